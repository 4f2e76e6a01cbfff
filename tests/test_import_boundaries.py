"""The import boundaries of the layers.

1. The numerics (flexgust_ros.model, .analysis, .simulation) stay free of ROS and rerun: they are
   importable (and testable) without rclpy or rerun-sdk; only flexgust_ros.ros and
   flexgust_ros.recording may use them.
2. flexgust_ros.ros imports nothing from flexgust_ros.analysis: the ROS adapter talks to the
   simulator interface (the simulation package re-exports what it needs), checked statically on
   every import statement of every module under flexgust_ros/ros/.
3. The plain-Python modules of flexgust_ros.ros (the protocol, validation, parameter, building and
   statistics modules) import no ROS package, so that they are testable without it.

The import checks run in a fresh interpreter so that modules which other tests imported into this
process cannot hide or fake a violation.
"""
import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]

CHECKED_PACKAGES = ['flexgust_ros.model', 'flexgust_ros.analysis', 'flexgust_ros.simulation']
#: the modules of flexgust_ros.ros that must import without any ROS package (or rerun)
ROS_FREE_MODULES = ['flexgust_ros.ros.interface', 'flexgust_ros.ros.params', 'flexgust_ros.ros.build',
                    'flexgust_ros.ros.commands', 'flexgust_ros.ros.lockstep', 'flexgust_ros.ros.pairing',
                    'flexgust_ros.ros.diagnostics', 'flexgust_ros.ros.timing', 'flexgust_ros.ros.rms',
                    'flexgust_ros.ros.session', 'flexgust_ros.ros.sink', 'flexgust_ros.ros.child',
                    'flexgust_ros.ros.bag']
FORBIDDEN = [
    'rclpy', 'rerun', 'rerun_bindings', 'rosidl_runtime_py',
    'std_msgs', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'visualization_msgs',
    'diagnostic_msgs', 'rosgraph_msgs', 'std_srvs',
]

# Runs in a subprocess: argv = [extra sys.path entry, packages or modules (comma separated), forbidden (comma
# separated)].  A package is walked (every submodule imported).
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
        for info in pkgutil.walk_packages(getattr(pkg, '__path__', []), prefix=root + '.', onerror=fail):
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


def test_model_analysis_and_simulation_do_not_import_ros_or_rerun():
    imported, violations = run_checker(CHECKED_PACKAGES, FORBIDDEN)
    assert set(CHECKED_PACKAGES) <= set(imported)
    assert violations == [], (
        f'{violations} got imported by {CHECKED_PACKAGES} (modules checked: {imported}); '
        'keep ROS/rerun code in flexgust_ros.ros / flexgust_ros.recording'
    )


def test_the_plain_modules_of_the_ros_package_import_no_ros():
    imported, violations = run_checker(ROS_FREE_MODULES, FORBIDDEN)
    assert imported == ROS_FREE_MODULES
    assert violations == [], f'{violations} got imported by {ROS_FREE_MODULES}'


def imported_modules(path, package):
    """Absolute names of the modules that the import statements of the file ``path`` (a module of
    ``package``) name, wherever they are (also inside functions); ``from a import b`` gives both
    ``a`` and ``a.b`` (b may be a submodule)."""
    tree = ast.parse(Path(path).read_text(), filename=str(path))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                mod = '.'.join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            names.append(mod)
            names += [f'{mod}.{a.name}' for a in node.names]
    return names


def analysis_imports(package_dir, package):
    """``{module file: [imports of flexgust_ros.analysis]}`` for every module under ``package_dir``."""
    out = {}
    for path in sorted(Path(package_dir).rglob('*.py')):
        bad = [n for n in imported_modules(path, package) if n == 'flexgust_ros.analysis'
               or n.startswith('flexgust_ros.analysis.')]
        if bad:
            out[path.name] = bad
    return out


def test_the_ros_package_imports_nothing_from_analysis():
    ros = REPO_ROOT / 'flexgust_ros' / 'ros'
    files = sorted(ros.rglob('*.py'))
    assert len(files) > 10 and any(p.name == 'node.py' for p in files)
    assert analysis_imports(ros, 'flexgust_ros.ros') == {}, (
        'flexgust_ros.ros uses the simulator interface only: take what it needs from flexgust_ros.simulation')


def test_the_static_check_finds_absolute_relative_and_nested_analysis_imports(tmp_path):
    pkg = tmp_path / 'ros'
    pkg.mkdir()
    (pkg / 'a.py').write_text('from ..analysis.trim import solve_trim\n')
    (pkg / 'b.py').write_text('def f():\n    import flexgust_ros.analysis.modes as m\n    return m\n')
    (pkg / 'c.py').write_text('from .. import analysis\n')
    (pkg / 'd.py').write_text('from ..simulation import TurbulenceModel\nfrom . import analysis_helpers\n')
    assert analysis_imports(pkg, 'flexgust_ros.ros') == {
        'a.py': ['flexgust_ros.analysis.trim', 'flexgust_ros.analysis.trim.solve_trim'],
        'b.py': ['flexgust_ros.analysis.modes'], 'c.py': ['flexgust_ros.analysis']}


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
