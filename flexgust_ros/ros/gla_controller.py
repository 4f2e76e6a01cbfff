"""``flexgust_gla_controller``: an example gust-load-alleviation controller for ``flexgust_node``.

What a user's controller looks like: it reads ``wing/loads`` (a point cloud, one point per load
station, :data:`.conversions.LOAD_FIELDS`) and ``odom``, pairs them by stamp, and commands
``control_surfaces/command`` with absolute deflections relative to the latched trim
``control_surfaces/trim``.  It acts on the state of step k only with the ``odom`` and the
``wing/loads`` stamped t_k (:class:`.pairing.StampPairing`: the two topics of one step can arrive
in either order), answers with that stamp, and counts and logs the messages that found no partner
of the same stamp (it never falls back on the latest loads).  It works in every time mode of the
simulator; in ``lockstep`` the echoed stamp answers the step.

Control law (:class:`GlaLaw`), per state sample k at sim time t_k:

    e_k    = M_k - mean_k                      perturbation of the midspan bending moment [N m]
                                               about its running mean (first order, time
                                               constant ``mean_time_constant_s``)
    f_k    = f_{k-1} + a (e_k - f_{k-1})       first-order low-pass, a = 1 - exp(-2 pi f_c dt)
    u_k    = clip(K f_k, -authority, +authority)
    outer flaps (both sides)  = trim + u_k
    inner flaps (both sides)  = trim - inner_ratio u_k

The sensed load is ``station`` (default ``M2@16r``: flatwise bending moment just right of the
midspan node).  With the positive gain K a more negative bending moment (more lift carried by
the wing) turns the outer flaps trailing edge up and the inner flaps down: lift moves inboard, the
bending moment drops.  The opposite inner deflection (``inner_ratio`` 1, equal flap spans) keeps
the total lift and pitching moment nearly unchanged.  That matters on this tailless wing: the
outer flaps alone are also its pitch control, and below ~0.1 Hz (where most of the midspan
bending variance of non-uniform turbulence lies) their pitching moment undoes the direct effect;
``inner_ratio: 0`` gives the outer-flaps-only law.

The command answering the state stamped t_k acts over the simulator's next step: a one-sample
computational delay, as in any sampled controller.  Its parameters and measured effect:
docs/ros-interface.md#controller.
"""

from __future__ import annotations

import gc
import math
import sys

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from . import conversions as cv
from . import interface as ifc
from .commands import WarnThrottle
from .pairing import StampPairing

_NS = 1_000_000_000
#: [s] throttle of the warnings about messages without a partner of the same stamp
WARN_THROTTLE_S = 2.0


class GlaLaw:
    """The control law of the module docstring; plain Python, testable without ROS.

    Parameters
    ----------
    gain_rad_per_nm : float
        [rad/(N m)] K.
    mean_time_constant_s : float
        [s] time constant of the running mean removed from the sensed load.
    lowpass_hz : float
        [Hz] corner of the first-order low-pass.
    authority_rad : float
        [rad] limit of the deflection increment u.
    """

    def __init__(self, gain_rad_per_nm, mean_time_constant_s, lowpass_hz, authority_rad):
        self.gain = float(gain_rad_per_nm)
        self.tau = float(mean_time_constant_s)
        self.lowpass_hz = float(lowpass_hz)
        self.authority = float(authority_rad)
        self.reset()

    def reset(self):
        self.t_s = None
        self.mean = 0.0
        self.filtered = 0.0
        self.u = 0.0

    def update(self, load, t_s):
        """New sample ``load`` [N m] at ``t_s`` [s]; returns the increment u [rad]."""
        if self.t_s is None:
            self.mean = load  # start at the first sample: no step at switch-on
        else:
            dt = max(t_s - self.t_s, 0.0)
            self.mean += (1.0 - math.exp(-dt / self.tau)) * (load - self.mean)
            a = 1.0 - math.exp(-2.0 * math.pi * self.lowpass_hz * dt)
            self.filtered += a * ((load - self.mean) - self.filtered)
        self.t_s = t_s
        self.u = min(max(self.gain * self.filtered, -self.authority), self.authority)
        return self.u


