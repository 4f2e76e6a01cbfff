"""flexgust_ros.model and flexgust_ros.analysis must stay free of ROS and rerun.

The numerics are importable (and testable) without rclpy or rerun-sdk; only flexgust_ros.ros and
flexgust_ros.recording may use them. The check runs in a fresh interpreter so that modules which
other tests imported into this process cannot hide or fake a violation.
"""
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]

CHECKED_PACKAGES = ['flexgust_ros.model', 'flexgust_ros.analysis']
FORBIDDEN = [
    'rclpy', 'rerun', 'rerun_bindings', 'rosidl_runtime_py',
    'std_msgs', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'visualization_msgs',
    'diagnostic_msgs', 'rosgraph_msgs', 'std_srvs',
]

# Runs in a subprocess: argv = [extra sys.path entry, packages (comma separated), forbidden (comma separated)].
# Prints one line per imported module ("IMPORTED name") and per violation ("VIOLATION name").
# It only uses importlib/pkgutil, which import nothing that could be on a forbidden list.
CHECKER = textwrap.dedent('''
    import importlib, pkgutil, sys
    sys.path.insert(0, sys.argv[1])
    packages = sys.argv[2].split(',')
    forbidden = sys.argv[3].split(',')

    def loaded(name):
        return any(m == name or m.startswith(name + '.') for m in sys.modules)

    already = [f for f in forbidden if loaded(f)]
    if already:
        print('CHECKER-BROKEN forbidden modules loaded before any import: ' + ','.join(already))
        sys.exit(3)

    def fail(name):
        raise ImportError('cannot import ' + name)

    for root in packages:
        pkg = importlib.import_module(root)
        print('IMPORTED ' + root)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=root + '.', onerror=fail):
            importlib.import_module(info.name)
            print('IMPORTED ' + info.name)

    for f in forbidden:
        if loaded(f):
            print('VIOLATION ' + f)
''')


def run_checker(packages, forbidden, path=REPO_ROOT):
    proc = subprocess.run(
        [sys.executable, '-c', CHECKER, str(path), ','.join(packages), ','.join(forbidden)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, f'checker failed (rc={proc.returncode}):\n{proc.stdout}\n{proc.stderr}'
    lines = proc.stdout.splitlines()
    imported = [ln.split(' ', 1)[1] for ln in lines if ln.startswith('IMPORTED ')]
    violations = [ln.split(' ', 1)[1] for ln in lines if ln.startswith('VIOLATION ')]
    return imported, violations


def test_model_and_analysis_do_not_import_ros_or_rerun():
    imported, violations = run_checker(CHECKED_PACKAGES, FORBIDDEN)
    assert set(CHECKED_PACKAGES) <= set(imported)
    assert violations == [], (
        f'{violations} got imported by {CHECKED_PACKAGES} (modules checked: {imported}); '
        'keep ROS/rerun code in flexgust_ros.ros / flexgust_ros.recording'
    )


@pytest.fixture
def fake_packages(tmp_path):
    """Two throw-away packages: one whose submodule imports json, one that imports nothing."""
    bad = tmp_path / 'fg_bad_pkg'
    (bad / 'sub').mkdir(parents=True)
    (bad / '__init__.py').write_text('')
    (bad / 'sub' / '__init__.py').write_text('')
    (bad / 'sub' / 'leaf.py').write_text('import json\n')  # only reachable by walking the tree
    good = tmp_path / 'fg_good_pkg'
    good.mkdir()
    (good / '__init__.py').write_text('')
    (good / 'leaf.py').write_text('import math\n')
    return tmp_path


def test_checker_flags_a_violation_in_a_nested_submodule(fake_packages):
    imported, violations = run_checker(['fg_bad_pkg'], ['json'], path=fake_packages)
    assert 'fg_bad_pkg.sub.leaf' in imported
    assert violations == ['json']


def test_checker_passes_a_clean_package(fake_packages):
    imported, violations = run_checker(['fg_good_pkg'], ['json'], path=fake_packages)
    assert imported == ['fg_good_pkg', 'fg_good_pkg.leaf']
    assert violations == []
