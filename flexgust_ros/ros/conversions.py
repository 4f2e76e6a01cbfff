"""Messages <-> numpy for the flexgust ROS 2 nodes (the one module that builds message types; the
commands are validated field by field in :mod:`.commands`).

Nothing here computes physics: every number published comes from a
:class:`flexgust_ros.simulation.Snapshot` or from the simulator's layout, and is only reshaped,
relabelled or converted to the ROS conventions (REP 103: SI units, right-handed frames, body FLU).

Frames
------
``odom``
    The simulator's flight frame: origin where the reference node was at t = 0, x along the trim
    heading, y to the left, z up (ENU-like, REP 105 ``odom``: continuous, no jumps except on
    ``reset``/``retrim``).
``base_link``
    The body frame at the reference node (midspan), FLU: x forward, y left, z up.

Attitude
--------
The simulator reports roll, pitch and heading with pitch positive *nose up* (the aeronautical
sense).  In FLU a nose-up rotation is a negative rotation about +y, so the quaternion published is
``q = q_z(heading) * q_y(-pitch) * q_x(roll)``; a ROS user converting it back with the usual ZYX
(yaw, pitch, roll) convention gets ``pitch_ros = -pitch``.

Point clouds (``sensor_msgs/PointCloud2``, one row, little-endian, dense)
-------------------------------------------------------------------------
The per-step spanwise values are point clouds, so that they carry the step's stamp in their header
(the same stamp as ``odom`` and ``/clock`` of that step) and RViz and Foxglove draw them.  Each
layout is defined once, here, from the simulator's labels (:data:`LOAD_FIELDS`, :data:`GUST_FIELDS`):

``wing/loads``
    One point per load station (node side, from the left tip; the simulator's ``"M2@16r"`` names
    without the quantity): ``x y z`` [m] FLOAT32, the station's node in the deformed shape placed at
    the reference node's position in ``odom`` (as ``wing/markers``); ``beam_station_m`` FLOAT32, the
    beam station from the left tip [m]; ``M1 M2 M3`` [N m] and ``F3`` [N] FLOAT64 (the
    :data:`~flexgust_ros.simulation.LOAD_QUANTITIES`: twisting, flatwise and chordwise bending
    moment, flatwise shear, trim plus perturbation, in the local beam frame); ``node`` UINT16 (1-based
    from the left tip) and ``side`` INT8 (-1 the element on the node's left, ``l``; +1 its right,
    ``r``).
``gust/velocity``
    One point per aerodynamic strip, from the left tip: ``x y z`` [m] FLOAT32, the strip's centre
    (the midpoint of its element's deformed end nodes, where ``wing/markers`` draws its gust arrow);
    ``w_gust`` [m/s] FLOAT64, the gust velocity normal to the strip
    (:data:`~flexgust_ros.simulation.GUST_QUANTITY`).
``gust/preview``
    The layout of ``gust/velocity`` (the strips where they are now), with ``w_gust`` the gust
    preview: what each strip will meet ``preview_time_s`` later (the snapshot's ``gust_preview_mps``).

The values are FLOAT64, as the simulator computes them: they are the exact state a controller is
scored against, equal to the library's bit for bit (FLOAT64 is one of the datatypes of
``sensor_msgs/msg/PointField``); the positions are FLOAT32, the type of the ``x y z`` fields that
point-cloud viewers expect, and only place the values for drawing (44 km from the origin, an hour
at 12.2 m/s, FLOAT32 still resolves 4 mm).  :func:`cloud_array` reads either cloud back as a numpy
structured array (field names as above), :func:`loads_from_cloud` the loads as (n_sides, 4).
"""

from __future__ import annotations

