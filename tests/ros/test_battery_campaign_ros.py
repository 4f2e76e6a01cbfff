"""The controller battery for real: ``flexgust campaign``'s ``controller_battery`` on a one-worker
Dask LocalCluster flies the simulator node and the example GLA controller in lockstep, each case on
a DDS domain of its own (215..232), open and closed loop on the same seed.

Two scenarios of 5 s: a 1-cos gust (H = 100 ft, 4 ft/s) and non-uniform turbulence (1 ft/s, seed 5).
Measured on this 2-core machine (identical in every run: lockstep without timeouts is
deterministic), midspan bending moment M2@16r, increments from trim:

=====================  ====================  ====================
scenario               RMS open -> closed    peak open -> closed
=====================  ====================  ====================
1-cos H 100 ft         383.7 -> 329.4 N m    834.7 -> 628.3 N m
                       (14.1 % lower)        (24.7 % lower)
turbulence 1 ft/s      1016.1 -> 649.6 N m   1396.1 -> 971.7 N m
                       (36.1 % lower)        (30.4 % lower)
=====================  ====================  ====================

The bounds below keep about half of each measured reduction as margin.  About 55-70 s in all (two
node start-ups of 15-35 s each dominate).  Then a case that passes its wall limit and a controller
that dies are recorded as those cases' errors, and no simulator or controller is left running.
"""
from __future__ import annotations

import math
import os
import textwrap

import pyarrow.parquet as pq
import pytest

from test_node_helpers import per_test_timeout, require_rclpy, timeout  # noqa: F401

TEST_TIMEOUT_S = 240.0
SCENARIOS = """\
      - {name: 1-cos H 100 ft, gust_model: one_minus_cosine, amplitude_ft_per_s: 4.0, gradient_ft: 100,
         start_s: 0.5, duration_s: 5}
      - {name: turbulence 1 ft/s, gust_model: non_uniform, sigma_ft_per_s: 1.0, seed: 5, duration_s: 5}
"""


def _campaign(tmp_path, body, name="battery"):
    from flexgust_ros.campaign.spec import load_campaign

    p = tmp_path / f"{name}.yaml"
    p.write_text("units: us_customary\nname: " + name + "\nanalyses:\n  controller_battery:\n"
                 + textwrap.indent(textwrap.dedent(body), "    "))
    return load_campaign(p)


