"""Shared pytest setup for flexgust_ros.

The paper's aircraft (config/patil_taylor_2006.yaml, centre pod 250 lb) is trimmed, linearized and
eigen-analysed once per test run: the session fixtures below hand the same objects to every test
that needs them (a cold trim and the QZ of the 831-state pencil cost about 2 s together, and
Table 2 another 2 s).  Their arrays are made read-only, so a test that writes into a shared
result fails at once instead of changing what the tests after it see.
"""
import os
import signal
from pathlib import Path

# One OpenBLAS thread unless the caller sets OPENBLAS_NUM_THREADS (before numpy is imported, and
# inherited by the CLI and node subprocesses): on a 2-core machine shared with other jobs,
# OpenBLAS's threads spin waiting for each other (see flexgust_ros.blas.blas_threads).  The
# fast suite measured at load 2-5: 98-105 s of CPU with the default thread count, 59-62 s with one.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
# No disk cache of operating points and turbulence kernels (flexgust_ros.cache), here and in the
# CLI and node children: the tests exercise the solves themselves, and a node's retrim keeps the
# duration its stream tests bound gaps against.  tests/test_cache.py turns it on in a temporary folder.
os.environ['FLEXGUST_CACHE_DIR'] = 'off'
# Figures in tests must never need a display.
os.environ.setdefault('MPLBACKEND', 'Agg')
# A shell without job control starts a background job with SIGINT ignored, and an ignored signal
# stays ignored in every child (Python then installs no KeyboardInterrupt handler): the Ctrl-C tests
# of the result files and the campaign would see their SIGINT dropped.  Restore the default here, in
# the pytest process and in each xdist worker, so that the children start with it too.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

#: the paper's "rigid" wing multiplies every rigidity by 50
RIGID_STIFFNESS_FACTOR = 50.0


def _read_only(*arrays):
    for a in arrays:
        a.flags.writeable = False


def pytest_collection_modifyitems(config, items):
    """Work units of ``pytest -n 2 --dist loadgroup`` (``make test``): every test under tests/ros in
    one group, so that one worker runs the node tests one after another (two started nodes at a
    time would load the wall-clock checks of each other) while the other worker runs the numerics;
    every other module is a group of its own, so that its module fixtures are built once.  A test's
    own ``xdist_group`` mark wins.  Without pytest-xdist the marks do nothing."""
    ros_dir = Path(__file__).resolve().parent / 'ros'
    for item in items:
        if item.get_closest_marker('xdist_group') is not None:
            continue
        path = Path(str(item.path)).resolve()
        group = 'ros' if ros_dir in path.parents else path.stem
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope='session')
def paper_aircraft():
    """The default aircraft, :func:`flexgust_ros.config.load_aircraft` (frozen dataclasses)."""
    from flexgust_ros.config import load_aircraft

    return load_aircraft()


@pytest.fixture(scope='session')
def paper_trim(paper_aircraft):
    """Level-flight trim of the default aircraft from a cold start (``solve_trim(load_aircraft())``)."""
    from flexgust_ros.analysis.trim import solve_trim

    tr = solve_trim(paper_aircraft)
    _read_only(tr.x, tr.u)
    return tr


@pytest.fixture(scope='session')
def paper_rigid_trim(paper_aircraft):
    """Trim of the paper's "rigid" wing: every rigidity of the default aircraft times 50."""
    from flexgust_ros.analysis.trim import solve_trim

    tr = solve_trim(paper_aircraft.with_stiffness_factor(RIGID_STIFFNESS_FACTOR))
    _read_only(tr.x, tr.u)
    return tr


@pytest.fixture(scope='session')
def paper_linear(paper_trim):
    """``linearize(paper_trim)``: the descriptor system [A] x' + [B] x = [G] u of eq. 40."""
    from flexgust_ros.analysis.linearize import linearize

    lin = linearize(paper_trim)
    _read_only(lin.A, lin.B, lin.G)
    return lin


@pytest.fixture(scope='session')
def paper_modes(paper_linear):
    """``modal_analysis(paper_linear)``: every finite eigenvalue with its label and eigenvectors."""
    from flexgust_ros.analysis.modes import modal_analysis

    ma = modal_analysis(paper_linear)
    _read_only(ma.right, ma.left)
    return ma


@pytest.fixture(scope='session')
def paper_table(paper_linear, paper_modes):
    """The paper's Table 2 for the default aircraft, ``paper_table2(lin, modes)`` with the 2x grid check."""
    from flexgust_ros.analysis.gust_tables import paper_table2

    table = paper_table2(paper_linear, paper_modes)
    for s in table.statistics:
        _read_only(*(a for a in (s.rms, s.intensity, s.n0_radps, s.n0_hz, s.omega_radps, s.psd, s.grid_change)
                     if isinstance(a, np.ndarray)))
    return table


@pytest.fixture(scope='session')
def paper_operating_point(paper_trim, paper_linear, paper_modes):
    """The :class:`~flexgust_ros.analysis.operating_point.OperatingPoint` of the fixtures above."""
    from flexgust_ros.analysis.operating_point import OperatingPoint

    return OperatingPoint.solve(paper_trim.aircraft, trim=paper_trim, lin=paper_linear, modes=paper_modes)


def pytest_assertrepr_compare(config, op, left, right):
    """Large byte strings (arrays compared bit for bit through ``tobytes()``): their lengths and the
    first byte that differs, instead of pytest's own diff, which took over 30 minutes on the
    megabytes of one failed comparison and looked like a hang."""
    if op != '==' or not isinstance(left, bytes) or not isinstance(right, bytes) or max(len(left), len(right)) <= 4096:
        return None
    n = min(len(left), len(right))
    differ = np.flatnonzero(np.frombuffer(left, np.uint8, n) != np.frombuffer(right, np.uint8, n))
    first = int(differ[0]) if differ.size else n
    return [f'{len(left)} bytes == {len(right)} bytes: {differ.size} of the first {n} differ, the first at byte {first} '
            f'(float64 element {first // 8})']
