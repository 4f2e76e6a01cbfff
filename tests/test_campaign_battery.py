"""The controller battery without ROS: its part of the campaign file, its cases, the rows computed
from recorded runs, the summary, and the process-group hygiene of its children.  The real battery
(nodes in lockstep on Dask) is tests/ros/test_battery_campaign_ros.py."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pyarrow as pa
import pytest

from flexgust_ros.campaign import analyses, spec, summaries
from flexgust_ros.errors import ConfigError
from flexgust_ros.units import FT_M, LBM_KG

SCENARIO = "{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: 4, gradient_ft: 100, duration_s: 5}"


def battery(tmp_path, body, extra=""):
    p = tmp_path / "b.yaml"
    p.write_text("units: us_customary\nname: b\n" + extra + "\nanalyses:\n  controller_battery:\n"
                 + textwrap.indent(textwrap.dedent(body), " " * 4))
    return spec.load_campaign(p)


def refused(tmp_path, body, extra=""):
    with pytest.raises(ConfigError) as exc:
        battery(tmp_path, body, extra)
    return str(exc.value)


# ------------------------------------------------------------------------------ the file


def test_scenarios_are_read_in_their_units_with_the_payload_as_the_case_variant(tmp_path):
    c = battery(tmp_path, f"""
        scenarios:
          - {SCENARIO}
          - {{name: t, gust_model: non_uniform, sigma_ft_per_s: 1, length_scale_ft: 500, seed: 7, duration_s: 60,
              center_pod_mass_lbm: 150}}
        """)
    p = c.analyses.controller_battery
    assert p.controller == spec.DEFAULT_CONTROLLER and p.outputs == spec.DEFAULT_BATTERY_OUTPUTS
    g, t = p.scenarios
    assert math.isclose(g.amplitude_m_per_s, 4 * FT_M) and math.isclose(g.gradient_m, 100 * FT_M)
    assert math.isclose(t.sigma_m_per_s, FT_M) and math.isclose(t.length_scale_m, 500 * FT_M)
    cases = spec.expand(c)["controller_battery"]
    assert [k.detail["scenario"] for k in cases] == ["g", "t"]
    assert cases[0].variant.center_pod_mass_kg is None
    assert math.isclose(cases[1].variant.center_pod_mass_kg, 150 * LBM_KG)
    assert math.isnan(cases[0].detail["sigma_m_per_s"]) and math.isnan(cases[1].detail["gradient_m"])
    assert len({k.case_id for k in cases}) == 2
    assert p.working_directory is None and cases[0].parameters.working_directory == str(tmp_path.resolve())
    # what the node is told (docs/ros-interface.md#parameters)
    params = analyses.battery_node_parameters(cases[0])
    assert params["gust.model"] == "one_minus_cosine" and math.isclose(params["gust.sigma_mps"], 4 * FT_M)
    assert math.isclose(params["gust.gradient_m"], 100 * FT_M) and "center_pod_kg" not in params
    params = analyses.battery_node_parameters(cases[1])
    assert params["gust.seed"] == 7 and math.isclose(params["center_pod_kg"], 150 * LBM_KG)
    assert isinstance(params["lockstep_timeout_s"], float) and params["dt_s"] == 0.01
    assert params["plant"] == "linear"  # the variants' default plant, passed to the node


def test_every_plant_of_the_variants_flies_the_battery(tmp_path):
    c = battery(tmp_path, f"scenarios: [{SCENARIO}]", "variants: {plant: [linear, nonlinear]}")
    cases = spec.expand(c)["controller_battery"]
    assert [analyses.battery_node_parameters(k)["plant"] for k in cases] == ["linear", "nonlinear"]
    assert len({k.case_id for k in cases}) == 2


@pytest.mark.parametrize("body, key", [
    ("scenarios: []", "controller_battery.scenarios: expected at least one scenario"),
    ("{}", "missing key 'analyses.controller_battery.scenarios'"),
    (f"scenarios: [{SCENARIO}]\ncolour: red", "unknown key 'analyses.controller_battery.colour'"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: 4, duration_s: 5, speed: 3}]",
     "unknown key 'analyses.controller_battery.scenarios[0].speed'"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: 4, duration_s: 0}]",
     "controller_battery.scenarios[0].duration_s = 0.0: expected a finite duration > 0 s"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: 4, duration_s: -3}]",
     "controller_battery.scenarios[0].duration_s = -3.0"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: 4, duration_s: ten}]",
     "key 'analyses.controller_battery.scenarios[0].duration_s' = 'ten': expected a number"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: 4, duration_s: .nan}]",
     "scenarios[0].duration_s' = nan: expected a finite number"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: 4, duration_s: 0.01}]",
     "controller_battery.scenarios[0].duration_s = 0.01: expected at least two steps"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: 4}]",
     "missing key 'analyses.controller_battery.scenarios[0].duration_s'"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, duration_s: 5}]",
     "controller_battery.scenarios[0].amplitude: a one_minus_cosine scenario needs an amplitude"),
    ("scenarios: [{name: g, gust_model: one_minus_cosine, amplitude_ft_per_s: -4, duration_s: 5}]",
     "down gusts are not done"),
    ("scenarios: [{name: t, gust_model: non_uniform, duration_s: 5}]",
     "controller_battery.scenarios[0].sigma: a non_uniform scenario needs an RMS gust velocity"),
    ("scenarios: [{name: t, gust_model: strip, sigma_ft_per_s: 1, duration_s: 5}]",
     "key 'analyses.controller_battery.scenarios[0].gust_model' = 'strip': expected one of"),
    ("scenarios: [{name: t, gust_model: dryden, duration_s: 5}]",
     "key 'analyses.controller_battery.scenarios[0].gust_model' = 'dryden': expected one of"),
    (f"scenarios: [{SCENARIO}, {SCENARIO}]", "controller_battery.scenarios[1].name = 'g': repeated scenario name"),
    (f"scenarios: [{SCENARIO}]\ncase_timeout_s: 0", "controller_battery.case_timeout_s = 0.0: expected a finite value > 0"),
    (f"scenarios: [{SCENARIO}]\ndt_s: 0.5", "controller_battery.dt_s = 0.5: expected at most 0.1 s"),
    (f"scenarios: [{SCENARIO}]\ncontroller: []", "controller_battery.controller: expected a command line"),
    (f"scenarios: [{SCENARIO}]\noutputs: [tip_vz]", "controller_battery.outputs: 'tip_vz' is not a load station"),
])
def test_a_bad_battery_is_refused_naming_the_key(tmp_path, body, key):
    assert key in refused(tmp_path, body)


def test_the_battery_refuses_altitude_variants(tmp_path):
    text = refused(tmp_path, f"scenarios: [{SCENARIO}]", extra="variants:\n  altitude_ft: [0, 5000]")
    assert "variants.altitude: the controller battery flies the simulator node" in text


# ------------------------------------------------------------------------------ rows and summary


def _recorded(n=200, dt=0.01):
    """Recorded runs as fly_scenario returns them: 3 nodes x 2 sides, a known signal per loop."""
    t = np.arange(n) * dt
    stations = (np.array([[1, 1, 0.0, 0], [2, -1, 1, 0], [2, 1, 1, 0], [3, -1, 2, 0]], dtype=float),
                ["node", "side", "beam_station_m", "y_m"])

    def run(scale, flap):
        loads = np.zeros((n, 4, 4))
        loads[:, 2, 1] = 1000.0 + scale * np.sin(2 * np.pi * t)  # M2@2r about a 1 g value of 1000 N m
        loads[:, 2, 3] = 50.0 + 0.5 * scale * np.sin(2 * np.pi * t)  # F3@2r
        surfaces = np.zeros((n, 2)) + 0.09
        surfaces[:, 0] += flap * np.sin(2 * np.pi * t)
        gust = np.tile(np.cos(t)[:, None], (1, 3))
        return {"t_s": t, "loads": loads, "gust": gust, "surfaces": surfaces, "surface_names": ["a", "b"],
                "lockstep_timeouts": 0, "lockstep_stamp_mismatch": 0, "commands_accepted": n}

    return {"open": run(100.0, 0.0), "closed": run(60.0, 0.01), "stations": stations, "trim": {"a": 0.09, "b": 0.09},
            "dt_s": dt, "domain": 215}


def test_battery_rows_compare_the_loops_per_output():
    rows = analyses.battery_rows(_recorded(), ("midspan_bending_moment", "F3@2r"))
    assert rows["output"] == ["M2@2r", "F3@2r", "a", "b", "gust"]  # the midspan of 3 nodes is node 2
    assert rows["kind"] == ["load", "load", "surface", "surface", "gust"]
    assert rows["unit"] == ["N m", "N", "rad", "rad", "m/s"]
    n = len(rows["output"])
    assert all(len(v) == n for v in rows.values())
    m2 = 0
    assert rows["reference_si"][m2] == 1000.0
    # a sine of amplitude 100 over whole periods: RMS 100 / sqrt(2), peak 100 (sampled)
    assert math.isclose(rows["rms_open_si"][m2], 100 / math.sqrt(2), rel_tol=1e-9)
    assert math.isclose(rows["rms_reduction"][m2], 0.4, rel_tol=1e-9)
    assert math.isclose(rows["peak_reduction"][m2], 0.4, rel_tol=1e-9)
    assert math.isclose(rows["rate_rms_open_si_per_s"][m2], 100 * 2 * np.pi / math.sqrt(2), rel_tol=5e-3)
    a = 2
    assert rows["rms_open_si"][a] == 0 and math.isnan(rows["rms_reduction"][a])  # open loop: flaps at trim
    assert math.isclose(rows["rms_closed_si"][a], 0.01 / math.sqrt(2), rel_tol=1e-9)
    assert rows["open_closed_max_difference_si"][-1] == 0.0  # the same gust
    assert set(rows) == set(analyses.BATTERY_COLUMNS)


def test_the_summary_keeps_one_row_per_case_and_load():
    rows = analyses.battery_rows(_recorded(), ("midspan_bending_moment", "F3@2r"))
    n = len(rows["output"])
    case = {"case_id": ["x"] * n, "case_index": [0] * n, "status": ["ok"] * n, "scenario": ["s"] * n,
            "gust_model": ["one_minus_cosine"] * n, "center_pod_mass_kg": [113.4] * n,
            "airspeed_m_per_s": [12.192] * n}
    table = pa.table({**case, **rows})
    s = summaries.controller_battery_summary(table).to_pydict()
    assert s["output"] == ["M2@2r", "F3@2r"]
    assert s["flap_surface"] == ["a", "a"] and math.isclose(s["flap_rms_closed_rad"][0], 0.01 / math.sqrt(2))
    assert s["gust_open_closed_max_difference_m_per_s"] == [0.0, 0.0]


# ------------------------------------------------------------------------------ process hygiene

_PARENT = textwrap.dedent("""
    import sys, tempfile, time
    from flexgust_ros.ros.child import ChildNode
    c = ChildNode('sleeper', None, None, None, tempfile.mkdtemp(), own_group=True,
                  argv=[sys.executable, '-c', 'import subprocess, sys, time; '
                        'subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]); time.sleep(60)'])
    print(c.pid, flush=True)
    time.sleep(60)