@pytest.fixture(scope="module")
def client():
    require_rclpy()
    from flexgust_ros.campaign.runner import connect

    c, cluster = connect(workers=1)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def _battery_processes():
    """Processes of this machine running a flexgust node or controller on a battery domain."""
    from flexgust_ros.ros.battery import DOMAINS

    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/environ", "rb") as f:
                env = dict(kv.split(b"=", 1) for kv in f.read().split(b"\0") if b"=" in kv)
            with open(f"/proc/{d}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
            with open(f"/proc/{d}/stat") as f:
                zombie = f.read().rsplit(")", 1)[1].split()[0] == "Z"
        except (OSError, ValueError):
            continue
        domain = env.get(b"ROS_DOMAIN_ID", b"").decode()
        if not zombie and domain.isdigit() and int(domain) in DOMAINS and "flexgust_ros" in cmd:
            found.append((int(d), domain, cmd[:120]))
    return found


@pytest.mark.slow
@timeout(200)
def test_a_small_battery_flies_open_and_closed_loop_on_the_same_gust(tmp_path, client):
    from flexgust_ros.campaign.report import write_report
    from flexgust_ros.campaign.runner import run_campaign

    c = _campaign(tmp_path, "scenarios:\n" + SCENARIOS)
    out = tmp_path / "out"
    summary = run_campaign(c, out, client=client)
    assert summary.failed == {} and len(summary.computed) == 2
    write_report(c, out, summary.tables)
    t = pq.read_table(out / "controller_battery.parquet").to_pydict()
    n_surfaces = 6
    per_case = 3 + n_surfaces + 1  # the default loads, every surface, the gust
    assert len(t["output"]) == 2 * per_case
    assert set(t["status"]) == {"ok"}, set(t["error"])
    assert t["scenario"] == ["1-cos H 100 ft"] * per_case + ["turbulence 1 ft/s"] * per_case
    rows = {(t["scenario"][i], t["output"][i]): {k: v[i] for k, v in t.items()} for i in range(len(t["output"]))}
    for scen in ("1-cos H 100 ft", "turbulence 1 ft/s"):
        gust = rows[(scen, "gust")]
        # the same seed, the same gust: every strip at every step identical open and closed loop
        assert gust["open_closed_max_difference_si"] == 0.0
        assert gust["rms_open_si"] == gust["rms_closed_si"] > 0.05
        m2 = rows[(scen, "M2@16r")]
        assert m2["steps"] == 500 and math.isclose(m2["simulated_s"], 5.0)
        assert m2["unit"] == "N m" and m2["kind"] == "load"
        # the driver's trim answers are checked connected both ways before the open loop starts; the
        # controller's odom subscription can still miss the very first state on a loaded machine (one
        # timeout, the trim held for that step: what the GLA law answers first anyway)
        assert m2["lockstep_timeouts_open"] == 0 and m2["lockstep_timeouts_closed"] <= 1, m2
        assert m2["commands_accepted_closed"] >= 500
        assert math.isclose(m2["rms_reduction"], 1 - m2["rms_closed_si"] / m2["rms_open_si"], rel_tol=1e-12)
        outer = rows[(scen, "flap_left_outer")]
        assert outer["rms_open_si"] == 0.0  # open loop: the flaps stay at trim
        assert 0 < outer["rms_closed_si"] < math.radians(5.0)
        assert outer["peak_closed_si"] <= 0.0873 + 1e-9  # the controller's authority
        print(f"\n{scen}: M2@16r RMS {m2['rms_open_si']:.1f} -> {m2['rms_closed_si']:.1f} N m "
              f"({100 * m2['rms_reduction']:.1f} %), peak {m2['peak_open_si']:.1f} -> {m2['peak_closed_si']:.1f} N m "
              f"({100 * m2['peak_reduction']:.1f} %), outer flap RMS {math.degrees(outer['rms_closed_si']):.2f} deg, "
              f"rate RMS {math.degrees(outer['rate_rms_closed_si_per_s']):.2f} deg/s")
    # what the controller does here (measured: module docstring), with margin
    assert rows[("1-cos H 100 ft", "M2@16r")]["rms_reduction"] > 0.07
    assert rows[("1-cos H 100 ft", "M2@16r")]["peak_reduction"] > 0.12
    assert rows[("turbulence 1 ft/s", "M2@16r")]["rms_reduction"] > 0.18
    assert rows[("turbulence 1 ft/s", "M2@16r")]["peak_reduction"] > 0.15
    # the summary, the figure and the report
    s = pq.read_table(out / "controller_battery_summary.parquet").to_pydict()
    assert s["output"] == ["M2@16r", "F3@16r", "M1@16r"] * 2
    assert (out / "figures" / "controller_battery_reductions.png").is_file()
    text = (out / "report.md").read_text()
    assert "## Controller scenario battery" in text and "controller_battery_reductions.png" in text
    assert _battery_processes() == []


@timeout(120)
def test_a_case_past_its_wall_limit_and_a_dying_controller_are_recorded(tmp_path, client):
    from flexgust_ros.campaign.runner import run_campaign

    c = _campaign(tmp_path, """\
        case_timeout_s: 3
        scenarios:
          - {name: short, gust_model: one_minus_cosine, amplitude_ft_per_s: 4.0, duration_s: 5}
        """, name="timeout")
    summary = run_campaign(c, tmp_path / "timeout", client=client)
    t = pq.read_table(tmp_path / "timeout" / "controller_battery.parquet").to_pydict()
    assert summary.failed == {"BatteryError": 1}
    assert t["status"] == ["error"] and t["error_type"] == ["BatteryError"]
    assert t["error"][0].startswith("case timeout: the simulator was not ready"), t["error"]
    assert _battery_processes() == []
    c = _campaign(tmp_path, """\
        controller: ["{python}", "-c", "import sys; sys.exit(3)"]
        scenarios:
          - {name: short, gust_model: one_minus_cosine, amplitude_ft_per_s: 4.0, duration_s: 5}
        """, name="dying")
    summary = run_campaign(c, tmp_path / "dying", client=client)
    t = pq.read_table(tmp_path / "dying" / "controller_battery.parquet").to_pydict()
    assert t["status"] == ["error"] and t["error_type"] == ["BatteryError"]
    assert "controller case" in t["error"][0] and "exited with status 3" in t["error"][0], t["error"]
    assert _battery_processes() == []
