"""The rerun recording reads back as a newcomer would see it (flexgust_ros/recording/rerun_sink.py).

Every check reads the ``.rrd`` file back (``rerun.chunk.RrdReader``: the blueprint store and the
recording's chunks), never the sink's own state:

1. The blueprint keeps the aircraft in view: an aircraft-frame 3-D view (origin ``/world/aircraft``)
   first, a flight-frame view whose camera tracks the wing; the trail override; time series from
   t = 0 to the time cursor; the key as the first tab of a row; spanwise views framed on their axes.
2. The styling is sent: colours, radii and pod labels on the 3-D entities; named, coloured series
   whose colours differ within each view; spanwise plots with a value axis of at least five ticks
   and a station axis that names the tips, pods and midspan.
3. The 3-D data is the simulation's geometry: the aircraft pose applied to the wing gives
   ``world_points`` of the record; the gust arrows are vertical in the flight frame; the flight
   path is a chain of segments ending at the aircraft; per-step and batch logging agree.
4. Flaps are logged as the change from trim; the key states numbering, signs and trim values.
"""

import math
import re

import numpy as np
import pytest

from flexgust_ros.errors import InputError
from flexgust_ros.simulation import (LOAD_QUANTITIES, SimulationSettings, TurbulenceSettings, body_to_flight,
                                     build_simulator, world_points)

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from flexgust_ros.recording import rerun_sink as rs  # noqa: E402
from flexgust_ros.recording.rerun_sink import ENTITY_PATHS as P  # noqa: E402

#: [m] positions and shapes are stored as float32: 1e-7 relative of a few km
GEOMETRY_ATOL_M = 1e-3
#: per-step (FlightPath.step) against batch (FlightPath.chunk) integration of the position: the
#: same sums in another order, then float32
STEP_VS_BATCH_ATOL_M = 1e-4
#: two series of one view are told apart: Euclidean RGB distance at least this (0-255 scale)
MIN_COLOUR_DISTANCE = 60.0
N_STEPS = 400


@pytest.fixture(scope="module")
def sim(paper_operating_point):
    """The paper's aircraft (250 lb centre pod), linear plant, dt = 0.01 s, on the session's
    operating point (tests/conftest.py)."""
    return build_simulator(paper_operating_point,
                           SimulationSettings(dt_s=0.01, turbulence=TurbulenceSettings(seed=11)))


@pytest.fixture(scope="module")
def recorded(sim, tmp_path_factory):
    """4 s logged as `flexgust simulate` does (log_record, 3-D at 50 Hz), flaps commanded 1.5 deg
    above trim so that they move; returns (path, record)."""
    path = tmp_path_factory.mktemp("rerun") / "run.rrd"
    sim.reset(seed=11)
    trim = sim.description.trim.controls_rad
    sim.command(trim + math.radians(1.5))
    rec = rs.open_recording(path)
    sink = rs.RerunSink.for_simulation(rec, sim)
    record = sim.run(N_STEPS, shape_stride=sink.frame_stride)
    sink.log_record(record)
    sink.close()
    rec.disconnect()
    sim.command(trim)
    sim.reset(seed=11)
    return path, record


# ---------------------------------------------------------------------------------------------
# reading back
# ---------------------------------------------------------------------------------------------

def _rows(reader, store=None, is_static=None):
    """{entity path: {column name: first row (pyarrow to_pylist)}} of a store's chunks."""
    stream = reader.stream(store=store)
    if is_static is not None:
        stream = stream.filter(is_static=is_static)
    out = {}
    for c in stream.to_chunks():
        batch = c.to_record_batch()
        cols = out.setdefault(c.entity_path, {})
        for i, f in enumerate(batch.schema):
            if f.name not in ("rerun.controls.RowId", "log_time", "blueprint"):
                cols[f.name] = batch.column(i)
    return out


def _first(column):
    return column.to_pylist()[0]


@pytest.fixture(scope="module")
def blueprint(recorded):
    reader = RrdReader(str(recorded[0]))
    (store,) = reader.blueprints()
    return _rows(reader, store)


@pytest.fixture(scope="module")
def static(recorded):
    return {e: {k: _first(v) for k, v in cols.items()} for e, cols in _rows(RrdReader(str(recorded[0])),
                                                                             is_static=True).items()}


