"""The parameters of ``flexgust_sim``: their specs, descriptors and checks, and the settings a
simulator is built from.

Each parameter is a :class:`ParamSpec` with a default, a description that starts with its unit,
a range or a set of choices, and a *kind*:

``restart``
    read-only: set it when the node starts;
``retrim``
    stored at once and applied by the ``retrim`` service (``pending_retrim`` in ``/diagnostics``);
``live``
    acts at once.

docs/ros-interface.md#parameters lists them (a test checks that its table matches :func:`param_specs`).
Imports no ROS package except in :func:`descriptor`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from ..errors import FlexgustError
from ..simulation import STOCHASTIC_MODELS, PlantKind, TurbulenceModel

PLANTS = tuple(p.value for p in PlantKind)
TIME_MODES = ('realtime', 'fast', 'lockstep')
RERUN_MODES = ('file', 'off', 'spawn', 'connect')
GUST_MODELS = tuple(m.value for m in TurbulenceModel)
STOCHASTIC_GUST_MODELS = tuple(m.value for m in STOCHASTIC_MODELS)
KINDS = ('restart', 'retrim', 'live')


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One parameter of the node.

    Attributes
    ----------
    name : str
        Dotted name (``gust.sigma_mps``; nested keys in the YAML file).
    default : bool, int, float, str or list of str
        Also fixes the parameter's type.
    description : str
        ``[unit] meaning`` (shown by ``ros2 param describe``).
    kind : str
        One of :data:`KINDS`.
    range : (lo, hi) or None
        Inclusive bounds of a number (the descriptor's integer or floating-point range).
    choices : tuple of str or None
        The allowed strings.
    """

    name: str
    default: object
    description: str
    kind: str
    range: tuple | None = None
    choices: tuple | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f'{self.name}: kind {self.kind!r}')
        if self.range is not None and (isinstance(self.default, bool) or not isinstance(self.default, (int, float))):
            raise TypeError(f'{self.name}: a range needs a numeric default, not {self.default!r}')


#: declared first: the other defaults come from the aircraft file it names
AIRCRAFT_CONFIG = ParamSpec(
    'aircraft_config', '', "path of the aircraft YAML; '' = the shipped paper aircraft (config/patil_taylor_2006.yaml); "
    'relative paths are tried from the working directory, then from config/', 'restart')


