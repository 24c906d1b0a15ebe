"""Runs of one stage from the same start share their gain updates (gm_tuner.iteration,
Trajectories) and come out exactly as if each had been run alone.

Truth: the same tune_stage run without the earlier runs (every update computed), and
design_point with the reuse switched off. The condition is the pitch stage at V 4835 m/s,
h 26 km (a node of the shipped schedule's grid), whose target Re s < -0.02 is not met: the
continuation and the bisection then tune it in looser members of its family from the same
start, which follow the failed run's trajectory while their half plane is not met.
"""

import dataclasses

import numpy as np
import pytest
from gm_tuner.cascade import build_stage, run_cascade
from gm_tuner.iteration import STALL_SWEEPS, InfeasibleRegionError, Trajectories, tune_stage
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.region_family import between, family_for
from gm_tuner.scheduling import design_point, without_alternatives
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.trim import trim

SPEED, ALTITUDE = 4835.365807607606, 26000.0
CHOSEN = without_alternatives(preset('cascade-integral'))


@pytest.fixture(scope='module')
def pitch():
    """The pitch stage, its target and its start gains as the cascade sets them there."""
    linear_model = linearize(trim(SPEED, ALTITUDE, Model()))
    spec = CHOSEN.stages[2]
    assert spec.stage == 'pitch'
    inner = dataclasses.replace(CHOSEN, stages=CHOSEN.stages[:2])
    start = run_cascade(inner, linear_model).gains.replace(**spec.fixed)
    return build_stage(linear_model, spec), spec.region, start


def outcome(stage, region, start, trajectories=None):
    """Everything a run decides: the error (message, gains, poles) or the gains and report."""
    try:
        gains, result = tune_stage(stage, region, start, trajectories=trajectories)
    except InfeasibleRegionError as exc:
        return 'not met', str(exc), exc.gains, exc.poles.tolist()
    return 'met', gains, result.as_dict()


def test_the_bisection_probes_reuse_the_failed_run_and_end_as_alone(pitch):
    stage, target, start = pitch
    runs = Trajectories()
    with pytest.raises(InfeasibleRegionError) as failed:
        tune_stage(stage, target, start, trajectories=runs)
    assert runs.reuses == 0
    member = family_for('pitch', target).member(failed.value.poles)
    probes = [between(target, member)]
    probes.append(between(probes[0], member))
    for probe in probes:
        before = runs.reuses
        shared = outcome(stage, probe, start, runs)
        assert shared[0] == 'not met'
        # Every update of the probe's run came from the first one (2 gains, >= 30 sweeps).
        assert len(runs.runs[-1]) == runs.reuses - before >= 2 * STALL_SWEEPS
        assert shared == outcome(stage, probe, start)


@pytest.mark.parametrize(
    'region',
    [
        None,  # the continuation's member: the 'reach' rule meets it at once
        Region(alpha=-0.016, xi=0.3, omega=5.0),  # a tighter cone: another iterative region
        Region(alpha=-0.004, xi=0.1, omega=5.0),  # a half plane met along the first gain
    ],
)
def test_where_the_runs_part_the_updates_are_computed(pitch, region):
    stage, target, start = pitch
    runs = Trajectories()
    with pytest.raises(InfeasibleRegionError) as failed:
        tune_stage(stage, target, start, trajectories=runs)
    region = region or family_for('pitch', target).member(failed.value.poles)
    shared = outcome(stage, region, start, runs)
    alone = outcome(stage, region, start)
    assert shared == alone
    made = len(runs.runs[-1])
    assert runs.reuses < made  # the run computed updates of its own


def test_design_point_is_the_same_without_reuse(monkeypatch):
    shared = design_point(CHOSEN, SPEED, ALTITUDE)
    monkeypatch.setattr(Trajectories, 'reused', lambda self, index, gains, target: None)
    alone = design_point(CHOSEN, SPEED, ALTITUDE)
    assert shared.adapted == alone.adapted == ('pitch',)
    assert shared.gains == alone.gains
    assert shared.regions == alone.regions and shared.unmet == alone.unmet
    assert (shared.start, shared.reason) == (alone.start, alone.reason)
    np.testing.assert_array_equal(
        [shared.gains[n] for n in shared.gains.names], [alone.gains[n] for n in alone.gains.names]
    )
