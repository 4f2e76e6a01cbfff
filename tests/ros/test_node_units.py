"""The message-level parts of the ROS adapter, without processes: message conversions, command
validation of real messages and the GLA control law (these need the ROS message packages; the
plain-Python parts are tested in tests/test_node_logic.py)."""
from __future__ import annotations

import math
import types

import numpy as np
import pytest

from test_node_helpers import per_test_timeout, require_rclpy  # noqa: F401

TEST_TIMEOUT_S = 30.0


@pytest.fixture(autouse=True)
def _rclpy():
    require_rclpy()  # the message types come with the ROS wheels


def _rotate(q, v):
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, float)
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def test_attitude_quaternion_follows_rep103_flu():
    from flexgust_ros.simulation.kinematics import attitude_quaternion

    nose_up = attitude_quaternion(0.0, 0.1, 0.0)
    assert _rotate(nose_up, [1, 0, 0])[2] == pytest.approx(math.sin(0.1))  # nose up: body x gains +z
    roll = attitude_quaternion(0.2, 0.0, 0.0)
    assert _rotate(roll, [0, 1, 0])[2] == pytest.approx(math.sin(0.2))  # right-handed about x: left wing up
    left = attitude_quaternion(0.0, 0.0, 0.3)
    assert _rotate(left, [1, 0, 0])[1] == pytest.approx(math.sin(0.3))  # heading +: turning left (ENU yaw)
    q = attitude_quaternion(0.3, -0.2, 1.1)
    assert sum(c * c for c in q) == pytest.approx(1.0)


def _layout_names():
    """The simulator's load names of one quantity for 3 nodes (sides 1r, 2l, 2r, 3l), and stations."""
    return ['M1@1r', 'M1@2l', 'M1@2r', 'M1@3l'], [0.0, 2.4, 2.4, 4.8]


