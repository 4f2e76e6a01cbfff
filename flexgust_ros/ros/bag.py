"""The node's rosbag2 recording (parameters ``bag.path``, ``bag.topics``): the messages of the topics
of :mod:`.interface`, serialised by rclpy, into a :class:`flexgust_ros.recording.bag.BagWriter`.

Times: every message is written with the sim time of the node when it was sent or received (the
stamp of its step, in nanoseconds) as MCAP ``publish_time``, and with ``log_time`` = that time plus
an offset that grows at every ``reset`` and ``retrim``: the sim clock (and every header stamp)
jumps back to 0, the log time goes on from one step after the last message.  So ``ros2 bag play``,
which replays by log time, plays the runs one after the other in the order they ran, with the
recorded ``/clock`` and stamps jumping back at each restart as they did live; a reader sees the
restart as ``publish_time`` falling while ``log_time`` rises.

Imports rclpy only when it serialises a message (:meth:`BagRecorder.record`): the topic selection
is checked by the parameter validation without ROS.
"""

from __future__ import annotations

from ..errors import FlexgustError, InputError
from ..recording.bag import BagTopic, BagWriter, CdrLength, check_bag_path
from . import interface as ifc


def check_bag_parameters(path, topics):
    """Before the trim: a bad ``bag.path`` (its parent missing, not writable, the directory there
    already) or an unknown name in ``bag.topics`` raises at once (InputError)."""
    if path:
        check_bag_path(path)
        bag_endpoints(topics)


def open_node_bag(path, topics, sensor_layout, node_name, namespace, dt_ns, on_error):
    """The node's :class:`BagRecorder`, made once the simulator has named its sensor topics
    (``sensor_layout``, None without sensors); None without ``bag.path``."""
    if not path:
        return None
    try:
        sensors = ifc.sensor_topics(sensor_layout) if sensor_layout is not None else []
        return BagRecorder(path, bag_endpoints(topics, sensors), node_name, namespace, dt_ns, on_error)
    except (FlexgustError, OSError) as exc:
        raise InputError(f'bag.path {path}: {exc}') from None


def bag_endpoints(names, sensors=None):
    """The topics that ``bag.topics`` names (by name, ``odom``, or full name, ``/odom``); ``[]`` or
    ``['']`` = every published and subscribed topic.  InputError names an unknown one.

    ``sensors``: the node's sensor topics (:func:`.interface.sensor_topics`, with a sensors file),
    recorded like the others; ``None`` while they are not known yet (before the simulator is
    built), when names of the form ``imu/<station>`` or ``wing/strain`` pass the check and are left out.
    """
    given = [n for n in names if n]
    topics = [t for t in ifc.TOPICS if t not in ifc.SENSOR_TOPICS] + list(sensors or ())
    if not given:
        return [t for t in topics if t.direction in ('published', 'subscribed')]
    known = {t.name: t for t in topics} | {t.path(): t for t in topics}
    bad = [n for n in given if n not in known and not (sensors is None and ifc.is_sensor_topic_name(n))]
    if bad:
        raise InputError(f'bag.topics: unknown {bad}; the topics are {[t.name for t in topics]}'
                         + ('' if sensors else ' (and with a sensors file imu/<station>, wing/strain)'))
    out = []
    for n in given:
        if n in known and known[n] not in out:
            out.append(known[n])
    return out


class BagRecorder:
    """Writes the node's messages into a bag (module docstring).

    Parameters
    ----------
    path : str
        ``bag.path``, a new directory.
    endpoints : sequence of Endpoint
        The topics recorded (:func:`bag_endpoints`).
    node_name, namespace : str
        The node's, for the full topic names.
    dt_ns : int
        [ns] the step: the log-time gap left at a restart.
    on_error : callable(Exception)
        Called once when a write fails (disk full, ...); the recording then stops, the node goes on.
    """

    def __init__(self, path, endpoints, node_name, namespace, dt_ns, on_error=None):
        self.topics = tuple(endpoints)
        self._name = {ep: ep.path(node_name, namespace) for ep in endpoints}
        self.writer = BagWriter(path, [BagTopic(self._name[ep], ep.type_name, ep.qos.reliability, ep.qos.durability,
                                                ep.qos.depth) for ep in endpoints])
        self._length = {ep: CdrLength(ep.type_name, self.writer.definitions[ep.type_name]) for ep in endpoints}
        self._dt_ns = int(dt_ns)
        self._on_error = on_error
        self.failed = None
        self._offset_ns = 0
        self._last_ns = None

    def records(self, endpoint):
        """``endpoint`` is recorded (and the recording has not failed)."""
        return self.failed is None and endpoint in self._name

    def write(self, endpoint, data, t_ns):
        """The serialised message ``data`` of ``endpoint`` sent or received at sim time ``t_ns``."""
        log_ns = self._offset_ns + int(t_ns)
        if self._last_ns is not None and log_ns < self._last_ns:
            log_ns = self._last_ns  # never backwards within a run (the log time orders the bag)
        try:
            self.writer.write(self._name[endpoint], log_ns, t_ns, data)
        except Exception as exc:  # noqa: BLE001 - the recording stops, the simulation goes on
            self.failed = exc
            if self._on_error is not None:
                self._on_error(exc)
            return
        self._last_ns = log_ns

    def serialize(self, endpoint, msg):
        """The CDR bytes of ``msg`` (a message of ``endpoint``'s type) as rclpy serialises them, cut
        to the message's own length (:class:`~flexgust_ros.recording.bag.CdrLength`)."""
        from rclpy.serialization import serialize_message

        data = serialize_message(msg)
        return data[:self._length[endpoint](data)]

    def record(self, endpoint, msg, t_ns):
        """A message object (a received command): serialised, then written; ignored when the topic
        is not recorded."""
        if self.records(endpoint):
            self.write(endpoint, self.serialize(endpoint, msg), t_ns)

    def restart(self):
        """The sim time starts again at 0 (reset, retrim): the log time goes on one step later."""
        if self._last_ns is not None:
            self._offset_ns = self._last_ns + self._dt_ns

    def close(self):
        """Finish the bag (idempotent); a failed one is finished as far as it was written."""
        self.writer.close()

    def abort(self):
        self.writer.abort()
