"""A loop and a region part defined only here, taken through tuning, the controller and the
offline simulation (docs/extending.md). The law is the paper's with that loop and its mode,
``PAPER_LAW.with_loop(GAMMA).with_mode(FLIGHT_PATH)``: a value passed where it matters, so
the law the programs fly (``loops.LAW``) is untouched, whatever it is.

The loop: flight-path angle gamma = theta - alpha, a PI loop that commands pitch, flown in a
mode 'flight-path' beside the velocity loop. The region part: Re(s) > -sigma, poles no faster
than sigma (an actuator-bandwidth bound), with its own guardian map. Truth: the law's
matrices written out by hand, eigenvalues by LAPACK, and the nonlinear run against the step.
"""

import dataclasses
import math

import numpy as np
import pytest
from gm_tuner.bialternate import bialternate_identity
from gm_tuner.cascade import paper_linear_model, run_cascade
from gm_tuner.guardian import MapFactor, shifted_determinant
from gm_tuner.intervals import guarded_interval_with_limits
from gm_tuner.presets import Preset, StageSpec, preset
from gm_tuner.region import Region
from gm_tuner.stages import affine_in_gain, stage_for
from hsv_bringup.foxglove_layout import layout
from hsv_controller.batch import simulate_batch
from hsv_controller.closed_loop import acting_integrators, closed_loop
from hsv_controller.control_law import law_matrices
from hsv_controller.gains import Gains, gain_units, paper_gains
from hsv_controller.loops import PAPER_LAW
from hsv_controller.scenarios import Scenario, SetpointStep
from hsv_controller.schedule import Schedule
from hsv_controller.simulation import run_metrics, simulate
from hsv_sim.vehicle import Uncertainty

from hsv_controller import loops

GAMMA = loops.Loop(
    'gamma',
    'flight-path',
    {'theta': 1.0, 'alpha': -1.0},
    'rad',
    drives='theta',
    proportional=loops.Gain('kp_gamma', 'rad/rad'),
    integral=loops.Gain('ki_gamma', '1/s'),
    tuned=('kp_gamma', 'ki_gamma'),
    max_offset=math.radians(5.0),
    topic='hsv/cmd/flight_path',
    display_unit='deg',
    display_factor=math.pi / 180.0,
)
FLIGHT_PATH = loops.Mode('flight-path', ('gamma', 'V'), stage='flight_path')
LAW = PAPER_LAW.with_loop(GAMMA).with_mode(FLIGHT_PATH)
PAPER_GAINS = paper_gains(LAW)  # the paper's gains on LAW: the new loop's are zero
LOOPS = LAW.loop_names
# The altitude is not controlled in this mode: its level-flight root (V and h) stays at 0,
# so the half plane admits it and no damping cone can hold (its map guards det(A)).
FLIGHT_PATH_REGION = Region(alpha=1e-3, omega=6.0)


@dataclasses.dataclass(frozen=True)
class NoFasterThan:
    """Re(s) > -sigma: its map is det((A + sigma I) (.) I) det(A + sigma I)."""

    value: float
    name: str = 'sigma'

    def inside(self, eigenvalues):
        return np.asarray(eigenvalues).real > -self.value

    def margin(self, eigenvalues):
        return np.asarray(eigenvalues).real.min(axis=-1, initial=np.inf) + self.value

    def factors(self):
        sigma = self.value

        def coefficients(A0, A1):
            return [bialternate_identity(A0 + sigma * np.eye(len(A0))), bialternate_identity(A1)]

        def pairs(function):
            def spectral(eigenvalues):
                i, j = np.triu_indices(len(eigenvalues), k=1)
                return function(eigenvalues[i], eigenvalues[j])

            return spectral

        pair = MapFactor(
            part=self.name,
            name=f'det((A + {sigma:g} I) (.) I)',
            degree=1,
            coefficients=coefficients,
            spectral=pairs(lambda li, lj: 0.5 * (li + lj) + sigma),
            spectral_scale=pairs(lambda li, lj: abs(li) + abs(lj) + sigma),
        )
        return [pair, shifted_determinant(self.name, -sigma)]

    def relaxed(self, poles, margin):
        fastest = float(np.asarray(poles).real.min())
        return self if fastest > -self.value else NoFasterThan(-fastest + margin)

    def describe(self):
        return f'Re(s) > {-self.value:g}'


