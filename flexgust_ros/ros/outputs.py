"""What ``flexgust_sim`` publishes: one publisher per published topic of :mod:`.interface`, the
per-step messages allocated once and refilled (:class:`.conversions.StateMessages`,
:class:`.conversions.WingMarkers`), and the static (latched) messages.  With a bag
(:class:`.bag.BagRecorder` as :attr:`Outputs.bag`) a recorded topic's message is serialised once,
and those bytes are published and then written to the bag: the bag holds what went out."""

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

    def __init__(self, node, description, preview=False, bag=None):
        self._node = node
        self.bag = bag
        self._pub = {t: self._publisher(t) for t in ifc.TOPICS
                     if t.direction == 'published' and t not in ifc.OPTIONAL_TOPICS}
        d = description
        lay = d.outputs
        self.msgs = m = cv.StateMessages(d.surface_names, lay.load_names[:lay.n_sides], lay.load_station_m, d.n_strips)
        self._markers = cv.WingMarkers(d.n_nodes, d.pod_nodes, d.pod_hang_m, d.n_strips)
        self._of = {ifc.CLOCK: m.clock, ifc.LOADS: m.loads, ifc.ODOM: m.odom, ifc.SURFACE_STATE: m.surfaces,
                    ifc.GUST: m.gust, ifc.GUST_PREVIEW: m.preview}
        self.set_preview(preview)

    def _publisher(self, topic):
        from rclpy.event_handler import PublisherEventCallbacks

        # No default QoS-event handlers: each one is a waitable the executor rebuilds its wait set
        # with on every turn (the command subscriptions keep theirs).
        return self._node.create_publisher(topic.type_class(), topic.name, topic.qos.profile(),
                                           event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))

    def set_preview(self, on):
        """``gust/preview`` exists while the simulator previews the gust (at start-up, and again
        after each retrim: the publisher is made or destroyed)."""
        pub = self._pub.get(ifc.GUST_PREVIEW)
        if on and pub is None:
            self._pub[ifc.GUST_PREVIEW] = self._publisher(ifc.GUST_PREVIEW)
        elif not on and pub is not None:
            self._node.destroy_publisher(self._pub.pop(ifc.GUST_PREVIEW))
        # the messages are refilled in place, so the (publisher, message) pairs are fixed
        self._step = tuple((t, self._pub[t], self._of[t]) for t in ifc.STEP_ORDER if t in self._pub)

    def _send(self, topic, msg, t_ns):
        """Publish ``msg`` on ``topic``; when the bag records the topic, the bytes published are
        written to it after the publish (a publish that fails at shutdown is not recorded)."""
        bag = self.bag
        if bag is None or not bag.records(topic):
            self._pub[topic].publish(msg)
            return
        data = bag.serialize(topic, msg)
        self._pub[topic].publish(data)
        bag.write(topic, data, t_ns)

    def step(self, snap, t_ns):
        """Every state topic of the step at sim time ``t_ns`` [ns], in :data:`.interface.STEP_ORDER`."""
        self.msgs.fill(snap, t_ns)
        if self.bag is None:
            for _, pub, msg in self._step:
                pub.publish(msg)
            return
        for topic, _, msg in self._step:
            self._send(topic, msg, t_ns)

    def static(self, description, t_ns):
        """The latched ``control_surfaces/trim``, and ``/clock`` at ``t_ns``."""
        self._send(ifc.SURFACE_TRIM, cv.joint_state_msg(description.surface_names, description.trim.controls_rad,
                                                        cv.time_msg(0)), t_ns)
        self.clock(t_ns)

    def clock(self, t_ns):
        self._send(ifc.CLOCK, cv.clock_msg(cv.time_msg(t_ns)), t_ns)

    def markers(self, shape_m, snap, t_ns):
        """``wing/markers``: the shape ``shape_m`` placed at the snapshot's position, its gusts."""
        self._send(ifc.MARKERS, self._markers.fill(shape_m, snap.position_m, snap.gust_mps, cv.time_msg(t_ns)), t_ns)

    def diagnostics(self, t_ns, level, message, hardware_id, values):
        """``/diagnostics`` with the simulator's status; ``level`` is a name of
        :data:`.conversions.DIAG_LEVELS`."""
        self._send(ifc.DIAGNOSTICS, cv.diagnostic_array_msg(
            cv.time_msg(t_ns), [(ifc.DIAGNOSTIC_NAME, cv.DIAG_LEVELS[level], message, hardware_id, values)]), t_ns)

    def odom_subscribers(self):
        return self._pub[ifc.ODOM].get_subscription_count()
