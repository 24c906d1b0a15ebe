"""The whole tuning cascade: the stages of a preset, inner to outer (docs/tuning.md).

Each stage starts from zero values of its own gains (the paper starts from the open loop)
and from upstream gains chosen by the preset (published or tuned). The result carries, per
stage, everything the tuner decided (:class:`gm_tuner.iteration.StageResult`), the upstream
gains it used, the report-only alternatives, and a final check of the poles with the final
set of gains.
"""

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from hsv_controller.gains import PAPER_GAINS, Gains, paper_gains
from hsv_controller.loops import LawDefinition
from hsv_sim.dynamics import Model
from hsv_sim.linearize import LinearModel, linearize
from hsv_sim.trim import trim
from hsv_sim.vehicle import model_options

from hsv_controller import loops
from hsv_sim import paper_values

from .iteration import (
    STALL_SWEEPS,
    InfeasibleRegionError,
    StageResult,
    Trajectories,
    pole_pairs,
    tune_stage,
)
from .presets import Preset, StageSpec, preset
from .region import Region
from .stages import Stage, stage_for


@dataclasses.dataclass(frozen=True)
class StageReport:
    """A stage's result in the cascade, with its context."""

    result: StageResult
    note: str
    upstream: dict  # gains of the earlier stages used while tuning this one
    alternatives: dict  # label -> dict (region, gains, poles) or {'error': message}
    final_poles: np.ndarray  # stage poles with the cascade's final gains
    final_inside: bool | None  # those poles inside the target region (None: no region)
    stage: Stage  # the stage structure (for plots and further analysis)
    tuned_at: Gains  # all gains as they were at the end of this stage's iteration

    def as_dict(self) -> dict[str, Any]:
        return {
            **self.result.as_dict(),
            'note': self.note,
            'upstream_gains': dict(self.upstream),
            'alternatives': self.alternatives,
            'final_poles': pole_pairs(self.final_poles),
            'final_inside_region': self.final_inside,
        }


@dataclasses.dataclass(frozen=True)
class CascadeResult:
    preset: str
    description: str
    upstream: str
    gains: Gains
    stages: tuple  # of StageReport
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        return {
            'preset': self.preset,
            'description': self.description,
            'upstream': self.upstream,
            'gains': self.gains.as_dict(),
            'paper_gains': PAPER_GAINS.as_dict(),
            'seconds': self.seconds,
            'stages': [stage.as_dict() for stage in self.stages],
        }


def build_stage(linear_model: Any, spec: StageSpec, law: LawDefinition = loops.LAW) -> Stage:
    """The :class:`gm_tuner.stages.Stage` of ``law`` for a StageSpec."""
    return stage_for(linear_model, spec.stage, spec.gain_names, law)


def _fixed_result(stage, spec, gains):
    poles = stage.poles(gains)
    return StageResult(
        stage=spec.stage,
        model=stage.model,
        region=None,
        gains={name: gains[name] for name in spec.gain_names},
        steps=(),
        poles=poles,
        inside=None,
        converged=True,
        sweeps=0,
        final_intervals={},
    )


def _alternative(stage, region, start):
    try:
        _, result = tune_stage(stage, region, start)
    except InfeasibleRegionError as exc:
        return {'region': region.as_dict(), 'error': str(exc)}
    return {
        'region': region.as_dict(),
        'gains': result.gains,
        'poles': pole_pairs(result.poles),
    }


def _tuned(
    memo: dict[Any, Any],
    stage: Stage,
    region: Region,
    start: Gains,
    progress: Callable[..., object] | None,
    stall_sweeps: int = STALL_SWEEPS,
) -> Any:
    """:func:`tune_stage` once per (stage, region, start gains) in ``memo`` (its error too);
    the runs in other regions from the same start share their updates (Trajectories)."""
    key = ('tuned', stage.name, stage.gain_names, region, start, stall_sweeps)
    if key not in memo:
        trail = ('trajectories', stage.name, stage.gain_names, start)
        runs = memo.setdefault(trail, Trajectories())
        try:
            memo[key] = tune_stage(
                stage,
                region,
                start,
                progress=progress,
                trajectories=runs,
                stall_sweeps=stall_sweeps,
            )
        except InfeasibleRegionError as exc:
            memo[key] = exc
    if isinstance(memo[key], InfeasibleRegionError):
        raise memo[key]
    return memo[key]


