"""The ROS 2 interface of ``flexgust_sim`` in one place: node names, topics, services and QoS.

Every user of the interface (the simulator node, the example controller, the demo driver,
bench/bench_node.py and the tests) takes its names and QoS profiles from here; no other module
spells a topic or service name.  docs/ros-interface.md#topics documents each entry, and a test checks that
its topic table matches :data:`TOPICS`.

This module imports no ROS package when it is imported (the demo driver and the command line
import it without rclpy): message and service classes are looked up, and QoS profiles built, when
first asked for (:meth:`Endpoint.type_class`, :meth:`Qos.profile`).

Names are relative (they follow the node's namespace) except ``/clock`` and ``/diagnostics``;
services are private to the simulator node (``~/reset`` is ``/flexgust_sim/reset`` for the default
node name), so that several nodes' generic ``reset`` or ``pause`` do not clash.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

#: name of the simulator node (``flexgust_node``)
SIM_NODE_NAME = 'flexgust_sim'
#: name of the example controller node (``flexgust_gla_controller``)
CONTROLLER_NODE_NAME = 'flexgust_gla_controller'
#: ``name`` of the simulator's status in ``/diagnostics``
DIAGNOSTIC_NAME = f'{SIM_NODE_NAME}: simulator'


@dataclass(frozen=True)
class Qos:
    """A QoS profile (history keep-last ``depth``), described without rclpy.

    Attributes
    ----------
    reliability : str
        ``'reliable'`` or ``'best_effort'``.
    durability : str
        ``'volatile'`` or ``'transient_local'`` (latched).
    depth : int
    """

    reliability: str
    durability: str
    depth: int

    def __post_init__(self):
        if self.reliability not in ('reliable', 'best_effort'):
            raise ValueError(f'reliability {self.reliability!r}')
        if self.durability not in ('volatile', 'transient_local'):
            raise ValueError(f'durability {self.durability!r}')

    def profile(self, depth=None):
        """The rclpy ``QoSProfile`` (``depth`` overrides the history depth, e.g. for a recorder)."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        return QoSProfile(depth=self.depth if depth is None else int(depth),
                          reliability=ReliabilityPolicy[self.reliability.upper()],
                          durability=DurabilityPolicy[self.durability.upper()],
                          history=HistoryPolicy.KEEP_LAST)

    def text(self):
        """``reliable, volatile, keep last 10``: how docs/ros-interface.md writes it."""
        return f'{self.reliability.replace("_", " ")}, {self.durability.replace("_", " ")}, keep last {self.depth}'


#: what the simulator publishes every step: reliable, volatile, a short history (REP 2003, driver side)
STATE_QOS = Qos('reliable', 'volatile', 10)
#: static data ("latched"): the last sample reaches a subscriber that joins later
LATCHED_QOS = Qos('reliable', 'transient_local', 1)
#: commands to the simulator (publisher and subscription)
COMMAND_QOS = Qos('reliable', 'volatile', 10)
#: how a consumer that must never slow the simulator subscribes to the state topics (REP 2003,
#: consumer side): a reliable reader that stalls can hold up the simulator's reliable writers, a
#: best-effort one cannot
CONSUMER_QOS = Qos('best_effort', 'volatile', 10)


@dataclass(frozen=True)
class Endpoint:
    """A topic or service of the simulator node.

    Attributes
    ----------
    name : str
        As the node creates it (relative, absolute, or ``~/`` for its own services).
    type_name : str
        ``package/msg/Type`` or ``package/srv/Type``.
    qos : Qos or None
        Topics only.
    direction : str
        ``'published'`` or ``'subscribed'`` by the simulator (topics), ``'service'``, or ``'relay'``
        (:data:`BATTERY_RELAY`, not the simulator's).
    """

    name: str
    type_name: str
    qos: Qos | None = None
    direction: str = 'published'

    def type_class(self):
        """The message or service class (imports its package)."""
        package, kind, cls = self.type_name.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), cls)

    def path(self, node_name=SIM_NODE_NAME, namespace='/'):
        """The fully qualified name for a node ``node_name`` in ``namespace`` (what a client in
        another node calls: ``/flexgust_sim/reset``, ``/odom``)."""
        ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
        if self.name.startswith('/'):
            return self.name
        if self.name.startswith('~/'):
            return f'{ns}/{node_name}/{self.name[2:]}'
        return f'{ns}/{self.name}'


def _topic(name, type_name, qos, direction='published'):
    return Endpoint(name, type_name, qos, direction)


# topics the simulator publishes
CLOCK = _topic('/clock', 'rosgraph_msgs/msg/Clock', STATE_QOS)
ODOM = _topic('odom', 'nav_msgs/msg/Odometry', STATE_QOS)
LOADS = _topic('wing/loads', 'sensor_msgs/msg/PointCloud2', STATE_QOS)
GUST = _topic('gust/velocity', 'sensor_msgs/msg/PointCloud2', STATE_QOS)
#: only while the gust preview is on (parameter gust.preview_time_s > 0)
GUST_PREVIEW = _topic('gust/preview', 'sensor_msgs/msg/PointCloud2', STATE_QOS)
SURFACE_STATE = _topic('control_surfaces/state', 'sensor_msgs/msg/JointState', STATE_QOS)
SURFACE_TRIM = _topic('control_surfaces/trim', 'sensor_msgs/msg/JointState', LATCHED_QOS)
MARKERS = _topic('wing/markers', 'visualization_msgs/msg/MarkerArray', STATE_QOS)
DIAGNOSTICS = _topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', STATE_QOS)
# topics it subscribes to
COMMAND = _topic('control_surfaces/command', 'sensor_msgs/msg/JointState', COMMAND_QOS, 'subscribed')
COMMANDS = _topic('control_surfaces/commands', 'std_msgs/msg/Float64MultiArray', COMMAND_QOS, 'subscribed')
THRUST = _topic('thrust/command', 'std_msgs/msg/Float64MultiArray', COMMAND_QOS, 'subscribed')

#: where the controller battery remaps a controller's commands to (the battery forwards each one to
#: COMMAND once it has recorded the step it answers: docs/campaigns.md#controller-battery); not a topic
#: of the simulator
BATTERY_RELAY = Endpoint('flexgust_battery/command', 'sensor_msgs/msg/JointState', COMMAND_QOS, 'relay')

#: every topic of the simulator, in the order of docs/ros-interface.md
TOPICS = (CLOCK, ODOM, LOADS, GUST, GUST_PREVIEW, SURFACE_STATE, SURFACE_TRIM, MARKERS, DIAGNOSTICS,
          COMMAND, COMMANDS, THRUST)
#: the state topics published every step, in their per-step order (/clock first, odom carries the
#: lockstep stamp a controller answers; the rest go out while it computes), all with the same stamp
STEP_ORDER = (CLOCK, LOADS, ODOM, SURFACE_STATE, GUST, GUST_PREVIEW)
#: published only when the simulator has them (the others always)
OPTIONAL_TOPICS = (GUST_PREVIEW,)

# services of the simulator (its own: ``~/``)
SRV_COMPUTE_RMS = Endpoint('~/compute_rms', 'std_srvs/srv/Trigger', direction='service')
SRV_RESET = Endpoint('~/reset', 'std_srvs/srv/Trigger', direction='service')
SRV_RETRIM = Endpoint('~/retrim', 'std_srvs/srv/Trigger', direction='service')
SRV_PAUSE = Endpoint('~/pause', 'std_srvs/srv/SetBool', direction='service')
SERVICES = (SRV_COMPUTE_RMS, SRV_RESET, SRV_RETRIM, SRV_PAUSE)
