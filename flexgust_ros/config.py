"""Aircraft configuration: typed, frozen dataclasses loaded from YAML, SI inside.

An aircraft file states its unit system (``units: us_customary`` or ``units: si``) and every key
names its unit (``airspeed_ft_per_s``, ``torsional_rigidity_lbf_ft2``); the loader converts each
value to SI exactly once, here, so nothing downstream ever sees a foot or a pound.  Unknown keys,
missing keys, wrong types and values that make the model meaningless (negative stiffness, zero
chord, fewer than 2 elements, a pod off the beam) raise :class:`~flexgust_ros.errors.ConfigError`
naming the key, the value and what was expected.

The dataclass fields carry the SI unit in their names (``_m``, ``_kg``, ``_n_m2``, ...).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .errors import ConfigError
from .units import FT_M, LBF_N, LBM_KG, SLUG_KG  # also importable from here, as before

#: unit suffix -> (dimension, factor to SI, unit system).  The SI suffix of each dimension is the
#: one whose factor is 1 and system is "si"; dimensionless per-radian slopes belong to both.
UNITS: dict[str, tuple[str, float, str]] = {
    "m": ("length", 1.0, "si"),
    "ft": ("length", FT_M, "us_customary"),
    "m_per_s": ("speed", 1.0, "si"),
    "ft_per_s": ("speed", FT_M, "us_customary"),
    "m_per_s2": ("acceleration", 1.0, "si"),
    "ft_per_s2": ("acceleration", FT_M, "us_customary"),
    "kg_per_m3": ("density", 1.0, "si"),
    "slug_per_ft3": ("density", SLUG_KG / FT_M**3, "us_customary"),
    "n_m2": ("rigidity", 1.0, "si"),
    "lbf_ft2": ("rigidity", LBF_N * FT_M**2, "us_customary"),
    "n": ("force", 1.0, "si"),
    "lbf": ("force", LBF_N, "us_customary"),
    "kg": ("mass", 1.0, "si"),
    "lbm": ("mass", LBM_KG, "us_customary"),
    "kg_per_m": ("mass_per_length", 1.0, "si"),
    "lbm_per_ft": ("mass_per_length", LBM_KG / FT_M, "us_customary"),
    "kg_m2_per_m": ("inertia_per_length", 1.0, "si"),
    "lbm_ft2_per_ft": ("inertia_per_length", LBM_KG * FT_M, "us_customary"),
    "rad": ("angle", 1.0, "si"),
    "deg": ("angle", math.pi / 180.0, "us_customary"),
    "rad_per_s": ("angular_rate", 1.0, "si"),
    "deg_per_s": ("angular_rate", math.pi / 180.0, "us_customary"),
    "per_rad": ("slope", 1.0, "any"),
}
UNIT_SYSTEMS = ("si", "us_customary")


def _unit(si_suffix):
    """Field metadata: the field is a physical quantity stored in SI under ``si_suffix``."""
    return {"unit": si_suffix}


# --------------------------------------------------------------------------------------------
# The aircraft
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class FlightCondition:
    """Steady level flight condition (the paper: 40 ft/s at sea level)."""

    airspeed_m_per_s: float = field(metadata=_unit("m_per_s"))
    air_density_kg_per_m3: float = field(metadata=_unit("kg_per_m3"))
    gravity_m_per_s2: float = field(metadata=_unit("m_per_s2"))

    def __post_init__(self):
        _positive(self, "airspeed_m_per_s", "air_density_kg_per_m3", "gravity_m_per_s2")


@dataclass(frozen=True, slots=True)
class Panel:
    """A straight stretch of the half wing: beam length and dihedral (positive = tip up)."""

    length_m: float = field(metadata=_unit("m"))
    dihedral_rad: float = field(metadata=_unit("rad"))

    def __post_init__(self):
        _positive(self, "length_m")
        if not abs(self.dihedral_rad) < math.pi / 2:
            raise ConfigError(f"dihedral {math.degrees(self.dihedral_rad):g} deg: expected |dihedral| < 90 deg")


@dataclass(frozen=True, slots=True)
class Section:
    """Cross-sectional properties (paper Table 1), constitutive laws of eqs. (5)-(6).

    Table 1 gives no extension or shear rigidity; the aircraft file sets them very stiff (as
    AeroBeams does; docs/physics.md#rigid-extension-shear), which keeps the equations of index 1: with exactly rigid extension and shear
    (R = 0) the rows of eq. (11) become velocity constraints whose multipliers F make the
    descriptor system index 2 and its mass matrix defective at infinity.
    """

    torsional_rigidity_n_m2: float = field(metadata=_unit("n_m2"))
    bending_rigidity_flatwise_n_m2: float = field(metadata=_unit("n_m2"))
    bending_rigidity_chordwise_n_m2: float = field(metadata=_unit("n_m2"))
    mass_per_length_kg_per_m: float = field(metadata=_unit("kg_per_m"))
    center_of_gravity_chord_fraction: float
    inertia_torsion_kg_m2_per_m: float = field(metadata=_unit("kg_m2_per_m"))
    inertia_flatwise_kg_m2_per_m: float = field(metadata=_unit("kg_m2_per_m"))
    inertia_chordwise_kg_m2_per_m: float = field(metadata=_unit("kg_m2_per_m"))
    axial_rigidity_n: float = field(metadata=_unit("n"))
    shear_rigidity_n: float = field(metadata=_unit("n"))

    def __post_init__(self):
        _positive(self, "axial_rigidity_n", "shear_rigidity_n", "torsional_rigidity_n_m2", "bending_rigidity_flatwise_n_m2",
                  "bending_rigidity_chordwise_n_m2", "mass_per_length_kg_per_m",
                  "inertia_torsion_kg_m2_per_m", "inertia_flatwise_kg_m2_per_m",
                  "inertia_chordwise_kg_m2_per_m")
        _fraction(self, "center_of_gravity_chord_fraction")


@dataclass(frozen=True, slots=True)
class Structure:
    """The beam: half-wing panels mirrored about midspan, equal elements along the beam."""

    half_wing_panels: tuple[Panel, ...]
    n_elements: int
    section: Section

    def __post_init__(self):
        if not self.half_wing_panels:
            raise ConfigError("structure.half_wing_panels: expected at least one panel")
        if self.n_elements < 2:
            raise ConfigError(f"structure.n_elements = {self.n_elements}: expected at least 2 elements")
        if self.n_elements % 2:
            raise ConfigError(f"structure.n_elements = {self.n_elements}: expected an even number "
                              "(midspan must be a node)")
        dl = self.element_length_m
        station = 0.0
        for i, p in enumerate(self.half_wing_panels[:-1]):
            station += p.length_m
            _on_node(f"structure.half_wing_panels[{i}] end", station, dl)

    @property
    def beam_length_m(self):
        """[m] tip-to-tip length along the undeformed beam."""
        return 2.0 * sum(p.length_m for p in self.half_wing_panels)

    @property
    def element_length_m(self):
        """[m] length of each of the equal elements."""
        return self.beam_length_m / self.n_elements

    @property
    def projected_span_m(self):
        """[m] undeformed tip-to-tip span projected on the horizontal."""
        return 2.0 * sum(p.length_m * math.cos(p.dihedral_rad) for p in self.half_wing_panels)


@dataclass(frozen=True, slots=True)
class Aero:
    """Section aerodynamics (paper Table 1, eqs. 22-37), coefficients at the quarter chord."""

    chord_m: float = field(metadata=_unit("m"))
    reference_axis_chord_fraction: float
    aerodynamic_center_chord_fraction: float
    lift_slope_per_rad: float = field(metadata=_unit("per_rad"))
    lift_per_flap_per_rad: float = field(metadata=_unit("per_rad"))
    drag_coefficient: float
    moment_coefficient: float
    moment_per_flap_per_rad: float = field(metadata=_unit("per_rad"))
    lift_coefficient_zero: float
    moment_per_alpha_per_rad: float = field(metadata=_unit("per_rad"))
    n_inflow_states: int

    def __post_init__(self):
        _positive(self, "chord_m", "lift_slope_per_rad")
        _fraction(self, "reference_axis_chord_fraction")
        _fraction(self, "aerodynamic_center_chord_fraction")
        if self.drag_coefficient < 0:
            raise ConfigError(f"aero.drag_coefficient = {self.drag_coefficient}: expected >= 0")
        if not 2 <= self.n_inflow_states <= 10:
            raise ConfigError(f"aero.n_inflow_states = {self.n_inflow_states}: expected 2..10 "
                              "(the Peters matrix is ill-conditioned beyond 10)")

    @property
    def semichord_m(self):
        """[m] b, half the chord."""
        return 0.5 * self.chord_m


@dataclass(frozen=True, slots=True)
class Pod:
    """A pod: point mass hanging below the beam, with its own (vertical-surface) aerodynamics."""

    name: str
    beam_station_m: float = field(metadata=_unit("m"))
    mass_kg: float = field(metadata=_unit("kg"))
    hang_below_m: float = field(metadata=_unit("m"))
    chord_m: float = field(metadata=_unit("m"))
    height_m: float = field(metadata=_unit("m"))
    lift_slope_per_rad: float = field(metadata=_unit("per_rad"))
    drag_coefficient: float

    def __post_init__(self):
        if self.mass_kg < 0:
            raise ConfigError(f"pod {self.name!r}: mass {self.mass_kg:g} kg: expected >= 0")
        _positive(self, "chord_m", "height_m")
        if self.lift_slope_per_rad < 0 or self.drag_coefficient < 0:
            raise ConfigError(f"pod {self.name!r}: negative aerodynamic coefficient")


@dataclass(frozen=True, slots=True)
class Motor:
    """A propulsive unit: follower thrust along the local chordwise axis at a node."""

    name: str
    beam_station_m: float = field(metadata=_unit("m"))


@dataclass(frozen=True, slots=True)
class ControlSurface:
    """A trailing-edge flap group covering whole elements between two beam stations."""

    name: str
    from_station_m: float = field(metadata=_unit("m"))
    to_station_m: float = field(metadata=_unit("m"))

    def __post_init__(self):
        if not self.to_station_m > self.from_station_m:
            raise ConfigError(f"control surface {self.name!r}: to_station {self.to_station_m:g} m must exceed "
                              f"from_station {self.from_station_m:g} m")


@dataclass(frozen=True, slots=True)
class ControlLimits:
    """Actuator limits applied by the simulator to every surface."""

    deflection_limit_rad: float = field(metadata=_unit("rad"))
    rate_limit_rad_per_s: float = field(metadata=_unit("rad_per_s"))

    def __post_init__(self):
        _positive(self, "deflection_limit_rad", "rate_limit_rad_per_s")


@dataclass(frozen=True, slots=True)
class Aircraft:
    """The whole aircraft and its flight condition, SI throughout."""

    name: str
    flight: FlightCondition
    structure: Structure
    aero: Aero
    pods: tuple[Pod, ...]
    center_pod_empty_mass_kg: float = field(metadata=_unit("kg"))
    motors: tuple[Motor, ...]
    control_surfaces: tuple[ControlSurface, ...]
    control_limits: ControlLimits

    def __post_init__(self):
        half = 0.5 * self.structure.beam_length_m
        dl = self.structure.element_length_m
        for kind, items in (("pod", self.pods), ("motor", self.motors)):
            names = [it.name for it in items]
            if len(set(names)) != len(names):
                raise ConfigError(f"{kind} names must be unique, got {names}")
            for it in items:
                if abs(it.beam_station_m) > half + 1e-9:
                    raise ConfigError(f"{kind} {it.name!r} at beam station {it.beam_station_m:g} m is off the beam "
                                      f"(expected |station| <= {half:g} m)")
                _on_node(f"{kind} {it.name!r}", it.beam_station_m + half, dl)
        if not self.control_surfaces:
            raise ConfigError("control_surfaces: expected at least one surface")
        names = [s.name for s in self.control_surfaces]
        if len(set(names)) != len(names):
            raise ConfigError(f"control surface names must be unique, got {names}")
        covered = []
        for s in self.control_surfaces:
            for end in (s.from_station_m, s.to_station_m):
                if abs(end) > half + 1e-9:
                    raise ConfigError(f"control surface {s.name!r} end {end:g} m is off the beam "
                                      f"(expected |station| <= {half:g} m)")
                _on_node(f"control surface {s.name!r}", end + half, dl)
            covered.append((s.from_station_m, s.to_station_m))
        covered.sort()
        for (a0, a1), (b0, b1) in zip(covered, covered[1:]):
            if b0 < a1 - 1e-9:
                raise ConfigError(f"control surfaces overlap between {b0:g} m and {a1:g} m")
        if self.center_pod_index is None:
            raise ConfigError("pods: expected a pod named 'center_pod' (the payload bay)")
        if not self.motors:
            raise ConfigError("motors: expected at least one motor (trim solves for thrust)")

    @property
    def center_pod_index(self):
        """Index of the payload pod in :attr:`pods`, or None."""
        for i, p in enumerate(self.pods):
            if p.name == "center_pod":
                return i
        return None

    @property
    def center_pod_mass_kg(self):
        """[kg] mass of the centre (payload) pod."""
        return self.pods[self.center_pod_index].mass_kg

    def with_center_pod_mass(self, mass_kg):
        """A copy with the centre pod (pod plus payload) of ``mass_kg``."""
        if not (math.isfinite(mass_kg) and mass_kg >= 0):
            raise ConfigError(f"centre pod mass {mass_kg!r} kg: expected a finite value >= 0")
        pods = list(self.pods)
        i = self.center_pod_index
        pods[i] = dataclasses.replace(pods[i], mass_kg=float(mass_kg))
        return dataclasses.replace(self, pods=tuple(pods))

    def with_airspeed(self, airspeed_m_per_s):
        """A copy flying at ``airspeed_m_per_s``."""
        if not (math.isfinite(airspeed_m_per_s) and airspeed_m_per_s > 0):
            raise ConfigError(f"airspeed {airspeed_m_per_s!r} m/s: expected a finite value > 0")
        return dataclasses.replace(self, flight=dataclasses.replace(self.flight, airspeed_m_per_s=float(airspeed_m_per_s)))

    def with_air_density(self, density_kg_per_m3):
        """A copy flying in air of ``density_kg_per_m3`` (e.g. the standard atmosphere at an altitude)."""
        if not (math.isfinite(density_kg_per_m3) and density_kg_per_m3 > 0):
            raise ConfigError(f"air density {density_kg_per_m3!r} kg/m^3: expected a finite value > 0")
        return dataclasses.replace(self, flight=dataclasses.replace(self.flight,
                                                                    air_density_kg_per_m3=float(density_kg_per_m3)))

    def with_stiffness_factor(self, factor):
        """A copy with every rigidity multiplied by ``factor`` (the paper's "rigid" wing: 50)."""
        s = self.structure.section
        section = dataclasses.replace(
            s,
            torsional_rigidity_n_m2=s.torsional_rigidity_n_m2 * factor,
            bending_rigidity_flatwise_n_m2=s.bending_rigidity_flatwise_n_m2 * factor,
            bending_rigidity_chordwise_n_m2=s.bending_rigidity_chordwise_n_m2 * factor,
        )
        return dataclasses.replace(self, structure=dataclasses.replace(self.structure, section=section))

    def with_inflow_states(self, n):
        """A copy with ``n`` Peters inflow states per element."""
        return dataclasses.replace(self, aero=dataclasses.replace(self.aero, n_inflow_states=int(n)))

    def with_elements(self, n):
        """A copy discretised with ``n`` equal elements (concentrated items must stay on nodes)."""
        return dataclasses.replace(self, structure=dataclasses.replace(self.structure, n_elements=int(n)))

    @property
    def total_mass_kg(self):
        """[kg] wing plus pods."""
        return (self.structure.section.mass_per_length_kg_per_m * self.structure.beam_length_m
                + sum(p.mass_kg for p in self.pods))


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------

DEFAULT_AIRCRAFT = "patil_taylor_2006.yaml"


def config_dir():
    """The directory holding the shipped aircraft files.

    From a source checkout (or an editable install) that is ``config/`` at the repository root; from
    an installed ROS package it is ``share/flexgust_ros/config`` under the install prefix.
    """
    here = Path(__file__).resolve().parent
    candidates = [here.parent / "config"]
    import sys

    candidates.append(Path(sys.prefix) / "share" / "flexgust_ros" / "config")
    for c in candidates:
        if (c / DEFAULT_AIRCRAFT).is_file():
            return c
    raise ConfigError(f"cannot find the shipped aircraft files (looked in {', '.join(map(str, candidates))})")


def default_aircraft_path():
    """Path of the paper's aircraft file."""
    return config_dir() / DEFAULT_AIRCRAFT


def load_aircraft(path=None):
    """Load an aircraft YAML file and convert it to SI.

    Parameters
    ----------
    path : str or Path, optional
        The file; the paper's aircraft (``config/patil_taylor_2006.yaml``) when omitted.

    Returns
    -------
    Aircraft

    Raises
    ------
    ConfigError
        Unreadable file, bad YAML, unknown/missing key, wrong type or unit, invalid value.
    """
    path = Path(path) if path is not None else default_aircraft_path()
    return aircraft_from_dict(read_yaml(path, "aircraft"), source=str(path))


def read_yaml(path, what):
    """The parsed YAML of the ``what`` file at ``path`` (ConfigError if unreadable or not YAML)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read {what} file {str(path)!r}: {exc.strerror}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None


def aircraft_from_dict(data, source="<dict>"):
    """Build an :class:`Aircraft` from a parsed YAML mapping (see :func:`load_aircraft`)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
    data = dict(data)
    return build_from_mapping(Aircraft, data, data.pop("units", None), source)


def _build(cls, data, path, system):
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'top level'}: expected a mapping, got {type(data).__name__} {data!r}")
    hints = typing.get_type_hints(cls)
    remaining = dict(data)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        key_path = f"{path}{f.name}"
        # a field with a default may be left out (the aircraft's fields have none: all are required)
        optional = f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        si = f.metadata.get("unit")
        if si is not None:
            base = f.name[: -len(si) - 1]
            key, factor = _find_unit_key(remaining, base, si, system, path)
            if key is None:
                if optional:
                    continue
                raise ConfigError(f"missing key '{path}{base}_<unit>' (e.g. '{path}{base}_{_example_unit(si, system)}')")
            value = remaining.pop(key)
            kwargs[f.name] = _quantity(hints[f.name], value, path + key, factor)
            continue
        if f.name not in remaining:
            if optional:
                continue
            raise ConfigError(f"missing key '{key_path}'")
        value = remaining.pop(f.name)
        kwargs[f.name] = _convert(hints[f.name], value, key_path, system)
    if remaining:
        unknown = ", ".join(f"'{path}{k}'" for k in remaining)
        allowed = ", ".join(_allowed_keys(cls, system))
        raise ConfigError(f"unknown key {unknown}; allowed here: {allowed}")
    return cls(**kwargs)


def build_from_mapping(cls, data, system, source="<dict>"):
    """A frozen dataclass ``cls`` from a parsed YAML mapping, the way the aircraft is built: every key
    known (unknown keys raise), unit-suffixed keys converted to SI from ``system``, fields with a
    default optional; nested dataclasses, tuples, enums (by value), bools and ``X | None`` fields."""
    if system not in UNIT_SYSTEMS:
        raise ConfigError(f"{source}: key 'units' = {system!r}: expected one of {', '.join(UNIT_SYSTEMS)}")
    try:
        return _build(cls, data, "", system)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _optional_item(hint):
    """X for a hint ``X | None`` (or ``Optional[X]``), else None."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0]
    return None


def _quantity(hint, value, key_path, factor):
    """A unit-suffixed value in SI: a number, a list of numbers (tuple fields) or null (``X | None``)."""
    item = _optional_item(hint)
    if item is not None:
        return None if value is None else _quantity(item, value, key_path, factor)
    if typing.get_origin(hint) is tuple:
        if not isinstance(value, list):
            raise ConfigError(f"key '{key_path}' = {value!r}: expected a list of numbers")
        return tuple(_number(v, f"{key_path}[{i}]", float) * factor for i, v in enumerate(value))
    return _number(value, key_path, float) * factor


def _convert(hint, value, key_path, system):
    origin = typing.get_origin(hint)
    item = _optional_item(hint)
    if item is not None:
        return None if value is None else _convert(item, value, key_path, system)
    if dataclasses.is_dataclass(hint):
        return _build(hint, value, key_path + ".", system)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        choices = [m.value for m in hint]
        if value not in choices:
            raise ConfigError(f"key '{key_path}' = {value!r}: expected one of {', '.join(map(str, choices))}")
        return hint(value)
    if origin is tuple:
        (item,) = {a for a in typing.get_args(hint) if a is not Ellipsis}
        if not isinstance(value, list):
            raise ConfigError(f"key '{key_path}' = {value!r}: expected a list")
        return tuple(_convert(item, v, f"{key_path}[{i}]", system) for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"key '{key_path}' = {value!r}: expected true or false")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"key '{key_path}' = {value!r}: expected a string")
        return value
    if hint is int:
        return _number(value, key_path, int)
    if hint is float:
        return _number(value, key_path, float)
    raise TypeError(f"unsupported config type {hint!r}")  # a programming error, not user input


def _number(value, key_path, kind):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        hint = ""
        if isinstance(value, str):
            try:
                float(value)
                hint = " (YAML reads exponents without a sign as text: write e.g. 2.5e+6)"
            except ValueError:
                pass
        raise ConfigError(f"key '{key_path}' = {value!r}: expected a number{hint}")
    if kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"key '{key_path}' = {value!r}: expected an integer")
        return int(value)
    if not math.isfinite(value):
        raise ConfigError(f"key '{key_path}' = {value!r}: expected a finite number")
    return float(value)


def _find_unit_key(mapping, base, si, system, path):
    dimension = UNITS[si][0]
    found = []
    for key in mapping:
        if key.startswith(base + "_"):
            suffix = key[len(base) + 1:]
            if suffix in UNITS and UNITS[suffix][0] == dimension:
                found.append(key)
    if not found:
        return None, None
    if len(found) > 1:
        raise ConfigError(f"keys {', '.join(path + k for k in found)} give the same quantity twice")
    key = found[0]
    _, factor, unit_system = UNITS[key[len(base) + 1:]]
    if unit_system not in ("any", system):
        raise ConfigError(f"key '{path}{key}' is in {unit_system} units but the file declares units: {system}")
    return key, factor


def _example_unit(si, system):
    dimension = UNITS[si][0]
    for suffix, (dim, _, sys_) in UNITS.items():
        if dim == dimension and sys_ in (system, "any"):
            return suffix
    return si


def _allowed_keys(cls, system):
    keys = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        si = f.metadata.get("unit")
        keys.append(f"{f.name[: -len(si) - 1]}_{_example_unit(si, system)}" if si else f.name)
    return keys


def _positive(obj, *names):
    for n in names:
        v = getattr(obj, n)
        if not v > 0:
            raise ConfigError(f"{type(obj).__name__.lower()}.{n} = {v!r}: expected a value > 0")


def _fraction(obj, name):
    v = getattr(obj, name)
    if not 0.0 <= v <= 1.0:
        raise ConfigError(f"{type(obj).__name__.lower()}.{name} = {v!r}: expected a chord fraction in [0, 1]")


def _on_node(what, station_from_left_m, dl):
    k = station_from_left_m / dl
    if abs(k - round(k)) > 1e-6:
        raise ConfigError(f"{what} at {station_from_left_m:g} m from the left tip is not on a node "
                          f"(nodes every {dl:g} m): change n_elements or the station")
