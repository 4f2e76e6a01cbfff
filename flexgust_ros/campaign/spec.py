"""The campaign file: typed, frozen dataclasses read from YAML like the aircraft file, and its cases.

A campaign file names the aircraft, its *variants* (the Cartesian product of centre-pod masses,
airspeeds, altitudes and plants), the *analyses* with their parameters, and the *outputs*. It
declares its unit system (``units: us_customary`` or ``units: si``) and every physical key names
its unit (``center_pod_mass_lbm``, ``airspeed_ft_per_s``, ``u_sigma_ft_per_s``); the loader is the
aircraft's (:func:`flexgust_ros.config.build_from_mapping`): unknown keys or analyses, wrong types
and units raise :class:`~flexgust_ros.errors.ConfigError` naming the key (docs/campaigns.md).

:func:`expand` turns a campaign into its :class:`Case` list: every case is plain data with a
stable identifier (a hash of everything its result depends on), so a rerun or ``--resume`` knows
what is already done and a worker knows which operating point a case needs
(:meth:`Variant.key`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path


from ..analysis.frequency import DEFAULT_PROJECTION, GustProjection
from ..analysis.gust_models import GustModel, TurbulenceModel
from ..config import build_from_mapping, read_yaml
from ..errors import ConfigError
from ..simulation.interface import RMS_OUTPUTS, PlantKind
from ..units import FT_M

#: the analyses a campaign file may name, in the order they run
ANALYSES = ("design_loads", "discrete_gust", "envelope", "monte_carlo", "controller_battery")


def _unit(si):
    return {"unit": si}


# --------------------------------------------------------------------------------------------
# The file
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variants:
    """The aircraft variants: every combination of the lists (a missing list: the aircraft file's value).

    Attributes
    ----------
    center_pod_mass_kg : tuple of float or None
        [kg] centre pod with payload (the paper's "weight" in lb is this mass in lbm).
    airspeed_m_per_s : tuple of float or None
        [m/s] true airspeed.
    altitude_m : tuple of float or None
        [m] geopotential altitude; the density is the ISA troposphere's (:mod:`.isa`).  None keeps
        the aircraft file's density (the paper's sea level).
    plant : tuple of PlantKind
        The time-domain plants (the frequency-domain analyses use the linearization once).
    """

    center_pod_mass_kg: tuple[float, ...] | None = field(default=None, metadata=_unit("kg"))
    airspeed_m_per_s: tuple[float, ...] | None = field(default=None, metadata=_unit("m_per_s"))
    altitude_m: tuple[float, ...] | None = field(default=None, metadata=_unit("m"))
    plant: tuple[PlantKind, ...] = (PlantKind.LINEAR,)

    def __post_init__(self):
        for name in ("center_pod_mass_kg", "airspeed_m_per_s", "altitude_m"):
            values = getattr(self, name)
            if values is not None and not values:
                raise ConfigError(f"variants.{name}: expected at least one value (or leave the key out)")
            if values is not None and len(set(values)) != len(values):
                raise ConfigError(f"variants.{name}: repeated values {list(values)}")
        if not self.plant or len(set(self.plant)) != len(self.plant):
            raise ConfigError(f"variants.plant: expected distinct plants of {', '.join(p.value for p in PlantKind)}")


@dataclass(frozen=True)
class DesignLoads:
    """Continuous-turbulence design loads in the manner of CS-25.341(b): P = P_1g +- U_sigma A.

    Attributes
    ----------
    gust_models : tuple of GustModel
        Spanwise models (the paper's three by default).
    length_scale_m : float
        [m] Von Karman L (the rule's 2500 ft).
    u_sigma_m_per_s : float
        [m/s] limit turbulence intensity U_sigma (docs/campaigns.md#defaults for the default).
    projection : GustProjection
    """

    gust_models: tuple[GustModel, ...] = (GustModel.NON_UNIFORM, GustModel.UNIFORM, GustModel.DISCRETE)
    length_scale_m: float = field(default=2500.0 * FT_M, metadata=_unit("m"))
    u_sigma_m_per_s: float = field(default=6.0 * FT_M, metadata=_unit("m_per_s"))
    projection: GustProjection = DEFAULT_PROJECTION

    def __post_init__(self):
        if not self.gust_models or GustModel.STRIP in self.gust_models:
            raise ConfigError("design_loads.gust_models: expected one or more of non_uniform, uniform, discrete")
        _positive("design_loads", self, "length_scale_m", "u_sigma_m_per_s")


#: [ft] the default gradients: 12 from the rule's 30 ft to its 350 ft
DEFAULT_GRADIENTS_FT = (30.0, 50.0, 75.0, 100.0, 125.0, 150.0, 175.0, 200.0, 237.5, 275.0, 312.5, 350.0)


@dataclass(frozen=True)
class DiscreteGust:
    """Tuned 1-cos gusts in the manner of CS-25.341(a): U_ds = U_ref (H / 350 ft)^(1/6).

    Attributes
    ----------
    gradients_m : tuple of float
        [m] gradient distances H (half the gust length).
    u_ref_m_per_s : float
        [m/s] reference gust velocity U_ref (docs/campaigns.md#defaults for the default).
    directions : tuple of int
        +1 up, -1 down.
    dt_s : float
        [s] time step.
    start_s : float
        [s] when the gust front reaches the wing.
    settle_s : float
        [s] how long the run goes on after the gust has passed.
    """

    gradients_m: tuple[float, ...] = field(default=tuple(h * FT_M for h in DEFAULT_GRADIENTS_FT),
                                           metadata=_unit("m"))
    u_ref_m_per_s: float = field(default=4.0 * FT_M, metadata=_unit("m_per_s"))
    directions: tuple[int, ...] = (1, -1)
    dt_s: float = 0.01
    start_s: float = 1.0
    settle_s: float = 10.0

    def __post_init__(self):
        if not self.gradients_m or any(not (math.isfinite(h) and h > 0) for h in self.gradients_m):
            raise ConfigError(f"discrete_gust.gradients: expected positive lengths, got {list(self.gradients_m)}")
        if not self.directions or any(d not in (1, -1) for d in self.directions) \
                or len(set(self.directions)) != len(self.directions):
            raise ConfigError(f"discrete_gust.directions = {list(self.directions)}: expected 1 (up) and/or -1 (down)")
        _positive("discrete_gust", self, "u_ref_m_per_s", "dt_s", "settle_s")
        if self.start_s < 0:
            raise ConfigError(f"discrete_gust.start_s = {self.start_s}: expected >= 0")

    @staticmethod
    def amplitude_mps(u_ref_mps, gradient_m):
        """[m/s] U_ds = U_ref (H / 350 ft)^(1/6) (CS-25.341(a)(2), without the alleviation factor)."""
        return u_ref_mps * (gradient_m / (350.0 * FT_M)) ** (1.0 / 6.0)


@dataclass(frozen=True)
class Envelope:
    """Trim and stability over the variants (payload x airspeed x altitude).

    Attributes
    ----------
    boundary : bool
        Also locate the stability boundary along the centre-pod masses of each airspeed and altitude.
    """

    boundary: bool = True


#: [-] the default levels of the level-crossing counts, in RMS of the frequency domain
DEFAULT_LEVELS_SIGMA = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)


@dataclass(frozen=True)
class MonteCarlo:
    """Monte Carlo turbulence: seeds x duration in the time domain, level crossings against Rice.

    Attributes
    ----------
    gust_model : TurbulenceModel
        A stochastic model (non_uniform, uniform, discrete).
    sigma_m_per_s : float
        [m/s] RMS gust velocity.
    length_scale_m : float
        [m] Von Karman L.
    seeds : tuple of int
        Turbulence seeds, one case each.
    duration_s : float
        [s] counted time per seed (after the start transient).
    transient_s : float or None
        [s] time discarded at the start (None: ten times the slowest time constant of the plant).
    dt_s : float
    outputs : tuple of str
        Output names or aliases.
    levels_sigma : tuple of float
        Levels y = k sigma_y (k >= 0) whose up-crossings (and the down-crossings of -y) are counted.
    """

    gust_model: TurbulenceModel = TurbulenceModel.NON_UNIFORM
    sigma_m_per_s: float = field(default=FT_M, metadata=_unit("m_per_s"))
    length_scale_m: float = field(default=2500.0 * FT_M, metadata=_unit("m"))
    seeds: tuple[int, ...] = tuple(range(1, 9))
    duration_s: float = 600.0
    transient_s: float | None = None
    dt_s: float = 0.01
    outputs: tuple[str, ...] = RMS_OUTPUTS
    levels_sigma: tuple[float, ...] = DEFAULT_LEVELS_SIGMA

    def __post_init__(self):
        if self.gust_model not in (TurbulenceModel.NON_UNIFORM, TurbulenceModel.UNIFORM, TurbulenceModel.DISCRETE):
            raise ConfigError(f"monte_carlo.gust_model = {self.gust_model.value!r}: expected non_uniform, uniform "
                              "or discrete")
        _positive("monte_carlo", self, "sigma_m_per_s", "length_scale_m", "duration_s", "dt_s")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or min(self.seeds) < 0:
            raise ConfigError(f"monte_carlo.seeds = {list(self.seeds)}: expected distinct integers >= 0")
        if self.transient_s is not None and not self.transient_s >= 0:
            raise ConfigError(f"monte_carlo.transient_s = {self.transient_s}: expected >= 0")
        if not self.outputs:
            raise ConfigError("monte_carlo.outputs: expected at least one output")
        if not self.levels_sigma or any(not (math.isfinite(k) and k >= 0) for k in self.levels_sigma):
            raise ConfigError(f"monte_carlo.levels_sigma = {list(self.levels_sigma)}: expected levels >= 0")


#: the example GLA controller with its shipped parameters; ``{python}`` is this interpreter and
#: ``{config}`` the package's config directory (flexgust_ros.config.config_dir)
DEFAULT_CONTROLLER = ("{python}", "-m", "flexgust_ros.ros.gla_controller", "--ros-args", "--params-file",
                      "{config}/gla_controller.yaml")
#: the loads compared open and closed loop by default (the midspan is the wing root of each half-wing)
DEFAULT_BATTERY_OUTPUTS = ("midspan_bending_moment", "midspan_shear", "midspan_twisting_moment")
#: the gust models of a scenario (the node's ``gust.model``)
BATTERY_GUSTS = (TurbulenceModel.ONE_MINUS_COSINE, TurbulenceModel.NON_UNIFORM, TurbulenceModel.UNIFORM,
                 TurbulenceModel.DISCRETE, TurbulenceModel.NONE)


@dataclass(frozen=True)
class Scenario:
    """One scenario of a controller battery: a gust and a payload, flown open and closed loop.

    Attributes
    ----------
    name : str
        Unique in the battery (the row label).
    gust_model : TurbulenceModel
        ``one_minus_cosine``, a turbulence model (``non_uniform``, ``uniform``, ``discrete``) or ``none``.
    duration_s : float
        [s] simulation time flown in each loop.
    sigma_m_per_s : float or None
        [m/s] RMS gust velocity (turbulence).
    length_scale_m : float
        [m] Von Karman L (turbulence).
    seed : int
        Turbulence seed (the same open and closed loop).
    amplitude_m_per_s : float or None
        [m/s] 1-cos peak gust velocity, upward (the node's ``gust.sigma_mps`` is positive).
    gradient_m : float
        [m] 1-cos gradient distance H (half the gust length).
    start_s : float
        [s] when the 1-cos gust front reaches the wing.
    center_pod_mass_kg : float or None
        [kg] centre pod with payload; None: the variant's.
    """

    name: str
    gust_model: TurbulenceModel
    duration_s: float
    sigma_m_per_s: float | None = field(default=None, metadata=_unit("m_per_s"))
    length_scale_m: float = field(default=2500.0 * FT_M, metadata=_unit("m"))
    seed: int = 1
    amplitude_m_per_s: float | None = field(default=None, metadata=_unit("m_per_s"))
    gradient_m: float = field(default=100.0 * FT_M, metadata=_unit("m"))
    start_s: float = 1.0
    center_pod_mass_kg: float | None = field(default=None, metadata=_unit("kg"))

    def node_parameters(self, dt_s):
        """The simulator node's gust parameters (docs/ros-interface.md#parameters)."""
        m = self.gust_model
        p = {"gust.model": m.value, "gust.seed": int(self.seed), "gust.length_scale_m": float(self.length_scale_m),
             "dt_s": float(dt_s)}
        if m is TurbulenceModel.ONE_MINUS_COSINE:
            p.update({"gust.sigma_mps": float(self.amplitude_m_per_s), "gust.gradient_m": float(self.gradient_m),
                      "gust.start_s": float(self.start_s)})
        elif m is not TurbulenceModel.NONE:
            p["gust.sigma_mps"] = float(self.sigma_m_per_s)
        return p


@dataclass(frozen=True)
class ControllerBattery:
    """A controller flown against the simulator node in ROS 2 lockstep, open and closed loop, over a
    list of scenarios (docs/campaigns.md#controller-battery).

    Attributes
    ----------
    scenarios : tuple of Scenario
    controller : tuple of str
        The controller's command line (``{python}``: this interpreter, ``{config}``: the package's
        config directory); it runs in ``working_directory``.
    working_directory : str or None
        Of the controller (relative to the campaign file; None: the campaign file's directory).
    outputs : tuple of str
        Load stations compared (``Q@<node><side>``, Q in M1, M2, M3, F3, or the aliases
        midspan_bending_moment, midspan_shear, midspan_twisting_moment).
    dt_s : float
        [s] the node's step.
    lockstep_timeout_s : float
        [s] wall time the node waits for a command before it steps with the last one held.
    case_timeout_s : float
        [s] wall limit of one case (start-up, both loops, stop); beyond it the case is an error.
    """

    scenarios: tuple[Scenario, ...]
    controller: tuple[str, ...] = DEFAULT_CONTROLLER
    working_directory: str | None = None
    outputs: tuple[str, ...] = DEFAULT_BATTERY_OUTPUTS
    dt_s: float = 0.01
    lockstep_timeout_s: float = 1.0
    case_timeout_s: float = 600.0

    def __post_init__(self):
        if not self.scenarios:
            raise ConfigError("controller_battery.scenarios: expected at least one scenario")
        if not self.controller or not all(isinstance(a, str) and a for a in self.controller):
            raise ConfigError("controller_battery.controller: expected a command line (a list of non-empty strings)")
        if not self.outputs:
            raise ConfigError("controller_battery.outputs: expected at least one load station")
        for o in self.outputs:
            if not (o in DEFAULT_BATTERY_OUTPUTS or _LOAD_NAME.match(o)):
                raise ConfigError(f"controller_battery.outputs: {o!r} is not a load station (e.g. M2@16r) or one of "
                                  f"{', '.join(DEFAULT_BATTERY_OUTPUTS)}")
        _positive("controller_battery", self, "dt_s", "lockstep_timeout_s", "case_timeout_s")
        if self.dt_s > 0.1:
            raise ConfigError(f"controller_battery.dt_s = {self.dt_s!r}: expected at most 0.1 s (the node's range)")
        if self.lockstep_timeout_s > 60:
            raise ConfigError(f"controller_battery.lockstep_timeout_s = {self.lockstep_timeout_s!r}: expected at "
                              "most 60 s (the node's range)")
        names = [sc.name for sc in self.scenarios]
        for i, sc in enumerate(self.scenarios):
            key = f"controller_battery.scenarios[{i}]"
            if not sc.name.strip():
                raise ConfigError(f"{key}.name: expected a non-empty name")
            if sc.name in names[:i]:
                raise ConfigError(f"{key}.name = {sc.name!r}: repeated scenario name")
            if sc.gust_model not in BATTERY_GUSTS:
                raise ConfigError(f"{key}.gust_model = {sc.gust_model.value!r}: expected one of "
                                  f"{', '.join(m.value for m in BATTERY_GUSTS)}")
            if not (math.isfinite(sc.duration_s) and sc.duration_s > 0):
                raise ConfigError(f"{key}.duration_s = {sc.duration_s!r}: expected a finite duration > 0 s")
            if sc.duration_s < 2 * self.dt_s:
                raise ConfigError(f"{key}.duration_s = {sc.duration_s!r}: expected at least two steps "
                                  f"({2 * self.dt_s:g} s)")
            one_cos = sc.gust_model is TurbulenceModel.ONE_MINUS_COSINE
            stochastic = sc.gust_model in (TurbulenceModel.NON_UNIFORM, TurbulenceModel.UNIFORM,
                                           TurbulenceModel.DISCRETE)
            if one_cos and (sc.amplitude_m_per_s is None or not 0 < sc.amplitude_m_per_s <= 30):
                raise ConfigError(f"{key}.amplitude: a one_minus_cosine scenario needs an amplitude above 0 and up "
                                  "to 30 m/s, e.g. amplitude_ft_per_s: 4 (the node's gust.sigma_mps is positive: "
                                  "down gusts are not done)")
            if not one_cos and sc.amplitude_m_per_s is not None:
                raise ConfigError(f"{key}.amplitude: only for one_minus_cosine scenarios")
            if stochastic and (sc.sigma_m_per_s is None or not 0 < sc.sigma_m_per_s <= 30):
                raise ConfigError(f"{key}.sigma: a {sc.gust_model.value} scenario needs an RMS gust velocity of 0 to "
                                  "30 m/s, e.g. sigma_ft_per_s: 1")
            if not stochastic and sc.sigma_m_per_s is not None:
                raise ConfigError(f"{key}.sigma: only for turbulence scenarios")
            if not 1.0 <= sc.length_scale_m <= 1e5:
                raise ConfigError(f"{key}.length_scale = {sc.length_scale_m!r} m: expected 1 to 1e5 m")
            if not 0.1 <= sc.gradient_m <= 1e4:
                raise ConfigError(f"{key}.gradient = {sc.gradient_m!r} m: expected 0.1 to 1e4 m")
            if not 0 <= sc.seed < 2 ** 31:
                raise ConfigError(f"{key}.seed = {sc.seed!r}: expected 0 .. 2^31-1")
            if not math.isfinite(sc.start_s) or sc.start_s < 0:
                raise ConfigError(f"{key}.start_s = {sc.start_s!r}: expected >= 0")
            if sc.center_pod_mass_kg is not None and not 0 <= sc.center_pod_mass_kg <= 1000:
                raise ConfigError(f"{key}.center_pod_mass = {sc.center_pod_mass_kg!r} kg: expected 0 to 1000 kg")


_LOAD_NAME = re.compile(r"^(M1|M2|M3|F3)@\d+[lr]$")


@dataclass(frozen=True)
class Analyses:
    """The analyses to run; a key given (even empty) runs that analysis with its defaults."""

    design_loads: DesignLoads | None = None
    discrete_gust: DiscreteGust | None = None
    envelope: Envelope | None = None
    monte_carlo: MonteCarlo | None = None
    controller_battery: ControllerBattery | None = None

    @property
    def selected(self):
        """(name, parameters) of each analysis to run, in :data:`ANALYSES` order."""
        return tuple((n, getattr(self, n)) for n in ANALYSES if getattr(self, n) is not None)


@dataclass(frozen=True)
class Outputs:
    """What to write besides the Parquet tables.

    Attributes
    ----------
    directory : str
        Results directory (relative to the current directory; ``--out`` overrides it).
    figures, report : bool
        PNG figures and the markdown report that links them.
    """

    directory: str = "campaign_results"
    figures: bool = True
    report: bool = True


@dataclass(frozen=True)
class Campaign:
    """A campaign file.

    Attributes
    ----------
    name : str
    aircraft : str or None
        Aircraft YAML (relative to the campaign file); None: the paper's aircraft.
    variants : Variants
    analyses : Analyses
    outputs : Outputs
    source : str
        The campaign file (set by :func:`load_campaign`).
    """

    name: str
    analyses: Analyses
    aircraft: str | None = None
    variants: Variants = Variants()
    outputs: Outputs = Outputs()
    source: str = field(default="<dict>", init=False)

    def __post_init__(self):
        if not self.analyses.selected:
            raise ConfigError(f"analyses: expected at least one of {', '.join(ANALYSES)}")
        if self.analyses.controller_battery is not None and self.variants.altitude_m is not None:
            raise ConfigError("variants.altitude: the controller battery flies the simulator node, which has no "
                              "air-density parameter (leave variants.altitude out, or run the battery in a campaign "
                              "of its own)")

    def aircraft_path(self):
        """The aircraft file as a path (None: the paper's)."""
        if self.aircraft is None:
            return None
        p = Path(self.aircraft)
        return p if p.is_absolute() or self.source.startswith("<") else Path(self.source).parent / p

    def settings(self):
        """Everything the campaign file says, SI, JSON-serialisable (stored with the results)."""
        return _plain(dataclasses.asdict(self))


def _positive(section, obj, *names):
    for n in names:
        v = getattr(obj, n)
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"{section}.{n} = {v!r}: expected a finite value > 0")


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "value") and not isinstance(value, (int, float, str)):
        return value.value
    return value


def campaign_from_dict(data, source="<dict>") -> Campaign:
    """A :class:`Campaign` from a parsed YAML mapping (see :func:`load_campaign`)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
    data = dict(data)
    system = data.pop("units", None)
    analyses = data.get("analyses")
    if isinstance(analyses, dict):
        # 'envelope:' with nothing after it reads as null in YAML: it means the analysis with its defaults
        data["analyses"] = {k: ({} if v is None else v) for k, v in analyses.items()}
    campaign = build_from_mapping(Campaign, data, system, source)
    object.__setattr__(campaign, "source", source)
    return campaign


def load_campaign(path) -> Campaign:
    """Read and validate a campaign file (ConfigError naming the key for anything wrong)."""
    return campaign_from_dict(read_yaml(path, "campaign"), source=str(path))


# --------------------------------------------------------------------------------------------
# Variants and cases
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variant:
    """One aircraft variant: what its operating point depends on (and the plant of time-domain cases).

    Attributes
    ----------
    aircraft_file : str or None
        The aircraft YAML (None: the paper's).
    center_pod_mass_kg, airspeed_m_per_s, altitude_m : float or None
        None: the aircraft file's value (for the altitude: its density).
    plant : PlantKind or None
        None for the frequency-domain analyses.
    """

    aircraft_file: str | None
    center_pod_mass_kg: float | None
    airspeed_m_per_s: float | None
    altitude_m: float | None
    plant: PlantKind | None = None

    def key(self):
        """What the operating point depends on (the worker's cache key): the plant is not part of it."""
        return (self.aircraft_file, self.center_pod_mass_kg, self.airspeed_m_per_s, self.altitude_m)

    def as_dict(self):
        return {"aircraft_file": self.aircraft_file, "center_pod_mass_kg": self.center_pod_mass_kg,
                "airspeed_m_per_s": self.airspeed_m_per_s, "altitude_m": self.altitude_m,
                "plant": None if self.plant is None else self.plant.value}


@dataclass(frozen=True)
class Case:
    """One unit of work: an analysis of one variant with the case's own parameters.

    Attributes
    ----------
    analysis : str
    index : int
        Position in the campaign's case list of this analysis (the row order of its table).
    variant : Variant
    parameters : object
        The analysis's parameters (:class:`DesignLoads`, ...).
    detail : dict
        The case's own values (gradient and direction, seed), JSON-serialisable.
    case_id : str
        Hash of the analysis, its parameters, the variant and the detail.
    """

    analysis: str
    index: int
    variant: Variant
    parameters: object
    detail: dict
    case_id: str


def case_identifier(analysis, parameters, variant: Variant, detail):
    detail = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in detail.items()}  # NaN: n/a
    text = json.dumps([analysis, _plain(dataclasses.asdict(parameters)), variant.as_dict(), detail],
                      sort_keys=True, allow_nan=False, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def variants(campaign: Campaign, with_plant: bool):
    """The variants of ``campaign`` in a fixed order (mass, airspeed, altitude, plant; last fastest)."""
    v = campaign.variants
    aircraft = None if campaign.aircraft_path() is None else str(campaign.aircraft_path().resolve())
    out = []
    for m in v.center_pod_mass_kg or (None,):
        for u in v.airspeed_m_per_s or (None,):
            for h in v.altitude_m or (None,):
                for p in (v.plant if with_plant else (None,)):
                    out.append(Variant(aircraft, m, u, h, p))
    return out


def _details(name, parameters):
    if name == "discrete_gust":
        return [{"gradient_m": h, "direction": d} for h in parameters.gradients_m for d in parameters.directions]
    if name == "monte_carlo":
        return [{"seed": s} for s in parameters.seeds]
    if name == "controller_battery":
        return [battery_detail(sc) for sc in parameters.scenarios]
    return [{}]


def battery_detail(sc: Scenario):
    """The case columns of a battery scenario (NaN for what does not apply: one type per column)."""
    nan = math.nan
    one_cos = sc.gust_model is TurbulenceModel.ONE_MINUS_COSINE
    return {"scenario": sc.name, "gust_model": sc.gust_model.value, "duration_s": float(sc.duration_s),
            "sigma_m_per_s": nan if sc.sigma_m_per_s is None else float(sc.sigma_m_per_s),
            "length_scale_m": float(sc.length_scale_m) if sc.sigma_m_per_s is not None else nan,
            "amplitude_m_per_s": float(sc.amplitude_m_per_s) if one_cos else nan,
            "gradient_m": float(sc.gradient_m) if one_cos else nan,
            "start_s": float(sc.start_s) if one_cos else nan, "seed": int(sc.seed)}


#: the analyses marched in time (their variants include the plant; the battery's is the node's ``plant``)
TIME_DOMAIN = ("discrete_gust", "monte_carlo", "controller_battery")


def expand(campaign: Campaign):
    """Every case of the campaign, as {analysis: [Case, ...]} in table order."""
    out = {}
    for name, parameters in campaign.analyses.selected:
        if name == "controller_battery":
            parameters = _battery_resolved(campaign, parameters)
        cases = []
        for variant in variants(campaign, with_plant=name in TIME_DOMAIN):
            for i, detail in enumerate(_details(name, parameters)):
                v = variant
                if name == "controller_battery":
                    sc = parameters.scenarios[i]
                    if sc.center_pod_mass_kg is not None:  # the scenario's payload
                        v = dataclasses.replace(variant, center_pod_mass_kg=sc.center_pod_mass_kg)
                cases.append(Case(name, len(cases), v, parameters, detail,
                                  case_identifier(name, parameters, v, detail)))
        out[name] = cases
    return out


def _battery_resolved(campaign, p: ControllerBattery):
    """The battery with its controller's working directory made absolute (relative to the file)."""
    base = Path(".") if campaign.source.startswith("<") else Path(campaign.source).parent
    wd = Path(p.working_directory) if p.working_directory is not None else Path(".")
    if not wd.is_absolute():
        wd = base / wd
    return dataclasses.replace(p, working_directory=str(wd.resolve()))
