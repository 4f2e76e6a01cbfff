"""The rosbag2 (MCAP) bag of the simulator node, without a node: flexgust_ros.recording.bag writes,
two other readers (rosbags' AnyReader, which reads the rosbag2 layout with metadata.yaml, and
mcap_ros2's decoder, which decodes from the schemas in the file) read back.

1. The schema of a type is its installed .msg text with every type it uses once, and decodes.
2. A bag written with rclpy's CDR bytes reads back with both readers: topics, types, QoS, counts,
   values, stamps, log and publish times; metadata.yaml has the counts.
3. Memory is bounded: the file grows chunk by chunk while it is written; a bag never closed
   (SIGKILL) reads up to its last complete chunk.
4. A bad bag path or an unknown type is refused with one line and leaves nothing behind.
5. The node's recorder: the log time goes on across a restart while the stamps start again.
"""
from __future__ import annotations

import io
import shutil

import numpy as np
import pytest
import yaml

from flexgust_ros.errors import InputError
from flexgust_ros.recording.bag import MSG_SEPARATOR, BagTopic, BagWriter, interface_file, message_definition

rclpy = pytest.importorskip('rclpy')
from rclpy.serialization import serialize_message

pytest.importorskip('rosbags')
pytest.importorskip('mcap_ros2')

DT_NS = 10_000_000


def _odom(k):
    from nav_msgs.msg import Odometry

    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * DT_NS, 10 ** 9)
    m.header.frame_id = 'odom'
    m.twist.twist.linear.x = 12.0 + 1e-3 * k
    m.pose.pose.orientation.w = 1.0
    return m


def _cloud(k, n=30):
    from flexgust_ros.ros.conversions import GustCloud, time_msg

    c = GustCloud(n)
    return c.fill(np.sin(0.1 * k + np.arange(n)), np.zeros((n + 1, 3)) + k, time_msg(k * DT_NS))


def test_the_schema_is_the_msg_file_with_each_type_it_uses_once_and_decodes():
    from mcap_ros2._dynamic import generate_dynamic

    text = message_definition('nav_msgs/msg/Odometry')
    parts = text.split(MSG_SEPARATOR + '\n')
    assert parts[0].rstrip('\n') == interface_file('nav_msgs/msg/Odometry').read_text().rstrip('\n')
    names = [p.splitlines()[0] for p in parts[1:]]
    assert len(names) == len(set(names))
    for dep in ('std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose',
                'geometry_msgs/Point', 'geometry_msgs/Quaternion', 'geometry_msgs/TwistWithCovariance',
                'geometry_msgs/Twist', 'geometry_msgs/Vector3'):
        assert f'MSG: {dep}' in names, names
    decoded = generate_dynamic('nav_msgs/Odometry', text)['nav_msgs/Odometry'](serialize_message(_odom(7)))
    assert decoded.twist.twist.linear.x == 12.007 and decoded.header.stamp.nanosec == 7 * DT_NS
    assert decoded.pose.pose.orientation.w == 1.0


def test_the_cdr_length_cuts_what_rclpy_serialises_to_the_message():
    """rmw_fastrtps' serialize_message returns the estimated size: a JointState of six surfaces has
    bytes after the message, which rosbags' strict reader refuses; cut to CdrLength they read back
    equal with both rclpy and rosbags."""
    import array

    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import JointState

    from flexgust_ros.recording.bag import CdrLength

    msg = JointState(name=['flap_left_outer'] * 6, position=array.array('d', [0.1 * i for i in range(6)]))
    data = serialize_message(msg)
    n = CdrLength('sensor_msgs/msg/JointState', message_definition('sensor_msgs/msg/JointState'))(data)
    print(f'JointState: {len(data)} bytes serialised, {n} of them the message')
    store = get_typestore(Stores.ROS2_JAZZY)
    assert n <= len(data)
    decoded = store.deserialize_cdr(data[:n], 'sensor_msgs/msg/JointState')
    assert list(decoded.name) == list(msg.name) and np.array_equal(decoded.position, msg.position)
    assert rclpy.serialization.deserialize_message(data[:n], JointState) == msg
    # the same length as rosbags' own encoding of the message (the alignment padding inside is rmw's, not zeroed)
    assert len(store.serialize_cdr(decoded, 'sensor_msgs/msg/JointState')) == n
    if n < len(data) - 3:
        with pytest.raises(Exception, match='size mismatch'):
            store.deserialize_cdr(data, 'sensor_msgs/msg/JointState')