def test_an_added_loop_joins_every_table_of_its_law_and_leaves_the_paper_s_alone():
    assert LOOPS == ('theta', 'h', 'V', 'gamma')
    assert {'kp_gamma', 'ki_gamma'} <= set(LAW.gain_names)
    assert gain_units(LAW)['ki_gamma'] == '1/s'
    assert PAPER_GAINS['kp_gamma'] == 0.0
    assert LAW.stage_names[-1] == 'flight_path'
    assert LAW.stage_gains('flight_path') == ('kp_gamma', 'ki_gamma', 'kp_v', 'kd_v')
    assert LAW.active_loops('flight-path') == tuple(LAW.loop(n) for n in ('V', 'gamma', 'theta'))
    assert LAW.setpoint_names[-1] == 'hsv/cmd/flight_path'
    # The paper's law is a value apart: unchanged, and so is every table derived from it.
    assert PAPER_LAW.loop_names == ('theta', 'h', 'V') and 'kp_gamma' not in PAPER_LAW.gain_names
    assert LAW.with_loop is not None and PAPER_LAW.modes == LAW.modes[:2]
    with pytest.raises(ValueError, match='unknown mode'):
        Scenario('gamma', 'flight-path', 1.0, (), law=PAPER_LAW)
    with pytest.raises(ValueError, match='drives'):
        PAPER_LAW.with_loop(dataclasses.replace(GAMMA, drives='nothing'))
    with pytest.raises(ValueError, match='already defined'):
        LAW.with_loop(GAMMA)
    with pytest.raises(ValueError, match='relative'):
        dataclasses.replace(GAMMA, topic='/hsv/cmd/flight_path')


def test_gain_names_and_their_hash_do_not_change_when_another_law_is_made():
    before = (PAPER_LAW.gain_names, hash(PAPER_LAW.gain_names), hash(PAPER_LAW))
    extended = PAPER_LAW.with_loop(
        dataclasses.replace(
            GAMMA, name='gamma2', proportional=None, integral=loops.Gain('ki_g2', '1/s')
        )
    )
    assert extended.gain_names[-1] == 'ki_g2'
    assert (PAPER_LAW.gain_names, hash(PAPER_LAW.gain_names), hash(PAPER_LAW)) == before
    # Gains of two laws are not interchangeable: a controller refuses the other law's.
    assert paper_gains(PAPER_LAW) != paper_gains(LAW)


def test_a_schedule_of_the_extended_law_round_trips_through_its_parameters():
    speeds, altitudes = [4000.0, 5000.0], [30000.0, 36000.0]
    tables = {
        name: [PAPER_GAINS[name] * f for f in (0.9, 1.0, 1.1, 1.2)] for name in LAW.gain_names
    }
    tables['kp_gamma'] = [0.1, 0.2, 0.3, 0.4]
    schedule = Schedule(speeds, altitudes, tables, LAW)
    again = Schedule.from_parameters(schedule.as_parameters(), law=LAW)
    assert again.as_parameters() == schedule.as_parameters()
    assert set(again.as_parameters()) == {'speeds', 'altitudes', *LAW.gain_names}
    gains, clamped = again.gains(4500.0, 33000.0)
    assert gains.law == LAW and not clamped
    assert gains['kp_gamma'] == pytest.approx(0.25, rel=1e-12)  # bilinear: the middle
    # The paper's law does not know the new gains.
    with pytest.raises(ValueError, match='unknown key'):
        Schedule.from_parameters(schedule.as_parameters(), law=PAPER_LAW)


