"""The results of a campaign on disk: one Parquet file per finished case, one table per analysis.

Layout of the results directory::

    campaign.json                      the campaign's settings (SI), its cases and the versions
    parts/<analysis>/<index>-<id>.parquet   one per finished case, written atomically as it arrives
    <analysis>.parquet                 the table: every finished case's rows in case order
    <analysis>_cases.parquet           one row per case: status, error, wall time, worker
    <derived>.parquet                  per-analysis summaries (:mod:`.summaries`)

A Parquet file is readable only once its footer is written, so each case goes to a file of its
own, renamed into place when complete: a campaign killed at any moment leaves every finished case
readable, and ``--resume`` runs the cases without a part.  The tables are assembled from the parts
after every run (and again by a resumed one), so an interrupted campaign, resumed, gives the table
of an uninterrupted one.  Values are SI; each row's ``unit`` column (or the column name) gives the
unit, and the schema metadata ``flexgust_campaign`` holds the column units, the campaign settings
and the package versions.
"""

from __future__ import annotations

import importlib.metadata
import json
import math
import os
import platform
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import InputError
from .worker import variant_aircraft

#: the Parquet schema metadata key of the campaign's description
METADATA_KEY = b"flexgust_campaign"
#: the packages whose versions go with the results
VERSIONED = ("flexgust_ros", "numpy", "scipy", "dask", "distributed", "pyarrow", "numba")

#: units of the columns whose name does not carry one; '*' columns are in the row's ``unit``
COLUMN_UNITS = {
    "center_pod_mass_kg": "kg", "airspeed_m_per_s": "m/s", "altitude_m": "m", "air_density_kg_per_m3": "kg/m^3",
    "trim_si": "*", "intensity_si_per_m_per_s": "* per m/s", "rms_at_u_sigma_si": "*", "design_max_si": "*",
    "design_min_si": "*", "max_si": "*", "min_si": "*", "peak_increment_si": "*", "level_si": "*",
    "rms_fd_si": "*", "rms_sampled_si": "*", "rms_td_si": "*", "n0_hz_fd": "Hz", "n0_hz_sampled": "Hz", "peak_max_si": "*", "peak_min_si": "*", "expected_peak_si": "*",
    "ratio_to_uniform": "-", "level_sigma": "sigma of the frequency domain", "up_crossings": "count",
    "down_crossings": "count", "rice_expected": "count",
    # controller_battery
    "reference_si": "*", "rms_open_si": "*", "rms_closed_si": "*", "std_open_si": "*", "std_closed_si": "*",
    "peak_open_si": "*", "peak_closed_si": "*", "max_open_si": "*", "max_closed_si": "*", "min_open_si": "*",
    "min_closed_si": "*", "rate_rms_open_si_per_s": "* per s", "rate_rms_closed_si_per_s": "* per s",
    "open_closed_max_difference_si": "*", "rms_reduction": "-", "std_reduction": "-", "peak_reduction": "-",
    "steps": "count", "lockstep_timeouts_open": "count", "lockstep_timeouts_closed": "count",
    "lockstep_stamp_mismatch_closed": "count", "commands_accepted_closed": "count", "seed": "-",
}


def versions():
    out = {"python": platform.python_version()}
    for name in VERSIONED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def _atomic_write_table(table, path):
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _atomic_write_text(text, path):
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def _nan(x):
    return math.nan if x is None else float(x)


