"""docs/ros-interface.md matches the code: its topic and service tables the interface module
(flexgust_ros/ros/interface.py: names, types, QoS), its parameter table the node's parameter specs
(flexgust_ros/ros/params.py: names, defaults, units, ranges or choices, kinds), its /diagnostics
section the keys the node reports, and its per-step order the interface's.  Plain Python: the
interface and the specs import no ROS package."""
from __future__ import annotations

import collections
import re
from pathlib import Path

import pytest

from flexgust_ros.ros import interface as ifc
from flexgust_ros.ros.params import AIRCRAFT_CONFIG, param_specs

DOC = Path(__file__).resolve().parents[1] / 'docs' / 'ros-interface.md'
_ANCHOR = re.compile(r'<a id="([^"]+)"></a>')
_TICKS = re.compile(r'`([^`]*)`')


def section(text, anchor):
    """The text from ``<a id="anchor">`` to the next explicit anchor."""
    start = text.index(f'<a id="{anchor}"></a>')
    m = _ANCHOR.search(text, start + 1)
    return text[start:m.start() if m else len(text)]


def table_rows(text):
    """The body rows of every markdown table in ``text``, as lists of stripped cells."""
    rows = []
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith('|') and i + 1 < len(lines) and re.match(r'^\|(\s*-+\s*\|)+\s*$', lines[i + 1]):
            for body in lines[i + 2:]:
                if not body.startswith('|'):
                    break
                rows.append([c.strip() for c in body.strip().strip('|').split('|')])
    return rows


def unticked(cell):
    m = re.fullmatch(r'`([^`]*)`', cell)
    return m.group(1) if m else cell


def documented_topics(text):
    """``{name: (type, qos text, direction)}`` of the topic tables."""
    out = {}
    for row in table_rows(section(text, 'topics')):
        direction = 'published' if len(row) == 6 else 'subscribed'
        out[unticked(row[0])] = (unticked(row[1]), row[-1], direction)
    return out


def _number(text):
    if not re.fullmatch(r'[-+0-9.eE^ ]+', text):
        raise ValueError(f'not a number: {text!r}')
    base, _, exp = text.replace(' ', '').partition('^')
    if exp:  # 2^31-1, 2^53
        power, _, minus = exp.partition('-')
        return float(base) ** float(power) - (float(minus) if minus else 0.0)
    return float(text)


def parse_default(cell):
    if cell.startswith('from the aircraft file:'):
        return _number(cell.split(':', 1)[1].strip())
    if cell in ('true', 'false'):
        return cell == 'true'
    if cell == '`""`':
        return ''
    if cell == '`[""]`':
        return ['']
    if cell.startswith('`'):
        return unticked(cell)
    return int(cell) if re.fullmatch(r'-?\d+', cell) else _number(cell)


def parse_range(cell):
    """(lo, hi), a tuple of choices, or None for '-'."""
    if cell == '-':
        return None
    if '..' in cell:
        lo, hi = (_number(x.strip()) for x in cell.split('..'))
        return lo, hi
    return tuple(_TICKS.findall(cell))


def parameter_mismatches(text, specs):
    """Differences between the parameter table of ``text`` and ``specs`` (a list of ParamSpec)."""
    rows = {unticked(r[0]): r for r in table_rows(section(text, 'parameters'))}
    problems = []
    if list(rows) != [s.name for s in specs]:
        problems.append(f'names/order: doc {list(rows)} vs specs {[s.name for s in specs]}')
    for spec in specs:
        row = rows.get(spec.name)
        if row is None:
            continue
        _, default, unit, rng, kind, _meaning = row
        value = parse_default(default)
        if isinstance(spec.default, float):
            if not (isinstance(value, float) and value == pytest.approx(spec.default, rel=1e-5)):
                problems.append(f'{spec.name}: default {default!r} vs {spec.default!r} (a double needs a decimal point)')
        elif value != spec.default or type(value) is not type(spec.default):
            problems.append(f'{spec.name}: default {default!r} vs {spec.default!r}')
        m = re.match(r'\[([^\]]+)\]', spec.description)
        if m and unit != m.group(1):
            problems.append(f'{spec.name}: unit {unit!r} vs the description\'s [{m.group(1)}]')
        if not m and unit not in ('-', 'path'):
            problems.append(f'{spec.name}: unit {unit!r} but the description gives none')
        documented = parse_range(rng)
        expected = spec.choices if spec.choices else (None if spec.range is None else tuple(map(float, spec.range)))
        if documented != expected:
            problems.append(f'{spec.name}: range/choices {rng!r} vs {expected!r}')
        if kind != spec.kind:
            problems.append(f'{spec.name}: kind {kind!r} vs {spec.kind!r}')
    return problems


