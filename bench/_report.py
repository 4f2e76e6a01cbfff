"""What every benchmark's results file starts and ends with: the machine, the versions, the date and
the load average (the 2-core machines are shared, so a number is read against its load), and the
line that says where the results went."""

import json
import os
import platform
import time

import numpy as np


def load():
    """The 1-minute load average."""
    return os.getloadavg()[0]


def header(benchmark):
    """The first keys of a results file: which benchmark, on what, when, at what load."""
    return {"benchmark": benchmark, "machine": platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__,
            "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "load_average_1min_start": load()}


def write(out, results, root):
    """Write ``results`` (with ``total_s`` and both load averages) to ``out`` and say so."""
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {out.relative_to(root)} in {results['total_s']:.0f} s; load average "
          f"{results['load_average_1min_start']:.1f} -> {results['load_average_1min_end']:.1f}")
