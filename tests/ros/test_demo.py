"""``flexgust demo`` (flexgust_ros/cli/demo.py and its driver flexgust_ros/ros/demo.py) with real
processes, for a short flight.

One run of ``python -m flexgust_ros.cli demo --duration-s 20 --json`` in a temporary directory: two
simulators and two controllers (open loop, closed loop) in lockstep on DDS domains of their own.
Checks the exit status, the JSON document (the three outputs, finite ratios, a lower midspan bending
moment in closed loop, no lockstep timeouts), the text report made from it and the .rrd.  About
30-60 s here, most of it the start-up (both simulators trim and build at once).  Plus a check without ROS: the CLI
and the driver import without rclpy, and ``flexgust demo`` then fails with one line.
"""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import textwrap

import pytest

from test_node_helpers import ROOT, per_test_timeout, require_rclpy, timeout  # noqa: F401

TEST_TIMEOUT_S = 440.0
DURATION_S = 20.0
OUTPUTS = ('M2@16r', 'F3@16r', 'vz@31')


def _run_driver(args, cwd, limit_s):
    """``flexgust demo`` as a subprocess; on timeout it gets SIGTERM (it then stops its nodes)."""
    proc = subprocess.Popen([sys.executable, '-m', 'flexgust_ros.cli', 'demo', *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=limit_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        pytest.fail(f'the demo driver did not finish within {limit_s:g} s\n{err[-3000:]}')
    return proc.returncode, out, err


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory):
    require_rclpy()
    tmp = tmp_path_factory.mktemp('demo')
    rrd = tmp / 'out' / 'encounter.rrd'
    rc, out, err = _run_driver(['--duration-s', str(DURATION_S), '--seed', '3', '--rrd', str(rrd), '--json',
                                '--quiet-children'], tmp, 400.0)  # a hang guard: 200 s ran out at load 8 (start-up 104 s)
    return {'rc': rc, 'out': out, 'err': err, 'rrd': rrd, 'tmp': tmp}


@timeout(420)
def test_the_demo_flies_open_and_closed_loop_and_reports(demo_run):
    assert demo_run['rc'] == 0, demo_run['err'][-4000:]
    doc = json.loads(demo_run['out'])
    assert doc['gust']['model'] == 'non_uniform' and doc['gust']['seed'] == 3
    assert set(OUTPUTS) <= set(doc['outputs']), doc['outputs'].keys()
    n_min = round(DURATION_S / doc['dt_s'])
    for key in ('open_loop', 'closed_loop'):
        run = doc[key]
        assert n_min <= run['steps'] <= n_min + 200, run['steps']  # paused a few steps after the end at most
        assert run['lockstep_timeouts'] == 0, run
        assert run['steps_per_s'] > 0
        assert run['surface_state_samples'] >= 0.9 * run['steps']
    units = {'M2@16r': 'N m', 'F3@16r': 'N', 'vz@31': 'm/s'}
    for name in OUTPUTS:
        o = doc['outputs'][name]
        assert o['unit'] == units[name]
        for k in ('predicted_rms', 'open_loop_rms', 'closed_loop_rms', 'ratio', 'ratio_standard_error'):
            assert o[k] is not None and math.isfinite(o[k]) and o[k] > 0, (name, k, o)
        assert 0.2 < o['ratio'] < 5.0, (name, o)  # a sane cross-check; 30 s is short for the phugoid
        assert math.isclose(o['reduction'], 1 - o['closed_loop_rms'] / o['open_loop_rms'], rel_tol=1e-12)
    assert doc['outputs']['M2@16r']['reduction'] > 0, doc['outputs']['M2@16r']
    flap = doc['closed_loop']['flap']
    assert 0 < flap['rms_about_mean_deg'] < 10 and flap['rate_rms_deg_per_s'] > 0
    assert flap['peak_from_trim_deg'] <= math.degrees(doc['controller']['authority_rad']) + 1e-6
    assert doc['open_loop']['flap']['peak_from_trim_deg'] < 1e-9  # open loop: the flaps stay at trim
    # the text report made from the same numbers
    from flexgust_ros.cli.demo import print_report

    lines = []
    print_report(doc, lines.append)
    text = '\n'.join(lines)
    for name in OUTPUTS:
        assert sum(line.lstrip().startswith(name) for line in lines) == 2, text  # cross-check + reduction
    assert 'ratio +- s.e.' in text and 'reduction' in text and 'Flap cost' in text and 'WARNING' not in text


@timeout(60)
def test_the_recording_holds_the_closed_loop_run(demo_run):
    from flexgust_ros.recording.rerun_sink import read_entity

    assert demo_run['rc'] == 0, demo_run['err'][-4000:]
    doc = json.loads(demo_run['out'])
    rrd = demo_run['rrd']
    assert rrd.is_file() and doc['rrd']['path'] == str(rrd.resolve())
    t, cols = read_entity(rrd, '/loads/bending_moment')
    assert cols and t.size >= doc['closed_loop']['steps'] - 1, t.size
    assert math.isclose(t[-1], doc['closed_loop']['t_s'] - doc['dt_s'], abs_tol=1e-6)
    assert not list(demo_run['tmp'].glob('*.log'))  # child logs went to a temporary directory, removed


def test_the_plant_option_reaches_the_simulators():
    """``--plant`` (default linear) becomes the simulators' ``plant`` parameter; other values are refused."""
    from flexgust_ros.cli import build_parser
    from flexgust_ros.errors import InputError
    from flexgust_ros.ros.demo import sim_params

    parser = build_parser()
    for argv, plant in ((['demo'], 'linear'), (['demo', '--plant', 'nonlinear'], 'nonlinear')):
        opts = parser.parse_args(argv)
        assert opts.plant == plant
        assert sim_params(opts, None)['plant'] == plant and sim_params(opts, None)['rerun.mode'] == 'off'
    with pytest.raises(InputError, match="invalid choice: 'chaotic'"):
        parser.parse_args(['demo', '--plant', 'chaotic'])


@timeout(60)
def test_without_rclpy_the_cli_imports_and_the_demo_fails_with_one_line():
    code = textwrap.dedent('''
        import importlib.abc, sys
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] in ('rclpy', 'rerun'):
                    raise ImportError('blocked: ' + name)
        sys.meta_path.insert(0, Block())
        import flexgust_ros.cli as cli
        import flexgust_ros.ros.demo
        cli.build_parser()
        sys.exit(cli.main(['demo', '--duration-s', '5']))
    ''')
    p = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True, text=True, timeout=50)
    assert p.returncode == 1, (p.stdout, p.stderr)
    assert p.stderr.strip().splitlines() == [
        'flexgust demo: error: rclpy is not importable (blocked: rclpy); run `make venv` (or use '
        '`flexgust demo --no-ros`)'], p.stderr