def test_the_law_of_the_new_loop_is_the_cascade_written_out():
    g = PAPER_GAINS.replace(kp_gamma=0.7, ki_gamma=0.2)
    law = law_matrices(g, 'flight-path')
    y = {name: LAW.measurement_names.index(name) for name in LAW.measurement_names}
    # theta_c = Kp_g (r_g - theta + alpha) + Ki_g z_g;
    # d_de = -Ka_alpha alpha - Ka_q q + Kp_theta (theta_c - theta) + Ki_theta z_theta
    kp_t, kp_g = g['kp_theta'], g['kp_gamma']
    assert law.Dy[0, y['theta']] == pytest.approx(-kp_t * kp_g - kp_t, rel=1e-15)
    assert law.Dy[0, y['alpha']] == pytest.approx(-g['k_a_alpha'] + kp_t * kp_g, rel=1e-15)
    assert law.Dz[0, LOOPS.index('gamma')] == pytest.approx(kp_t * g['ki_gamma'], rel=1e-15)
    assert law.Dr[0, LOOPS.index('gamma')] == pytest.approx(kp_t * kp_g, rel=1e-15)
    # the velocity loop acts as in altitude mode, the altitude loop is off
    assert law.Dy[1, y['V']] == -g['kp_v'] and law.Dy[1, y['V_dot']] == -g['kd_v']
    assert not law.Dr[:, LOOPS.index('h')].any() and not law.Ey[LOOPS.index('h')].any()
    assert law.Ey[LOOPS.index('gamma'), y['theta']] == -1.0
    assert law.Ey[LOOPS.index('gamma'), y['alpha']] == 1.0


def test_the_new_loop_is_tuned_controlled_and_flown():
    """Guardian-map tuning of its stage, the tuner's poles equal to the linear closed loop's,
    and the nonlinear offline run following a flight-path step."""
    linear = paper_linear_model()
    paper = preset('paper')
    plan = Preset(
        'flight-path',
        'paper inner stages, then the flight-path stage',
        paper.stages[:3]
        + (
            StageSpec(
                'flight_path',
                FLIGHT_PATH_REGION,
                ('kp_gamma', 'ki_gamma'),
                fixed={'kp_v': PAPER_GAINS['kp_v'], 'kd_v': PAPER_GAINS['kd_v']},
            ),
        ),
        upstream='published',
        law=LAW,
    )
    result = run_cascade(plan, linear)
    report = result.stages[-1]
    assert report.result.converged and report.final_inside
    gains = result.gains
    assert gains['kp_gamma'] > 0.0 and gains['ki_gamma'] > 0.0
    # The stage's poles are the linear closed loop's: 7-state model, integrators of the pitch
    # and flight-path loops (the velocity integral gain is not tuned).
    loop = closed_loop(linear.A7, linear.B7, gains, 'flight-path', integrators=('theta', 'gamma'))
    assert np.sort_complex(report.final_poles) == pytest.approx(
        np.sort_complex(np.linalg.eigvals(loop.A)), abs=1e-9
    )
    assert FLIGHT_PATH_REGION.contains(np.linalg.eigvals(loop.A))

    step = math.radians(0.05)  # small: the tuned Kp_gamma is large (the disk bounds it)
    plan = Scenario('gamma-step', 'flight-path', 40.0, (SetpointStep(1.0, 'gamma', step),), law=LAW)
    run = simulate(plan, gains)
    assert run.completed
    gamma = run.measured('gamma')
    assert np.array_equal(gamma, run.state('theta') - run.state('alpha'))
    trim_gamma = gamma[0]
    assert abs(gamma[run.t < 1.0] - trim_gamma).max() < 1e-9
    assert gamma[-1] - trim_gamma == pytest.approx(step, rel=0.02)  # the integrator's zero error
    assert run.reference('gamma')[-1] == pytest.approx(trim_gamma + step, rel=1e-12)
    assert abs(run.state('V')[-1] - run.state('V')[0]) < 1.0  # m/s: the speed is held
    # The linear closed loop predicts the small-step response (zero-order hold aside).
    responses = _linear_step(loop, LOOPS.index('gamma'), step, run.t - 1.0)
    predicted = responses[:, loop.states.index('x4')] - responses[:, loop.states.index('x1')]
    error = np.abs(predicted - (gamma - trim_gamma))
    assert error.max() < 0.25 * step and error[-100:].max() < 1e-3 * step


