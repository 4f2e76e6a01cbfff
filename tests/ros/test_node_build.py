"""Building the node's simulator and stepping it, without ROS (flexgust_ros.ros.build and .session).

The retrim process builds the plant in a child and sends it back pickled: a pickled plant, linear
or nonlinear, must step bit for bit as the original, and the child's plant as the one the node
builds at start-up.  A step of the nonlinear plant that raises must leave the session with the last
good state recorded and the failure named, and a restart must step again as a fresh plant does.
The operating point is the session's (tests/conftest.py); the child reuses it.
"""
from __future__ import annotations

import pickle

import numpy as np
import pytest

from flexgust_ros.config import default_aircraft_path, load_aircraft
from flexgust_ros.errors import FlexgustError, OutOfRangeError
from flexgust_ros.ros.build import BuildProcess, build_simulation
from flexgust_ros.ros.params import PLANTS, SimSettings
from flexgust_ros.ros.session import SimSession
from flexgust_ros.simulation import (PlantKind, SimulationSettings, TurbulenceModel, TurbulenceSettings,
                                     build_simulator)

SEED = 11
#: [m/s] a 1-cos gust that drives a strip of the nonlinear plant past 20 deg at t = 2.65 s
VIOLENT_MPS = 8.0


@pytest.fixture(scope='module')
def base():
    return load_aircraft()


@pytest.fixture(scope='module')
def op(paper_operating_point):
    """``OperatingPoint.solve(load_aircraft())``, the session's (tests/conftest.py)."""
    return paper_operating_point


def node_settings(base, plant, gust_model='uniform', sigma_mps=0.3048):
    return SimSettings(aircraft_path=str(default_aircraft_path()), plant=plant, center_pod_kg=base.center_pod_mass_kg,
                       airspeed_mps=base.flight.airspeed_m_per_s, dt_s=0.01, gust_model=gust_model,
                       sigma_mps=sigma_mps, length_scale_m=762.0, seed=SEED)


def assert_same_steps(a, b, n, command_at=50):
    """``n`` steps of two simulators give identical snapshots (a flap command from step ``command_at``)."""
    for k in range(n):
        if k == command_at:
            c = a.description.trim.controls_rad + np.linspace(-0.01, 0.01, len(a.description.surface_names))
            a.command(c)
            b.command(c)
        sa, sb = a.step(), b.step()
        for name in ('loads', 'rigid', 'gust_mps', 'position_m', 'attitude_rad', 'controls_rad'):
            assert np.array_equal(getattr(sa, name), getattr(sb, name)), (name, k)
        assert np.array_equal(sa.vz_mps, sb.vz_mps), k


@pytest.mark.parametrize('plant', PLANTS)
def test_a_pickled_plant_steps_bit_for_bit_as_the_original(op, plant):
    """The linear plant's stepper keeps its state in views of one aligned block, and the nonlinear
    plant holds SuperLU factors: both are rebuilt on unpickling, so the copy of a plant that has
    already stepped goes on exactly as the original."""
    turbulence = TurbulenceSettings(model=TurbulenceModel.UNIFORM, seed=SEED)
    sim = build_simulator(op, SimulationSettings(plant=PlantKind(plant), turbulence=turbulence))
    for _ in range(7):
        sim.step()
    copy = pickle.loads(pickle.dumps(sim, protocol=pickle.HIGHEST_PROTOCOL))
    assert_same_steps(sim, copy, 300)


@pytest.mark.parametrize('plant', PLANTS)
def test_the_retrim_process_builds_the_plant_the_node_builds_at_start(base, op, plant):
    """BuildProcess (a spawned child, the operating point reused) returns a plant that steps as the
    one build_simulation makes in this process."""
    settings = node_settings(base, plant)
    local = build_simulation(settings, base, reuse=op)
    remote = BuildProcess().run(settings, base, local)
    assert remote.log[0] == 'trim, linear model and modes reused (aircraft unchanged)'
    assert f'{plant} plant' in remote.log[-1]
    assert remote.sim.description.plant.value == plant
    assert_same_steps(local.sim, remote.sim, 300)


class _Sink:
    def __init__(self):
        self.t = []
        self.closed = False

    def log_snapshot(self, snap):
        self.t.append(snap.t_s)

    def flush(self):
        pass

    def close(self):
        self.closed = True


def test_a_failed_step_leaves_the_last_good_state_recorded_and_a_restart_steps_as_a_fresh_plant(base, op):
    """Given the nonlinear plant in a violent 1-cos gust, the session returns the library's states
    up to the step that raises, records the last good one (the error's snapshot), names the failure
    with its time, and after restart and reset it steps from the trim again as a fresh plant."""
    turbulence = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, sigma_mps=VIOLENT_MPS,
                                    amplitude_mps=VIOLENT_MPS, length_scale_m=762.0, seed=SEED)
    ref = build_simulator(op, SimulationSettings(plant=PlantKind.NONLINEAR, turbulence=turbulence))
    snaps = []
    with pytest.raises(OutOfRangeError) as caught:
        for _ in range(1000):
            snaps.append(ref.step())
    snaps.append(caught.value.snapshot)
    k_fail = len(snaps) - 1  # the step from t_k_fail raised; its start is the last good state
    assert 100 < k_fail < 500, k_fail

    built = build_simulation(node_settings(base, 'nonlinear', 'one_minus_cosine', VIOLENT_MPS), base, reuse=op)
    session = SimSession(built, [], ('command', 'commands', 'thrust'), lambda key, text: None, pytest.fail)
    session.sink = sink = _Sink()
    for k in range(k_fail + 1):
        assert session.failure is None, k
        snap, t_ns = session.step(command_timeout_ns=0)
        assert t_ns == k * 10_000_000
        assert np.array_equal(snap.loads, snaps[k].loads) and np.array_equal(snap.rigid, snaps[k].rigid), k
    f = session.failure
    assert f is not None and f.kind == 'OutOfRangeError' and f.published
    assert f.time_s == pytest.approx(k_fail * 0.01, abs=1e-12)
    assert 'angle of attack' in f.first_line and '\n' not in f.first_line
    assert session.k == k_fail + 1 and session.last_snap.t_s == pytest.approx(k_fail * 0.01)
    assert sink.t == [pytest.approx(k * 0.01) for k in range(k_fail + 1)]  # the last good state recorded
    assert session.rms.batch.count == k_fail + 1  # and in the statistics of compute_rms
    session.close_sink()
    assert sink.closed and session.sink is None
    # the plant stayed at the last good state: its shape is still there to draw
    assert np.all(np.isfinite(built.sim.shape_m()))
    session.restart()
    built.sim.reset()
    assert session.failure is None and session.k == 0
    fresh = build_simulator(op, SimulationSettings(plant=PlantKind.NONLINEAR, turbulence=turbulence))
    for k in range(50):
        snap, _ = session.step(command_timeout_ns=0)
        assert np.array_equal(snap.loads, fresh.step().loads), k


def test_a_plant_error_without_a_snapshot_publishes_nothing(base, op):
    """A FlexgustError that carries no snapshot: nothing to publish or record, the counter stays."""
    built = build_simulation(node_settings(base, 'linear'), base, reuse=op)
    session = SimSession(built, [], ('command', 'commands', 'thrust'), lambda key, text: None, pytest.fail)
    session.step(0)

    def broken():
        raise FlexgustError('broken plant\nsecond line')

    built.sim.step = broken
    snap, t_ns = session.step(0)
    assert snap is None and t_ns == 10_000_000 and session.k == 1
    assert session.failure.first_line == 'broken plant' and not session.failure.published
    assert session.failure.time_s == pytest.approx(0.01)