import array
import json
import math
import re

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..simulation import GUST_QUANTITY, LOAD_QUANTITIES

ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'
#: the fields of a point's position, FLOAT32 (what point-cloud viewers draw)
POSITION_FIELDS = (('x', np.float32), ('y', np.float32), ('z', np.float32))
#: the constant fields of a load station: its node (1-based from the left tip), side (-1 l, +1 r), beam station [m]
STATION_FIELDS = (('beam_station_m', np.float32), ('node', np.uint16), ('side', np.int8))
#: ``wing/loads``: one point per load station (the fields in their order in the point)
LOAD_FIELDS = (POSITION_FIELDS + STATION_FIELDS[:1] + tuple((q, np.float64) for q in LOAD_QUANTITIES)
               + STATION_FIELDS[1:])
#: ``gust/velocity``: one point per strip
GUST_FIELDS = POSITION_FIELDS + ((GUST_QUANTITY, np.float64),)
#: [m per m/s] length of a gust arrow in ``wing/markers`` per unit gust velocity
GUST_ARROW_M_PER_MPS = 5.0
_NS = 1_000_000_000
_LOAD_NAME = re.compile(r'^(M[123]|F[123])@(\d+)([lr])$')


# ---------------------------------------------------------------------------------------------
# Time
# ---------------------------------------------------------------------------------------------

def time_msg(t_ns):
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nsec = divmod(int(t_ns), _NS)
    return Time(sec=sec, nanosec=nsec)


def stamp_ns(stamp):
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * _NS + stamp.nanosec


def clock_msg(stamp):
    return Clock(clock=stamp)


# ---------------------------------------------------------------------------------------------
# Point clouds
# ---------------------------------------------------------------------------------------------

#: ``sensor_msgs/msg/PointField`` datatype of each numpy type used in a cloud
_POINT_FIELD_TYPE = {np.dtype(np.int8): PointField.INT8, np.dtype(np.uint8): PointField.UINT8,
                     np.dtype(np.int16): PointField.INT16, np.dtype(np.uint16): PointField.UINT16,
                     np.dtype(np.int32): PointField.INT32, np.dtype(np.uint32): PointField.UINT32,
                     np.dtype(np.float32): PointField.FLOAT32, np.dtype(np.float64): PointField.FLOAT64}
_NUMPY_TYPE = {v: k for k, v in _POINT_FIELD_TYPE.items()}


def point_dtype(fields):
    """Little-endian numpy structured dtype of ``fields`` ((name, numpy type), ...): every field at
    its natural alignment, the point padded to a multiple of the largest (8 bytes with a FLOAT64)."""
    return np.dtype([(name, np.dtype(t).newbyteorder('<')) for name, t in fields], align=True)


def cloud_msg(dtype, n_points, frame_id):
    """An unorganised (height 1), dense, little-endian PointCloud2 of ``n_points`` points of ``dtype``
    (:func:`point_dtype`), its ``data`` zero."""
    fields = [PointField(name=name, offset=off, datatype=_POINT_FIELD_TYPE[t.newbyteorder('=')], count=1)
              for name, (t, off) in dtype.fields.items()]
    m = PointCloud2(height=1, width=int(n_points), fields=fields, is_bigendian=False, point_step=dtype.itemsize,
                    row_step=dtype.itemsize * int(n_points), is_dense=True)
    m.header.frame_id = frame_id
    m.data = bytes(dtype.itemsize * int(n_points))
    return m


def cloud_array(msg):
    """The points of a PointCloud2 as a numpy structured array (one named field per PointField;
    any field layout, either byte order; a copy-free view of ``msg.data``)."""
    order = '>' if msg.is_bigendian else '<'
    names, formats, offsets = [], [], []
    for f in msg.fields:
        t = _NUMPY_TYPE[f.datatype].newbyteorder(order)
        names.append(f.name)
        formats.append(t if f.count == 1 else (t, (f.count,)))
        offsets.append(f.offset)
    dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': msg.point_step})
    n = msg.width * msg.height
    if msg.row_step != msg.point_step * msg.width:
        raise ValueError(f'row_step {msg.row_step} with padding between rows is not supported')
    return np.frombuffer(msg.data, dtype=dtype, count=n)