@pytest.fixture(scope='module')
def doc():
    return DOC.read_text()


@pytest.fixture(scope='module')
def specs():
    from flexgust_ros.config import load_aircraft

    a = load_aircraft()
    return [AIRCRAFT_CONFIG] + param_specs(a.center_pod_mass_kg, a.flight.airspeed_m_per_s)


def test_the_topic_tables_match_the_interface_module(doc):
    expected = {t.name: (t.type_name, t.qos.text(), t.direction) for t in ifc.TOPICS}
    assert documented_topics(doc) == expected


def test_the_service_table_matches_the_interface_module(doc):
    rows = table_rows(section(doc, 'services'))
    assert [(unticked(r[0]), unticked(r[1]), unticked(r[2])) for r in rows] == [
        (s.name, s.path(), s.type_name) for s in ifc.SERVICES]


def test_the_parameter_table_matches_the_parameter_specs(doc, specs):
    assert parameter_mismatches(doc, specs) == []


def test_the_per_step_order_is_the_interfaces(doc):
    text = section(doc, 'step-order')
    order = _TICKS.findall(text.split('in this order,', 1)[1])[:len(ifc.STEP_ORDER)]
    assert order == [t.name for t in ifc.STEP_ORDER]


def test_every_diagnostics_key_is_documented(doc):
    from flexgust_ros.ros.diagnostics import status_values
    from flexgust_ros.ros.timing import WindowStats
    from flexgust_ros.simulation import Stability

    values = status_values(state='running', time_mode='lockstep', steps=0, t_ns=0, window=WindowStats(), now=1.0,
                           nominal_period_s=0.01, counts=collections.Counter(), pending=set(),
                           stability=Stability(stable=True, unstable_modes=(), phugoid_eigenvalue_per_s=None))
    documented = set(_TICKS.findall(section(doc, 'diagnostics')))
    assert set(values) - documented == set()


def test_the_checks_find_a_wrong_default_unit_range_kind_and_a_missing_parameter(doc, specs):
    """The parameter check is not vacuous: each kind of error in the table is reported."""
    wrong = (doc.replace('| `dt_s` | 0.01 | s | 1e-4 .. 0.1 | restart |', '| `dt_s` | 0.02 | ms | 1e-4 .. 1 | live |')
             .replace('| `max_steps` | 0 |', '| `max_steps` | 0.0 |'))
    wrong = re.sub(r'\| `gust.seed` .*\n', '', wrong)
    problems = parameter_mismatches(wrong, specs)
    for needle in ('names/order', 'dt_s: default', 'dt_s: unit', 'dt_s: range', 'dt_s: kind', 'max_steps: default'):
        assert any(p.startswith(needle) for p in problems), (needle, problems)
    wrong_topics = documented_topics(doc.replace('| `odom` | `nav_msgs/msg/Odometry`', '| `odom` | `nav_msgs/msg/Path`'))
    assert wrong_topics['odom'][0] == 'nav_msgs/msg/Path'


def test_the_point_cloud_tables_match_the_conversions(doc):
    """docs/ros-interface.md#point-clouds gives every field of wing/loads and gust/velocity with its
    datatype and offset, and the point step, as conversions.py lays them out (the one definition)."""
    pytest.importorskip('sensor_msgs')  # the PointField datatypes come with the ROS wheels
    from flexgust_ros.ros import conversions as cv

    names = {7: 'FLOAT32', 8: 'FLOAT64', 4: 'UINT16', 1: 'INT8'}
    rows = {unticked(r[0]): r for r in table_rows(section(doc, 'point-clouds'))}
    for topic, cloud in ((ifc.LOADS, cv.LoadCloud(['M1@1r', 'M1@2l'], [0.0, 1.0])), (ifc.GUST, cv.GustCloud(2))):
        msg = cloud.msg
        documented = [tuple(f.replace('`', '').split()) for f in rows[topic.name][2].split(', ')]
        assert documented == [(f.name, names[f.datatype], str(f.offset)) for f in msg.fields], topic.name
        assert int(rows[topic.name][3]) == msg.point_step
