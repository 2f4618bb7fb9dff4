"""Running the space–time runs: ``poroframe run`` subprocesses, stopped and resumed across sessions.

Each run is a ``poroframe run`` subprocess in its own work directory (``store.run_dir``) with a
checkpoint every ``--checkpoint-steps`` steps; a run found there interrupted (a checkpoint and no
completed run.json) continues with ``poroframe run --resume``. When the budget ends the running run
gets SIGUSR1 (poroframe.run.signals: stop after this step, checkpoint; exit status 3; mpirun forwards
it to every rank), so that the next session resumes it. SIGINT/SIGTERM to the driver do the same, and
so does the driver's death by any signal (the child's parent-death signal, Linux); a run that does not
exit within ``--grace-s`` after the signal is killed (its process group) and resumes from its last
scheduled checkpoint. The driver exits 3 while selected runs are left, 0 when none are. A failed run
is not retried without ``--retry-failed``.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time as _time
from pathlib import Path
from typing import Sequence

from poroframe.checkpoint_format import newest_good
from .runs import BASE_SCENARIO, ROOT, Run, extra_overrides, run_overrides
from .store import (append_segment, collect, keep_partial, partial_path, read_json, result_paths, run_dir,
                    state_of)
from .cost import affordable, budget_decision, estimates, order_by_cost

RESUMABLE_TABLES = ("solver", "checkpoint")   # the tables `poroframe run --resume --set` accepts
STOP_SIGNAL = signal.SIGUSR1   # forwarded by mpirun; poroframe stops after the step, checkpointed


class Stopper:
    """SIGINT/SIGTERM to the driver: pass STOP_SIGNAL on to the running run and start nothing more."""

    def __init__(self):
        self.requested, self.child = False, None

    def __enter__(self):
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)

    def _handle(self, signum, frame):
        self.requested = True
        self.stop_child()

    def stop_child(self):
        if self.child is not None and self.child.poll() is None:
            os.killpg(self.child.pid, STOP_SIGNAL)


def _detach() -> None:
    """In the child before exec: its own process group (signals reach every rank) and, on Linux,
    STOP_SIGNAL when the driver dies (even by SIGKILL), so that no run goes on unwatched."""
    os.setsid()
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(STOP_SIGNAL))    # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def resume_command(d: Path, ranks: int, extra: Sequence[str]) -> list[str]:
    """``poroframe run --resume d`` on ``ranks`` ranks with the ``extra`` overrides it accepts (a
    resumed run keeps its scenario; only its solver and checkpoint keys may change)."""
    cmd = [sys.executable, "-m", "poroframe.cli", "run", "--resume", str(d), "--quiet"]
    for s in extra:
        if s.split("=", 1)[0].split(".", 1)[0] in RESUMABLE_TABLES:
            cmd += ["--set", s]
    return on_ranks(cmd, ranks)


def command(run: Run, scenario: Path, d: Path, resume: bool, checkpoint_steps: int, extra: Sequence[str]) -> list[str]:
    if resume:
        return resume_command(d, run.ranks, extra)
    cmd = [sys.executable, "-m", "poroframe.cli", "run", str(scenario), "--quiet", "--overwrite", "--out", str(d)]
    for s in (*run_overrides(run, checkpoint_steps), *extra):
        cmd += ["--set", s]
    return on_ranks(cmd, run.ranks)


def on_ranks(cmd: list[str], ranks: int) -> list[str]:
    return ["mpirun", "-n", str(ranks), *cmd] if ranks > 1 else cmd


def execute(run: Run, args, deadline: float, stopper: Stopper) -> int:
    """One segment of a run (new or resumed); stopped by STOP_SIGNAL at ``deadline``. Exit status."""
    d = run_dir(Path(args.work), run)
    resume = state_of(run, Path(args.work), Path(args.results)) == "resume"
    d.parent.mkdir(parents=True, exist_ok=True)
    scenario = ROOT / "scenarios" / BASE_SCENARIO.format(n=run.set)
    cmd = command(run, scenario, d, resume, args.checkpoint_steps, extra_overrides(run, args.set or []))
    t0 = _time.monotonic()
    rc = watched(cmd, d.parent / f"{run.name}.driver.log", deadline, stopper, args.grace_s)
    if d.exists():
        append_segment(d, read_json(d / "run.json") or {}, _time.monotonic() - t0, rc)
    return rc


def watched(cmd: Sequence[str], log_path: Path, deadline: float, stopper: Stopper, grace_s: float) -> int:
    """Run ``cmd`` (a run's segment) in its own process group, its output appended to ``log_path``;
    STOP_SIGNAL at ``deadline`` (monotonic clock) or when the driver is stopped, SIGKILL of every
    rank ``grace_s`` after that if it has not exited. Its exit status."""
    with open(log_path, "a") as log:
        log.write(f"\n$ {' '.join(cmd)}\n")
        log.flush()
        stopper.child = proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                                preexec_fn=_detach, env=dict(os.environ, OMP_NUM_THREADS="1"))
        signalled = None
        while proc.poll() is None:
            now = _time.monotonic()
            if signalled is None and (now >= deadline or stopper.requested):
                stopper.stop_child()
                signalled = now
            elif signalled is not None and now - signalled > grace_s:
                os.killpg(proc.pid, signal.SIGKILL)      # every rank: the process group
                proc.wait()
            _time.sleep(0.5)
        stopper.child = None
    return proc.returncode


def cmd_run(runs: Sequence[Run], refs: set[Run], args) -> int:
    work, results = Path(args.work), Path(args.results)
    budget = args.budget_minutes * 60 if args.budget_minutes else math.inf
    t_end = _time.monotonic() + budget
    for r in runs:
        if state_of(r, work, results) == "collect":
            collect(r, work, results, r in refs)
    states = {r: state_of(r, work, results) for r in runs}     # once: a resumable state checksums its checkpoint
    for r in runs:
        if states[r] == "damaged":
            print(f"space_time: {r.folder}/{r.name}: left out: no good checkpoint in {run_dir(work, r)} "
                  f"({'; '.join(newest_good(run_dir(work, r)))}); move it away to start the run again", flush=True)
    todo = [r for r in runs if states[r] in ("new", "resume") or (args.retry_failed and states[r] == "failed")]
    est = estimates(todo, args)
    todo = affordable(todo, refs, est, args.max_hours)
    with Stopper() as stopper:
        for r in order_by_cost(todo, est):
            left = t_end - _time.monotonic()
            decision = budget_decision(est[r], left - args.grace_s, args.partial)
            if stopper.requested or decision == "stop":
                why = "stop requested" if stopper.requested else \
                    f"estimate {est[r] / 60:.1f} min, {max(left, 0) / 60:.1f} min of the budget left"
                print(f"space_time: stopping before {r.folder}/{r.name} ({why})", flush=True)
                break
            if args.retry_failed:
                result_paths(results, r)[1].unlink(missing_ok=True)
            print(f"space_time: {r.folder}/{r.name}: {state_of(r, work, results)}, estimate "
                  f"{est[r] / 60:.1f} min{' (partial)' if decision == 'partial' else ''}", flush=True)
            if decision == "partial":
                print(f"space_time: it will be stopped at the budget's end; its checkpoint stays in {args.work}: "
                      "that folder must survive until the next session for it to resume", flush=True)
            rc = execute(r, args, t_end - args.grace_s, stopper)
            info = read_json(run_dir(work, r) / "run.json") or {}
            if info.get("status") in ("completed", "failed"):     # killed: stays "running", resumable
                rec = collect(r, work, results, r in refs)
                print(f"space_time: {r.folder}/{r.name}: {rec['status']}, wall {rec['wall_time_s']:.0f} s", flush=True)
            else:
                until = keep_partial(r, work, results)
                print(f"space_time: {r.folder}/{r.name}: {info.get('status')} (exit {rc}); resumable"
                      + (f"; its probes up to t = {until:g} s kept in {partial_path(results, r)}" if until else ""),
                      flush=True)
            if decision == "partial":
                break
    left = [r for r in todo if state_of(r, work, results) in ("new", "resume")]
    print(f"space_time: {len(left)} of the selected runs left" + (" (run this again to continue)" if left else ""))
    return 3 if left else 0


def cmd_plan(runs: Sequence[Run], refs: set[Run], args) -> int:
    est = estimates(runs, args)
    runs = affordable(runs, refs, est, args.max_hours)
    states = {r: state_of(r, Path(args.work), Path(args.results)) for r in runs}
    total = 0.0
    print(f"{'run':34s} {'state':8s} estimate")
    for r in order_by_cost(runs, est):
        if states[r] in ("new", "resume"):
            total += est[r]
        mark = " (reference)" if r in refs else ""
        print(f"{r.folder + '/' + r.name:34s} {states[r]:8s} {_hours(est[r])}{mark}")
    counts = {s: list(states.values()).count(s) for s in sorted(set(states.values()))}
    print(f"{len(runs)} runs: {counts}; still to run: about {_hours(total)} (estimate, 1 run at a time)")
    return 0


def _hours(s: float) -> str:
    return f"{s / 3600:.2f} h" if s >= 3600 else f"{s / 60:.1f} min"