def loads_from_cloud(msg):
    """(n_sides, 4) array [N m, N] of a ``wing/loads`` cloud, columns :data:`LOAD_QUANTITIES`."""
    pts = cloud_array(msg)
    return np.stack([pts[q].astype(float) for q in LOAD_QUANTITIES], axis=-1)


def parse_load_name(name):
    """``"M2@16r"`` -> (``"M2"``, 16, +1); the side is -1 for ``l`` and +1 for ``r``."""
    m = _LOAD_NAME.match(name)
    if m is None:
        raise ValueError(f'not a load output name: {name!r}')
    return m.group(1), int(m.group(2)), (-1 if m.group(3) == 'l' else 1)


def station_rows(pts, node, side):
    """Rows of the load station at ``node`` (1-based), ``side`` (-1 l, +1 r) in a ``wing/loads``
    cloud's points (:func:`cloud_array`)."""
    return np.flatnonzero((pts['node'] == node) & (pts['side'] == side))


def wing_points(shape_m, position_m):
    """[m] the deformed node positions ``shape_m`` (flight frame about the reference node) placed
    at the reference node's position in ``odom``: where ``wing/markers`` and the clouds draw the wing."""
    return np.asarray(shape_m) + np.asarray(position_m)[None, :]


def strip_centres(points):
    """[m] centre of every strip: the midpoint of its element's end nodes ``points`` (n_nodes, 3)."""
    return 0.5 * (points[:-1] + points[1:])


def field_block(points, names):
    """A writable (n_points, len(names)) view of the consecutive fields ``names`` (one type, no gap)
    of the structured array ``points``: the fields of every point filled by one assignment."""
    fields = points.dtype.fields
    t, first = fields[names[0]][:2]
    for i, name in enumerate(names):
        if fields[name][0] != t or fields[name][1] != first + i * t.itemsize:
            raise ValueError(f'fields {names} are not consecutive fields of one type')
    return np.ndarray((points.size, len(names)), dtype=t, buffer=points, offset=first,
                      strides=(points.dtype.itemsize, t.itemsize))


class LoadCloud:
    """``wing/loads``: allocated once from the simulator's output layout, refilled every step.

    Parameters
    ----------
    load_names : sequence of str
        The simulator's names of one quantity at every load station (``"M1@1r"``, ...), from the
        left tip (:attr:`~flexgust_ros.simulation.OutputLayout.load_names`).
    load_station_m : sequence of float
        [m] their beam stations.
    """

    dtype = point_dtype(LOAD_FIELDS)

    def __init__(self, load_names, load_station_m):
        parsed = [parse_load_name(n) for n in load_names]
        self.node_index = np.array([node - 1 for _, node, _ in parsed], dtype=np.intp)  # row of shape_m
        self.points = np.zeros(len(parsed), dtype=self.dtype)
        self.points['node'] = [node for _, node, _ in parsed]
        self.points['side'] = [side for _, _, side in parsed]
        self.points['beam_station_m'] = load_station_m
        self._xyz = field_block(self.points, ('x', 'y', 'z'))
        self._loads = field_block(self.points, LOAD_QUANTITIES)
        self.msg = cloud_msg(self.dtype, len(parsed), ODOM_FRAME)

    def fill(self, loads, points_m, stamp):
        """``loads`` (4, n_sides) [N m, N], the wing's nodes ``points_m`` (n_nodes, 3) in ``odom``."""
        self._xyz[:] = points_m[self.node_index]
        self._loads[:] = loads.T
        self.msg.header.stamp = stamp
        self.msg.data = self.points.tobytes()
        return self.msg


