"""Rigid-body kinematics of the reference node: attitude from the gravity direction, heading and
position integrated from the body velocities, and the body-to-flight rotation.

Frames: body FLU (x forward, y left, z up) at the reference node; the flight frame has x along
the trim heading, y left, z up.  The intrinsic formulation carries no attitude states: the
gravity vector g in the body frame gives roll and pitch exactly,

    g = (-sin th, -sin ph cos th, -cos ph cos th),

and only the heading and the position need integrating, which :class:`FlightPath` does with
forward Euler (exact for the trim's straight level flight; the value at step k uses the rates up
to step k - 1).  Both plants use it, so their positions are integrated alike.
"""

from __future__ import annotations

import math

import numpy as np


def roll_pitch(gx, gy, gz):
    """Roll and pitch [rad] from the gravity vector in body FLU (scalars or arrays)."""
    norm = np.sqrt(gx * gx + gy * gy + gz * gz)
    return np.arctan2(-gy, -gz), np.arcsin(np.clip(-gx / norm, -1.0, 1.0))


def rigid_rates(rigid, roll, pitch, heading):
    """Heading rate [rad/s] and velocity in the flight frame [m/s] (x along the trim heading, z up)
    from body FLU velocities and rates (the rows of :data:`~.interface.RIGID_NAMES`), for scalars
    or arrays of steps."""
    rigid = np.asarray(rigid)
    x, y, z, q, r = (rigid[..., i] for i in (0, 1, 2, 4, 5))
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    heading_rate = (q * sr + r * cr) / np.maximum(cp, 1e-6)
    # body FLU -> level: roll about x, then pitch nose-up, then heading about z
    y1 = cr * y - sr * z
    z1 = sr * y + cr * z
    xl = cp * x - sp * z1
    zl = sp * x + cp * z1
    ch, sh = np.cos(heading), np.sin(heading)
    v = np.stack([ch * xl - sh * y1, sh * xl + ch * y1, zl], axis=-1)
    return heading_rate, v


def body_to_flight(attitude_rad):
    """Rotation matrices body FLU -> flight frame for (..., 3) roll, pitch (nose up), heading:
    R = R_z(heading) R_y(-pitch) R_x(roll), the rotation used by the position integration."""
    a = np.asarray(attitude_rad, dtype=float)
    cr, sr = np.cos(a[..., 0]), np.sin(a[..., 0])
    cp, sp = np.cos(a[..., 1]), np.sin(a[..., 1])
    ch, sh = np.cos(a[..., 2]), np.sin(a[..., 2])
    R = np.empty(a.shape[:-1] + (3, 3))
    # R_y(-pitch) R_x(roll) = [[cp, -sp sr, -sp cr], [0, cr, -sr], [sp, cp sr, cp cr]]
    m00, m01, m02 = cp, -sp * sr, -sp * cr
    m10, m11, m12 = np.zeros_like(cp), cr, -sr
    m20, m21, m22 = sp, cp * sr, cp * cr
    R[..., 0, 0] = ch * m00 - sh * m10
    R[..., 0, 1] = ch * m01 - sh * m11
    R[..., 0, 2] = ch * m02 - sh * m12
    R[..., 1, 0] = sh * m00 + ch * m10
    R[..., 1, 1] = sh * m01 + ch * m11
    R[..., 1, 2] = sh * m02 + ch * m12
    R[..., 2, 0] = m20
    R[..., 2, 1] = m21
    R[..., 2, 2] = m22
    return R


