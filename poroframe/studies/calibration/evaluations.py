"""The model runs of a calibration: each point a results directory, cached on disk, run ``jobs`` at a time, and its residuals."""

from __future__ import annotations

import json
import math
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

from poroframe.core import scenario as sc
from poroframe.errors import ScenarioError
from poroframe.run.output import atomic_write
from poroframe.studies import overrides, scheduler
from poroframe.studies.batch import message_of, raise_if_interrupted, run_point, status_of
from poroframe.studies.ranges import to_values

PENALTY = 1000.0                    # the residual of a failed evaluation [probe unit]
SAME_POINT = 1e-12                  # normalised coordinates closer than this are one point (round-off)


def _iqr_weights(tg) -> np.ndarray:
    iqr = tg.q75 - tg.q25
    return np.maximum(iqr / np.mean(iqr), 0.1)


# objective -> the residual weights w_k of a target: r_k = (s(t_k) − m(t_k)) / w_k
OBJECTIVES = {
    "rmse": lambda tg: np.ones_like(tg.t),
    "iqr_weighted": _iqr_weights,       # where the recordings disagree counts less
}


def weights(cal, tg) -> np.ndarray:
    """The residual weights of the calibration's objective."""
    return OBJECTIVES[cal.table["objective"]](tg)


def simulated(run_dir: Path, probe: str) -> tuple[np.ndarray, np.ndarray]:
    """(time from the end of the stabilisation [s], probe values) of a completed run."""
    from poroframe.run.output import read_csv

    header, data = read_csv(Path(run_dir) / "probes.csv")
    if probe not in header:
        raise ScenarioError(str(run_dir), "calibration.probe", f"no probe {probe!r}; probes: {', '.join(header[1:])}")
    shift = sc.read_toml(Path(run_dir) / "scenario.toml").get("time", {}).get("stabilisation", 0.0)
    t, y = data[:, 0] - shift, data[:, header.index(probe)]
    ok = np.isfinite(y)
    return t[ok], y[ok]


def residuals_of(run_dir: Path, cal, tg, w: np.ndarray, discrepancy=None) -> np.ndarray:
    """r_k = (s(t_k) + δ(t_k) − m(t_k)) / w_k, δ a multi-fidelity correction (correction.py; none:
    0); PENALTY everywhere if the run did not complete."""
    if status_of(run_dir) != "completed":
        return np.full(len(tg.t), PENALTY)
    t, y = simulated(run_dir, cal.table["probe"])
    s = np.interp(tg.t, t, y) + (discrepancy.on(tg.t) if discrepancy is not None else 0.0)
    return (s - tg.median) / w


