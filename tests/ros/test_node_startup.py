"""flexgust_node refuses to start with one clear error line and a non-zero exit status when the
aircraft file, a parameter or the trim is wrong (no traceback, no hang)."""
from __future__ import annotations

import subprocess
import sys

import pytest

from test_node_helpers import NODE_YAML, per_test_timeout, require_rclpy, timeout  # noqa: F401

TEST_TIMEOUT_S = 90.0


def _run(ros_env, tmp_path, *params):
    require_rclpy()
    args = [sys.executable, '-m', 'flexgust_ros.ros.node', '--ros-args', '--params-file', str(NODE_YAML),
            '-p', 'rerun.mode:="off"']
    for p in params:
        args += ['-p', p]
    return subprocess.run(args, env=ros_env, cwd=tmp_path, capture_output=True, text=True, timeout=80)


def _one_error_line(res):
    out = res.stdout + res.stderr
    errors = [line for line in out.splitlines() if '[FATAL]' in line or '[ERROR]' in line]
    assert len(errors) == 1, out
    assert 'Traceback' not in out, out
    return errors[0]


def test_a_bad_aircraft_file_ends_the_node(ros_env, tmp_path):
    bad = tmp_path / 'bad_aircraft.yaml'
    bad.write_text('units: metric\nname: nothing\n')
    res = _run(ros_env, tmp_path, f'aircraft_config:={bad}')
    assert res.returncode == 2
    line = _one_error_line(res)
    assert 'cannot start' in line and 'units' in line and str(bad) in line


def test_a_missing_aircraft_file_ends_the_node(ros_env, tmp_path):
    res = _run(ros_env, tmp_path, f'aircraft_config:={tmp_path / "nowhere.yaml"}')
    assert res.returncode == 2
    assert 'cannot read aircraft file' in _one_error_line(res)


@pytest.mark.parametrize('param, expect', [
    ('time_mode:=warp', 'expected one of realtime, fast, lockstep'),
    ('plant:=chaotic', 'expected one of linear, nonlinear'),
    ('dt_s:=0.5', 'dt_s'),
    ('gust.model:=dryden', 'non_uniform'),
    ('gust.seed:=-1', 'gust.seed'),
    ('surfaces:=[flap_left_outer, aileron]', 'aileron'),
])
def test_a_bad_parameter_ends_the_node(ros_env, tmp_path, param, expect):
    res = _run(ros_env, tmp_path, param)
    assert res.returncode == 2
    line = _one_error_line(res)
    assert 'cannot start: bad parameter' in line and expect in line, line


@timeout(90)
def test_a_trim_failure_ends_the_node(ros_env, tmp_path):
    res = _run(ros_env, tmp_path, 'airspeed_mps:=2.0')
    assert res.returncode == 2
    line = _one_error_line(res)
    assert 'no level trim at 2 m/s' in line


@pytest.mark.parametrize('params, expect', [
    (('gust.preview_time_s:=0.015',), 'preview_time_s = 0.015 s is not a multiple of the step dt = 0.01 s'),
    (('gust.preview_noise_mps:=0.1',), 'preview_noise_mps = 0.1 with preview_time_s = 0'),
])
def test_a_bad_gust_preview_ends_the_node_before_the_trim(ros_env, tmp_path, params, expect):
    res = _run(ros_env, tmp_path, *params)
    assert res.returncode == 2
    line = _one_error_line(res)
    assert 'cannot start' in line and expect in line, line
    assert 'trim:' not in res.stdout + res.stderr  # refused before the slow start-up


@pytest.mark.parametrize('case', ['parent_is_a_file', 'exists'])
def test_an_unwritable_bag_path_ends_the_node_before_the_trim_and_leaves_nothing(ros_env, tmp_path, case):
    (tmp_path / 'file').write_text('x')
    (tmp_path / 'old').mkdir()
    bag, expect = {'parent_is_a_file': (tmp_path / 'file' / 'bag', 'is not a directory'),
                   'exists': (tmp_path / 'old', 'already exists')}[case]
    before = sorted(p.name for p in tmp_path.rglob('*'))
    res = _run(ros_env, tmp_path, f'bag.path:={bag}')
    assert res.returncode == 2
    line = _one_error_line(res)
    assert 'cannot start' in line and str(bag) in line and expect in line, line
    assert 'trim:' not in res.stdout + res.stderr
    assert sorted(p.name for p in tmp_path.rglob('*')) == before  # nothing written


def test_an_unknown_bag_topic_ends_the_node(ros_env, tmp_path):
    res = _run(ros_env, tmp_path, f'bag.path:={tmp_path / "bag"}', 'bag.topics:=[odom, wing/nothing]')
    assert res.returncode == 2
    line = _one_error_line(res)
    assert 'cannot start' in line and "unknown ['wing/nothing']" in line, line
    assert not (tmp_path / 'bag').exists()