class GustCloud:
    """``gust/velocity``: one point per strip at its centre, refilled every step."""

    dtype = point_dtype(GUST_FIELDS)

    def __init__(self, n_strips):
        self.points = np.zeros(int(n_strips), dtype=self.dtype)
        self._xyz = field_block(self.points, ('x', 'y', 'z'))
        self._w = field_block(self.points, (GUST_QUANTITY,))[:, 0]
        self.msg = cloud_msg(self.dtype, n_strips, ODOM_FRAME)

    def fill(self, gust_mps, points_m, stamp):
        """``gust_mps`` (n_strips,) [m/s], the wing's nodes ``points_m`` (n_nodes, 3) in ``odom``."""
        self._xyz[:] = strip_centres(points_m)
        self._w[:] = gust_mps
        self.msg.header.stamp = stamp
        self.msg.data = self.points.tobytes()
        return self.msg


# ---------------------------------------------------------------------------------------------
# Odometry and joint states
# ---------------------------------------------------------------------------------------------

def quaternion_from_attitude(roll, pitch_nose_up, heading):
    """Orientation of base_link (FLU) in odom: q_z(heading) q_y(-pitch) q_x(roll), as (x, y, z, w)."""
    hr, hp, hy = 0.5 * roll, -0.5 * pitch_nose_up, 0.5 * heading
    cr, sr = math.cos(hr), math.sin(hr)
    cp, sp = math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


class StateMessages:
    """The per-step messages, allocated once and refilled in place from each snapshot.

    rclpy serialises a message when it is published, so one instance per topic can be reused; this
    halves the Python cost of a step compared with building the nested messages anew.
    """

    def __init__(self, surface_names, load_names, load_station_m, n_strips):
        self.clock = Clock()
        self._loads = LoadCloud(load_names, load_station_m)
        self._gust = GustCloud(n_strips)
        self._preview = GustCloud(n_strips)
        self.loads, self.gust, self.preview = self._loads.msg, self._gust.msg, self._preview.msg
        self.surfaces = JointState()
        self.surfaces.name = list(surface_names)
        self.odom = Odometry()
        self.odom.header.frame_id = ODOM_FRAME
        self.odom.child_frame_id = BASE_FRAME

    def fill(self, snapshot, t_ns):
        """Refill every message from ``snapshot`` stamped ``t_ns`` [ns]; returns the stamp."""
        stamp = time_msg(t_ns)
        self.clock.clock = stamp
        points = wing_points(snapshot.shape_m, snapshot.position_m)
        self._loads.fill(snapshot.loads, points, stamp)
        self._gust.fill(snapshot.gust_mps, points, stamp)
        if snapshot.gust_preview_mps is not None:
            self._preview.fill(snapshot.gust_preview_mps, points, stamp)
        self.surfaces.header.stamp = stamp
        self.surfaces.position = array.array('d', np.ascontiguousarray(snapshot.controls_rad, dtype=float).tobytes())
        o = self.odom
        o.header.stamp = stamp
        p = snapshot.position_m.tolist()
        pos = o.pose.pose.position
        pos.x, pos.y, pos.z = p
        a = snapshot.attitude_rad.tolist()
        q = o.pose.pose.orientation
        q.x, q.y, q.z, q.w = quaternion_from_attitude(a[0], a[1], a[2])
        r = snapshot.rigid.tolist()
        tw = o.twist.twist
        tw.linear.x, tw.linear.y, tw.linear.z = r[0], r[1], r[2]
        tw.angular.x, tw.angular.y, tw.angular.z = r[3], r[4], r[5]
        return stamp


def joint_state_msg(names, positions, stamp):
    m = JointState()
    m.header.stamp = stamp
    m.name = list(names)
    m.position = np.asarray(positions, dtype=float).tolist()
    return m


# ---------------------------------------------------------------------------------------------
# Markers
# ---------------------------------------------------------------------------------------------

def _marker(ns, mid, kind, color, scale):
    m = Marker()
    m.header.frame_id = ODOM_FRAME
    m.ns = ns
    m.id = mid
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = scale
    m.color = ColorRGBA(r=color[0], g=color[1], b=color[2], a=color[3])
    return m