class Evaluations:
    """Runs of the model at points z (all parameters), cached on disk and in memory, ``jobs`` at a
    time, or on Slurm every point submitted since the last array as one array, run once a result
    is needed (an optimiser step's point and its finite-difference points, a generation);
    thread-safe (multi-start runs its starts in threads)."""

    def __init__(self, cal, out: Path, tg, registry=None, log=None):
        self.cal, self.out, self.tg, self.registry, self.log = cal, out, tg, registry, log
        self.w = weights(cal, tg)
        self.lock = threading.Lock()
        self.slurm = cal.scheduler.slurm
        self.parallel = cal.table["jobs"] > 0 or self.slurm is not None   # submit points ahead of need
        self.batch: list[tuple[tuple, Path, Future]] = []                 # for the next array
        self.array_lock = threading.Lock()
        self.pool = ThreadPoolExecutor(max(cal.table["jobs"], 1))
        self.futures: dict[tuple, Future] = {}
        self.discrepancy = None         # the multi-fidelity correction δ the residuals include (correction.py)
        self.speculative: set[tuple] = set()    # keys submitted ahead of need, not asked for since
        self.index: dict[tuple, int] = {}
        (out / "evals").mkdir(parents=True, exist_ok=True)
        for f in sorted((out / "evals").glob("*.json")):
            point = json.loads(f.read_text())
            self.index[tuple(point["z"])] = int(f.stem)

    @staticmethod
    def key(z) -> tuple:
        return tuple(float(v) for v in np.clip(z, 0.0, 1.0))

    def values(self, z) -> np.ndarray:
        return to_values(self.cal.parameters, z)

    def sets(self, z) -> list[str]:
        return overrides.at_point(self.cal.sets, self.cal.parameters, self.values(z))

    def _on_disk(self, key: tuple) -> tuple:
        """The point on disk that ``key`` is up to round-off (every normalised coordinate within
        ``SAME_POINT``: values written to a file and read back), else ``key``."""
        if key in self.index:
            return key
        return next((k for k in self.index if max(abs(a - b) for a, b in zip(k, key)) <= SAME_POINT), key)

    def submit(self, z, speculative: bool = False) -> Future:
        """Start (or find) the run of point z; ``speculative``: ahead of need (a Jacobian's points
        beside its point), so :meth:`withdraw` may cancel it while it waits."""
        key = self.key(z)
        with self.lock:
            key = self._on_disk(key)
            if not speculative:
                self.speculative.discard(key)
            if key in self.futures:
                return self.futures[key]
            if key not in self.index:
                i = max(self.index.values(), default=-1) + 1
                self.index[key] = i
                atomic_write(self.out / "evals" / f"{i:05d}.json", json.dumps(
                    {"z": list(key), "values": dict(zip(self.cal.names, map(float, self.values(key))))}) + "\n")
            run_dir = self.out / "evals" / f"{self.index[key]:05d}"
            future: Future = Future()
            if status_of(run_dir) in ("completed", "failed"):
                future.set_result(run_dir)
            elif self.slurm is not None:
                self.batch.append((key, run_dir, future))
            elif self.cal.table["jobs"] == 0:
                future.set_result(self._run(key, run_dir))
            else:
                future = self.pool.submit(self._run, key, run_dir)
                if speculative:
                    self.speculative.add(key)
            self.futures[key] = future
            return future

    def withdraw(self, z) -> bool:
        """Cancel the run of a point submitted ahead of need and not asked for since, if it has not
        started (the step it was for was rejected): whether it was. It runs if asked for later."""
        with self.lock:
            key = self._on_disk(self.key(z))
            future = self.futures.get(key)
            if key in self.speculative and future is not None and future.cancel():
                del self.futures[key]
                self.speculative.discard(key)
                return True
        return False

    def _run(self, key, run_dir: Path) -> Path:
        status = run_point(self.cal.scenario, self.sets(key), run_dir, in_process=self.cal.table["jobs"] == 0,
                           ranks=self.cal.table["ranks"], registry=self.registry)
        raise_if_interrupted([status], f"evaluation {run_dir}",     # not a result, never scored
                             "run the calibration again to go on (it is started again)")
        return run_dir

    def run_dir(self, z) -> Path:
        future = self.submit(z)
        if not future.done() and self.slurm is not None:
            self.flush()
        return future.result()

    def flush(self) -> None:
        """Run the points submitted since the last array as one Slurm array (one at a time)."""
        with self.array_lock:
            with self.lock:
                batch, self.batch = self.batch, []
            if not batch:
                return                  # taken by the array that just ended
            points = [scheduler.Point(int(run_dir.name), tuple(self.sets(key))) for key, run_dir, _ in batch]
            try:
                scheduler.run_points(self.out, "evals", self.cal.scenario, points, self.slurm, log=self.log)
            except BaseException as e:
                for *_, future in batch:
                    future.set_exception(e)
                raise
            for _, run_dir, future in batch:
                future.set_result(run_dir)

    def residuals(self, z) -> np.ndarray:
        """r_k = (s(t_k) + δ(t_k) − m(t_k)) / w_k (δ: ``discrepancy``, if any); PENALTY everywhere
        if the run failed."""
        return residuals_of(self.run_dir(z), self.cal, self.tg, self.w, self.discrepancy)

    def rows(self) -> list[dict]:
        """One row per evaluation on disk: values, objective RMS (with the correction δ, if any),
        status, message."""
        out = []
        for key, i in sorted(self.index.items(), key=lambda kv: kv[1]):
            run_dir = self.out / "evals" / f"{i:05d}"
            status = status_of(run_dir) or "missing"
            rmse = (float(np.sqrt(np.mean(residuals_of(run_dir, self.cal, self.tg, self.w, self.discrepancy) ** 2)))
                    if status == "completed" else math.nan)
            out.append({"index": i, **dict(zip(self.cal.names, map(float, self.values(key)))),
                        "objective_rms": rmse, "status": status,
                        "message": "" if status == "completed" else message_of(run_dir)[-300:].replace("\n", " ")})
        return out