def _views(bp):
    """{view id: (class, name, origin)} of the blueprint."""
    out = {}
    for path, cols in bp.items():
        if re.fullmatch(r"/view/[0-9a-f-]+", path):
            out[path[len("/view/"):]] = (_first(cols["ViewBlueprint:class_identifier"])[0],
                                         _first(cols["ViewBlueprint:display_name"])[0],
                                         _first(cols["ViewBlueprint:space_origin"])[0])
    return out


def _containers(bp):
    """{container id: (kind, [child 'view/..' or 'container/..'])}; kind 1 = tabs (rerun 0.41)."""
    return {path[len("/container/"):]: (_first(cols["ContainerBlueprint:container_kind"])[0],
                                        _first(cols["ContainerBlueprint:contents"]))
            for path, cols in bp.items() if re.fullmatch(r"/container/[0-9a-f-]+", path)}


def _boundary(column):
    """('Absolute' | 'CursorRelative' | 'Infinite', value) of a TimeRangeBoundary union column."""
    u = column
    code = u.type_codes[0].as_py()
    index = u.type.type_codes.index(code)
    name = u.type[index].name
    value = u.field(index)[u.offsets[0].as_py()].as_py() if name != "Infinite" else None
    return name, value


def _rgb(packed):
    """(r, g, b) of a rerun colour (0xRRGGBBAA)."""
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


def _temporal(path, entity):
    t, cols = rs.read_entity(path, entity)
    return t, cols


# ---------------------------------------------------------------------------------------------
# 1. the blueprint
# ---------------------------------------------------------------------------------------------

def test_blueprint_opens_on_the_aircraft_and_the_flight_frame_camera_tracks_the_wing(blueprint):
    views = _views(blueprint)
    containers = _containers(blueprint)
    three_d = {vid: v for vid, v in views.items() if v[0] == "3D"}
    assert sorted(v[2] for v in three_d.values()) == [P["world"], P["aircraft"]]
    # the two 3-D views share one tabs container, the aircraft frame first (the tab shown)
    (tabs,) = [c for c in containers.values() if any(x[5:] in three_d for x in c[1])]
    assert tabs[0] == 1 and [views[x[5:]][2] for x in tabs[1]] == [P["aircraft"], P["world"]]
    for vid, (_, name, origin) in three_d.items():
        eye = blueprint[f"/view/{vid}/EyeControls3D"]
        if origin == P["world"]:
            # the viewer tracks an entity by its own bounding box: the wing, a child of the pose
            assert _first(eye["EyeControls3D:tracking_entity"]) == [P["wing"]]
            assert P["wing"].startswith(P["aircraft"] + "/")
            assert "follow" in name
            assert _first(blueprint[f"/view/{vid}/LineGrid3D"]["LineGrid3D:visible"]) == [True]
        else:
            assert "EyeControls3D:tracking_entity" not in eye  # fixed to the aircraft by its origin
            assert _first(blueprint[f"/view/{vid}/ViewContents"]["ViewContents:query"]) == [f"{P['world']}/**"]
        trail = _first(blueprint[f"/view/{vid}/ViewContents/overrides{P['flight_path']}/visualizers"]
                       ["VisibleTimeRanges:ranges"])
        assert trail == [{"timeline": rs.TIMELINE, "range": {"start": -round(rs.TRAIL_S * 1e9), "end": 0}}]


def test_time_series_run_from_zero_to_the_cursor(blueprint):
    series = [vid for vid, v in _views(blueprint).items() if v[0] == "TimeSeries"]
    assert len(series) == 9
    for vid in series:
        rng = blueprint[f"/view/{vid}/TimeAxis"]["TimeAxis:view_range"].flatten()
        assert _boundary(rng.field("start")) == ("Absolute", 0)
        assert _boundary(rng.field("end")) == ("CursorRelative", 0)


def test_the_key_is_the_first_tab_of_a_row(blueprint):
    views = _views(blueprint)
    (key,) = [vid for vid, v in views.items() if v[2] == P["info"]]
    assert views[key][0] == "TextDocument" and "Key" in views[key][1]
    (holder,) = [c for c in _containers(blueprint).values() if f"view/{key}" in c[1]]
    assert holder[0] == 1 and holder[1][0] == f"view/{key}"


