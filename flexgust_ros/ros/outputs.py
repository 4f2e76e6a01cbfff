"""What ``flexgust_sim`` publishes: one publisher per published topic of :mod:`.interface`, the
per-step messages allocated once and refilled (:class:`.conversions.StateMessages`,
:class:`.conversions.WingMarkers`), and the static (latched) messages."""

from __future__ import annotations

from . import conversions as cv
from . import interface as ifc


class Outputs:
    """The simulator node's publishers.

    Parameters
    ----------
    node : rclpy.node.Node
    description : SimulatorDescription
        Sizes of the messages (surfaces, load stations, strips, nodes, pods).
    """

    def __init__(self, node, description):
        from rclpy.event_handler import PublisherEventCallbacks

        # No default QoS-event handlers: each one is a waitable the executor rebuilds its wait set
        # with on every turn (the command subscriptions keep theirs).
        self._pub = {t: node.create_publisher(t.type_class(), t.name, t.qos.profile(),
                                              event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
                     for t in ifc.TOPICS if t.direction == 'published' and t not in ifc.SENSOR_TOPICS}
        self._node = node
        self._sensors = None
        d = description
        lay = d.outputs
        self.msgs = m = cv.StateMessages(d.surface_names, lay.load_names[:lay.n_sides], lay.load_station_m, d.n_strips)
        self._markers = cv.WingMarkers(d.n_nodes, d.pod_nodes, d.pod_hang_m, d.n_strips)
        of = {ifc.CLOCK: m.clock, ifc.LOADS: m.loads, ifc.ODOM: m.odom, ifc.SURFACE_STATE: m.surfaces,
              ifc.GUST: m.gust}
        # the messages are refilled in place, so the (publisher, message) pairs are fixed
        self._step = tuple((self._pub[t], of[t]) for t in ifc.STEP_ORDER)

    def step(self, snap, t_ns):
        """Every state topic of the step at sim time ``t_ns`` [ns], in :data:`.interface.STEP_ORDER`."""
        self.msgs.fill(snap, t_ns)
        for pub, msg in self._step:
            pub.publish(msg)

    def sensors(self, layout):
        """Create (or, after a retrim, keep) the publishers of the sensor topics of ``layout``."""
        from rclpy.event_handler import PublisherEventCallbacks

        if self._sensors is None:
            none = PublisherEventCallbacks(use_default_callbacks=False)
            imu = [self._node.create_publisher(ifc.IMU.type_class(), ifc.imu_topic(label).name, ifc.IMU.qos.profile(),
                                               event_callbacks=none) for label in layout.imu_labels]
            strain = self._node.create_publisher(ifc.STRAIN.type_class(), ifc.STRAIN.name, ifc.STRAIN.qos.profile(),
                                                 event_callbacks=none)
            self._sensors = (imu, strain)
        self.sensor_msgs = cv.SensorMessages(layout)

    def sensor_step(self, sample, t_ns):
        """The sensor messages due at this step (a :class:`SensorSample`), stamped with its sim time."""
        imu, strain = self._sensors
        if sample.imu is not None:
            for pub, msg in zip(imu, self.sensor_msgs.fill_imu(sample.imu, t_ns)):
                pub.publish(msg)
        if sample.strain is not None:
            strain.publish(self.sensor_msgs.fill_strain(sample.strain))

    def static(self, description, t_ns):
        """The latched ``control_surfaces/trim``, and ``/clock`` at ``t_ns``."""
        self._pub[ifc.SURFACE_TRIM].publish(
            cv.joint_state_msg(description.surface_names, description.trim.controls_rad, cv.time_msg(0)))
        self.clock(t_ns)

    def clock(self, t_ns):
        self._pub[ifc.CLOCK].publish(cv.clock_msg(cv.time_msg(t_ns)))

    def markers(self, shape_m, snap, t_ns):
        """``wing/markers``: the shape ``shape_m`` placed at the snapshot's position, its gusts."""
        self._pub[ifc.MARKERS].publish(self._markers.fill(shape_m, snap.position_m, snap.gust_mps, cv.time_msg(t_ns)))

    def diagnostics(self, t_ns, level, message, hardware_id, values):
        """``/diagnostics`` with the simulator's status; ``level`` is a name of
        :data:`.conversions.DIAG_LEVELS`."""
        self._pub[ifc.DIAGNOSTICS].publish(cv.diagnostic_array_msg(
            cv.time_msg(t_ns), [(ifc.DIAGNOSTIC_NAME, cv.DIAG_LEVELS[level], message, hardware_id, values)]))

    def odom_subscribers(self):
        return self._pub[ifc.ODOM].get_subscription_count()