def param_specs(center_pod_kg, airspeed_mps):
    """Every parameter after :data:`AIRCRAFT_CONFIG`; ``center_pod_kg`` [kg] and ``airspeed_mps``
    [m/s] are the defaults of the aircraft file."""
    return [
        ParamSpec('center_pod_kg', float(center_pod_kg),
                  '[kg] centre pod mass (pod plus payload); default from the aircraft file; applied by the retrim '
                  'service', 'retrim', (0.0, 1000.0)),
        ParamSpec('airspeed_mps', float(airspeed_mps),
                  '[m/s] trim airspeed; default from the aircraft file; applied by the retrim service',
                  'retrim', (1.0, 100.0)),
        ParamSpec('plant', 'linear', 'the model marched in time: linear (the linearized aircraft about the trim, '
                  'stepped exactly) or nonlinear (the full nonlinear model, marched implicitly; stepping stops '
                  'with a /diagnostics ERROR when a step fails)', 'restart', choices=PLANTS),
        ParamSpec('dt_s', 0.01, '[s] integration step = sim-time publish period of the state topics',
                  'restart', (1e-4, 0.1)),
        ParamSpec('time_mode', 'realtime', 'realtime (wall timer at dt_s / real_time_factor), fast (as fast as '
                  'possible) or lockstep (wait for the command stamped t_k before each step)',
                  'restart', choices=TIME_MODES),
        ParamSpec('real_time_factor', 1.0, '[-] sim seconds per wall second in realtime mode',
                  'live', (0.01, 100.0)),
        ParamSpec('lockstep_timeout_s', 1.0, '[s] wall time the lockstep mode waits for the command stamped t_k; '
                  'on timeout it steps with the last command held (counted in /diagnostics)', 'live', (0.001, 60.0)),
        ParamSpec('start_paused', False, 'start with stepping paused (resume with the pause service)', 'restart'),
        ParamSpec('gust.model', 'non_uniform', 'gust model: ' + ', '.join(GUST_MODELS) + '; applied by retrim',
                  'retrim', choices=GUST_MODELS),
        ParamSpec('gust.sigma_mps', 0.3048, '[m/s] RMS gust velocity (stochastic models) or 1-cos amplitude; '
                  'applied by retrim', 'retrim', (1e-6, 30.0)),
        ParamSpec('gust.length_scale_m', 762.0, '[m] Von Karman length scale; applied by retrim', 'retrim',
                  (1.0, 1e5)),
        ParamSpec('gust.seed', 1, '[-] seed of the turbulence generator; applied by retrim', 'retrim',
                  (0, 2 ** 31 - 1)),
        ParamSpec('gust.gradient_m', 30.0, '[m] 1-cos gust: gradient distance H (half the gust length); applied '
                  'by retrim', 'retrim', (0.1, 1e4)),
        ParamSpec('gust.start_s', 1.0, '[s] 1-cos gust: sim time at which the gust front reaches the reference '
                  'node; applied by retrim', 'retrim', (-1e4, 1e6)),
        ParamSpec('gust.preview_time_s', 0.0, '[s] gust/preview: the gust each strip meets this much later (a '
                  'multiple of dt_s); 0 = off, gust/preview not published; applied by retrim', 'retrim', (0.0, 100.0)),
        ParamSpec('gust.preview_noise_mps', 0.0, '[m/s] standard deviation of white noise added to gust/preview '
                  '(needs gust.preview_time_s > 0); 0 = the exact future gust; applied by retrim', 'retrim',
                  (0.0, 10.0)),
        ParamSpec('surfaces', [''], 'order of the values of control_surfaces/commands (Float64MultiArray); '
                  '[] or [""] = every surface in aircraft-file order; a subset is allowed', 'restart'),
        ParamSpec('command_timeout_s', 0.5, '[s] sim time after which a surface or thrust command that was not '
                  'refreshed falls back to its trim value; 0 = never', 'live', (0.0, 1e6)),
        ParamSpec('thrust_max_n', 200.0, '[N] per-motor thrust commands are clamped to [0, thrust_max_n]', 'live',
                  (0.0, 1e4)),
        ParamSpec('markers_rate_hz', 10.0, '[Hz] wall-clock rate of wing/markers; 0 = off', 'live', (0.0, 100.0)),
        ParamSpec('diagnostics_rate_hz', 1.0, '[Hz] wall-clock rate of /diagnostics; 0 = off', 'live',
                  (0.0, 100.0)),
        ParamSpec('rerun.mode', 'file', 'rerun recording: file (rerun.path), off, spawn (a viewer) or connect '
                  '(rerun.url)', 'restart', choices=RERUN_MODES),
        ParamSpec('rerun.path', 'flexgust_sim.rrd', 'path of the .rrd file when rerun.mode is file', 'restart'),
        ParamSpec('rerun.url', '', 'gRPC url of a viewer when rerun.mode is connect; "" = the rerun default',
                  'restart'),
        ParamSpec('bag.path', '', "rosbag2 recording (MCAP): the bag directory to create (its parent must exist, "
                  "the directory must not); '' = off", 'restart'),
        ParamSpec('bag.topics', [''], 'the topics recorded in the bag, by name (odom, /clock, ...); [] or [""] = '
                  'every published and subscribed topic', 'restart'),
        ParamSpec('max_steps', 0, '[-] stop the node after this many steps; 0 = forever', 'live', (0, 2 ** 53)),
        ParamSpec('duration_s', 0.0, '[s] stop the node at this sim time; 0 = forever', 'live', (0.0, 1e9)),
    ]


