"""Campaign benchmarks: scaling from one to two Dask workers, the overhead per case, and the
100-variant continuous-turbulence design-load campaign against a single-process loop.

Each number is a ratio against a baseline measured in the same run (the machine is shared):

* ``scaling``: the same campaign of N envelope cases (trim + linearization + QZ each, no sharing
  between cases) on a LocalCluster of 1 and of 2 single-threaded workers; speed-up = wall(1) /
  wall(2).  The cluster is started before the clock runs (its start is not part of a campaign's cost).
* ``overhead``: per case, the run's wall time on one worker minus the time the cases spent in
  :func:`~flexgust_ros.campaign.worker.run_case`, over N (scheduling, serialization, writing the part).
* ``design_loads``: config/campaigns/design_loads.yaml (10 weights x 10 airspeeds, three gust models
  each) on two workers, and the first ``--loop-variants`` of its cases in a plain loop in this
  process (no Dask, no files); time per case of each and their ratio.

Run only when the machine is quiet (1-minute load below ~1.5 on 2 cores): the script prints and
stores the load before and after.  ``--small-aircraft`` runs the scaling cases on a 12-element copy
of the paper's aircraft (cheaper cases, so the overhead weighs more).

    .venv/bin/python bench/bench_campaign.py [--cases 40] [--skip-design-loads] [--out bench/results_campaign.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load():
    return os.getloadavg()


def commit():
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def envelope_campaign(n_cases, directory, small):
    from flexgust_ros.campaign.spec import load_campaign

    masses = [150 + 140 * i / max(n_cases // 2 - 1, 1) for i in range(n_cases // 2)]
    aircraft = ""
    if small:
        text = (ROOT / "config" / "patil_taylor_2006.yaml").read_text().replace("n_elements: 30", "n_elements: 12")
        (directory / "small.yaml").write_text(text)
        aircraft = "aircraft: small.yaml\n"
    p = directory / "scaling.yaml"
    p.write_text(f"units: us_customary\nname: scaling\n{aircraft}variants:\n"
                 f"  center_pod_mass_lbm: [{', '.join(f'{m:.3f}' for m in masses)}]\n"
                 f"  airspeed_ft_per_s: [40, 42]\nanalyses:\n  envelope:\n"
                 "outputs: {figures: false, report: false}\n")
    return load_campaign(p)


def _warm():
    """Import what a case needs, so that the first case does not carry the imports (seconds)."""
    import flexgust_ros.campaign.worker  # noqa: F401
    import flexgust_ros.simulation  # noqa: F401


def timed_run(campaign, workers):
    """(wall time of the cases on a started cluster whose workers have imported the package, summary)."""
    from flexgust_ros.campaign.runner import connect, run_campaign

    client, cluster = connect(workers=workers)
    try:
        client.run(_warm)
        with tempfile.TemporaryDirectory() as out:
            summary = run_campaign(campaign, out, client=client)
        summary.load_at_end = load()  # the 1/5/15-min load when this run's last case finished
    finally:
        client.close()
        cluster.close()
    return summary.wall_s, summary


def bench_scaling(n_cases, small):
    with tempfile.TemporaryDirectory() as d:
        c = envelope_campaign(n_cases, Path(d), small)
        w1, s1 = timed_run(c, 1)
        w2, s2 = timed_run(c, 2)
    work1 = sum(s1.elapsed_s)
    return {
        "cases": s1.total, "small_aircraft": small,
        "wall_1_worker_s": w1, "wall_2_workers_s": w2, "speedup": w1 / w2,
        "case_mean_s": work1 / s1.total,
        "overhead_per_case_s": (w1 - work1) / s1.total,
        "failed": {**s1.failed, **s2.failed},
        "load_after_1_worker": s1.load_at_end, "load_after_2_workers": s2.load_at_end,
    }


def bench_design_loads(loop_variants):
    from flexgust_ros.blas import blas_threads
    from flexgust_ros.campaign import worker
    from flexgust_ros.campaign.spec import expand, load_campaign

    c = load_campaign(ROOT / "config" / "campaigns" / "design_loads.yaml")
    wall, summary = timed_run(c, 2)
    cases = expand(c)["design_loads"][:loop_variants]
    worker.clear_cache()
    t0 = time.perf_counter()
    with blas_threads(1):
        for case in cases:  # the single-process loop: the same work, no Dask, no files
            worker.run_case(case)
    loop = time.perf_counter() - t0
    per_case_campaign = wall / summary.total
    per_case_loop = loop / len(cases)
    return {
        "variants": summary.total, "wall_2_workers_s": wall, "under_5_min": wall < 300.0,
        "failed": summary.failed, "per_case_campaign_s": per_case_campaign,
        "loop_variants": len(cases), "per_case_loop_s": per_case_loop,
        "campaign_to_loop_ratio": per_case_campaign / per_case_loop,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--small-aircraft", action="store_true")
    ap.add_argument("--skip-design-loads", action="store_true")
    ap.add_argument("--loop-variants", type=int, default=10)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results_campaign.json"))
    args = ap.parse_args()
    result = {"commit": commit(), "load_before": load()}
    print(f"1/5/15-min load before: {result['load_before']}")
    result["scaling"] = bench_scaling(args.cases, args.small_aircraft)
    print(json.dumps(result["scaling"], indent=2))
    if not args.skip_design_loads:
        result["design_loads"] = bench_design_loads(args.loop_variants)
        print(json.dumps(result["design_loads"], indent=2))
    result["load_after"] = load()
    print(f"1/5/15-min load after: {result['load_after']}")
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
