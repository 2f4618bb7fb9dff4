"""The JIT cache lock (poroframe.fem.compilation): which modules without a marker are killed
compilations (old ones, and those a lock holder that died started) and which another process may
still be compiling (kept); the holder record in the lock file, written while held and emptied after;
a real holder killed by SIGKILL while it compiles."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from poroframe.fem.compilation import LOCK_NAME, STALE_AFTER_S, _lock_cache, _release, jit, stale_modules

SO = ".cpython-312-x86_64-linux-gnu.so"


def test_a_marked_module_is_never_stale():
    names = ["a.c", "a.c.cached", "a" + SO]
    assert stale_modules(names, {"a.c": 0.0}, now=1e9, died_at=0.0) == []


def test_an_unmarked_module_is_stale_only_when_all_its_files_are_old():
    now = 1e6
    names = ["young.c", "old.c", "busy.c", "busy.o"]
    mtime = {"young.c": now - 60.0, "old.c": now - STALE_AFTER_S - 1.0,
             "busy.c": now - STALE_AFTER_S - 1.0, "busy.o": now - 5.0}     # its compiler still writes
    assert stale_modules(names, mtime, now) == ["old.c"]
    assert stale_modules(names, mtime, now, stale_after_s=30.0) == ["old.c", "young.c"]
    assert stale_modules(names, mtime, now, stale_after_s=2 * STALE_AFTER_S) == []


def test_the_modules_a_dead_holder_started_are_stale_and_the_others_kept():
    now = 1e6
    names = ["before.c", "during.c", "during.o"]
    mtime = {"before.c": now - 100.0, "during.c": now - 30.0, "during.o": now - 29.0}
    assert stale_modules(names, mtime, now, died_at=now - 40.0) == ["during.c"]
    assert stale_modules(names, mtime, now, died_at=None) == []


def test_the_lock_records_its_holder_and_sweeps_only_what_is_stale(tmp_path):
    old = tmp_path / "old.c"
    old.write_text("")
    os.utime(old, (time.time() - STALE_AFTER_S - 60.0,) * 2)
    busy = tmp_path / "busy.c"           # another process compiling without the lock
    busy.write_text("")
    done = tmp_path / "done.c"
    done.write_text("")
    (tmp_path / "done.c.cached").write_text("")
    os.utime(done, (0.0, 0.0))
    lock = _lock_cache(tmp_path)
    record = json.loads((tmp_path / LOCK_NAME).read_text())
    assert record["pid"] == os.getpid() and abs(record["started"] - time.time()) < 60.0
    _release(lock)
    assert (tmp_path / LOCK_NAME).read_text() == ""
    assert not old.exists() and busy.exists() and done.exists()


def test_a_holder_killed_while_compiling_leaves_its_modules_to_be_swept(tmp_path):
    """A process takes the lock, starts a module (its .c, no marker) and is killed (SIGKILL): the
    next holder removes that module, keeps a young one started before it took the lock (another
    process's), and a compilation through ``jit`` then runs with the lock."""
    before = tmp_path / "other.c"
    before.write_text("")
    os.utime(before, (time.time() - 120.0,) * 2)
    code = ("import os, signal, sys\nfrom pathlib import Path\n"
            "from poroframe.fem.compilation import _lock_cache\n"
            "cache = Path(sys.argv[1]); _lock_cache(cache)\n"
            "(cache / 'mine.c').write_text('int x;')\n"
            "os.kill(os.getpid(), signal.SIGKILL)\n")
    p = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == -9, p.stderr
    assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] != os.getpid()
    lock = _lock_cache(tmp_path)
    _release(lock)
    assert not (tmp_path / "mine.c").exists() and before.exists()


def test_jit_releases_the_lock_when_the_compilation_fails(tmp_path, monkeypatch):
    from mpi4py import MPI

    from poroframe.fem import compilation

    monkeypatch.setattr(compilation.dolfinx_jit, "get_options", lambda: {"cache_dir": str(tmp_path)})

    def fails():
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
        raise ValueError("no such form")

    with pytest.raises(ValueError, match="no such form"):
        jit(MPI.COMM_SELF, fails)
    assert (tmp_path / LOCK_NAME).read_text() == ""
    assert jit(MPI.COMM_SELF, lambda: 42) == 42