def test_spanwise_views_are_framed_on_their_axes(blueprint, static):
    views = _views(blueprint)
    for q, unit in rs.SPANWISE_QUANTITIES:
        (vid,) = [vid for vid, v in views.items() if v[2] == f"{P['spanwise']}/{q}"]
        assert views[vid][1] == f"{q} along the beam [{unit}]"
        (box,) = _first(blueprint[f"/view/{vid}/VisualBounds2D"]["VisualBounds2D:range"])
        ticks = np.array(static[rs.spanwise_path(q, "ticks")]["Points2D:positions"])
        # every tick label and the axis title inside the frame
        assert box["x_range"][0] < ticks[:, 0].min() and ticks[:, 0].max() < box["x_range"][1]
        assert box["y_range"][0] < ticks[:, 1].min() and ticks[:, 1].max() < box["y_range"][1]


# ---------------------------------------------------------------------------------------------
# 2. styling
# ---------------------------------------------------------------------------------------------

def test_3d_entities_carry_their_colours_radii_and_labels(static, sim):
    wing, pods, gust = static[P["wing"]], static[P["pods"]], static[P["gust_arrows"]]
    assert _rgb(wing["LineStrips3D:colors"][0]) == rs._WING_COLOR and wing["LineStrips3D:radii"][0] < 0  # ui points
    assert _rgb(pods["Points3D:colors"][0]) == rs._POD_COLOR
    assert pods["Points3D:radii"][0] == pytest.approx(rs._POD_RADIUS_M)
    assert pods["Points3D:labels"] == [n.replace("_", " ") for n in sim.description.pod_names]
    assert pods["Points3D:show_labels"] == [True]
    assert _rgb(gust["Arrows3D:colors"][0]) == rs._GUST_COLOR
    assert _rgb(static[P["trim_wing"]]["LineStrips3D:colors"][0]) == rs._TRIM_COLOR
    assert _rgb(static[P["flight_path"]]["LineStrips3D:colors"][0]) == rs._PATH_COLOR
    colours = {rs._WING_COLOR, rs._POD_COLOR, rs._GUST_COLOR, rs._TRIM_COLOR, rs._PATH_COLOR}
    assert len(colours) == 5


@pytest.mark.parametrize("key", ["bending_moment", "shear", "flaps", "velocity", "rates", "attitude", "position",
                                 "vertical_velocity", "gust"])
def test_series_are_named_in_words_and_coloured_apart(static, key):
    lines = static[P[key]]
    names, colours, widths = lines["SeriesLines:names"], lines["SeriesLines:colors"], lines["SeriesLines:widths"]
    assert len(names) == len(colours) == len(widths) >= 2
    for name in names:
        assert re.search(r"\b[a-z]{2,}\b", name), name  # a word, not only a code such as M2@16r or vz@31
    rgb = np.array([_rgb(c) for c in colours], dtype=float)
    d = np.linalg.norm(rgb[:, None] - rgb[None, :], axis=-1)[np.triu_indices(len(names), 1)]
    assert d.min() >= MIN_COLOUR_DISTANCE, (key, d.min())


def test_series_names_say_where_and_keep_the_output_code(static, sim):
    mid = sim.description.midspan_node
    bending = static[P["bending_moment"]]["SeriesLines:names"]
    assert bending[0] == f"midspan, right side (M2@{mid}r)"  # the paper's quantity, first column
    assert [n for n in bending[1:] if "pod" in n and "outboard" in n] == bending[1:]
    vz = static[P["vertical_velocity"]]["SeriesLines:names"]
    assert vz == ["left tip (vz@1)", f"midspan (vz@{mid})", f"right tip (vz@{sim.description.n_nodes})"]
    assert all(n.endswith("- trim") for n in static[P["flaps"]]["SeriesLines:names"])
    # mirror images: the left side drawn wider than the right, so a symmetric pair stays visible
    shear = static[P["shear"]]
    assert shear["SeriesLines:widths"][0] > shear["SeriesLines:widths"][1]