def _set_points(points, xyz):
    for p, (a, b, c) in zip(points, xyz):
        p.x, p.y, p.z = a, b, c


class WingMarkers:
    """``wing/markers`` in ``odom``: the deformed reference axis (LINE_STRIP, ns ``wing``, id 0), the
    pods (SPHERE_LIST, ns ``pods``, id 1) and the strip gusts (one ARROW per strip from the strip
    centre, ns ``gust``, ids 0..n_strips-1, :data:`GUST_ARROW_M_PER_MPS` metres per m/s, up positive).

    The shape (flight-frame axes, about the reference node) is placed at the reference node's
    position; the rigid attitude perturbation is not applied to it.  The messages are built once
    and their points updated in place.
    """

    def __init__(self, n_nodes, pod_nodes, pod_hang_m, n_strips):
        self.pod_nodes = list(pod_nodes)
        self.pod_hang_m = np.asarray(pod_hang_m, dtype=float)
        self.line = _marker('wing', 0, Marker.LINE_STRIP, (0.2, 0.5, 1.0, 1.0), (0.3, 0.0, 0.0))
        self.line.points = [Point() for _ in range(n_nodes)]
        self.pods = _marker('pods', 1, Marker.SPHERE_LIST, (0.9, 0.6, 0.1, 1.0), (1.5, 1.5, 1.5))
        self.pods.points = [Point() for _ in self.pod_nodes]
        self.arrows = []
        for i in range(n_strips):
            # ARROW with two points: scale.x shaft diameter, scale.y head diameter, scale.z head length
            a = _marker('gust', i, Marker.ARROW, (0.1, 0.8, 0.3, 0.8), (0.15, 0.4, 0.4))
            a.points = [Point(), Point()]
            self.arrows.append(a)
        self.msg = MarkerArray(markers=[self.line, self.pods] + self.arrows)

    def fill(self, shape_m, offset_m, gust_mps, stamp):
        pts = wing_points(shape_m, offset_m)
        for m in self.msg.markers:
            m.header.stamp = stamp
        _set_points(self.line.points, pts.tolist())
        pod = pts[self.pod_nodes]
        pod[:, 2] -= self.pod_hang_m
        _set_points(self.pods.points, pod.tolist())
        mid = strip_centres(pts)
        top = mid.copy()
        top[:, 2] += GUST_ARROW_M_PER_MPS * np.asarray(gust_mps)
        for a, c, t in zip(self.arrows, mid.tolist(), top.tolist()):
            p0, p1 = a.points
            p0.x, p0.y, p0.z = c
            p1.x, p1.y, p1.z = t
        return self.msg


# ---------------------------------------------------------------------------------------------
# Diagnostics
# ---------------------------------------------------------------------------------------------

def _value(v):
    if isinstance(v, float):
        return f'{v:.6g}'
    if isinstance(v, (dict, list, tuple)):
        return json.dumps(v, sort_keys=True)
    return str(v)


def diagnostic_array_msg(stamp, statuses):
    """DiagnosticArray from ``[(name, level, message, hardware_id, {key: value}), ...]``."""
    out = DiagnosticArray()
    out.header.stamp = stamp
    for name, level, message, hw, values in statuses:
        s = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hw)
        s.values = [KeyValue(key=k, value=_value(v)) for k, v in values.items()]
        out.status.append(s)
    return out


def diagnostic_values(msg, name):
    """{key: value string} of the status ``name`` in a DiagnosticArray (for consumers and tests)."""
    for s in msg.status:
        if s.name == name:
            return {kv.key: kv.value for kv in s.values}
    return None


#: ``diagnostic_msgs/DiagnosticStatus`` level of each level name of :mod:`flexgust_ros.ros.diagnostics`
DIAG_LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN, 'error': DiagnosticStatus.ERROR}
