"""The campaign runner: the cases of a campaign on a Dask cluster, each result written as it arrives.

Local by default: a ``dask.distributed.LocalCluster`` with one single-threaded worker process per
core (``--workers N`` to change it); with ``scheduler="tcp://HOST:PORT"`` any running Dask cluster
(``dask scheduler`` and ``dask worker`` by hand, dask-jobqueue on a batch system, ...).  The
scheduler reruns the tasks of a worker that dies on the others; a case that fails inside the
model is recorded with its error (:func:`~.worker.run_case`), and so is a task that raised
something unexpected.

Placement.  The cases of one variant share its operating point, which a worker computes once
(:mod:`.worker`): each variant's cases are therefore submitted with a loose preference for one
worker (round robin over variants, or over slices of a variant's cases when there are fewer
variants than workers).  A loose preference is a hint: idle workers still steal work and a dead
worker's cases go elsewhere.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field

from ..errors import FlexgustError, InputError
from .spec import expand
from .store import ResultStore
from .worker import run_case

#: [s] how long to wait for a scheduler given by address
CONNECT_TIMEOUT_S = 10.0
#: [s] how long to wait for the first worker of that scheduler
WORKER_TIMEOUT_S = 60.0


class CampaignInterrupted(FlexgustError):
    """The campaign was interrupted (Ctrl-C); the cases written so far are kept."""


@dataclass
class RunSummary:
    """What one run of a campaign did.

    Attributes
    ----------
    total : int
        Cases of the campaign.
    skipped : int
        Cases already done (``--resume``).
    computed : list of str
        case_id of each case computed by this run, in the order they finished.
    failed : dict
        error type -> number of cases of this run that failed with it (out_of_range included).
    wall_s : float
        [s] from the first submission to the last result.
    workers : int
    tables : dict
        analysis -> its assembled pyarrow table.
    elapsed_s : list of float
        [s] each computed case's wall time on its worker.
    """

    total: int
    skipped: int
    computed: list = field(default_factory=list)
    failed: dict = field(default_factory=dict)
    wall_s: float = 0.0
    workers: int = 0
    tables: dict = field(default_factory=dict)
    elapsed_s: list = field(default_factory=list)


def check_scheduler_address(address):
    if "://" not in address or not address.split("://", 1)[1]:
        raise InputError(f"--scheduler {address!r}: expected an address such as tcp://127.0.0.1:8786")
    return address


def connect(workers=None, scheduler=None):
    """(client, cluster or None): a client of the scheduler at ``scheduler``, or of a new LocalCluster
    of ``workers`` single-threaded worker processes (default: one per core)."""
    from dask.distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler is not None:
        check_scheduler_address(scheduler)
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler} "
                             f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'no answer'})") \
                from None
        try:
            client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
        except (OSError, TimeoutError):
            client.close()
            raise InputError(f"the Dask scheduler at {scheduler} has no worker after {WORKER_TIMEOUT_S:g} s "
                             "(start some with: dask worker ADDRESS --nworkers 1 --nthreads 1)") from None
        return client, None
    n = workers if workers is not None else (os.cpu_count() or 1)
    # the worker processes ignore Ctrl-C (the terminal sends it to the whole process group): this
    # process cancels their work and closes them itself
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
    try:
        # no dashboard; the scheduler's HTTP server (health routes) on a free port: on its default
        # 8787, taken by any other cluster on the machine, distributed warns on stderr
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.ERROR,
                               env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
        client = Client(cluster)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return client, cluster


def _main_thread():
    import threading

    return threading.current_thread() is threading.main_thread()


def placement(cases, worker_addresses):
    """A preferred worker address for each case: variants (in order of first appearance) round robin;
    with fewer variants than workers each variant's cases are split into contiguous slices first."""
    if not worker_addresses:
        return [None] * len(cases)
    groups = {}
    for i, c in enumerate(cases):
        groups.setdefault((c.variant.key(), c.variant.plant), []).append(i)
    n_w = len(worker_addresses)
    slices = max(1, math.ceil(n_w / max(1, len(groups))))
    out = [None] * len(cases)
    g = 0
    for members in groups.values():
        size = math.ceil(len(members) / slices)
        for s in range(0, len(members), size):
            for i in members[s:s + size]:
                out[i] = worker_addresses[g % n_w]
            g += 1
    return out