def test_a_bag_reads_back_with_rosbags_and_the_mcap_decoder(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    from flexgust_ros.ros.conversions import cloud_array

    path = tmp_path / 'run'
    topics = [BagTopic('/odom', 'nav_msgs/msg/Odometry'), BagTopic('/gust/velocity', 'sensor_msgs/msg/PointCloud2'),
              BagTopic('/control_surfaces/trim', 'sensor_msgs/msg/JointState', durability='transient_local', depth=1)]
    w = BagWriter(path, topics)
    sent = {'/odom': [], '/gust/velocity': []}
    for k in range(200):
        for name, msg in (('/odom', _odom(k)), ('/gust/velocity', _cloud(k))):
            data = serialize_message(msg)
            w.write(name, 5 * DT_NS + k * DT_NS, k * DT_NS, data)  # log time offset from publish time
            sent[name].append(data)
    w.close()
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['storage_identifier'] == 'mcap' and info['relative_file_paths'] == ['run_0.mcap']
    assert info['message_count'] == 400 and info['duration']['nanoseconds'] == 199 * DT_NS
    counts = {t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']}
    assert counts == {'/odom': 200, '/gust/velocity': 200, '/control_surfaces/trim': 0}
    # rosbags: the rosbag2 layout, the QoS offered, the messages in log-time order with their values
    with AnyReader([path]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        assert by_topic['/odom'].msgtype == 'nav_msgs/msg/Odometry' and by_topic['/odom'].msgcount == 200
        qos = by_topic['/control_surfaces/trim'].ext.offered_qos_profiles[0]
        assert qos.durability.name.lower() == 'transient_local' and qos.depth == 1
        got = {'/odom': [], '/gust/velocity': []}
        for con, log_ns, raw in reader.messages():
            got[con.topic].append((log_ns, bytes(raw), reader.deserialize(raw, con.msgtype)))
    for name in got:
        assert [g[1] for g in got[name]] == sent[name]  # the bytes written, in order
        assert [g[0] for g in got[name]] == [5 * DT_NS + k * DT_NS for k in range(200)]
    o = got['/odom'][123][2]
    assert o.twist.twist.linear.x == 12.123 and o.header.stamp.sec * 10 ** 9 + o.header.stamp.nanosec == 123 * DT_NS
    g = got['/gust/velocity'][17][2]
    assert np.array_equal(np.frombuffer(g.data.tobytes(), dtype=np.uint8),
                          np.frombuffer(bytes(_cloud(17).data), dtype=np.uint8))
    # mcap + mcap_ros2: the ros2 profile, schema encoding, publish times, decoded from the file's schemas
    with open(path / 'run_0.mcap', 'rb') as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == 'ros2'
        seen = 0
        for schema, channel, message, decoded in r.iter_decoded_messages(topics=['/gust/velocity']):
            assert schema.encoding == 'ros2msg' and schema.name == 'sensor_msgs/msg/PointCloud2'
            assert channel.message_encoding == 'cdr'
            assert yaml.safe_load(channel.metadata['offered_qos_profiles'])[0]['reliability'] == 'reliable'
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
            assert message.publish_time == seen * DT_NS == message.log_time - 5 * DT_NS
            w_gust = cloud_array(decoded)['w_gust']  # the decoder's message, read by its fields
            assert np.array_equal(w_gust, np.sin(0.1 * seen + np.arange(30)))
            seen += 1
        assert seen == 200


def test_the_file_grows_chunk_by_chunk_and_an_unclosed_bag_reads_up_to_its_last_chunk(tmp_path):
    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    chunk = 64 * 1024
    w = BagWriter(tmp_path / 'b', [BagTopic('/gust/velocity', 'sensor_msgs/msg/PointCloud2')], chunk_size=chunk)
    rng = np.random.default_rng(1)
    from sensor_msgs.msg import PointCloud2

    written, sizes = 0, []
    for k in range(400):
        m = PointCloud2(width=1000, height=1, point_step=1, row_step=1000)
        m.data = rng.integers(0, 256, 1000, dtype=np.uint8).tobytes()  # incompressible
        data = serialize_message(m)
        w.write('/gust/velocity', k * DT_NS, k * DT_NS, data)
        written += len(data)
        if k % 50 == 49:
            sizes.append((written, w.file.stat().st_size))
    # what is held in memory stays below a chunk (plus the file object's buffer): the rest is on disk
    for n, size in sizes:
        assert n - size < chunk + 16 * 1024, sizes
    # a copy of the file as it is now, never finished (no summary, no footer): as after a SIGKILL
    snapshot = w.file.read_bytes()
    w.close()
    messages, error = 0, None
    try:
        for record in StreamReader(io.BytesIO(snapshot), skip_magic=False).records:
            messages += isinstance(record, Message)
    except (McapError, EOFError, ValueError) as exc:
        error = exc
    print(f"unclosed bag: {messages} of 400 messages read, then {type(error).__name__}: {error}")
    assert error is not None  # it is truncated ...
    assert 400 - messages <= chunk // 1000 + 1 and messages > 300  # ... and holds all but the last chunk's


@pytest.mark.parametrize('case', ['parent_is_a_file', 'exists', 'no_parent', 'unknown_type'])
def test_a_bad_bag_path_or_type_is_refused_and_leaves_nothing(tmp_path, case):
    (tmp_path / 'file').write_text('x')
    (tmp_path / 'old').mkdir()
    path, topics = {'parent_is_a_file': (tmp_path / 'file' / 'bag', None), 'exists': (tmp_path / 'old', None),
                    'no_parent': (tmp_path / 'nowhere' / 'bag', None),
                    'unknown_type': (tmp_path / 'bag', [BagTopic('/x', 'nosuch_msgs/msg/Thing')])}[case]
    expect = {'parent_is_a_file': 'is not a directory', 'exists': 'already exists', 'no_parent': 'does not exist',
              'unknown_type': 'nosuch_msgs/msg/Thing'}[case]
    before = sorted(p.name for p in tmp_path.rglob('*'))
    with pytest.raises(InputError, match=expect) as err:
        BagWriter(path, topics or [BagTopic('/odom', 'nav_msgs/msg/Odometry')])
    assert '\n' not in str(err.value)
    assert sorted(p.name for p in tmp_path.rglob('*')) == before


def test_the_recorders_log_time_goes_on_across_a_restart_while_the_stamps_start_again(tmp_path):
    from rosbags.highlevel import AnyReader

    from flexgust_ros.ros import interface as ifc
    from flexgust_ros.ros.bag import BagRecorder, bag_endpoints

    assert set(bag_endpoints([''])) == {t for t in ifc.TOPICS}  # every topic by default
    assert bag_endpoints(['odom', '/clock', '/odom']) == [ifc.ODOM, ifc.CLOCK]
    with pytest.raises(InputError, match="unknown \\['wing/strain_gauge'\\]"):
        bag_endpoints(['odom', 'wing/strain_gauge'])
    rec = BagRecorder(tmp_path / 'b', [ifc.ODOM], ifc.SIM_NODE_NAME, '/', DT_NS)
    for k in range(50):
        rec.record(ifc.ODOM, _odom(k), k * DT_NS)
    rec.restart()  # reset: the sim time is 0 again
    for k in range(30):
        rec.record(ifc.ODOM, _odom(k), k * DT_NS)
    rec.record(ifc.CLOCK, _odom(0), 0)  # not recorded: ignored
    rec.close()
    with AnyReader([tmp_path / 'b']) as reader:
        rows = [(log_ns, reader.deserialize(raw, c.msgtype).header.stamp) for c, log_ns, raw in reader.messages()]
    logs = [r[0] for r in rows]
    stamps = [s.sec * 10 ** 9 + s.nanosec for _, s in rows]
    assert logs == [k * DT_NS for k in range(50)] + [(50 + k) * DT_NS for k in range(30)]
    assert stamps == [k * DT_NS for k in range(50)] + [k * DT_NS for k in range(30)]
    shutil.rmtree(tmp_path / 'b')