def test_loads_cloud_round_trip_values_labels_and_positions():
    """Given loads, a deformed shape and the simulator's labels, the wing/loads cloud, serialised
    and read back as a subscriber gets it, gives every value bit for bit (FLOAT64), the labels of
    LOAD_QUANTITIES and the station fields, and each station at its node's position (FLOAT32)."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import PointCloud2, PointField

    from flexgust_ros.ros import conversions as cv
    from flexgust_ros.simulation import LOAD_QUANTITIES

    names, stations = _layout_names()
    rng = np.random.default_rng(3)
    loads = rng.normal(size=(4, 4)) * 1e4  # (quantity, station)
    points = rng.normal(size=(3, 3)) * 30.0  # 3 nodes
    cloud = cv.LoadCloud(names, stations)
    msg = cloud.fill(loads, points, cv.time_msg(1_230_000_000))
    back = deserialize_message(serialize_message(msg), PointCloud2)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (1, 230_000_000)
    assert back.header.frame_id == cv.ODOM_FRAME == 'odom'
    assert (back.height, back.width, back.is_bigendian, back.is_dense) == (1, 4, False, True)
    assert back.row_step == back.point_step * 4 and len(back.data) == back.row_step
    fields = {f.name: f for f in back.fields}
    assert [f.name for f in back.fields] == [n for n, _ in cv.LOAD_FIELDS]
    assert list(fields)[3:9] == ['beam_station_m', *LOAD_QUANTITIES, 'node'][:6]
    assert all(fields[q].datatype == PointField.FLOAT64 for q in LOAD_QUANTITIES)
    assert all(fields[c].datatype == PointField.FLOAT32 for c in 'xyz')
    assert (fields['node'].datatype, fields['side'].datatype) == (PointField.UINT16, PointField.INT8)
    assert all(f.count == 1 and f.offset % np.dtype(cv._NUMPY_TYPE[f.datatype]).itemsize == 0 for f in back.fields)
    np.testing.assert_array_equal(cv.loads_from_cloud(back), loads.T)  # bit for bit
    pts = cv.cloud_array(back)
    np.testing.assert_array_equal(pts['node'], [1, 2, 2, 3])
    np.testing.assert_array_equal(pts['side'], [1, -1, 1, -1])
    np.testing.assert_array_equal(pts['beam_station_m'], np.float32(stations))
    xyz = np.stack([pts['x'], pts['y'], pts['z']], axis=-1)
    np.testing.assert_array_equal(xyz, points[[0, 1, 1, 2]].astype(np.float32))
    assert cv.station_rows(pts, 2, 1).tolist() == [2] and cv.station_rows(pts, 4, 1).size == 0
    # refilled in place: the next step's values, the same layout
    msg2 = cloud.fill(loads + 1.0, points, cv.time_msg(1_240_000_000))
    np.testing.assert_array_equal(cv.loads_from_cloud(msg2), loads.T + 1.0)
    with pytest.raises(ValueError):
        cv.parse_load_name('vz@3')
    with pytest.raises(ValueError):  # the one-assignment views need consecutive fields of one type
        cv.field_block(cloud.points, ('z', 'M1'))


def test_gust_cloud_round_trip_and_strip_centres():
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import PointCloud2, PointField

    from flexgust_ros.ros import conversions as cv
    from flexgust_ros.simulation import GUST_QUANTITY

    nodes = np.array([[0.0, 2.0, 1.0], [0.0, 0.0, 0.0], [0.2, -2.0, 1.0]])
    gust = np.array([0.123456789012345, -0.5])
    msg = cv.GustCloud(2).fill(gust, nodes, cv.time_msg(10))
    back = deserialize_message(serialize_message(msg), PointCloud2)
    assert [(f.name, f.datatype) for f in back.fields] == [
        ('x', PointField.FLOAT32), ('y', PointField.FLOAT32), ('z', PointField.FLOAT32), (GUST_QUANTITY, PointField.FLOAT64)]
    assert back.header.frame_id == 'odom' and back.header.stamp.nanosec == 10 and back.width == 2
    pts = cv.cloud_array(back)
    np.testing.assert_array_equal(pts[GUST_QUANTITY], gust)
    np.testing.assert_array_equal(np.stack([pts['x'], pts['y'], pts['z']], -1),
                                  np.float32([[0.0, 1.0, 0.5], [0.1, -1.0, 0.5]]))


def test_cloud_array_reads_a_big_endian_cloud_with_other_offsets():
    """The reader follows the message's fields, not the writer's layout."""
    from sensor_msgs.msg import PointCloud2, PointField

    from flexgust_ros.ros import conversions as cv

    dt = np.dtype({'names': ['a', 'b'], 'formats': ['>f8', '>i2'], 'offsets': [2, 12], 'itemsize': 16})
    arr = np.zeros(3, dt)
    arr['a'], arr['b'] = [1.5, -2.0, 3.25], [7, -8, 9]
    msg = PointCloud2(height=1, width=3, is_bigendian=True, point_step=16, row_step=48, data=arr.tobytes(),
                      fields=[PointField(name='a', offset=2, datatype=PointField.FLOAT64, count=1),
                              PointField(name='b', offset=12, datatype=PointField.INT16, count=1)])
    pts = cv.cloud_array(msg)
    assert pts['a'].tolist() == [1.5, -2.0, 3.25] and pts['b'].tolist() == [7, -8, 9]


def test_commands_are_validated_by_reason():
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from flexgust_ros.ros import commands as cv

    index = {'a': 0, 'b': 1, 'c': 2}
    idx, val = cv.parse_joint_command(JointState(name=['c', 'a'], position=[0.1, 0.2]), index)
    assert list(idx) == [2, 0] and list(val) == [0.1, 0.2]
    cases = [
        (JointState(name=['a', 'b'], position=[0.1]), 'wrong_length'),
        (JointState(name=['x'], position=[0.1]), 'unknown_name'),
        (JointState(name=['a', 'a'], position=[0.1, 0.2]), 'duplicate_name'),
        (JointState(name=['a'], position=[math.nan]), 'not_finite'),
        (JointState(name=['a'], position=[-math.inf]), 'not_finite'),
    ]
    for msg, reason in cases:
        with pytest.raises(cv.CommandRejected) as exc:
            cv.parse_joint_command(msg, index)
        assert exc.value.reason == reason
    idx, val = cv.parse_joint_command(JointState(), index)  # an empty answer is valid (holds everything)
    assert idx.size == 0
    with pytest.raises(cv.CommandRejected, match='3 values, expected 2'):
        cv.parse_array_command(Float64MultiArray(data=[1.0, 2.0, 3.0]), 2, 'x')
    np.testing.assert_array_equal(cv.parse_thrust_command(Float64MultiArray(data=[7.0]), 5), [7.0] * 5)
    with pytest.raises(cv.CommandRejected) as exc:
        cv.parse_thrust_command(Float64MultiArray(data=[1.0, 2.0]), 5)
    assert exc.value.reason == 'wrong_length'


def test_gla_law_acts_on_the_perturbation_and_respects_its_authority():
    from flexgust_ros.ros.gla_controller import GlaLaw

    law = GlaLaw(gain_rad_per_nm=1e-4, mean_time_constant_s=10.0, lowpass_hz=0.5, authority_rad=0.05)
    assert law.update(-9000.0, 0.0) == 0.0  # the first sample defines the mean: no step at switch-on
    for k in range(1, 2001):
        u = law.update(-9000.0, 0.01 * k)
    assert u == pytest.approx(0.0, abs=1e-12)  # a steady load: nothing to alleviate
    for k in range(2001, 2101):
        u = law.update(-9500.0, 0.01 * k)  # 500 N m more bending: outer flaps trailing edge up
    assert -0.05 < u < 0.0
    for k in range(2101, 2201):
        u = law.update(-1e6, 0.01 * k)
    assert u == -0.05  # clipped
    law.reset()
    assert law.update(-1e6, 0.0) == 0.0


def test_gla_controller_pairs_odom_and_loads_by_stamp(domain_id):
    """The controller node in this process, its callbacks fed in the orders a subscriber can see:
    each answer carries a stamp of a step it holds both messages of and uses that step's load; a
    step whose loads never come is not answered (counted and logged), never answered with the
    previous loads; after a reset (stamps back) the filters restart."""
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from flexgust_ros.ros import conversions as cv
    from flexgust_ros.ros.gla_controller import GlaController

    names = [f'M1@{n}{s}' for n in range(1, 32) for s in 'lr'][1:-1]
    cloud = cv.LoadCloud(names, np.linspace(0.0, 72.0, 60))
    row = cv.station_rows(cloud.points, 16, 1)[0]
    shape = np.zeros((31, 3))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        node = GlaController(context=ctx)
        sent = []
        node._pub.publish = lambda m: sent.append((cv.stamp_ns(m.header.stamp), dict(zip(m.name, m.position))))
        seen = []
        node._law.update = lambda load, t_s: seen.append((round(t_s * 1e9), load)) or 0.0
        node._on_trim(JointState(name=['flap_left_outer', 'flap_right_outer'], position=[0.09, 0.09]))

        def loads(t_ns, m2):
            m = np.zeros((4, 60))
            m[1, row] = m2
            return cloud.fill(m, shape, cv.time_msg(t_ns))

        def odom(t_ns):
            o = Odometry()
            o.header.stamp = cv.time_msg(t_ns)
            return o

        node._on_loads(loads(0, -9000.0))
        node._on_odom(odom(0))  # in publishing order
        node._on_odom(odom(10))  # odom before its loads
        assert [t for t, _ in sent] == [0]
        node._on_loads(loads(10, -9010.0))
        node._on_odom(odom(20))  # its loads are lost
        node._on_loads(loads(30, -9030.0))
        node._on_odom(odom(30))
        assert [t for t, _ in sent] == [0, 10, 30] and seen == [(0, -9000.0), (10, -9010.0), (30, -9030.0)]
        assert node.pairing.unpaired == {'odom': 1, 'loads': 0}
        node._on_loads(loads(0, -8000.0))  # reset: time back to 0
        reset = []
        node._law.reset = lambda: reset.append(True)
        node._on_odom(odom(0))
        assert sent[-1][0] == 0 and seen[-1] == (0, -8000.0) and reset == [True]
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