class Progress:
    """A one-line progress display on a terminal (nothing otherwise)."""

    def __init__(self, total, stream=None, enabled=None):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total, self.done, self.failed = total, 0, 0
        self.t0 = time.perf_counter()

    def update(self, failed=False):
        self.done += 1
        self.failed += bool(failed)
        if not self.enabled:
            return
        t = time.perf_counter() - self.t0
        left = t / self.done * (self.total - self.done)
        width = 30
        bar = "#" * int(width * self.done / max(self.total, 1))
        self.stream.write(f"\r[{bar:<{width}}] {self.done}/{self.total} cases, {self.failed} failed, "
                          f"{t:.0f} s, ~{left:.0f} s left ")
        self.stream.flush()

    def close(self):
        if self.enabled and self.done:
            self.stream.write("\n")
            self.stream.flush()


def run_campaign(campaign, out_dir, *, workers=None, scheduler=None, resume=False, progress=None, client=None,
                 on_result=None) -> RunSummary:
    """Run every case of ``campaign`` not yet in ``out_dir`` and assemble its tables.

    Parameters
    ----------
    campaign : Campaign
    out_dir : path
    workers : int, optional
        Worker processes of the local cluster (default one per core).
    scheduler : str, optional
        Address of a running Dask scheduler instead of a local cluster.
    resume : bool
        Keep the finished cases of an earlier run in ``out_dir`` and run only the others.
    progress : Progress, optional
    client : dask.distributed.Client, optional
        An existing client (then neither ``workers`` nor ``scheduler`` is used and it is not closed).
    on_result : callable(outcome), optional
        Called after each case's part is written.

    Raises
    ------
    InputError
        Results already in ``out_dir`` without ``resume``, an unwritable ``out_dir``, an unreachable
        scheduler: before anything is computed.
    CampaignInterrupted
        Ctrl-C; the cases written so far stay.
    """
    cases = expand(campaign)
    store = ResultStore(out_dir, campaign, cases, resume=resume)
    done = store.done() if resume else set()
    todo = [c for name in cases for c in cases[name] if c.case_id not in done]
    summary = RunSummary(total=sum(len(v) for v in cases.values()), skipped=len(done))
    if todo:
        own = client is None
        cluster = None
        if own:
            client, cluster = connect(workers, scheduler)
        futures = []
        try:
            addresses = sorted(client.scheduler_info(n_workers=-1)["workers"])
            summary.workers = len(addresses)
            prefer = placement(todo, addresses)
            progress = progress or Progress(len(todo))
            t0 = time.perf_counter()
            by_key = {}
            for case, where in zip(todo, prefer):
                fut = client.submit(run_case, case, key=f"{case.analysis}-{case.index:06d}-{case.case_id}",
                                    pure=False, workers=None if where is None else [where],
                                    allow_other_workers=True)
                by_key[fut.key] = case
                futures.append(fut)
            from dask.distributed import as_completed

            for fut in as_completed(futures):
                case = by_key[fut.key]
                outcome = _outcome(fut, case)
                store.write(case, outcome)
                summary.computed.append(case.case_id)
                summary.elapsed_s.append(outcome.get("elapsed_s") or math.nan)
                if outcome["status"] != "ok":
                    summary.failed[outcome["error_type"]] = summary.failed.get(outcome["error_type"], 0) + 1
                progress.update(failed=outcome["status"] != "ok")
                if on_result is not None:
                    on_result(outcome)
            summary.wall_s = time.perf_counter() - t0
        except KeyboardInterrupt:
            written = len(summary.computed)
            raise CampaignInterrupted(
                f"interrupted: {written} case(s) of this run written ({written + summary.skipped} of "
                f"{summary.total} in {out_dir}); rerun with --resume to complete the rest") from None
        finally:
            if progress is not None:
                progress.close()
            for f in futures:
                if not f.done():
                    f.cancel()
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    summary.tables = store.write_tables()
    from .summaries import write_summaries

    write_summaries(store, summary.tables)
    return summary


def _outcome(fut, case):
    """The outcome of a finished future; an exception raised by the task becomes the case's error."""
    try:
        return fut.result()
    except Exception as exc:  # noqa: BLE001 - recorded as the case's error; the campaign goes on
        return {"case_id": case.case_id, "analysis": case.analysis, "index": case.index, "status": "error",
                "rows": None, "error_type": type(exc).__name__, "error": str(exc).splitlines()[0] if str(exc) else "",
                "error_time_s": None, "elapsed_s": None, "worker": "", "cached": False, "operating_point_s": None}
