"""Sensors on the wing: IMUs at the pods and wing tips, strain-gauge bridges at load stations.

Two layers:

* the *exact* values of a step, which a :class:`~.snapshot.Snapshot` evaluates from the plant's state
  when first read (:attr:`~.snapshot.Snapshot.imu`, :meth:`~.snapshot.Snapshot.load_values`):
  :func:`imu_kinematics` turns the intrinsic beam states of a station's node into what an
  accelerometer and a gyro rigidly attached there read;
* the *measurement* (:class:`SensorModel`): sampling at a divisor of the step rate with a
  zero-order hold, white noise, a bias random walk and a latency of whole steps, drawn from
  generators of their own (:func:`sensor_generators`), so that turning sensors on or changing them
  does not change the gust realisation of a seed.

Kinematics (paper Sec. II: V and Omega are the inertial velocity and angular velocity of the
reference line, measured in the local deformed frame B of the node; g the gravity direction in B).
A point at a fixed offset r in B (a pod hangs below its node) moves with v = V + Omega x r; its
inertial acceleration in B components is a = dv/dt + Omega x v with dv/dt = V' + Omega' x r.  An
accelerometer reads the specific force

    f = V' + Omega' x r + Omega x (V + Omega x r) - g0 g,

(at rest in level flight +g0 along the local up axis), a gyro reads Omega.  Station frame: FLU at
the station, x forward along the local chord (b2), y left (-b1), z up (b3), the rotation
:data:`~flexgust_ros.analysis.outputs.BEAM_TO_FLU` that the body frame of the reference node uses too.

Result files (``flexgust simulate --sensors --out``, :class:`~flexgust_ros.recording.results.ResultsWriter`
with ``sensors=``): a :class:`SensorHistory` made with ``rows=True`` also keeps one row per step of
:func:`sensor_columns` (what is published at that step, NaN where nothing is), only for the steps since
its last :meth:`SensorHistory.take_columns`, so that the writer appends them to the chunk's record batch
and the memory stays one chunk whatever the run length.

Noise model (per channel, the convention of IMU calibration tools such as Kalibr): a white noise
density sigma_w [unit/sqrt(Hz)] gives a sample standard deviation sigma_w sqrt(f_s) at the sample
rate f_s (two-sided PSD sigma_w^2, one-sided 2 sigma_w^2); a bias random walk density sigma_b
[unit/s/sqrt(Hz) = unit/sqrt(s)] moves the bias by sigma_b sqrt(1/f_s) per sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..analysis.outputs import BEAM_TO_FLU
from ..config import build_from_mapping, read_yaml
from ..errors import ConfigError, InputError
from .kinematics import attitude_quaternion, attitude_quaternions

#: the wing-tip IMU stations (the pods' come from the aircraft file)
TIP_STATIONS = ("left_tip", "right_tip")
#: topic-style label of a station's IMU
IMU_PREFIX = "imu/"
#: the load quantities a strain-gauge bridge measures: twisting, flatwise and chordwise bending moment
STRAIN_QUANTITIES = ("M1", "M2", "M3")
#: the IMU channels of one station (columns of a sample): specific force, angular rate (FLU), orientation (x y z w)
IMU_CHANNELS = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z", "q_x", "q_y", "q_z", "q_w")
#: the exact values of a snapshot's ``imu``: the channels, then the truth a filter is scored against: the
#: station's velocity [m/s] and the gravity direction [-], both in its FLU frame
IMU_TRUTH = IMU_CHANNELS + ("v_x", "v_y", "v_z", "g_x", "g_y", "g_z")
#: SI unit of each of :data:`IMU_CHANNELS`
IMU_CHANNEL_UNITS = ("m/s^2",) * 3 + ("rad/s",) * 3 + ("-",) * 4
#: prefix of a strain gauge's result-file column (its load label follows, ``strain/M2@16r``; the bare load
#: label is the plant's exact load)
STRAIN_PREFIX = "strain/"
#: last part of the result-file column of a group's sample time (``imu/t``, ``strain/t``)
SAMPLE_TIME = "t"
#: spawn key of the sensors' seed sequence (the gust stream uses the seed itself: the two never overlap)
SENSOR_SPAWN_KEY = 0x5E5


# ---------------------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class ImuSettings:
    """The IMUs (one per station, all alike).

    Defaults: the ADIS16448 values of the rotors_simulator Gazebo IMU plugin (accelerometer
    0.004 m/s^2/sqrt(Hz), 0.006 m/s^3/sqrt(Hz); gyro 3.39e-4 rad/s/sqrt(Hz), 3.88e-5 rad/s^2/sqrt(Hz)).
    """

    stations: tuple[str, ...] = ()  #: station names; () = every pod and both tips
    sample_rate_hz: float = 100.0
    latency_steps: int = 0
    accel_noise_density_m_per_s2_per_sqrt_hz: float = 0.004
    accel_bias_random_walk_m_per_s3_per_sqrt_hz: float = 0.006
    gyro_noise_density_rad_per_s_per_sqrt_hz: float = 3.3937e-4
    gyro_bias_random_walk_rad_per_s2_per_sqrt_hz: float = 3.8785e-5


@dataclass(frozen=True)
class StrainSettings:
    """The strain-gauge bridges, each calibrated to one moment at one load station."""

    #: load labels (M1, M2, M3 at a node side): bending and torsion at midspan, bending at +-56 ft (nodes 9
    #: and 23, between the inner motors and the outer pods)
    stations: tuple[str, ...] = ("M2@16r", "M1@16r", "M2@9l", "M2@23r")
    sample_rate_hz: float = 100.0
    latency_steps: int = 0
    moment_noise_density_n_m_per_sqrt_hz: float = 0.5
    moment_bias_random_walk_n_m_per_sqrt_s: float = 0.05


@dataclass(frozen=True)
class SensorSettings:
    """The ``sensors`` block of a sensor file (:func:`load_sensor_settings`).

    ``noise: false`` publishes the exact values (still sampled, held and delayed);
    ``latency_buffer_steps`` is the length of the delay line every latency must fit in.
    """

    noise: bool = True
    latency_buffer_steps: int = 100
    imu: ImuSettings = ImuSettings()
    strain: StrainSettings = StrainSettings()

    def __post_init__(self):
        if not 1 <= self.latency_buffer_steps <= 100000:
            raise ConfigError(f"sensors.latency_buffer_steps = {self.latency_buffer_steps}: expected 1 .. 100000")
        for group in ("imu", "strain"):
            s = getattr(self, group)
            for name in s.__dataclass_fields__:
                v = getattr(s, name)
                if name == "sample_rate_hz" and not v > 0:
                    raise ConfigError(f"sensors.{group}.{name} = {v!r}: expected a rate > 0")
                if ("density" in name or "random_walk" in name) and not v >= 0:
                    raise ConfigError(f"sensors.{group}.{name} = {v!r}: expected a value >= 0")
            if not 0 <= s.latency_steps <= self.latency_buffer_steps:
                raise ConfigError(f"sensors.{group}.latency_steps = {s.latency_steps}: expected 0 .. "
                                  f"latency_buffer_steps = {self.latency_buffer_steps}")


def sensor_settings_from_dict(data, source="<dict>"):
    """:class:`SensorSettings` from a parsed file: a mapping with one key ``sensors``."""
    if not isinstance(data, dict) or set(data) != {"sensors"}:
        keys = ", ".join(map(repr, data)) if isinstance(data, dict) else type(data).__name__
        raise ConfigError(f"{source}: expected one top-level key 'sensors', got {keys}")
    return build_from_mapping(SensorSettings, data["sensors"] or {}, "si", source)


def load_sensor_settings(path):
    """:class:`SensorSettings` from a YAML file (ConfigError naming the key for bad input)."""
    return sensor_settings_from_dict(read_yaml(path, "sensor"), source=str(path))


def sample_divisor(sample_rate_hz, dt_s, what):
    """Steps per sample: the sample rate must divide the step rate 1/dt (ConfigError otherwise)."""
    n = 1.0 / (sample_rate_hz * dt_s)
    if n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-9 * n:
        raise ConfigError(f"sensors.{what}.sample_rate_hz = {sample_rate_hz:g}: expected a divisor of the step rate "
                          f"{1.0 / dt_s:g} Hz (dt = {dt_s:g} s), e.g. {1.0 / dt_s:g}, {0.5 / dt_s:g}, {0.25 / dt_s:g}")
    return int(round(n))


# ---------------------------------------------------------------------------------------- layout
@dataclass(frozen=True)
class ImuStations:
    """Where the IMUs can be: every pod (at its centre, below its node) and both wing tips.

    Attributes
    ----------
    names : tuple of str
    nodes : tuple of int
        0-based node of each station.
    offset_m : ndarray, shape (n, 3)
        [m] the station's offset from its node in the node frame (beam components).
    trim_yaw_rad : ndarray, shape (n,)
        [rad] heading of each station frame relative to the reference node's at trim.
    """

    names: tuple
    nodes: tuple
    offset_m: np.ndarray
    trim_yaw_rad: np.ndarray

    @property
    def labels(self):
        return tuple(IMU_PREFIX + n for n in self.names)

    def index(self, name):
        try:
            return self.names.index(name)
        except ValueError:
            raise ConfigError(f"sensors.imu.stations: unknown station {name!r}: expected some of "
                              f"{', '.join(self.names)}") from None


def imu_stations(model, trim_shape):
    """The :class:`ImuStations` of an aeroelastic model at its trim shape (pods, then the tips)."""
    n_nodes = model.geometry.n_nodes
    nodes = tuple(int(n) for n in model.pod_nodes) + (0, n_nodes - 1)
    offsets = np.array([model.node_offset[n] for n in nodes[:len(model.pod_nodes)]] + [np.zeros(3)] * 2)
    ref = model.geometry.reference_node
    C_ref = trim_shape.node_frame[ref]
    yaw = []
    for n in nodes:
        R = (BEAM_TO_FLU @ C_ref.T @ trim_shape.node_frame[n] @ BEAM_TO_FLU.T)  # station FLU -> reference body FLU
        yaw.append(math.atan2(R[1, 0], R[0, 0]))
    return ImuStations(names=tuple(model.pod_names) + TIP_STATIONS, nodes=nodes, offset_m=offsets,
                       trim_yaw_rad=np.array(yaw))


# ---------------------------------------------------------------------------------------- kinematics
def imu_kinematics(states, offset_m, g0, heading_rad, trim_yaw_rad):
    """What IMUs rigidly attached at the stations read at one step, exactly (module docstring).

    Parameters
    ----------
    states : ndarray, shape (n, 5, 3)
        Beam components at each station's node of V [m/s], Omega [rad/s], their time derivatives
        V', Omega', and the gravity direction g [-] (unit at the nonlinear state), in this order.
    offset_m : ndarray, shape (n, 3)
        [m] each station's offset from its node (beam components).
    g0 : float
        [m/s^2] gravity.
    heading_rad : float
        Heading of the reference node; each station adds its trim yaw ``trim_yaw_rad`` (n,).

    Returns
    -------
    ndarray, shape (n, 16)
        :data:`IMU_TRUTH`: specific force [m/s^2] and angular velocity [rad/s] in the station's FLU
        frame, the station frame's orientation in the flight frame (``odom``) as a quaternion (roll and
        pitch from the local gravity direction, heading = the reference node's + the trim yaw), then the
        station's velocity and the gravity direction in its FLU frame.

    Plain float arithmetic: for a handful of stations it is several times faster than numpy's calls
    on 3-vectors, and it runs at every sample step of the node.
    """
    # FLU components from the start (x = b2, y = -b1, z = b3): a cross product of two vectors turned
    # alike is the turned cross product
    out = []
    heading = float(heading_rad)
    for (V, W, Vd, Wd, g), r, yaw in zip(states.tolist(), np.asarray(offset_m).tolist(), trim_yaw_rad.tolist()):
        vx, vy, vz = V[1], -V[0], V[2]
        wx, wy, wz = W[1], -W[0], W[2]
        ax, ay, az = Vd[1], -Vd[0], Vd[2]
        bx, by, bz = Wd[1], -Wd[0], Wd[2]
        gx, gy, gz = g[1], -g[0], g[2]
        rx, ry, rz = r[1], -r[0], r[2]
        # v = V + Omega x r; f = V' + Omega' x r + Omega x v - g0 g
        px, py, pz = vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx
        fx = ax + by * rz - bz * ry + wy * pz - wz * py - g0 * gx
        fy = ay + bz * rx - bx * rz + wz * px - wx * pz - g0 * gy
        fz = az + bx * ry - by * rx + wx * py - wy * px - g0 * gz
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        pitch = math.asin(min(1.0, max(-1.0, -gx / norm)))
        q = attitude_quaternion(math.atan2(-gy, -gz), pitch, heading + yaw)
        out.append((fx, fy, fz, wx, wy, wz) + q + (px, py, pz, gx, gy, gz))
    return np.array(out)


def _flu(a):
    """Beam components (..., 3) in FLU: x = b2, y = -b1, z = b3."""
    return np.stack([a[..., 1], -a[..., 0], a[..., 2]], axis=-1)


def imu_kinematics_many(states, offset_m, g0, heading_rad, trim_yaw_rad):
    """:func:`imu_kinematics` of m steps at once: ``states`` (m, n, 5, 3), ``heading_rad`` (m,);
    returns (m, n, 16).  The same expressions on arrays (equal up to rounding: numpy's asin, atan2,
    sin and cos against the math module's)."""
    s = np.asarray(states, dtype=float)
    V, W, Vd, Wd, g = (_flu(s[..., i, :]) for i in range(5))
    r = _flu(np.asarray(offset_m, dtype=float))
    p = V + np.cross(W, r)  # v = V + Omega x r
    f = Vd + np.cross(Wd, r) + np.cross(W, p) - g0 * g  # f = V' + Omega' x r + Omega x v - g0 g
    norm = np.sqrt(g[..., 0] * g[..., 0] + g[..., 1] * g[..., 1] + g[..., 2] * g[..., 2])
    pitch = np.arcsin(np.clip(-g[..., 0] / norm, -1.0, 1.0))
    heading = np.asarray(heading_rad, dtype=float)[:, None] + np.asarray(trim_yaw_rad)[None, :]
    q = attitude_quaternions(np.arctan2(-g[..., 1], -g[..., 2]), pitch, heading)
    return np.concatenate([f, W, q, p, g], axis=-1)


# ---------------------------------------------------------------------------------------- measurement
def sensor_generators(seed):
    """(imu, strain) generators of a run's seed, independent of its gust stream (``default_rng(seed)``)
    and of each other: children of ``SeedSequence(seed, spawn_key=(SENSOR_SPAWN_KEY,))``."""
    imu, strain = np.random.SeedSequence(int(seed), spawn_key=(SENSOR_SPAWN_KEY,)).spawn(2)
    return np.random.default_rng(imu), np.random.default_rng(strain)


@dataclass
class _Channel:
    """One group of channels: sampling divisor, latency, noise per channel, bias, delay line."""

    n_per_sample: int
    latency: int
    white_std: np.ndarray  # per sample, of the noisy channels
    bias_std: np.ndarray  # per sample, of the noisy channels
    noisy: slice  # the channels that carry noise (the IMU orientation does not)
    ring: np.ndarray  # (buffer + 1, n_channels)
    bias: np.ndarray = field(default=None)

    def reset(self):
        self.bias = np.zeros_like(self.white_std)


@dataclass(frozen=True)
class SensorLayout:
    """What the sensors of a run are: IMU stations and their labels, strain labels, rates, latencies.

    Attributes
    ----------
    imu_names, imu_labels : tuple of str
        Station names (``center_pod``) and labels (``imu/center_pod``).
    imu_index : tuple of int
        Position of each in the :class:`ImuStations` of the plant.
    strain_labels : tuple of str
        ``M2@16r``-style load labels, the order of ``wing/strain``.
    strain_index : tuple of int
        Flat index of each into ``Snapshot.loads.ravel()``.
    imu_steps, strain_steps : int
        Steps per sample.
    imu_latency_steps, strain_latency_steps : int
    imu_variance : tuple of float
        Per-sample white-noise variance of the accelerometer [(m/s^2)^2] and the gyro [(rad/s)^2]
        (0 with noise off): the diagonals of the Imu message's covariances.
    strain_variance : float
    """

    imu_names: tuple
    imu_labels: tuple
    imu_index: tuple
    strain_labels: tuple
    strain_index: tuple
    imu_steps: int
    strain_steps: int
    imu_latency_steps: int
    strain_latency_steps: int
    imu_variance: tuple
    strain_variance: float


def sensor_layout(description, settings: SensorSettings):
    """The :class:`SensorLayout` of ``settings`` on a plant (ConfigError for a station it lacks, a sample
    rate that does not divide the step rate)."""
    st = description.imu_stations
    imu = settings.imu
    names = tuple(imu.stations) or st.names
    if len(set(names)) != len(names):
        raise ConfigError(f"sensors.imu.stations: a station is listed twice in {list(names)}")
    idx = tuple(st.index(n) for n in names)
    lay = description.outputs
    strain_idx = []
    for label in settings.strain.stations:
        q = label.split("@", 1)[0]
        if q not in STRAIN_QUANTITIES or label not in lay.load_names:
            raise ConfigError(f"sensors.strain.stations: {label!r}: expected a moment {', '.join(STRAIN_QUANTITIES)} "
                              f"at a node side, e.g. 'M2@16r' (nodes 1..{lay.n_nodes}, sides l/r)")
        strain_idx.append(lay.load_names.index(label))
    if len(set(strain_idx)) != len(strain_idx):
        raise ConfigError(f"sensors.strain.stations: a station is listed twice in {list(settings.strain.stations)}")
    dt = description.dt_s
    n_imu = sample_divisor(imu.sample_rate_hz, dt, "imu")
    n_strain = sample_divisor(settings.strain.sample_rate_hz, dt, "strain")
    on = 1.0 if settings.noise else 0.0
    return SensorLayout(
        imu_names=names, imu_labels=tuple(IMU_PREFIX + n for n in names), imu_index=idx,
        strain_labels=tuple(settings.strain.stations), strain_index=tuple(strain_idx), imu_steps=n_imu,
        strain_steps=n_strain, imu_latency_steps=imu.latency_steps,
        strain_latency_steps=settings.strain.latency_steps,
        imu_variance=(on * imu.accel_noise_density_m_per_s2_per_sqrt_hz ** 2 * imu.sample_rate_hz,
                      on * imu.gyro_noise_density_rad_per_s_per_sqrt_hz ** 2 * imu.sample_rate_hz),
        strain_variance=on * settings.strain.moment_noise_density_n_m_per_sqrt_hz ** 2 * settings.strain.sample_rate_hz)


@dataclass(frozen=True)
class SensorSample:
    """The sensor values published at one step (None: no sample of that kind is due).

    ``imu`` (n_imu, 10) (:data:`IMU_CHANNELS`) and ``strain`` (n_strain,) [N m]: the measurement
    taken ``latency_steps`` earlier, at ``imu_t_s`` / ``strain_t_s``.
    """

    imu: np.ndarray | None
    strain: np.ndarray | None
    imu_t_s: float | None
    strain_t_s: float | None


class SensorModel:
    """Sampled, noisy, delayed sensor values of a run (module docstring), one :meth:`update` per step.

    Parameters
    ----------
    description : SimulatorDescription
    settings : SensorSettings
    generators : (numpy.random.Generator, numpy.random.Generator)
        For the IMUs and the strain gauges (:func:`sensor_generators` of the run's seed); :meth:`reset`
        takes a new pair.
    seed : int, optional
        The seed ``generators`` are :func:`sensor_generators` of, for the record (a result file's
        metadata); :meth:`from_seed` makes both.
    """

    def __init__(self, description, settings: SensorSettings, generators, *, seed=None):
        self.description = description
        self.settings = settings
        self.layout = lay = sensor_layout(description, settings)
        imu, strain = settings.imu, settings.strain
        on = 1.0 if settings.noise else 0.0
        n_i = len(lay.imu_names)
        fs_i, fs_s = imu.sample_rate_hz, strain.sample_rate_hz
        w = np.zeros((n_i, 6))
        b = np.zeros((n_i, 6))
        w[:, 0:3] = on * imu.accel_noise_density_m_per_s2_per_sqrt_hz * math.sqrt(fs_i)
        w[:, 3:6] = on * imu.gyro_noise_density_rad_per_s_per_sqrt_hz * math.sqrt(fs_i)
        b[:, 0:3] = on * imu.accel_bias_random_walk_m_per_s3_per_sqrt_hz / math.sqrt(fs_i)
        b[:, 3:6] = on * imu.gyro_bias_random_walk_rad_per_s2_per_sqrt_hz / math.sqrt(fs_i)
        buf = settings.latency_buffer_steps + 1
        self._imu = _Channel(lay.imu_steps, lay.imu_latency_steps, w, b, slice(0, 6),
                             np.zeros((buf, n_i, len(IMU_CHANNELS))))
        n_s = len(lay.strain_labels)
        self._strain = _Channel(
            lay.strain_steps, lay.strain_latency_steps,
            np.full(n_s, on * strain.moment_noise_density_n_m_per_sqrt_hz * math.sqrt(fs_s)),
            np.full(n_s, on * strain.moment_bias_random_walk_n_m_per_sqrt_s / math.sqrt(fs_s)),
            slice(None), np.zeros((buf, n_s)))
        self._imu_sel = np.asarray(lay.imu_index, dtype=int)
        self.reset(generators, seed=seed)

    @classmethod
    def from_seed(cls, description, settings: SensorSettings, seed):
        """The model of a run's ``seed``: generators :func:`sensor_generators` (seed), the seed recorded."""
        return cls(description, settings, sensor_generators(seed), seed=int(seed))

    def reset(self, generators, *, seed=None):
        """Back to t = 0: empty delay lines, zero biases, the new generators (of ``seed``, if known)."""
        self.seed = None if seed is None else int(seed)
        self._rng_imu, self._rng_strain = generators
        self._imu.reset()
        self._strain.reset()

    def _measure(self, ch, rng, exact, k):
        slot = k % ch.ring.shape[0]
        if k % ch.n_per_sample == 0:
            if self.settings.noise:
                # one draw for the white noise and the bias step; the bias walks once per sample, so the
                # first sample has zero bias
                z = rng.standard_normal((2,) + ch.bias.shape)
                exact[..., ch.noisy] += ch.bias + ch.white_std * z[0]
                ch.bias += ch.bias_std * z[1]
            ch.ring[slot] = exact
        j = k - ch.latency
        if j >= 0 and j % ch.n_per_sample == 0:
            return ch.ring[j % ch.ring.shape[0]].copy(), j
        return None, None

    def _measure_block(self, ch, rng, exact, k0, n):
        """:meth:`_measure` of steps k0 .. k0 + n - 1 at once: ``exact`` (m, ...) the exact values at
        the block's sample steps, in order.  The same draws (one array of them is the same stream as
        m draws of one sample each), the same bias recursion (a cumulative sum starting from the bias
        is the same sequence of additions) and the same delay line, so the values equal those of
        :meth:`update` step by step bit for bit.  Returns (published values (p, ...), the steps they
        were taken (p,)), those published at k0 .. k0 + n - 1."""
        N, L, R = ch.n_per_sample, ch.latency, ch.ring.shape[0]
        takes = np.arange(-(-k0 // N) * N, k0 + n, N)
        meas = np.array(exact, dtype=float).reshape((takes.size,) + ch.ring.shape[1:])
        if self.settings.noise and takes.size:
            z = rng.standard_normal((takes.size, 2) + ch.bias.shape)
            bias = np.cumsum(np.concatenate([ch.bias[None], ch.bias_std * z[:, 1]]), axis=0)
            meas[..., ch.noisy] += bias[:-1] + ch.white_std * z[:, 0]
            ch.bias = bias[-1].copy()
        j0 = max(0, k0 - L)
        taken = np.arange(-(-j0 // N) * N, k0 + n - L, N)
        out = np.empty((taken.size,) + ch.ring.shape[1:])
        old = taken < k0  # taken in an earlier block: still in the delay line (R > latency)
        out[old] = ch.ring[taken[old] % R]
        if takes.size:
            out[~old] = meas[(taken[~old] - takes[0]) // N]
            last = takes > k0 + n - 1 - R  # what later steps can still publish: distinct slots
            ch.ring[takes[last] % R] = meas[last]
        return out, taken

    def update_block(self, k0, n, imu_exact, strain_exact):
        """The samples published at steps k0 .. k0 + n - 1 (those of :meth:`update` step by step, bit
        for bit, given the same exact values), from the exact values at the block's sample steps:
        ``imu_exact`` (m_imu, n_imu, 10) of the stations of :attr:`layout` and ``strain_exact``
        (m_strain, n_strain) at the steps :meth:`wants` names.

        Returns
        -------
        (imu (p, n_imu, 10), imu_taken (p,), strain (q, n_strain), strain_taken (q,))
            The published samples and the steps each was taken (published ``latency_steps`` later).
        """
        imu, ji = self._measure_block(self._imu, self._rng_imu, imu_exact, k0, n)
        strain, js = self._measure_block(self._strain, self._rng_strain, strain_exact, k0, n)
        return imu, ji, strain, js

    def take_steps(self, k0, n):
        """(imu, strain): positions in 0 .. n - 1 of the steps of k0 .. k0 + n - 1 that take a sample."""
        return tuple(np.arange((-k0) % ch.n_per_sample, n, ch.n_per_sample) for ch in (self._imu, self._strain))

    def wants(self, k):
        """(imu, strain): whether step k takes a sample of that kind (so its exact values are needed)."""
        return k % self._imu.n_per_sample == 0, k % self._strain.n_per_sample == 0

    def update(self, snapshot, k):
        """The :class:`SensorSample` published at step ``k`` (the snapshot of that step); advances the
        noise only at the steps that take a sample, so call it at every step in order."""
        take_imu, take_strain = self.wants(k)
        # (copies: the noise is added in place)
        imu_exact = snapshot.imu[self._imu_sel, :len(IMU_CHANNELS)] if take_imu else None
        strain_exact = np.array(snapshot.load_values(self.layout.strain_index), dtype=float) if take_strain else None
        dt = self.description.dt_s
        imu, ji = self._measure(self._imu, self._rng_imu, imu_exact, k)
        strain, js = self._measure(self._strain, self._rng_strain, strain_exact, k)
        return SensorSample(imu=imu, strain=strain, imu_t_s=None if ji is None else ji * dt,
                            strain_t_s=None if js is None else js * dt)


#: the ``.npz`` keys of :meth:`SensorHistory.npz_arrays` (``flexgust simulate --sensors --npz``)
SENSOR_NPZ_KEYS = {
    "imu_t_s": "(n_imu_samples,) [s] time at which each IMU sample was taken (published latency_steps later)",
    "imu": "(n_imu_samples, n_stations, 10) f_x f_y f_z [m/s^2], omega_x omega_y omega_z [rad/s] (station FLU), "
           "q_x q_y q_z q_w (station frame in the flight frame): the measurement",
    "imu_labels": "(n_stations,) 'imu/<station>'",
    "imu_channels": "(10,) names of the last axis of imu",
    "strain_t_s": "(n_strain_samples,) [s] time at which each strain sample was taken",
    "strain": "(n_strain_samples, n_strain) [N m] measured moments",
    "strain_labels": "(n_strain,) load labels, e.g. 'M2@16r'",
    "sensor_settings_json": "() the sensors block as JSON (SI units in the key names)",
}


def sensor_columns(layout: SensorLayout):
    """The result-file columns of a :class:`SensorLayout`, in file order: (name, SI unit, group) each.

    Group ``imu``: ``imu/t`` [s], the time the IMU sample published at the row's step was taken
    (t - latency), then ``imu/<station>/<channel>`` for every station and :data:`IMU_CHANNELS`;
    group ``strain``: ``strain/t`` [s], then ``strain/<load label>`` [N m] per bridge.  The names
    are the layout's labels (those of the topics and of :data:`SENSOR_NPZ_KEYS`).
    """
    cols = [(IMU_PREFIX + SAMPLE_TIME, "s", "imu")]
    cols += [(f"{label}/{ch}", unit, "imu") for label in layout.imu_labels
             for ch, unit in zip(IMU_CHANNELS, IMU_CHANNEL_UNITS)]
    cols.append((STRAIN_PREFIX + SAMPLE_TIME, "s", "strain"))
    cols += [(STRAIN_PREFIX + label, "N m", "strain") for label in layout.strain_labels]
    return tuple(cols)


def sensor_settings_json(settings: SensorSettings):
    """The sensors block as JSON (SI units in the key names): ``sensor_settings_json`` of the ``.npz``
    and the ``settings`` of a result file's ``flexgust.sensors``."""
    import dataclasses
    import json

    return json.dumps(dataclasses.asdict(settings), sort_keys=True)


def sensor_arrays(layout: SensorLayout, settings_json, imu_t_s, imu, strain_t_s, strain):
    """The :data:`SENSOR_NPZ_KEYS` arrays of a run's published samples (one definition for the
    ``.npz`` of :class:`SensorHistory` and the reader of result files)."""
    n_i, n_s = len(layout.imu_labels), len(layout.strain_labels)
    return {
        "imu_t_s": np.array(imu_t_s, dtype=float).reshape(-1),
        "imu": np.array(imu, dtype=float).reshape(-1, n_i, len(IMU_CHANNELS)),
        "imu_labels": np.array(layout.imu_labels),
        "imu_channels": np.array(IMU_CHANNELS),
        "strain_t_s": np.array(strain_t_s, dtype=float).reshape(-1),
        "strain": np.array(strain, dtype=float).reshape(-1, n_s),
        "strain_labels": np.array(layout.strain_labels),
        "sensor_settings_json": np.array(settings_json),
    }


#: snapshots a :class:`SensorHistory` evaluates at once (their exact values in one product), in blocks
#: of the run's steps k // HISTORY_BLOCK_STEPS; a divisor of the generic batch's chunk (GENERIC_CHUNK_STEPS)
HISTORY_BLOCK_STEPS = 512


class SensorHistory:
    """The samples a :class:`SensorModel` publishes over a run, kept for a file.

    Call with each snapshot of the run in order (``Simulator.run(..., on_snapshot=history)``).  It
    holds up to :data:`HISTORY_BLOCK_STEPS` snapshots and evaluates their exact values at once
    (:meth:`~.snapshot.Snapshot.evaluate_imu`, one product for the linear plant instead of one per
    step: most of the sensors' cost) before :meth:`SensorModel.update_block` measures them.  The
    samples equal those of :meth:`SensorModel.update` step by step (the node's path) up to the
    rounding of the exact values (a matrix product against matrix-vector products); the noise,
    bias, hold and latency are the same bit for bit.  The blocks are the steps k with the same
    k // :data:`HISTORY_BLOCK_STEPS`, cut short only where :meth:`take_columns` asks for the rows
    (a chunk's end) and at the end: two histories of one run whose chunks are multiples of the block
    (those of the generic batch are) give the same samples bit for bit (the rounding of a product
    can depend on how many rows it has).

    Parameters
    ----------
    model : SensorModel
    keep : bool
        Keep every sample for :meth:`npz_arrays` (memory grows with the run).
    rows : bool
        Keep one row per step of :func:`sensor_columns` for the steps since the last
        :meth:`take_columns` (a result file's writer takes them with each chunk: memory one chunk).
    """

    def __init__(self, model: SensorModel, *, keep=True, rows=False):
        self.model = model
        self.keep = bool(keep)
        self.rows = bool(rows)
        self.columns = sensor_columns(model.layout)
        lay = model.layout
        n_i = len(lay.imu_labels) * len(IMU_CHANNELS)
        #: where each group's values go in a row: sample time, then the values
        self._imu_cols = (0, slice(1, 1 + n_i))
        self._strain_cols = (1 + n_i, slice(2 + n_i, len(self.columns)))
        self._imu_sel = np.asarray(lay.imu_index, dtype=int)
        self._imu, self._imu_t, self._strain, self._strain_t = [], [], [], []
        self._pending = []
        self._buffer = np.empty((1024 if self.rows else 0, len(self.columns)))
        self._n_rows = 0
        self._k = 0  # snapshots measured (those pending not yet)

    @property
    def steps(self):
        """Snapshots seen so far."""
        return self._k + len(self._pending)

    @property
    def buffered_steps(self):
        """Steps held for the next :meth:`take_columns` (as rows, or snapshots not yet measured)."""
        return self._n_rows + len(self._pending)

    @property
    def buffer_capacity(self):
        """Rows the row buffer can hold before it grows (it doubles when a chunk needs more)."""
        return self._buffer.shape[0]

    def __call__(self, snapshot):
        self._pending.append(snapshot)
        if (self._k + len(self._pending)) % HISTORY_BLOCK_STEPS == 0:
            self._measure()

    def _measure(self):
        """Measure the pending snapshots: exact values at once, then the block's samples."""
        snaps, self._pending = self._pending, []
        if not snaps:
            return
        from .snapshot import Snapshot

        model, lay, k0, n = self.model, self.model.layout, self._k, len(snaps)
        at_imu, at_strain = model.take_steps(k0, n)
        imu_exact = Snapshot.evaluate_imu([snaps[i] for i in at_imu])
        imu_exact = imu_exact[:, self._imu_sel, :len(IMU_CHANNELS)] if at_imu.size else np.empty(0)
        strain_exact = (Snapshot.evaluate_many([snaps[i] for i in at_strain], load_index=lay.strain_index)["load_values"]
                        if at_strain.size else np.empty(0))
        imu, ji, strain, js = model.update_block(k0, n, imu_exact, strain_exact)
        self._k += n
        dt = model.description.dt_s
        if self.keep:
            self._imu.append(imu)
            self._imu_t.append(ji * dt)
            self._strain.append(strain)
            self._strain_t.append(js * dt)
        if self.rows:
            need = self._n_rows + n
            if need > self._buffer.shape[0]:
                grown = np.empty((max(need, 2 * self._buffer.shape[0]), self._buffer.shape[1]))
                grown[:self._n_rows] = self._buffer[:self._n_rows]
                self._buffer = grown
            block = self._buffer[self._n_rows:need]
            block.fill(np.nan)
            for value, taken, latency, (ti, sl) in ((imu, ji, lay.imu_latency_steps, self._imu_cols),
                                                    (strain, js, lay.strain_latency_steps, self._strain_cols)):
                at = taken + latency - k0  # the rows of the steps they are published at
                block[at, ti] = taken * dt
                block[at, sl] = value.reshape(len(at), -1)
            self._n_rows = need

    def take_columns(self):
        """(n_columns, n) the :func:`sensor_columns` of the n steps since the last call, one contiguous
        row per column (NaN where nothing is published), and forget them."""
        if not self.rows:
            raise InputError("this SensorHistory keeps no rows (make it with rows=True for a result file)")
        self._measure()
        block = self._buffer[:self._n_rows].T.copy()
        self._n_rows = 0
        return block

    def npz_arrays(self):
        if not self.keep:
            raise InputError("this SensorHistory keeps no samples (made with keep=False)")
        self._measure()
        lay = self.model.layout

        def cat(parts, shape):
            return np.concatenate(parts) if parts else np.empty(shape)

        n_i, n_s = len(lay.imu_labels), len(lay.strain_labels)
        return sensor_arrays(lay, sensor_settings_json(self.model.settings), cat(self._imu_t, 0),
                             cat(self._imu, (0, n_i, len(IMU_CHANNELS))), cat(self._strain_t, 0),
                             cat(self._strain, (0, n_s)))
