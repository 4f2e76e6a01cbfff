"""``flexgust demo``: the ROS 2 gust encounter of ``make demo`` after a trim report, or with
``--no-ros`` the trim, the named modes and a centre-pod sweep without ROS (docs/cli.md#flexgust-demo).

The options, their checks, the wall-time limit, the signals and the report are here; the ROS
driver (two simulator and controller pairs in lockstep, :func:`flexgust_ros.ros.demo.run_demo`)
imports rclpy only when it runs, so this command's parser is built without ROS.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading

from ..errors import InputError
from .common import add_common_options, aircraft_from_args, trim_document
from .validate import finite, integer, path_text, positive

NAME = "demo"
HELP = ("the simulator node and the example controller in ROS 2 lockstep: 300 s of non-uniform turbulence, "
        "open loop vs closed loop, RMS cross-check, gust_encounter.rrd (after a short trim report)")
#: [lb] the centre-pod weights of the ``--no-ros`` stability sweep
NO_ROS_SWEEP_LB = (0.0, 100.0, 200.0, 250.0, 300.0, 350.0, 400.0, 500.0, 600.0)
DEFAULT_DURATION_S = 300.0
DEFAULT_SEED = 1
DEFAULT_RRD = "gust_encounter.rrd"
#: [s] wall time for the whole demo (both runs) before it gives up
DEFAULT_WALL_TIMEOUT_S = 600.0


class Interrupted(BaseException):
    """SIGTERM or SIGHUP (Ctrl-C is KeyboardInterrupt)."""


def add_parser(sub):
    p = sub.add_parser(NAME, help=HELP, description=HELP)
    add_common_options(p)
    p.add_argument("--no-ros", action="store_true",
                   help="instead: the trim, modes and stability report of the paper's aircraft (no ROS)")
    p.add_argument("--duration-s", type=float, default=DEFAULT_DURATION_S, metavar="T",
                   help=f"simulated flight per run [s] (default {DEFAULT_DURATION_S:g})")
    p.add_argument("--plant", choices=("linear", "nonlinear"), default="linear",
                   help="the simulator node's plant (its parameter plant; default linear)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, metavar="N",
                   help=f"turbulence seed, the same in both runs (default {DEFAULT_SEED})")
    p.add_argument("--rrd", default=DEFAULT_RRD, metavar="PATH",
                   help=f"rerun recording of the closed-loop run (default ./{DEFAULT_RRD})")
    p.add_argument("--quiet-children", action="store_true",
                   help="child logs to files in a temporary directory (printed on failure) instead of the terminal")
    p.add_argument("--wall-timeout-s", type=float, default=None, metavar="S",
                   help=f"give up after this much wall time (default: {DEFAULT_WALL_TIMEOUT_S:g} s or twice "
                        "--duration-s, the larger)")
    return p


def check_options(opts):
    """Raise InputError with one line for impossible option values of the ROS run."""
    finite(opts.duration_s, "--duration-s", above=0.0, at_most=1e6, what="0 < T <= 1e6 s")
    integer(opts.seed, "--seed", at_least=0, at_most=2 ** 31 - 1, what="0 <= N <= 2147483647")
    if opts.wall_timeout_s is not None:
        positive(opts.wall_timeout_s, "--wall-timeout-s")
    path_text(opts.rrd, "--rrd")


def wall_timeout(opts):
    """[s] the wall-time limit of the whole demo."""
    if opts.wall_timeout_s is not None:
        return opts.wall_timeout_s
    return max(DEFAULT_WALL_TIMEOUT_S, 2.0 * opts.duration_s)


def run(args):
    """The ROS 2 gust encounter after the trim; ``--no-ros``: the report without ROS."""
    from ..ros.demo import rclpy_missing
    from . import trim

    args.center_pod_lb = None
    if args.no_ros:
        return no_ros_report(args)
    for given, flag in ((args.rigid, "--rigid"), (args.airspeed_fps is not None, "--airspeed-fps"),
                        (args.inflow_states is not None, "--inflow-states"), (args.elements is not None, "--elements")):
        if given:
            raise InputError(f"{flag} works only with --no-ros (the ROS nodes fly the aircraft file as it is)")
    check_options(args)
    missing = rclpy_missing()
    if missing:
        print(f"flexgust demo: error: {missing}", file=sys.stderr)
        return 1
    if args.json:
        from ..analysis.trim import solve_trim

        trim_doc = trim_document(solve_trim(aircraft_from_args(args)), False)
    else:
        print("== flexgust demo: the flying wing of Patil & Taylor (AIAA 2006-1638) in ROS 2 ==\n")
        print("-- trim (flexible) --")
        trim.run(args)
        print("\n-- gust encounter: flexgust_sim + flexgust_gla_controller in lockstep, open loop vs closed loop --")
    doc, status = run_cli(args, json_out=args.json)
    if status:
        return status
    return {"trim": trim_doc, **doc} if args.json else None


def no_ros_report(args):
    """The trim, the modes and the stability sweep of ``demo --no-ros``."""
    from . import modes, stability, trim

    print("== flexgust demo --no-ros: the flying wing of Patil & Taylor (AIAA 2006-1638) ==\n")
    print("-- trim (flexible) --")
    trim.run(args)
    print("\n-- modes about the trim --")
    tr, ma = modes.trim_and_modes(args, None)
    modes.print_modes(tr, ma)
    print("\n-- stability against centre-pod weight (the paper: phugoid unstable above 320 lb) --")
    stability.print_sweep(stability.stability_sweep(args, list(NO_ROS_SWEEP_LB)))
    return None


def _signals_to_exceptions():
    """SIGTERM and SIGHUP raise Interrupted in the main thread; returns a restore function."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def fire(signum, frame):
        raise Interrupted(signal.Signals(signum).name)

    old = {s: signal.signal(s, fire) for s in (signal.SIGTERM, signal.SIGHUP)}
    return lambda: [signal.signal(s, h) for s, h in old.items()]


