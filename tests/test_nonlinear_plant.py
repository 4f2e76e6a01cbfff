"""The nonlinear plant against the linear one, and how it stops (what tests/test_plants.py does not cover).

1. Small-amplitude limit: in a 1-cos gust of 0.01 ft/s every output of the nonlinear plant, as a
   perturbation from trim, equals the linear plant's within 1 % of its peak; in turbulence of
   sigma = 0.01 ft/s their RMS agree (slow).
2. Out of range: a gust that takes a strip beyond attached flow stops the run with OutOfRangeError,
   the record up to the last good step and the plant at that step.
3. Unstable trims run in both plants; only the frequency-domain prediction is refused.
"""

import math

import numpy as np
import pytest

from flexgust_ros.config import FT_M, LBM_KG
from flexgust_ros.errors import OutOfRangeError, UnstableTrimError
from flexgust_ros.simulation import (LinearPlant, OperatingPoint, PlantKind, SimulationSettings, TurbulenceModel,
                                     TurbulenceSettings, build_simulator)

#: [rad/s] the linear plant's modal cutoff for the comparison: with the default 100 rad/s its static
#: residualisation of the faster modes differs from the marched model by up to 1.13 % of a peak
#: (twisting moment near the pods); at 2,000 rad/s the worst output is within 0.21 % (measured)
COMPARISON_CUTOFF_RADPS = 2000.0
#: the required agreement, a fraction of each output's peak (1-cos) or RMS (turbulence)
SMALL_AMPLITUDE_TOL = 0.01
#: outputs whose peak is below this fraction of the largest of their kind are zero by symmetry (the
#: antisymmetric motion in a symmetric gust) or by construction (the free ends): round-off only
NEGLIGIBLE = 1e-6


def _perturbations(sim, n):
    rec = sim.run(n)
    names = sim.description.outputs.names
    return names, np.column_stack([rec.perturbation(nm) for nm in names])


def _significant(names, scale):
    """Outputs whose scale is not negligible against the largest of their kind (the same quantity)."""
    kind = [nm.split("@")[0] if "@" in nm else "rigid" for nm in names]
    largest = {k: max(s for kk, s in zip(kind, scale) if kk == k) for k in set(kind)}
    return np.array([s > NEGLIGIBLE * largest[k] for k, s in zip(kind, scale)])


def _pair(operating_point, turbulence, n):
    nonlinear = build_simulator(operating_point, SimulationSettings(plant=PlantKind.NONLINEAR, turbulence=turbulence))
    names, y_nl = _perturbations(nonlinear, n)
    linear = LinearPlant(operating_point, turbulence=turbulence, cutoff_radps=COMPARISON_CUTOFF_RADPS)
    _, y_lin = _perturbations(linear, n)
    return names, y_lin, y_nl


def test_small_one_minus_cosine_gust_every_output_matches_the_linear_plant(paper_operating_point):
    turbulence = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=0.01 * FT_M,
                                    gradient_m=30 * FT_M, start_s=1.0)
    names, lin, nl = _pair(paper_operating_point, turbulence, 1500)
    peak = np.abs(lin).max(axis=0)
    real = _significant(names, peak)
    assert real.sum() > 270  # loads, velocities, geometry of the symmetric response
    error = np.abs(nl - lin).max(axis=0) / np.where(real, peak, 1.0)
    worst = int(np.argmax(np.where(real, error, 0.0)))
    print(f"{real.sum()} outputs, worst {names[worst]}: {error[worst]:.2e} of its peak")
    assert error[real].max() < SMALL_AMPLITUDE_TOL, names[worst]
    for name in ("M2@16r", "F3@16r", "vz@31", "dz@31", "twist@31", "dihedral@r", "alpha", "w", "q"):
        assert real[names.index(name)], name