class ResultStore:
    """The results directory of one campaign.

    Parameters
    ----------
    directory : Path
    campaign : Campaign
    cases : dict of str -> list of Case
        :func:`~.spec.expand` of the campaign.
    resume : bool
        Keep the parts already there (else a directory with results is refused).
    """

    def __init__(self, directory, campaign, cases, *, resume=False):
        self.directory = Path(directory)
        self.campaign = campaign
        self.cases = cases
        self._variant_columns = {}
        self._prepare(resume)

    # ------------------------------------------------------------------ setup
    def _prepare(self, resume):
        d = self.directory
        if d.exists() and not d.is_dir():
            raise InputError(f"--out {str(d)!r} exists and is not a directory")
        try:
            d.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(prefix=".probe.", dir=d)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            raise InputError(f"--out {str(d)!r}: cannot write there ({exc.strerror})") from None
        existing = sorted(d.glob("parts/*/*.parquet"))
        if existing and not resume:
            raise InputError(f"--out {str(d)!r} already holds {len(existing)} case results: rerun with --resume "
                             "to complete them, or choose another directory")
        now = versions()
        if existing and (d / "campaign.json").is_file():
            try:
                before = json.loads((d / "campaign.json").read_text()).get("versions", {})
            except (OSError, ValueError):
                before = {}
            changed = {k: (before.get(k), v) for k, v in now.items() if before.get(k) != v}
            if changed:  # a table must not mix results of two builds
                raise InputError(f"--out {str(d)!r} holds results of other package versions "
                                 f"({', '.join(f'{k} {a} -> {b}' for k, (a, b) in changed.items())}): "
                                 "choose another directory")
        for name in self.cases:
            (d / "parts" / name).mkdir(parents=True, exist_ok=True)
        manifest = {"campaign": self.campaign.settings(), "cases": {k: len(v) for k, v in self.cases.items()},
                    "versions": now}
        _atomic_write_text(json.dumps(manifest, indent=2, allow_nan=False) + "\n", d / "campaign.json")

    def part_path(self, case):
        return self.directory / "parts" / case.analysis / f"{case.index:06d}-{case.case_id}.parquet"

    def done(self):
        """case_id of every case with a readable part (a torn or foreign file is ignored and redone)."""
        ids = set()
        for name, cases in self.cases.items():
            wanted = {c.case_id for c in cases}
            for p in (self.directory / "parts" / name).glob("*.parquet"):
                cid = p.stem.split("-", 1)[-1]
                if cid in wanted:
                    try:
                        pq.read_metadata(p)
                    except (OSError, pa.ArrowInvalid):
                        continue
                    ids.add(cid)
        return ids

    # ------------------------------------------------------------------ one case
    def variant_columns(self, variant):
        """The case columns of a variant: the effective mass, airspeed, altitude, density and plant."""
        key = (variant.key(), variant.plant)
        hit = self._variant_columns.get(key)
        if hit is None:
            a = variant_aircraft(variant)
            hit = self._variant_columns[key] = {
                "center_pod_mass_kg": a.center_pod_mass_kg, "airspeed_m_per_s": a.flight.airspeed_m_per_s,
                "altitude_m": _nan(variant.altitude_m), "air_density_kg_per_m3": a.flight.air_density_kg_per_m3,
                "plant": "" if variant.plant is None else variant.plant.value}
        return hit

    def write(self, case, outcome):
        """Write one case's part (its rows with the case columns, or one row with its error)."""
        rows = outcome.get("rows") or {}
        n = len(next(iter(rows.values()))) if rows else 1
        cols = {"case_id": [case.case_id] * n, "case_index": [case.index] * n}
        for k, v in self.variant_columns(case.variant).items():
            cols[k] = [v] * n
        for k, v in case.detail.items():
            if k not in rows:
                cols[k] = [v] * n
        cols["status"] = [outcome["status"]] * n
        cols["error_type"] = [outcome.get("error_type") or ""] * n
        cols["error"] = [outcome.get("error") or ""] * n
        cols["error_time_s"] = [_nan(outcome.get("error_time_s"))] * n
        cols.update(rows)
        arrays = {k: _array(v) for k, v in cols.items()}
        meta = {k: outcome.get(k) for k in ("elapsed_s", "operating_point_s", "cached", "worker", "status",
                                            "error_type", "error")}
        table = pa.table(arrays).replace_schema_metadata({b"flexgust_case": json.dumps(meta, default=str)})
        _atomic_write_table(table, self.part_path(case))

    # ------------------------------------------------------------------ tables
    def metadata(self, analysis):
        return {METADATA_KEY: json.dumps({
            "analysis": analysis, "column_units": COLUMN_UNITS,
            "unit_note": "values are SI; '*' columns are in the unit of the row's 'unit' column",
            "campaign": self.campaign.settings(), "versions": versions()}, allow_nan=False)}

    def assemble(self, analysis):
        """(table, cases table) of ``analysis`` from its parts, in case order (None if no part)."""
        parts, logs = [], []
        for case in self.cases[analysis]:
            p = self.part_path(case)
            if not p.exists():
                continue
            t = pq.read_table(p)
            meta = json.loads(t.schema.metadata.get(b"flexgust_case", b"{}"))
            parts.append(t.replace_schema_metadata(None))
            logs.append({"case_id": case.case_id, "case_index": case.index, "status": meta.get("status"),
                         "error_type": meta.get("error_type") or "", "error": meta.get("error") or "",
                         "elapsed_s": _nan(meta.get("elapsed_s")),
                         "operating_point_s": _nan(meta.get("operating_point_s")),
                         "cached": bool(meta.get("cached")), "worker": meta.get("worker") or ""})
        if not parts:
            return None, None
        table = pa.concat_tables(parts, promote_options="permissive")
        table = table.replace_schema_metadata(self.metadata(analysis))
        log = pa.table({k: _array([r[k] for r in logs]) for k in logs[0]})
        return table, log

    def write_tables(self):
        """Assemble and write every analysis's table; {analysis: table}."""
        out = {}
        for analysis in self.cases:
            table, log = self.assemble(analysis)
            if table is None:
                continue
            _atomic_write_table(table, self.directory / f"{analysis}.parquet")
            _atomic_write_table(log, self.directory / f"{analysis}_cases.parquet")
            out[analysis] = table
        return out

    def write_derived(self, name, table, analysis):
        if table is not None and table.num_rows:
            _atomic_write_table(table.replace_schema_metadata(self.metadata(analysis)),
                                self.directory / f"{name}.parquet")


def _array(values):
    """A pyarrow array of one column (floats as float64, None as null)."""
    if values and all(isinstance(v, (bool, np.bool_)) for v in values):
        return pa.array([bool(v) for v in values], pa.bool_())
    if values and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values):
        return pa.array([int(v) for v in values], pa.int64())
    if values and all(isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
                      for v in values):
        return pa.array(np.asarray(values, dtype=float), pa.float64())
    if all(v is None or isinstance(v, str) for v in values):
        return pa.array(values, pa.string())
    return pa.array(values)


def read_table(path):
    """A campaign table and its description (the ``flexgust_campaign`` metadata as a dict)."""
    t = pq.read_table(path)
    meta = t.schema.metadata or {}
    return t, json.loads(meta.get(METADATA_KEY, b"{}"))
