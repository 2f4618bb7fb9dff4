"""JIT compilation of forms and expressions, safe against other jobs (and killed ones) sharing
the FFCx cache directory."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from dolfinx import jit as dolfinx_jit
from mpi4py import MPI


def jit(comm: MPI.Comm, compile_):
    """Run ``compile_`` (which JIT-compiles a form or expression) safely against other jobs and
    killed ones sharing the cache directory.

    DOLFINx compiles on rank 0 and then loads on the other ranks; FFCx marks a module being
    compiled by creating its ``.c`` file and waits (10 s by default) for a ``.c.cached`` marker
    that a process killed while compiling never writes. Here rank 0 holds an exclusive lock on
    the cache directory while it compiles, so any ``.c`` without its marker found under the
    lock is stale and removed; another job waits for the lock instead of timing out. The lock
    dies with its process.
    """
    lock = _lock_cache() if comm.rank == 0 else None
    try:
        return compile_()
    finally:
        if lock is not None:
            fcntl.flock(lock, fcntl.LOCK_UN)
            lock.close()


def _lock_cache():
    """Take the cache directory's exclusive lock (waiting for it) and remove stale modules."""
    cache = Path(dolfinx_jit.get_options()["cache_dir"])
    cache.mkdir(parents=True, exist_ok=True)
    lock = open(cache / "poroframe.lock", "w")
    fcntl.flock(lock, fcntl.LOCK_EX)
    names = set(os.listdir(cache))       # one listing: the cache holds thousands of files
    for name in names:
        if name.endswith(".c") and name + ".cached" not in names:
            (cache / name).unlink(missing_ok=True)
    return lock