def attitude_quaternion(roll, pitch, heading):
    """(x, y, z, w) of R_z(heading) R_y(-pitch) R_x(roll) (pitch nose up, the rotation of
    :func:`body_to_flight`), scalars: the orientation of body FLU in the flight frame (ROS's
    geometry_msgs/Quaternion order)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(-0.5 * pitch), math.sin(-0.5 * pitch)
    ch, sh = math.cos(0.5 * heading), math.sin(0.5 * heading)
    a, b, c, d = cp * ch, sp * sh, sp * ch, cp * sh
    return sr * a - cr * b, cr * c + sr * d, cr * d - sr * c, cr * a + sr * b


def attitude_quaternions(roll, pitch, heading):
    """:func:`attitude_quaternion` of arrays: (..., 4) x y z w (the same expressions, numpy's sin and cos)."""
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(-0.5 * pitch), np.sin(-0.5 * pitch)
    ch, sh = np.cos(0.5 * heading), np.sin(0.5 * heading)
    a, b, c, d = cp * ch, sp * sh, sp * ch, cp * sh
    return np.stack([sr * a - cr * b, cr * c + sr * d, cr * d - sr * c, cr * a + sr * b], axis=-1)


def world_points(shape_m, attitude_rad, position_m, trim_attitude_rad):
    """[m] points in the flight frame including the rigid motion.

    ``shape_m`` (..., n, 3) is given in the trim flight frame about the reference node (attitude
    held at trim); the rigid rotation since trim, R(attitude) R(trim attitude)^T, is applied about
    the reference node and the reference node's position is added.  Vectorised over leading axes
    of ``shape_m``, ``attitude_rad`` (..., 3) and ``position_m`` (..., 3).
    """
    R = body_to_flight(attitude_rad) @ np.swapaxes(body_to_flight(trim_attitude_rad), -1, -2)
    pts = np.asarray(shape_m) @ np.swapaxes(R, -1, -2)
    return pts + np.asarray(position_m)[..., None, :]


class FlightPath:
    """Heading and position of the reference node, integrated from the rigid-body outputs.

    :meth:`step` (per step, scalar arithmetic: a closed loop's budget is microseconds) and
    :meth:`chunk` (a batch of steps, vectorised) give the same values: the attitude at step k
    from its own gravity direction, heading and position by forward Euler with the rates up to
    step k - 1.
    """

    __slots__ = ("dt_s", "heading_rad", "position_m")

    def __init__(self, dt_s):
        self.dt_s = float(dt_s)
        self.reset()

    def reset(self):
        self.heading_rad = 0.0
        self.position_m = np.zeros(3)

    def step(self, rigid):
        """(attitude [rad] (3,), position [m] (3,)) at this step from its rigid-body values (9,),
        then advance heading and position over the step."""
        uu, vv, ww, _, q, r, gx, gy, gz = rigid.tolist()
        roll = math.atan2(-gy, -gz)
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        pitch = math.asin(min(1.0, max(-1.0, -gx / norm)))
        heading = self.heading_rad
        pos = self.position_m
        attitude = np.array((roll, pitch, heading))
        position = pos.copy()
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        y1 = cr * vv - sr * ww
        z1 = sr * vv + cr * ww
        xl = cp * uu - sp * z1
        zl = sp * uu + cp * z1
        ch, sh = math.cos(heading), math.sin(heading)
        dt = self.dt_s
        self.heading_rad = heading + dt * (q * sr + r * cr) / max(cp, 1e-6)
        pos[0] += dt * (ch * xl - sh * y1)
        pos[1] += dt * (sh * xl + ch * y1)
        pos[2] += dt * zl
        return attitude, position

    def chunk(self, r):
        """(attitude (n, 3), position (n, 3)) over a chunk of rigid-body rows ``r`` (n, 9),
        continuing the heading and position."""
        roll, pitch = roll_pitch(r[:, 6], r[:, 7], r[:, 8])
        hd0, _ = rigid_rates(r, roll, pitch, 0.0)
        heading = self.heading_rad + self.dt_s * np.concatenate([[0.0], np.cumsum(hd0)[:-1]])
        _, dp = rigid_rates(r, roll, pitch, heading)
        att = np.column_stack([roll, pitch, heading])
        pos = self.position_m + self.dt_s * np.vstack([np.zeros(3), np.cumsum(dp, axis=0)[:-1]])
        self.heading_rad = float(heading[-1] + self.dt_s * hd0[-1])
        self.position_m = pos[-1] + self.dt_s * dp[-1]
        return att, pos
