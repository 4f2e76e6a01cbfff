"""A disk cache of the set-up that is a pure function of its inputs: operating points, turbulence
kernels and the frequency-domain predictions a run is compared with.

Trimming, linearizing and decomposing the default aircraft takes about 3 s, and designing the
non-uniform turbulence kernels at dt = 0.01 s another 3-4 s; a one-hour ``flexgust simulate`` runs
in about 4 s.  Both set-up results depend only on their inputs (the aircraft; the turbulence
model, sigma, L, the strip positions, dt and the airspeed) and on the code that computes them, so
they are kept on disk and loaded (8 ms and about 0.2 s) when the same inputs come again; so is the
frequency-domain RMS prediction that ``flexgust simulate`` compares a run with (0.5-1 s; keyed by
:attr:`~flexgust_ros.analysis.operating_point.OperatingPoint.digest` and the plant's settings).

What makes a hit exact: the key is the SHA-256 of the pickled inputs, the digest of every
``.py`` file of this package, and the versions of Python, numpy, scipy and numba.  Any change of
the code or of a library is a miss, never a stale hit; equal keys need byte-equal pickled inputs.
A result loaded from the cache is the very object computed before (pickled with protocol 5), so
a simulation from a hit is bit for bit the one from a fresh solve.

Where: ``$FLEXGUST_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/flexgust_ros`` or
``~/.cache/flexgust_ros``.  ``FLEXGUST_CACHE_DIR=off`` turns the cache off (the test suite
does, so that its timings and failure paths are the uncached ones).  Entries are written to a
temporary file and renamed, so parallel writers (pytest workers, Dask workers, a node's retrim
child) never leave a torn file; an entry that cannot be read is rebuilt and rewritten.  The
directory is kept under :data:`MAX_BYTES` by removing the least recently used entries.  The
files are pickles: the cache directory must be as trusted as the code itself.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

ENV = "FLEXGUST_CACHE_DIR"
OFF = "off"
MAX_BYTES = 2 * 2**30
"""[B] Size kept in the cache directory (a non-uniform kernel set at dt = 0.01 s is 66 MB)."""
_SUFFIX = ".pickle"


def cache_dir() -> Path | None:
    """The cache directory, or None when ``$FLEXGUST_CACHE_DIR`` is ``off``."""
    given = os.environ.get(ENV, "").strip()
    if given.lower() == OFF:
        return None
    if given:
        return Path(given).expanduser()
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or Path.home() / ".cache"
    return Path(base) / "flexgust_ros"


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of every ``.py`` file of the package (path and bytes) and of the library versions."""
    import numpy
    import scipy

    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    try:
        import numba
        numba_version = numba.__version__
    except ImportError:
        numba_version = "none"
    h.update(f"{sys.version}|{numpy.__version__}|{scipy.__version__}|{numba_version}".encode())
    return h.hexdigest()


def entry_key(kind: str, inputs) -> str:
    """The file stem of ``inputs`` of ``kind``: ``kind-<sha256>``."""
    h = hashlib.sha256(code_digest().encode())
    h.update(kind.encode())
    h.update(pickle.dumps(inputs, protocol=5))
    return f"{kind}-{h.hexdigest()}"


def cached(kind: str, inputs, build):
    """``build()``, or what an earlier ``build()`` with the same ``kind`` and ``inputs`` returned.

    Returns ``(value, hit)``.  Errors of ``build`` propagate and nothing is stored; a cache that
    cannot be read or written (a read-only home, a full disk) costs the build, never the result.
    """
    where = cache_dir()
    if where is None:
        return build(), False
    path = where / (entry_key(kind, inputs) + _SUFFIX)
    try:
        with open(path, "rb") as f:
            value = pickle.load(f)
        os.utime(path)  # recently used: kept by the size bound
        return value, True
    except Exception:  # none yet, or a torn or foreign file: built and written below
        pass
    # the value returned is the stored one read back, so that the first run and every later one
    # use the very same object (some objects pickle a few bytes differently before a round trip,
    # which would make keys derived from them, such as OperatingPoint.digest, miss once)
    data = pickle.dumps(build(), protocol=5)
    _store(where, path, data)
    return pickle.loads(data), False


def _store(where: Path, path: Path, data: bytes) -> None:
    try:
        where.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem[:40]}.", suffix=".tmp", dir=where)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _trim(where)
    except OSError:
        pass


def _trim(where: Path, max_bytes: int = MAX_BYTES) -> None:
    """Remove the least recently used entries (and temporaries older than an hour) above ``max_bytes``."""
    entries = []
    now = time.time()
    for p in where.iterdir():
        try:
            st = p.stat()
        except OSError:
            continue
        if p.suffix == ".tmp" and now - st.st_mtime > 3600:
            p.unlink(missing_ok=True)
        elif p.suffix == _SUFFIX:
            entries.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in entries)
    for _, size, p in sorted(entries):
        if total <= max_bytes:
            break
        p.unlink(missing_ok=True)
        total -= size