def test_the_new_loop_flies_in_the_batch_simulator_with_its_step_metrics():
    """The batch simulator (robustness analysis) takes the loop from its definition: each
    sample equals its scalar run, and the metrics are those of gamma = theta - alpha."""
    gains = PAPER_GAINS.replace(kp_gamma=1.5, ki_gamma=0.3)
    plan = Scenario('gamma-step', 'flight-path', 20.0, (SetpointStep(1.0, 'gamma', 1e-3),), law=LAW)
    samples = [Uncertainty(), Uncertainty(cl=0.9, cd=1.1)]
    batch = simulate_batch(plan, samples, gains=gains, record=True)
    assert batch.loops == ('gamma',) and batch.completed.all()
    for i, uncertainty in enumerate(samples):
        run = simulate(plan, gains, uncertainty=uncertainty)
        scale = np.maximum(1.0, np.abs(run.x))
        assert np.max(np.abs(batch.history['x'][i] - run.x) / scale) < 1e-9
        metric = run_metrics(run)['gamma']
        gamma = run.measured('gamma')
        assert metric.final_error == pytest.approx(gamma[-1] - run.reference('gamma')[-1])
        assert batch.final_error['gamma'][i] == pytest.approx(metric.final_error, abs=1e-12)
        assert batch.overshoot_pct['gamma'][i] == pytest.approx(metric.overshoot_pct, abs=1e-9)
    # The integrators that act in its mode: pitch (inner) and gamma while Ki_gamma != 0.
    assert acting_integrators(gains, 'flight-path') == ('theta', 'gamma')
    assert acting_integrators(gains.replace(ki_gamma=0.0), 'flight-path') == ('theta',)
    assert acting_integrators(PAPER_GAINS, 'altitude') == ('theta',)  # Ki_h = Ki_V = 0


def test_the_new_loop_has_its_setpoint_topic_and_live_panels():
    assert LAW.setpoint_topics()['/hsv/cmd/flight_path'] == 'gamma'
    assert LAW.setpoint_topics('/fleet/b')['/fleet/b/hsv/cmd/flight_path'] == 'gamma'
    panels = layout(LAW)['configById']
    paths = [p['value'] for p in panels['Plot!gamma']['paths']]
    assert paths[:2] == ['/hsv/state.position[4]', '/hsv/cmd/flight_path.data']
    assert '/hsv/state.position[1]' in paths  # alpha, weight -1
    publish = panels['Publish!flight-path']
    assert publish['topicName'] == '/hsv/cmd/flight_path'
    assert 'flight-path mode; at most 5 deg from trim' in publish['buttonTooltip']