def run_cascade(
    preset: Preset,
    linear_model: LinearModel,
    progress: Callable[[str], object] | None = None,
    memo: dict[Any, Any] | None = None,
    initial: Gains | None = None,
    stall_sweeps: Sequence[int] | None = None,
) -> CascadeResult:
    """Tune every stage of ``preset`` (of its law, ``preset.law``) on ``linear_model`` (an
    hsv_sim LinearModel).

    ``progress(message)`` is called once per stage and per sweep (for a CLI's stderr).
    ``memo``: a dict kept by the caller between runs on the same ``linear_model``: a stage
    whose structure, region and start gains were tuned before is not tuned again (a stage's
    iteration is a function of those alone), so runs that differ in one stage's region redo
    that stage and the ones after it only.
    ``initial``: the values each tuned stage starts its own gains from (default zero, the
    open loop; gm_tuner.scheduling.design_point's second start is the nominal design).
    Raises InfeasibleRegionError naming the stage and region if one cannot be met.
    """
    started = time.perf_counter()
    law = preset.law
    tuned = Gains(law)
    results = []
    stages: list[tuple] = []
    memo = {} if memo is None else memo
    for spec in preset.stages:
        structure = ('stage', law, spec.stage, tuple(spec.gain_names))
        if structure not in memo:
            memo[structure] = build_stage(linear_model, spec, law)
        stage = memo[structure]
        earlier = [name for done in stages for name in done[0].gain_names]
        source = paper_gains(law) if preset.upstream == 'published' else tuned
        upstream = {name: source[name] for name in earlier}
        own = {name: 0.0 if initial is None else initial[name] for name in spec.gain_names}
        start = tuned.replace(**upstream, **own)
        if progress:
            target = spec.region.describe() if spec.region else 'fixed gains'
            progress(f'stage {spec.stage}: {stage.model}; region {target}')
        start = start.replace(**spec.fixed)  # gains the stage holds (all, without a region)
        if spec.region is None:
            result = _fixed_result(stage, spec, start)
        else:
            sweep_progress = None
            if progress:

                def sweep_progress(
                    stage_: Stage, sweep: int, gains: Gains, spec: StageSpec = spec
                ) -> None:
                    values = ', '.join(f'{n} {gains[n]:.6g}' for n in spec.gain_names)
                    progress(f'  sweep {sweep}: {values}')

            stall = STALL_SWEEPS if stall_sweeps is None else stall_sweeps[len(stages)]
            start, result = _tuned(memo, stage, spec.region, start, sweep_progress, stall)
        alternatives = {
            label: _alternative(stage, region, start) for label, region in spec.alternatives.items()
        }
        tuned = tuned.replace(**spec.fixed).replace(**result.gains)
        stages.append((spec, stage, result, upstream, alternatives, start))
    for spec, stage, result, upstream, alternatives, tuned_at in stages:
        final_poles = stage.poles(tuned)
        final_inside = None if spec.region is None else spec.region.contains(final_poles)
        results.append(
            StageReport(
                result=result,
                note=spec.note,
                upstream=upstream,
                alternatives=alternatives,
                final_poles=final_poles,
                final_inside=final_inside,
                stage=stage,
                tuned_at=tuned_at,
            )
        )
    return CascadeResult(
        preset=preset.name,
        description=preset.description,
        upstream=preset.upstream,
        gains=tuned,
        stages=tuple(results),
        seconds=time.perf_counter() - started,
    )


def paper_linear_model(variant: str = 'paper') -> LinearModel:
    """The linear models at the paper's flight condition (V0 4500 m/s, h0 33500 m)."""
    model = Model(options=model_options(variant))
    condition = paper_values.FLIGHT_CONDITION
    return linearize(trim(condition['speed'], condition['altitude'], model))


def tuned_gains(integral: bool = False) -> Gains:
    """Gains of the ``paper`` preset (``paper-integral`` with integral=True) at the paper's
    flight condition: the tuner's answer that the controller and the reports use."""
    name = 'paper-integral' if integral else 'paper'
    return run_cascade(preset(name), paper_linear_model()).gains