def run_cli(opts, say=None, json_out=False):
    """Run the ROS driver on checked options and print the report; returns (document, exit status).

    Failures of the run are one line on stderr (status 1); SIGINT, SIGTERM and SIGHUP stop the
    nodes (status 130).  Progress lines go to ``say`` (default: stdout, or stderr with ``json_out``).
    """
    from ..ros.demo import DemoError, run_demo

    if say is None:
        stream = sys.stderr if json_out else sys.stdout

        def say(text):
            print(text, file=stream, flush=True)
    resolved = argparse.Namespace(**{**vars(opts), "wall_timeout_s": wall_timeout(opts)})
    restore = _signals_to_exceptions()
    try:
        doc = run_demo(resolved, say)
    except DemoError as exc:
        print(f"flexgust demo: error: {exc}", file=sys.stderr)
        return None, 1
    except (KeyboardInterrupt, Interrupted) as exc:
        print(f'flexgust demo: interrupted ({str(exc) or "SIGINT"}); the nodes were stopped', file=sys.stderr)
        return None, 130
    finally:
        restore()
    if not json_out:
        print_report(doc, say)
    return doc, 0


def _fmt(v, width, digits=4):
    """``v`` right-aligned in ``width`` with ``digits`` significant digits, "-" for None."""
    if v is None:
        return f'{"-":>{width}}'
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(v)))) if v and math.isfinite(v) else digits - 1
    return f"{v:>{width}.{decimals}f}"


def print_report(doc, say):
    """The report of a demo document: the RMS cross-check, the load alleviation, the flap cost, the lockstep."""
    g = doc["gust"]
    a, b = doc["open_loop"], doc["closed_loop"]
    say("")
    say(f'RMS cross-check, open loop: frequency domain (compute_rms, linear model) vs time domain (run A, '
        f'{a["steps"]} steps = {a["t_s"]:g} s)')
    say(f'  {"output":<7} {"quantity":<23} {"unit":<4} {"predicted":>10} {"time domain":>12}   ratio +- s.e.')
    for name, o in doc["outputs"].items():
        ratio = "-" if o["ratio"] is None else f'{o["ratio"]:.3f}'
        if o["ratio_standard_error"] is not None:
            ratio += f' +- {o["ratio_standard_error"]:.3f}'
        say(f'  {name:<7} {o["quantity"]:<23} {o["unit"]:<4} {_fmt(o["predicted_rms"], 10)} '
            f'{_fmt(o["open_loop_rms"], 12)}   {ratio}')
    say(f'  (gust {g["model"]}, sigma {g["sigma_mps"]:g} m/s, L {g["length_scale_m"]:g} m, seed {g["seed"]}; '
        'ratio = time domain / predicted, batch-means standard error of 10 s blocks)')
    say("")
    say(f'Gust load alleviation: same seed, same turbulence; RMS about the mean, open loop (run A, {a["steps"]} '
        f'steps) vs closed loop (run B, {b["steps"]} steps)')
    say(f'  {"output":<7} {"quantity":<23} {"unit":<4} {"open loop":>10} {"closed loop":>12}   reduction')
    for name, o in doc["outputs"].items():
        red = o["reduction"]
        text = "-" if red is None else f"{100 * red:+.1f} %" + (" (higher: worse)" if red < 0 else "")
        say(f'  {name:<7} {o["quantity"]:<23} {o["unit"]:<4} {_fmt(o["open_loop_rms"], 10)} '
            f'{_fmt(o["closed_loop_rms"], 12)}   {text}')
    f = b["flap"]
    c = doc["controller"]
    say("")
    if "rms_about_mean_deg" in f:
        auth = c.get("authority_rad")
        say(f'Flap cost, closed loop ({f["surface"]}; the right outer flap moves the same, the inner flaps '
            f'opposite, inner_ratio {c.get("inner_ratio", 1):g}): {f["samples"]} of {f["steps"]} '
            'control_surfaces/state samples received (best effort)')
        rate = "-" if f["rate_rms_deg_per_s"] is None else f'{f["rate_rms_deg_per_s"]:.2f}'
        peak = "-" if f["peak_from_trim_deg"] is None else f'{f["peak_from_trim_deg"]:.2f}'
        say(f'  RMS about the mean {f["rms_about_mean_deg"]:.2f} deg, rate RMS {rate} deg/s, peak {peak} deg from '
            f'trim' + (f" (authority {math.degrees(auth):.2f} deg)" if auth else ""))
    else:
        say(f'Flap cost: no control_surfaces/state samples of {f["surface"]} received')
    say(f'Lockstep: open loop {a["steps_per_s"]:.0f} steps/s, closed loop {b["steps_per_s"]:.0f} steps/s (with the '
        f'rerun file sink); lockstep timeouts {a["lockstep_timeouts"]} and {b["lockstep_timeouts"]}')
    for key, r in (("open loop", a), ("closed loop", b)):
        if r["lockstep_timeouts"]:
            say(f'WARNING: {r["lockstep_timeouts"]} lockstep steps of the {key} run timed out (no answer within '
                'lockstep_timeout_s: the simulator stepped with the last command held); the runs are not exactly '
                'the lockstep protocol')
    rrd = doc["rrd"]
    say(f'Recording: {rrd["path"]} ({rrd["bytes"] / 1e6:.1f} MB); open it with: {rrd["open_with"]}')
    say(f'Wall time {doc["total_wall_s"]:.0f} s (start-up {doc["startup_wall_s"]:.0f} s)')