@pytest.mark.slow
def test_small_turbulence_every_output_has_the_linear_plants_rms(paper_operating_point):
    """300 s of non-uniform turbulence of sigma = 0.01 ft/s (measured: 275 of 279 outputs within 1 %, the
    worst, the chordwise bending moment next to the tips, 1.19 %; pointwise the histories differ more,
    in the 60-320 rad/s content of the held gust that dt = 0.01 s does not resolve:
    docs/nonlinear_marching.md)."""
    names, lin, nl = _pair(paper_operating_point, TurbulenceSettings(sigma_mps=0.01 * FT_M, seed=3), 30000)
    rms_lin, rms_nl = np.sqrt((lin ** 2).mean(axis=0)), np.sqrt((nl ** 2).mean(axis=0))
    real = _significant(names, rms_lin)
    ratio = rms_nl[real] / rms_lin[real]
    main = [names.index(n) for n in ("M2@16r", "F3@16r", "vz@31", "dz@31", "alpha", "w", "q")]
    assert np.all(np.abs(rms_nl[main] / rms_lin[main] - 1) < SMALL_AMPLITUDE_TOL)
    assert np.abs(ratio - 1).max() < 2 * SMALL_AMPLITUDE_TOL
    assert np.mean(np.abs(ratio - 1) < SMALL_AMPLITUDE_TOL) > 0.97


def test_a_gust_beyond_attached_flow_stops_the_run_and_keeps_the_record(paper_operating_point):
    """A 40 ft/s gust on a 40 ft/s aircraft: a strip passes 20 deg; the run stops with the record of
    every step before, the plant at the last good step, and the error names where and when."""
    turbulence = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=40 * FT_M,
                                    gradient_m=30 * FT_M, start_s=0.2)
    sim = build_simulator(paper_operating_point, SimulationSettings(plant=PlantKind.NONLINEAR, turbulence=turbulence))
    chunks = []
    with pytest.raises(OutOfRangeError, match="attached flow") as info:
        sim.run(500, on_chunk=chunks.append)
    exc = info.value
    assert exc.quantity == "angle_of_attack_rad" and abs(exc.value) > exc.limit == pytest.approx(math.radians(20))
    rec = exc.record
    assert rec is not None and rec.n_steps == sim.k + 1 and rec.t_s[-1] == pytest.approx(exc.time_s)
    assert exc.snapshot.t_s == pytest.approx(exc.time_s) and np.array_equal(rec.loads[-1], exc.snapshot.loads)
    assert sum(c.n_steps for c in chunks) == rec.n_steps
    assert np.all(np.isfinite(rec.loads)) and np.abs(np.degrees(rec.geometry[:, -1])).max() < 90
    with pytest.raises(OutOfRangeError):  # the plant stays at the last good step: the same step fails again
        sim.step()
    sim.reset()
    assert sim.k == 0


@pytest.mark.parametrize("plant", [PlantKind.LINEAR, PlantKind.NONLINEAR], ids=lambda p: p.value)
def test_an_unstable_trim_runs(plant):
    """At a 350 lb centre pod the phugoid is unstable (eigenvalue +0.0256 +- 0.499i 1/s): both plants
    fly it; only the frequency-domain prediction refuses (a PSD about it is meaningless)."""
    from flexgust_ros.config import load_aircraft

    op = OperatingPoint.solve(load_aircraft().with_center_pod_mass(350 * LBM_KG))
    assert not op.modes.stable
    turbulence = TurbulenceSettings(model=TurbulenceModel.ONE_MINUS_COSINE, amplitude_mps=FT_M, gradient_m=30 * FT_M)
    sim = build_simulator(op, SimulationSettings(plant=plant, turbulence=turbulence))
    assert not sim.description.stability.stable and "phugoid" in sim.description.stability.unstable_modes
    rec = sim.run(3000)
    assert rec.n_steps == 3000 and np.all(np.isfinite(rec.loads))
    with pytest.raises(UnstableTrimError, match="unstable"):
        sim.predicted_statistics()
