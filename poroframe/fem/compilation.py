"""JIT compilation of forms and expressions, safe against other jobs (and killed ones) sharing
the FFCx cache directory."""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path
from typing import Iterable, Mapping

from dolfinx import jit as dolfinx_jit
from mpi4py import MPI

LOCK_NAME = "poroframe.lock"
STALE_AFTER_S = 3600.0      # s: an unmarked module none of whose files changed for this long is a
                            # killed compilation, whoever compiled it (FFCx compiles a form in seconds)
CLOCK_SLACK_S = 2.0         # s: file times against the holder's start (file systems round mtimes)


def jit(comm: MPI.Comm, compile_):
    """Run ``compile_`` (which JIT-compiles a form or expression) safely against other jobs and
    killed ones sharing the cache directory.

    DOLFINx compiles on rank 0 and then loads on the other ranks; FFCx marks a module being
    compiled by creating its ``.c`` file and waits (10 s by default) for a ``.c.cached`` marker
    that a process killed while compiling never writes. Here rank 0 holds an exclusive lock on
    the cache directory while it compiles, and writes in the lock file who holds it and since when
    (emptied when it is done). A job that takes the lock and finds a holder written there knows
    that the holder died while compiling: the modules without a marker that it started are stale
    and removed (:func:`stale_modules`), as is any module without a marker untouched for
    ``STALE_AFTER_S``. A module another process is compiling without the lock (a plain DOLFINx
    script sharing the cache) is left alone. Another job waits for the lock instead of timing out.
    The lock dies with its process.
    """
    lock = _lock_cache() if comm.rank == 0 else None
    try:
        return compile_()
    finally:
        if lock is not None:
            _release(lock)


def stale_modules(names: Iterable[str], mtime: Mapping[str, float], now: float,
                  died_at: float | None = None, stale_after_s: float = STALE_AFTER_S) -> list[str]:
    """The ``.c`` files of ``names`` (a cache directory's listing) that are killed compilations.

    A ``.c`` with its ``.c.cached`` marker is compiled. One without is stale when every file of
    its module (``mtime``: [s] of ``MODULE.*`` files) is older than ``stale_after_s``, or when it
    changed after ``died_at`` [s], the start of a lock holder that died while compiling (so it
    started it). Otherwise another process may be compiling it: it is kept.
    """
    modules = unmarked(names)
    newest: dict[str, float] = {}
    for n, t in mtime.items():
        stem = n.split(".", 1)[0]
        if stem in modules:
            newest[stem] = max(newest.get(stem, -float("inf")), t)
    out = []
    for m in sorted(modules):
        t = newest.get(m, -float("inf"))
        if now - t > stale_after_s or (died_at is not None and t >= died_at - CLOCK_SLACK_S):
            out.append(m + ".c")
    return out


def unmarked(names: Iterable[str]) -> set[str]:
    """The modules of a cache listing whose ``.c`` has no ``.c.cached`` marker."""
    names = set(names)
    return {n[: -len(".c")] for n in names if n.endswith(".c") and n + ".cached" not in names}


def _died_at(text: str) -> float | None:
    """When the holder recorded in the lock file started [s] (None: empty, its holder finished; 0
    for a record torn by its holder's death, so that every unmarked module is suspect)."""
    if not text.strip():
        return None
    try:
        started = json.loads(text).get("started")
    except (ValueError, AttributeError):
        return 0.0
    return float(started) if isinstance(started, (int, float)) else 0.0


def _lock_cache(cache: Path | None = None):
    """Take the cache directory's exclusive lock (waiting for it), remove stale modules and write
    this process in the lock file."""
    cache = Path(cache if cache is not None else dolfinx_jit.get_options()["cache_dir"])
    cache.mkdir(parents=True, exist_ok=True)
    lock = open(cache / LOCK_NAME, "a+")
    fcntl.flock(lock, fcntl.LOCK_EX)
    lock.seek(0)
    died_at = _died_at(lock.read())
    names = os.listdir(cache)            # one listing: the cache holds thousands of files
    suspects = unmarked(names)
    mtime = {}
    for n in names:
        if n.split(".", 1)[0] in suspects:
            try:
                mtime[n] = os.stat(cache / n).st_mtime
            except FileNotFoundError:
                pass
    for name in stale_modules(names, mtime, time.time(), died_at):
        (cache / name).unlink(missing_ok=True)
    lock.seek(0)
    lock.truncate()
    lock.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}))
    lock.flush()
    return lock


def _release(lock) -> None:
    """Empty the holder record (this compilation finished) and release the lock."""
    lock.seek(0)
    lock.truncate()
    lock.flush()
    fcntl.flock(lock, fcntl.LOCK_UN)
    lock.close()