def test_spanwise_plots_have_a_value_axis_and_a_station_axis_that_names_places(static, sim):
    d = sim.description
    for q, unit in rs.SPANWISE_QUANTITIES:
        labels = static[rs.spanwise_path(q, "ticks")]["Points2D:labels"]
        values = [s for s in labels if re.fullmatch(r"-?[\d ]+(\.\d+)?", s)]
        assert len(values) >= 5, (q, values)
        trim = d.trim.loads[LOAD_QUANTITIES.index(q)]
        v = np.array([float(s.replace(" ", "")) for s in values])
        assert v.min() <= trim.min() and v.max() >= trim.max()  # the trim distribution lies within the ticks
        stations = [s for s in labels if s.startswith("node ")]
        for node, place in [(1, "left tip"), (d.midspan_node, "midspan"), (d.n_nodes, "right tip")] + [
                (n + 1, p.replace("_", " ")) for n, p in zip(d.pod_nodes, d.pod_names) if n + 1 != d.midspan_node]:
            x = d.outputs.node_station_m[node - 1]
            assert f"node {node}, {x:.1f} m\n{place}" in stations, (q, node, stations)
        assert any("beam station from the left tip [m]" in s for s in labels)
        assert f"{q} [{unit}]" in labels
        assert _rgb(static[rs.spanwise_path(q)]["LineStrips2D:colors"][0]) == rs._WING_COLOR
        assert _rgb(static[rs.spanwise_path(q, "trim")]["LineStrips2D:colors"][0]) == rs._TRIM_COLOR
        legend = static[rs.spanwise_path(q, "legend")]
        assert [_rgb(c) for c in legend["Points2D:colors"]] == [rs._WING_COLOR, rs._TRIM_COLOR]
        assert legend["Points2D:labels"] == [f"{q} at the time cursor", f"{q} at trim"]


# ---------------------------------------------------------------------------------------------
# 3. the 3-D data
# ---------------------------------------------------------------------------------------------

def _pose(path):
    t, cols = _temporal(path, P["aircraft"])
    trans = np.array([row[0] for row in cols["Transform3D:translation"]])
    # rerun stores a 3x3 matrix column by column
    R = np.array([np.reshape(row[0], (3, 3)).T for row in cols["Transform3D:mat3x3"]])
    return t, trans, R


def test_the_pose_applied_to_the_wing_is_the_simulated_geometry(recorded, sim):
    path, record = recorded
    t, trans, R = _pose(path)
    rows = record.shape_index
    assert np.allclose(t, record.t_s[rows])
    tw, cols = _temporal(path, P["wing"])
    assert np.array_equal(tw, t)
    wing = np.array([row[0] for row in cols["LineStrips3D:strips"]])
    expected = world_points(record.shape_m, record.attitude_rad[rows], record.position_m[rows],
                            sim.description.trim.attitude_rad)
    assert np.allclose(wing @ np.swapaxes(R, 1, 2) + trans[:, None, :], expected, atol=GEOMETRY_ATOL_M)
    assert np.allclose(trans, record.position_m[rows], atol=GEOMETRY_ATOL_M)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-6)  # a rotation
    # pods hang below their nodes in the aircraft frame
    _, cols = _temporal(path, P["pods"])
    pods = np.array(cols["Points3D:positions"])
    d = sim.description
    hang = np.zeros((len(d.pod_nodes), 3))
    hang[:, 2] = d.pod_hang_m
    assert np.allclose(pods, record.shape_m[:, list(d.pod_nodes)] - hang, atol=GEOMETRY_ATOL_M)


def test_gust_arrows_are_vertical_in_the_flight_frame(recorded):
    path, record = recorded
    _, _, R = _pose(path)
    _, cols = _temporal(path, P["gust_arrows"])
    vectors = np.array(cols["Arrows3D:vectors"])                                     # aircraft frame
    in_flight = vectors @ np.swapaxes(R, 1, 2)
    expected = np.zeros_like(in_flight)
    expected[:, :, 2] = 20.0 * record.gust_mps[record.shape_index]                   # default 20 m per m/s
    assert np.abs(record.gust_mps).max() > 0.05  # turbulence present, so this is not 0 == 0
    assert np.allclose(in_flight, expected, atol=1e-5)


def test_the_flight_path_is_a_chain_of_segments_ending_at_the_aircraft(recorded):
    path, record = recorded
    t, trans, _ = _pose(path)
    tp, cols = _temporal(path, P["flight_path"])
    assert np.array_equal(tp, t)
    seg = np.array([row[0] for row in cols["LineStrips3D:strips"]])                 # (n_frames, 2, 3)
    assert np.allclose(seg[:, 1], trans) and np.allclose(seg[1:, 0], seg[:-1, 1])
    assert np.allclose(seg[0, 0], seg[0, 1])  # the first frame has no previous one
    assert np.linalg.norm(trans[-1] - trans[0]) > 40.0  # 4 s at 12 m/s: the aircraft did move