def _described(text, lo=None, hi=None):
    d = ParameterDescriptor(description=text)
    if lo is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return d


class GlaController(Node):
    """The controller node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__(ifc.CONTROLLER_NODE_NAME, **kwargs)
        self.declare_parameter('gain_rad_per_nm', 1.0e-4, _described(
            '[rad/(N m)] gain K from the filtered bending-moment perturbation to the outer-flap increment',
            -1e-2, 1e-2))
        self.declare_parameter('mean_time_constant_s', 10.0, _described(
            '[s] time constant of the running mean removed from the sensed load', 0.1, 1000.0))
        self.declare_parameter('lowpass_hz', 0.5, _described('[Hz] first-order low-pass corner', 0.01, 50.0))
        self.declare_parameter('authority_rad', 0.0873, _described(
            '[rad] limit of the flap increment about trim', 0.0, 0.5))
        self.declare_parameter('inner_ratio', 1.0, _described(
            '[-] inner flaps move by -inner_ratio * u (0 = outer flaps only)', 0.0, 2.0))
        self.declare_parameter('station', 'M2@16r', ParameterDescriptor(
            description='sensed load, quantity@node side as in the fields node, side of wing/loads (M1|M2|M3|F3 @ '
                        'node l|r)', read_only=True))
        self.declare_parameter('outer_surfaces', ['flap_left_outer', 'flap_right_outer'], ParameterDescriptor(
            description='surfaces moved by +u', read_only=True))
        self.declare_parameter('inner_surfaces', ['flap_left_inner', 'flap_right_inner'], ParameterDescriptor(
            description='surfaces moved by -inner_ratio u', read_only=True))
        self.declare_parameter('enabled', True, ParameterDescriptor(
            description='false: answer every state with the trim deflections (open loop, same timing)'))
        self.add_on_set_parameters_callback(self._check)
        self.add_post_set_parameters_callback(self._apply)
        quantity, node, side = cv.parse_load_name(self.get_parameter('station').value)
        self._want = (quantity, node, side)
        self._law = GlaLaw(self._p('gain_rad_per_nm'), self._p('mean_time_constant_s'), self._p('lowpass_hz'),
                           self._p('authority_rad'))
        self._row = None  # station row in wing/loads
        self._trim = None  # {surface: rad}
        self.pairing = StampPairing(('odom', 'loads'))
        self._unpaired_seen = 0
        self._throttle = WarnThrottle(WARN_THROTTLE_S)
        self.answers = 0
        self._pub = self.create_publisher(ifc.COMMAND.type_class(), ifc.COMMAND.name, ifc.COMMAND.qos.profile(),
                                          event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        # the state topics best effort (interface.CONSUMER_QOS): a reliable reader that stalls (a
        # stopped or overloaded controller) can make the simulator's reliable writers block on it; a
        # best-effort reader never slows the simulator, and in lockstep it never has more than one
        # sample per topic in flight, so nothing is lost on one host
        for topic, cb in ((ifc.SURFACE_TRIM, self._on_trim), (ifc.LOADS, self._on_loads), (ifc.ODOM, self._on_odom)):
            qos = topic.qos if topic.qos is ifc.LATCHED_QOS else ifc.CONSUMER_QOS
            self.create_subscription(topic.type_class(), topic.name, cb, qos.profile())
        # The handle must be kept: a dropped jump callback crashes rclpy on the next backward jump.
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1)), post_callback=self._on_jump)
        self.get_logger().info(
            f'gain {self._law.gain:g} rad/(N m) on {self.get_parameter("station").value}, running mean '
            f'{self._law.tau:g} s, low-pass {self._law.lowpass_hz:g} Hz, authority {self._law.authority:g} rad, '
            f'inner ratio {self._p("inner_ratio"):g}, use_sim_time {self._p("use_sim_time")}')

    def _p(self, name):
        return self.get_parameter(name).value

    def _check(self, params):
        for prm in params:
            if isinstance(prm.value, float) and not math.isfinite(prm.value):
                return SetParametersResult(successful=False, reason=f'{prm.name}: expected a finite value')
        return SetParametersResult(successful=True)

    def _apply(self, params):
        names = {p.name for p in params}
        if names & {'gain_rad_per_nm', 'mean_time_constant_s', 'lowpass_hz', 'authority_rad'}:
            law = self._law
            law.gain, law.tau = self._p('gain_rad_per_nm'), self._p('mean_time_constant_s')
            law.lowpass_hz, law.authority = self._p('lowpass_hz'), self._p('authority_rad')

    # ----------------------------------------------------------------- inputs
    def _sensed(self, msg):
        """The sensed load of a ``wing/loads`` cloud [N m or N], None when its station is not there."""
        pts = cv.cloud_array(msg)
        quantity, node, side = self._want
        row = self._row
        if row is None or row >= pts.size or pts['node'][row] != node or pts['side'][row] != side:
            hit = cv.station_rows(pts, node, side)
            if hit.size != 1:
                self._warn(('station',), f'station {self.get_parameter("station").value} is not in {ifc.LOADS.name}')
                return None
            self._row = row = int(hit[0])
        return float(pts[quantity][row])

    def _on_trim(self, msg):
        self._trim = dict(zip(msg.name, msg.position))
        self._law.reset()

    def _on_loads(self, msg):
        self._paired(self.pairing.add('loads', cv.stamp_ns(msg.header.stamp), self._sensed(msg)))

    def _on_odom(self, msg):
        self._paired(self.pairing.add('odom', cv.stamp_ns(msg.header.stamp)))

    def _on_jump(self, jump):
        self.get_logger().info(f'sim time jumped by {jump.delta.nanoseconds / _NS:+.6f} s')

    def _warn(self, key, text):
        suppressed = self._throttle(key)
        if suppressed is not None:
            self.get_logger().warning(text + (f' ({suppressed} more like it not shown)' if suppressed else ''))

    # ----------------------------------------------------------------- answer
    def _paired(self, pair):
        """After each message: report what found no partner, answer a complete pair."""
        n = self.pairing.n_unpaired
        if n > self._unpaired_seen:
            self._unpaired_seen = n
            self._warn(('unpaired',), f'{ifc.ODOM.name} and {ifc.LOADS.name}: messages without a partner of the same '
                       f'stamp were dropped, their steps not answered ({self.pairing.text()} since the start)')
        if pair is not None:
            if pair.restarted:  # the simulator was reset or retrimmed (time went back): filters from scratch
                self._law.reset()
            self._answer(pair.t_ns, pair.values['loads'])

    def _answer(self, t_ns, load):
        """Answer the state stamped ``t_ns`` with the sensed load of the same stamp (None: unknown).

        Answering at once when the pair is complete, never waiting for later messages, keeps the
        loop from locking into late answers after lockstep timeouts.
        """
        msg = JointState()
        msg.header.stamp = cv.time_msg(t_ns)
        if self._trim is not None and load is not None:
            u = self._law.update(load, t_ns / _NS) if self._p('enabled') else 0.0
            ratio = self._p('inner_ratio')
            names, pos = [], []
            for n in self._p('outer_surfaces'):
                if n in self._trim:
                    names.append(n)
                    pos.append(self._trim[n] + u)
            if ratio:
                for n in self._p('inner_surfaces'):
                    if n in self._trim:
                        names.append(n)
                        pos.append(self._trim[n] - ratio * u)
            msg.name = names
            msg.position = pos
        self._pub.publish(msg)  # empty until the trim is known: still answers the lockstep
        self.answers += 1


def main(args=None):
    """Console script ``flexgust_gla_controller --ros-args --params-file config/gla_controller.yaml``."""
    rclpy.init(args=args)
    node = None
    try:
        node = GlaController()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        gc.collect()
        gc.freeze()  # start-up objects out of the cyclic collector's passes (ms pauses in the loop)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        if rclpy.ok():  # a callback that fails to publish after SIGINT/SIGTERM is the shutdown itself
            raise
    finally:
        if node is not None:
            # the pairing's counts at the end (logging works after a signal shut the context down)
            node.get_logger().info(f'stamp pairing of {ifc.ODOM.name} and {ifc.LOADS.name}: {node.pairing.text()}')
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