""")


def _group_members(pgid):
    """Processes of group ``pgid`` that are not zombies (a container's init may never reap them)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                out.append(int(d))
    return out


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is dead
        return f.read().rsplit(")", 1)[1].split()[0] != "Z"


def test_an_own_group_child_dies_with_its_parent_and_stop_kills_its_group(tmp_path):
    from flexgust_ros.ros.child import ChildNode

    parent = subprocess.Popen([sys.executable, "-c", _PARENT], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    assert os.getpgid(child) == child  # a group of its own
    time.sleep(0.5)
    parent.kill()  # SIGKILL: no cleanup code runs in the parent
    parent.wait(10)
    end = time.monotonic() + 10
    while _alive(child) and time.monotonic() < end:
        time.sleep(0.05)
    assert not _alive(child)
    try:  # its own child (a grandchild of the parent) is not covered by PR_SET_PDEATHSIG: ours to end
        os.killpg(child, signal.SIGKILL)
    except ProcessLookupError:
        pass
    # stop(): SIGINT to the group, then SIGKILL to whatever is left in it (the grandchild)
    c = ChildNode("sleeper", None, None, None, tmp_path, own_group=True,
                  argv=[sys.executable, "-c", "import subprocess, sys, time; subprocess.Popen([sys.executable, '-c', "
                        "'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)']); "
                        "print('started', flush=True); time.sleep(60)"])
    assert c.wait_for_log("started", 20)
    pgid = c.pid
    assert len(_group_members(pgid)) == 2
    c.stop(signal.SIGINT, timeout=5)
    end = time.monotonic() + 5
    while _group_members(pgid) and time.monotonic() < end:
        time.sleep(0.05)
    assert _group_members(pgid) == []