def test_per_step_logging_records_the_same_scene_as_the_batch(recorded, sim, tmp_path, monkeypatch):
    """log_snapshot (the ROS node's path, pieces flushed at other boundaries) against log_record."""
    path, record = recorded
    monkeypatch.setattr(rs, "EVALUATE_ROWS", 37)
    sim.reset(seed=11)
    trim = sim.description.trim.controls_rad
    sim.command(trim + math.radians(1.5))
    step_path = tmp_path / "steps.rrd"
    rec = rs.open_recording(step_path)
    sink = rs.RerunSink.for_simulation(rec, sim, flush_every_s=1.3, max_latency_s=None)
    for _ in range(N_STEPS):
        sink.log_snapshot(sim.step())
    sink.close()
    rec.disconnect()
    sim.command(trim)
    sim.reset(seed=11)
    for key, column in (("aircraft", "Transform3D:translation"), ("aircraft", "Transform3D:mat3x3"),
                        ("flight_path", "LineStrips3D:strips"), ("wing", "LineStrips3D:strips"),
                        ("gust_arrows", "Arrows3D:vectors"), ("flaps", "Scalars:scalars")):
        t1, a = _temporal(path, P[key])
        t2, b = _temporal(step_path, P[key])
        assert np.array_equal(t1, t2), key
        assert np.allclose(np.array(a[column], dtype=float), np.array(b[column], dtype=float),
                           atol=STEP_VS_BATCH_ATOL_M), key


# ---------------------------------------------------------------------------------------------
# 4. flaps and the key
# ---------------------------------------------------------------------------------------------

def test_flaps_are_logged_as_the_change_from_trim(recorded, sim):
    path, record = recorded
    t, cols = _temporal(path, P["flaps"])
    flaps = np.array(cols["Scalars:scalars"])
    expected = np.degrees(record.controls_rad - sim.description.trim.controls_rad)
    assert np.allclose(flaps, expected, atol=1e-9)
    # the actuators ramp at their rate limit to the commanded 1.5 deg above trim
    assert flaps[0].max() < 1.5 and flaps[-1] == pytest.approx(np.full(6, 1.5))


def test_the_key_explains_numbering_signs_and_trim(static, sim):
    text = static[P["info"]]["TextDocument:text"][0]
    d = sim.description
    mid = d.midspan_node
    assert f"Nodes 1 to {d.n_nodes} from the left tip; node {mid} is midspan" in text
    assert f"`M2@{mid}r` is M2 just right of node {mid}" in text
    m2 = d.trim.loads[LOAD_QUANTITIES.index("M2")][d.outputs.index(f"M2@{mid}r") % d.outputs.n_sides]
    assert f"trim {m2:+,.0f} N m at midspan" in text and m2 < 0  # negative: lift bends the tips up
    assert f"{np.degrees(d.trim.controls_rad[0]):+.2f} deg on every flap" in text
    assert "## Settings" in text and '"seed": 11' in text
    for word in ("Aircraft frame", "Flight frame", "positive up", "trailing edge down", "blue", "orange"):
        assert word in text


def test_follow_false_leaves_the_flight_frame_camera_fixed(sim, tmp_path):
    rec = rs.open_recording(None)
    sink = rs.RerunSink.for_simulation(rec, sim, follow=False, blueprint=False)
    path = tmp_path / "fixed.rbl"
    sink.blueprint().save(rs.APPLICATION_ID, str(path))
    reader = RrdReader(str(path))
    bp = _rows(reader, reader.blueprints()[0])
    for vid, (cls, name, origin) in _views(bp).items():
        if cls == "3D":
            assert "EyeControls3D:tracking_entity" not in bp[f"/view/{vid}/EyeControls3D"], origin
            assert "follow" not in name


@pytest.mark.parametrize("options, match", [
    ({"pod_names": ("a",)}, "1 names for 3 pods"),
    ({"trim_controls_rad": np.zeros(4)}, "4 values for 6 surfaces"),
])
def test_bad_styling_options_are_named_errors(sim, options, match):
    rec = rs.open_recording(None)
    with pytest.raises(InputError, match=match):
        rs.RerunSink.for_simulation(rec, sim, blueprint=False, **options)


def test_body_to_flight_is_the_rotation_the_pose_uses(recorded, sim):
    """The logged rotation is R(attitude) R(trim attitude)^T of the simulation's kinematics."""
    path, record = recorded
    _, _, R = _pose(path)
    rows = record.shape_index
    expected = body_to_flight(record.attitude_rad[rows]) @ body_to_flight(sim.description.trim.attitude_rad).T
    assert np.allclose(R, expected, atol=1e-6)
    assert np.abs(record.attitude_rad[rows] - record.attitude_rad[rows][0]).max() > 1e-4  # it does rotate
