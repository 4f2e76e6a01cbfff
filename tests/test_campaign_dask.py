"""Campaigns on real Dask clusters: a scheduler and two workers started as separate processes on
loopback give the local run's tables bit for bit; a worker killed in the middle loses nothing;
Ctrl-C then ``--resume`` gives the uninterrupted tables with nothing computed twice; an
unreachable scheduler is refused before anything is computed.  The campaign has a weight that
cannot be trimmed: its cases are recorded with their TrimError, identically everywhere.

The campaign is small (one weight that trims and one that does not, 12 cases) and the separate
cluster is started once for the module (the bit-for-bit test runs on it, then the kill test kills
one of its workers): starting worker processes and solving an operating point per worker are
what these tests cost."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from flexgust_ros.campaign import runner
from flexgust_ros.campaign.spec import expand, load_campaign
from flexgust_ros.cli import main

BIN = Path(sys.executable).parent
CAMPAIGN = """\
units: us_customary
name: cluster check
variants:
  center_pod_mass_lbm: [250, 20000]   # the last cannot be trimmed: its cases carry the TrimError
analyses:
  design_loads:
  envelope:
  discrete_gust:
    gradients_ft: [30, 350]
outputs:
  figures: false
  report: false
"""
TABLES = ("design_loads", "envelope", "discrete_gust", "design_loads_envelope", "discrete_gust_envelope",
          "envelope_boundary")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def dask_cluster(n_workers=2):
    """``dask scheduler`` and ``n_workers`` x ``dask worker --nworkers 1 --nthreads 1`` on 127.0.0.1."""
    from dask.distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    workers = []
    try:
        for _ in range(n_workers):
            workers.append(subprocess.Popen(
                [str(BIN / "dask"), "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-nanny",
                 "--no-dashboard", "--host", "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        procs += workers
        deadline = time.monotonic() + 90
        while True:
            try:
                with Client(address, timeout="5s") as c:
                    if len(c.scheduler_info(n_workers=-1)["workers"]) >= n_workers:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("the Dask cluster did not come up")
            time.sleep(0.5)
        yield address, workers
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def tables(directory):
    return {name: pq.read_table(Path(directory) / f"{name}.parquet") for name in TABLES}


def assert_same_tables(a, b):
    """Same schema and every value bit for bit (floats compared as their 64-bit patterns, so that
    the NaN of a missing altitude compares equal to itself)."""
    for name in TABLES:
        ta, tb = a[name], b[name]
        assert ta.schema.remove_metadata() == tb.schema.remove_metadata(), name
        assert ta.num_rows == tb.num_rows, name
        for col in ta.column_names:
            x = ta.column(col).to_numpy(zero_copy_only=False)
            y = tb.column(col).to_numpy(zero_copy_only=False)
            if x.dtype.kind == "f":
                assert np.array_equal(x.view(np.int64), y.view(np.int64)), (name, col)
            else:
                assert list(x) == list(y), (name, col)


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("cluster") / "campaign.yaml"
    p.write_text(CAMPAIGN)
    return p


N_CASES = 12  # design loads and envelope: 1 per weight; discrete gusts: 2 gradients x 2 directions per weight


@pytest.fixture(scope="module")
def reference(campaign_file, tmp_path_factory):
    """The uninterrupted run on a local cluster of this process (one single-threaded worker: no
    process to start; a case's arithmetic is the same in any worker, one BLAS thread each)."""
    from dask.distributed import Client, LocalCluster

    out = tmp_path_factory.mktemp("reference")
    with LocalCluster(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster, \
            Client(cluster) as client:
        summary = runner.run_campaign(load_campaign(campaign_file), out, client=client)
    assert summary.failed == {"TrimError": 6} and len(summary.computed) == summary.total == N_CASES
    return tables(out)


@pytest.fixture(scope="module")
def cluster():
    """A scheduler and two workers as separate processes, shared by the module's tests (the kill
    test, which ends one worker, runs last)."""
    with dask_cluster(2) as running:
        yield running


def test_separate_scheduler_and_workers_give_the_local_tables_bit_for_bit(campaign_file, reference, cluster,
                                                                          tmp_path):
    address, _ = cluster
    summary = runner.run_campaign(load_campaign(campaign_file), tmp_path, scheduler=address)
    assert summary.workers == 2 and len(summary.computed) == N_CASES
    assert_same_tables(tables(tmp_path), reference)
    log = [r for name in ("design_loads", "envelope", "discrete_gust")
           for r in pq.read_table(tmp_path / f"{name}_cases.parquet").to_pylist()]
    assert len({r["worker"] for r in log}) == 2
    # each worker solves a variant's operating point once and reuses it for the variant's other cases
    solved = Counter(r["worker"] for r in log if not r["cached"])
    assert max(solved.values()) <= 2  # two variants


def test_ctrl_c_then_resume_gives_the_same_tables_and_computes_nothing_twice(campaign_file, reference, cluster,
                                                                            tmp_path):
    """The command with its own local cluster (one worker process), interrupted once the first case
    is written; ``--resume`` completes it (on the module's cluster: which cluster runs the rest does
    not matter)."""
    out = tmp_path / "out"
    cmd = [str(BIN / "flexgust"), "campaign", str(campaign_file), "--out", str(out)]
    # Ctrl-C's default action in the command even when this run inherited SIGINT ignored (a shell
    # starts background jobs so, and Python then installs no KeyboardInterrupt handler)
    proc = subprocess.Popen([*cmd, "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    parts = out / "parts"
    deadline = time.monotonic() + 240
    while not list(parts.glob("*/*.parquet")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "rerun with --resume" in err
    before = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts.glob("*/*.parquet")}
    assert 1 <= len(before) < N_CASES
    done = subprocess.run([*cmd, "--scheduler", cluster[0], "--resume", "--json"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["skipped_done"] == len(before) and doc["computed"] == N_CASES - len(before)
    for p, stamp in before.items():  # the cases finished before Ctrl-C were not rewritten
        assert (p.stat().st_ino, p.stat().st_mtime_ns) == stamp
    assert_same_tables(tables(out), reference)


def test_a_worker_killed_in_the_middle_loses_no_case(campaign_file, reference, cluster, tmp_path):
    address, workers = cluster
    killed = []

    def kill_one(outcome):
        if not killed:
            victim = workers[0]
            victim.send_signal(signal.SIGKILL)
            victim.wait(timeout=20)
            killed.append(victim.pid)

    summary = runner.run_campaign(load_campaign(campaign_file), tmp_path, scheduler=address, on_result=kill_one)
    assert killed and len(summary.computed) == N_CASES and summary.failed == {"TrimError": 6}
    assert_same_tables(tables(tmp_path), reference)
    workers_used = {r["worker"].rsplit(":", 1)[1] for name in ("design_loads", "envelope", "discrete_gust")
                    for r in pq.read_table(tmp_path / f"{name}_cases.parquet").to_pylist()}
    assert str(killed[0]) in workers_used or len(workers_used) == 1


def test_an_unreachable_scheduler_is_one_line_and_status_2_before_anything_runs(campaign_file, tmp_path, capsys,
                                                                                 monkeypatch):
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT_S", 2.0)
    address = f"tcp://127.0.0.1:{free_port()}"
    t0 = time.monotonic()
    assert main(["campaign", str(campaign_file), "--scheduler", address, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"cannot reach the Dask scheduler at {address}" in err[0]
    assert not list((tmp_path / "o").glob("parts/*/*.parquet")) and time.monotonic() - t0 < 30


def test_placement_spreads_variants_and_slices_a_lone_variant():
    c = load_campaign(Path(__file__).resolve().parents[1] / "config" / "campaigns" / "discrete_gust.yaml")
    cases = expand(c)["discrete_gust"]  # one mass, two plants: 2 groups of 24
    where = runner.placement(cases, ["a", "b", "c", "d"])
    assert set(where) == {"a", "b", "c", "d"}
    for w in "abcd":  # each worker's cases belong to one plant
        assert len({cases[i].variant.plant for i, x in enumerate(where) if x == w}) == 1


def test_a_scheduler_without_workers_is_refused_with_one_line(campaign_file, tmp_path, capsys, monkeypatch):
    from dask.distributed import LocalCluster

    monkeypatch.setattr(runner, "WORKER_TIMEOUT_S", 2.0)
    with LocalCluster(n_workers=0, processes=False, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}) as empty:
        address = empty.scheduler_address
        assert main(["campaign", str(campaign_file), "--scheduler", address, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has no worker" in err[0]