def test_the_new_loop_s_setpoints_are_recorded_and_drawn(tmp_path):
    """A bag with a flight-path setpoint (written by rosbags' serializer): the recorder's
    table has the topic, the flight log reads it, and hsv plot draws gamma = theta - alpha."""
    from bag_helpers import STATE, STORE, Float64, Header, JointState, Time
    from hsv_bag.reader import BagReader
    from hsv_bag.writer import BagWriter
    from hsv_bringup.cli.plot import panels, plot_flight
    from hsv_bringup.flight_log import flight
    from hsv_sim.contract.interface import recorded_topics, topic_types

    from hsv_bag import qos

    assert topic_types(LAW.setpoint_names)['hsv/cmd/flight_path'] == 'std_msgs/msg/Float64'
    assert 'hsv/cmd/flight_path' not in recorded_topics(PAPER_LAW.setpoint_names)
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/hsv/state', STATE, [qos.default_offer()])
        writer.add_topic('/hsv/cmd/flight_path', 'std_msgs/msg/Float64', [qos.default_offer()])
        for k in range(20):
            state = JointState(
                header=Header(stamp=Time(sec=0, nanosec=k * 10_000_000), frame_id=''),
                name=['alpha', 'theta'],
                position=np.array([0.03 + 0.001 * k, 0.05]),
                velocity=np.array([], dtype=float),
                effort=np.array([], dtype=float),
            )
            writer.write('/hsv/state', bytes(STORE.serialize_cdr(state, STATE)), k * 10_000_000)
        setpoint = bytes(STORE.serialize_cdr(Float64(data=0.021), 'std_msgs/msg/Float64'))
        writer.write('/hsv/cmd/flight_path', setpoint, 50_000_000)
    data = flight(BagReader(bag), law=LAW)
    assert data.setpoints['gamma'].values.tolist() == [0.021]
    assert data.signals['gamma'].values == pytest.approx(0.02 - 0.001 * np.arange(20), abs=1e-15)
    assert panels(LAW)['gamma'] == ('gamma (deg)', 1.0 / GAMMA.display_factor, 'gamma')
    assert 'gamma' not in panels(PAPER_LAW) and panels(PAPER_LAW)['theta'][2] == 'theta'
    paths = plot_flight(data, tmp_path, 'flight-path', law=LAW)
    assert tmp_path / 'gamma.png' in paths
    assert (tmp_path / 'gamma.png').read_bytes().startswith(b'\x89PNG')


def _linear_step(loop, reference, size, times):
    """x(t) of the linear closed loop for a step of ``size`` in one reference at t = 0, on the
    uniform grid ``times`` (exact discretization: one matrix exponential)."""
    from scipy.linalg import expm

    n = loop.A.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n] = loop.A
    block[:n, n] = loop.B[:, reference] * size
    step = expm(block * (times[1] - times[0]))
    augmented = np.zeros(n + 1)
    augmented[n] = 1.0
    out = np.zeros((times.size, n))
    for k, t in enumerate(times):
        if t > 0.0:
            augmented = step @ augmented
        out[k] = augmented[:n]
    return out


def test_a_region_part_defined_here_guards_the_tuning():
    linear = paper_linear_model()
    stage = stage_for(linear, 'k_a_q')
    start = PAPER_GAINS.replace(k_a_q=0.0)
    base = Region(alpha=-1.0, xi=0.35, omega=10.0)
    limited = Region(alpha=-1.0, xi=0.35, omega=10.0, extra=(NoFasterThan(4.0),))
    assert limited.parts == ('alpha', 'xi', 'omega', 'sigma')
    assert limited.describe().endswith('Re(s) > -4')
    A0, A1 = affine_in_gain(stage, start, 'k_a_q')
    wide, _ = guarded_interval_with_limits(A0, A1, PAPER_GAINS['k_a_q'], base)
    narrow, parts = guarded_interval_with_limits(A0, A1, PAPER_GAINS['k_a_q'], limited)
    # The new part cuts the interval: at its new end a pole sits on Re(s) = -4 (LAPACK).
    assert narrow[1] < wide[1] and parts[1] == 'sigma'
    end_poles = np.linalg.eigvals(A0 + narrow[1] * A1)
    assert end_poles.real.min() == pytest.approx(-4.0, abs=1e-6)
    inside = np.linalg.eigvals(A0 + 0.5 * (narrow[0] + narrow[1]) * A1)
    assert limited.contains(inside) and not limited.contains(end_poles * 1.01)
    # Through the whole iteration: the tuned poles obey the new part as well.
    spec = StageSpec('k_a_q', limited, ('k_a_q',), fixed={'k_a_alpha': PAPER_GAINS['k_a_alpha']})
    plan = Preset('limited', 'k_a_q with a speed bound', (spec,), upstream='published')
    tuned = run_cascade(plan, linear).stages[0]
    assert tuned.final_inside and (tuned.final_poles.real > -4.0).all()
    assert Gains(**tuned.result.gains)['k_a_q'] < wide[1]
