"""The :class:`~.interface.SimulatorDescription` of a plant about an operating point (shared by the plants)."""

from __future__ import annotations

import numpy as np

from ..analysis.frequency import strip_geometry
from ..analysis.operating_point import OperatingPoint
from ..analysis.outputs import output_aliases, outputs
from .geometry import evaluate as evaluate_geometry
from .geometry import geometry_outputs
from .gust_system import flu_rows, trim_vertical_velocity
from .interface import LOAD_QUANTITIES, PlantKind, SimulatorDescription, Stability, TrimValues
from .kinematics import roll_pitch
from .sensors import imu_stations


def describe(op: OperatingPoint, plant: PlantKind, dt_s, layout):
    """The :class:`SimulatorDescription` of a plant about the operating point ``op``."""
    trim, lin = op.trim, op.lin
    m = trim.model
    a = m.aircraft
    C_trim = outputs(list(layout.load_names), lin).C
    trim_loads = (C_trim @ trim.x).reshape(len(LOAD_QUANTITIES), layout.n_sides)
    C_rigid, _ = flu_rows(lin)
    trim_rigid = C_rigid @ trim.x
    shape = trim.shape.node_position_m
    values = TrimValues(
        controls_rad=trim.u[m.inputs.slices["flap"]], thrust_n=trim.u[m.inputs.slices["thrust"]],
        loads=trim_loads, rigid=trim_rigid, vz_mps=trim_vertical_velocity(lin), shape_m=shape,
        geometry=evaluate_geometry(geometry_outputs(m), trim.x, shape, trim_rigid),
        attitude_rad=np.array(tuple(float(v) for v in roll_pitch(*trim_rigid[6:9])) + (0.0,)),
        angle_of_attack_rad=float(trim.angle_of_attack_rad), flap_rad=float(trim.flap_rad),
        thrust_per_motor_n=float(trim.thrust_per_motor_n), tip_deflection_m=float(trim.tip_deflection_m))
    lim = a.control_limits
    return SimulatorDescription(
        plant=plant, aircraft_name=a.name, dt_s=float(dt_s), outputs=layout, surface_names=tuple(m.surface_names),
        motor_names=tuple(m.motor_names), pod_names=tuple(m.pod_names),
        pod_nodes=tuple(int(n) for n in m.pod_nodes), pod_hang_m=tuple(float(p.hang_below_m) for p in a.pods),
        strip_y_m=strip_geometry(lin).y_m, midspan_node=m.geometry.reference_node + 1,
        deflection_limit_rad=float(lim.deflection_limit_rad), rate_limit_rad_per_s=float(lim.rate_limit_rad_per_s),
        trim=values, stability=Stability.of(op.modes), aliases=output_aliases(lin),
        imu_stations=imu_stations(m, trim.shape))
