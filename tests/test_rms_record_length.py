"""How long a record ``compute_rms``'s time-domain ratio needs (docs/ros-interface.md#compute_rms-record-length).

The node's time-domain RMS is the standard deviation of everything published since the start,
reset or retrim, with a batch-means standard error of 10 s blocks (:class:`flexgust_ros.ros.rms.TimeDomainRms`,
:class:`flexgust_ros.simulation.BatchRms`).  This test runs the same estimator over the records of
many seeds (the library's linear plant, the node's default settings: non-uniform turbulence,
sigma 0.3048 m/s, L 762 m, dt 0.01 s) and checks the statements of the documentation:

* at 20 s (two blocks, the first standard error) and 60 s the ratio is biased low by the start from
  trim and its reported standard error is several times smaller than the spread over seeds;
* at 600 s the bias is below the reported standard error, the reported error is within a factor 2
  of the spread, and the spread is that of a Gaussian record, sqrt(I / 2T) with the integral
  correlation time I of the predicted PSD.

Run with ``-s`` to print the table the documentation quotes.
"""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow

SEEDS = range(100, 124)
CHECKPOINTS_S = (20, 60, 120, 300, 600)


@pytest.fixture(scope='module')
def spread(paper_operating_point):
    from flexgust_ros.ros.rms import TimeDomainRms
    from flexgust_ros.simulation import SimulationSettings, TurbulenceModel, TurbulenceSettings, build_simulator
    from flexgust_ros.simulation.statistics import integral_correlation_time_s

    dt = 0.01
    sim = build_simulator(paper_operating_point, SimulationSettings(
        dt_s=dt, turbulence=TurbulenceSettings(model=TurbulenceModel.NON_UNIFORM, seed=SEEDS[0])))
    td = TimeDomainRms(sim)
    pred = sim.predicted_statistics(td.names)
    icorr = integral_correlation_time_s(pred.omega_radps, pred.psd)
    steps = {round(T / dt): T for T in CHECKPOINTS_S}
    ratio = {T: [] for T in CHECKPOINTS_S}
    se = {T: [] for T in CHECKPOINTS_S}
    for seed in SEEDS:
        sim.reset(seed)
        td.reset()
        _, y = sim.run_outputs(max(steps), td.names)  # about trim; BatchRms removes the record mean anyway
        for k, row in enumerate(y, start=1):
            td.batch.add(row)
            if k in steps:
                rms, rms_se, _ = td.batch.result()
                ratio[steps[k]].append(rms / pred.rms)
                se[steps[k]].append(rms_se / pred.rms)
    out = {}
    for T in CHECKPOINTS_S:
        r, s = np.array(ratio[T]), np.array(se[T])
        out[T] = {'mean_ratio': r.mean(0), 'spread': r.std(0, ddof=1), 'reported_se': s.mean(0),
                  'z_spread': ((r - 1.0) / s).std(0, ddof=1), 'gaussian_se': np.sqrt(icorr / (2.0 * T))}
    print(f'\n{len(SEEDS)} seeds; outputs {td.names}; integral correlation time I = {np.round(icorr, 2)} s')
    print(f'{"T [s]":>6} {"mean ratio":>20} {"spread over seeds":>20} {"mean reported se":>20} '
          f'{"sqrt(I/2T)":>20} {"std of (ratio-1)/se":>22}')
    for T, o in out.items():
        cells = [' '.join(f'{x:6.3f}' for x in o[k]) for k in ('mean_ratio', 'spread', 'reported_se', 'gaussian_se')]
        print(f'{T:6.0f} ' + ' '.join(f'{c:>20}' for c in cells) + f' {" ".join(f"{x:6.2f}" for x in o["z_spread"]):>22}')
    return out


def test_short_records_are_biased_and_their_standard_error_is_far_too_small(spread):
    assert spread[20]['z_spread'][0] > 5  # M2@16r: two 10 s blocks say almost nothing about the error
    assert spread[60]['mean_ratio'][0] < 0.9  # the start from trim: the response has not built up yet
    assert spread[60]['z_spread'][0] > 2


def test_from_600_s_the_ratio_and_its_standard_error_are_meaningful(spread):
    o = spread[600]
    assert np.all(np.abs(o['mean_ratio'] - 1.0) < o['reported_se']), o
    assert np.all(o['z_spread'] < 2.0), o
    np.testing.assert_allclose(o['spread'], o['gaussian_se'], rtol=0.35)