def descriptor(spec: ParamSpec):
    """The rcl_interfaces ``ParameterDescriptor`` of a spec (description, read-only flag, range)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    d = ParameterDescriptor(description=spec.description, read_only=spec.kind == 'restart')
    if spec.name == 'rerun.mode':
        d.dynamic_typing = True  # YAML reads a bare `off` as the boolean false; accepted as 'off'
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if spec.range is not None:
        lo, hi = spec.range
        if isinstance(spec.default, int):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    if isinstance(spec.default, list):
        d.type = ParameterType.PARAMETER_STRING_ARRAY
    return d


def check_value(name, value, spec: ParamSpec | None, surface_names=None):
    """Why ``name = value`` is refused (the checks a descriptor cannot express), or None.

    ``surface_names`` are the aircraft's surfaces (None while the aircraft is not loaded yet).
    """
    if name == 'rerun.mode' and value is False:
        return None  # YAML's bare `off`
    if spec is not None and spec.choices and value not in spec.choices:
        return f'{name} = {value!r}: expected one of {", ".join(spec.choices)}'
    if name == 'rerun.path' and isinstance(value, str) and not value.strip():
        return 'rerun.path is empty'
    if isinstance(value, float) and not math.isfinite(value):
        return f'{name} = {value!r}: expected a finite value'
    if name == 'bag.topics' and value is not None:
        from .bag import bag_endpoints

        try:
            bag_endpoints(value)
        except FlexgustError as exc:
            return str(exc)
    if name == 'surfaces' and surface_names is not None and value is not None:
        given = [n for n in value if n]
        bad = [n for n in given if n not in surface_names]
        if bad:
            return f'surfaces: unknown {bad}; the aircraft has {list(surface_names)}'
        if len(set(given)) != len(given):
            return f'surfaces: repeated names in {given}'
    return None


def resolve_aircraft_path(text):
    """The aircraft file of the ``aircraft_config`` parameter ('' = the shipped paper aircraft)."""
    from ..config import config_dir, default_aircraft_path

    if not text:
        return default_aircraft_path()
    p = Path(text).expanduser()
    if p.is_absolute() or p.is_file():
        return p
    try:
        q = config_dir() / p
    except FlexgustError:
        return p
    return q if q.is_file() else p


def load_base_aircraft(text):
    """The aircraft of the ``aircraft_config`` parameter and its resolved path (str).  Raises
    FlexgustError (ConfigError) when the file is missing or wrong."""
    from ..config import load_aircraft

    path = resolve_aircraft_path(text)
    return load_aircraft(path), str(path)


@dataclasses.dataclass(frozen=True)
class SimSettings:
    """What a simulator is built from (the 'restart' and 'retrim' parameters)."""

    aircraft_path: str
    plant: str
    center_pod_kg: float
    airspeed_mps: float
    dt_s: float
    gust_model: str
    sigma_mps: float
    length_scale_m: float
    seed: int
    gradient_m: float = 30.0
    start_s: float = 1.0
    preview_time_s: float = 0.0
    preview_noise_mps: float = 0.0

    @classmethod
    def from_parameters(cls, aircraft_path, value):
        """From the node's parameters; ``value(name)`` is a parameter's current value."""
        return cls(aircraft_path=str(aircraft_path), plant=value('plant'), center_pod_kg=value('center_pod_kg'),
                   airspeed_mps=value('airspeed_mps'), dt_s=value('dt_s'), gust_model=value('gust.model'),
                   sigma_mps=value('gust.sigma_mps'), length_scale_m=value('gust.length_scale_m'),
                   seed=int(value('gust.seed')), gradient_m=value('gust.gradient_m'), start_s=value('gust.start_s'),
                   preview_time_s=value('gust.preview_time_s'), preview_noise_mps=value('gust.preview_noise_mps'))

    @property
    def aircraft_key(self):
        """Equal keys: the same trim, linear model and modes (a retrim may reuse them)."""
        return (self.aircraft_path, self.center_pod_kg, self.airspeed_mps)

    @property
    def stochastic(self):
        """True when the gust model has a frequency-domain RMS to compare with."""
        return self.gust_model in STOCHASTIC_GUST_MODELS

    def gust_json(self):
        out = {'model': self.gust_model, 'sigma_mps': self.sigma_mps, 'length_scale_m': self.length_scale_m,
               'seed': self.seed}
        if self.gust_model == 'one_minus_cosine':
            out.update(gradient_m=self.gradient_m, start_s=self.start_s)
        if self.preview_time_s > 0:
            out.update(preview_time_s=self.preview_time_s, preview_noise_mps=self.preview_noise_mps)
        return out
