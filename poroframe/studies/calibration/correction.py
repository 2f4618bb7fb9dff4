"""Multi-fidelity calibration: the fit runs a cheap (coarse) discretisation, corrected by how far a
fine one is from it at the current optimum.

With ``fine_set`` (overrides of a finer discretisation) and ``corrections = K``, a calibration
iterates a zeroth-order output correction ("defect correction", output space mapping):

    δ_k(t) = s_f(t; z_k) − s_c(t; z_k)                    [probe unit]
    z_{k+1} = argmin_z Σ_i ((s_c(t_i; z) + δ_k(t_i) − m(t_i)) / w_i)²

s_c and s_f the probe of the coarse and the fine runs, z_0 the plain (uncorrected) fit, m the
target's median, w its weights. One fine run per correction; every coarse run is an ordinary
evaluation (``evals/``), shared by all corrections. It stops when no parameter moves by more
than ``correction_tolerance`` (normalised coordinates) or after K corrections, and the fine model
is run at the last point and reported.

Its fixed point z* has r_f(z*) = r_c(z*) + δ and J_c(z*)ᵀ r_f(z*) = 0: the fine model's residual
at a point where the *coarse* model's gradient vanishes. That is the fine optimum where the two
models' Jacobians agree; the fine model's own gradient is not computed (p fine runs per
iteration). The report therefore gives the fine RMSE at the first and the last point, measured,
not assumed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poroframe.errors import ScenarioError, SolveError
from poroframe.studies import overrides
from poroframe.studies.batch import message_of, raise_if_interrupted, run_point

COLUMNS = ("time", "discrepancy")      # s from the end of the stabilisation; probe unit


@dataclass(frozen=True, eq=False)
class Discrepancy:
    """δ(t) at times ``t`` [s from the end of the stabilisation], interpolated linearly between."""

    t: np.ndarray
    d: np.ndarray
    source: str = ""

    def on(self, t) -> np.ndarray:
        return np.interp(t, self.t, self.d)

    def rms_on(self, t) -> float:
        return float(np.sqrt(np.mean(self.on(t) ** 2)))


def between(fine: tuple[np.ndarray, np.ndarray], coarse: tuple[np.ndarray, np.ndarray], source: str = "") \
        -> Discrepancy:
    """fine − coarse on the union of both curves' times over their common span (both curves are
    (time, values), linear between their samples)."""
    (tf, yf), (tc, yc) = fine, coarse
    lo, hi = max(tf[0], tc[0]), min(tf[-1], tc[-1])
    t = np.union1d(tf, tc)
    t = t[(t >= lo) & (t <= hi)]
    return Discrepancy(t, np.interp(t, tf, yf) - np.interp(t, tc, yc), source)


def write(path: Path, disc: Discrepancy) -> None:
    """The discrepancy as a CSV (``time,discrepancy``), written whole or not at all."""
    from poroframe.run.output import atomic_write

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    lines = [",".join(COLUMNS)] + [f"{t!r},{d!r}" for t, d in zip(map(float, disc.t), map(float, disc.d))]
    atomic_write(Path(path), "\n".join(lines) + "\n")


def check_fine_set(fine_set: tuple[str, ...], keys: set[str], where: str) -> None:
    """The fine overrides may change the discretisation only: never a fitted parameter's key."""
    clash = sorted({s.split("=", 1)[0].strip() for s in fine_set} & keys)
    if clash:
        raise ScenarioError(where, "calibration.fine_set", f"sets the fitted parameter key(s) {', '.join(clash)}; "
                            "fine_set may change only the discretisation (mesh, steps, solver)")


def fine_dir(out: Path, k: int) -> Path:
    """The fine run at the point of correction ``k`` (k = number of corrections before it)."""
    return Path(out) / "fine" / f"{k:02d}"


def run_fine(cal, values, run_dir: Path, registry=None) -> Path:
    """The fine discretisation (``set`` then ``fine_set``) at parameter ``values``, unless it ended;
    RunStopped if a stop signal stopped it, SolveError if it failed (the correction needs it)."""
    sets = overrides.at_point(list(cal.sets) + list(cal.fine_sets), cal.parameters, values)
    status = run_point(cal.scenario, sets, run_dir, in_process=cal.table["jobs"] == 0,
                       ranks=cal.table["fine_ranks"], registry=registry)
    raise_if_interrupted([status], f"fine run {run_dir}", "run the calibration again to go on")
    if status != "completed":
        raise SolveError(f"fine run {run_dir} failed, so the fit cannot be corrected there: "
                         f"{message_of(run_dir)[-500:]}")
    return run_dir


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r ** 2)))


def at(ev, z) -> dict:
    """A point as an optimiser's result (no optimisation): its point and objective RMS."""
    z = np.asarray(z, dtype=float)
    return {"z": z, "rms": _rms(ev.residuals(z)), "nfev": 1, "status": 0, "message": "the initial values, not "
            "fitted (correct_from = \"initial\")", "start": list(map(float, z))}


def correct(ev, out: Path, best: dict, registry=None, log=None) -> tuple[dict, list[dict]]:
    """Correct the plain fit ``best`` by fine runs (the module's iteration): (the last corrected
    least-squares result, one record per fine run: its point, the fine and the coarse RMSE there,
    and for each correction made from it the discrepancy's RMS, the corrected fit's RMSE and the
    step). Leaves ``ev.discrepancy`` at the last δ used, so the caller's residuals at the result
    are the corrected ones. Resumable: fine runs and evaluations on disk are replayed."""
    from poroframe.studies.calibration.evaluations import residuals_of, simulated
    from poroframe.studies.calibration.optimisers import least_squares_from

    cal, probe, free = ev.cal, ev.cal.table["probe"], list(ev.cal.free)
    records: list[dict] = []
    z, converged = np.asarray(best["z"], dtype=float), False
    for k in range(cal.table["corrections"] + 1):
        fine, coarse = run_fine(cal, ev.values(z), fine_dir(out, k), registry), ev.run_dir(z)
        record = {"correction": k, **dict(zip(cal.names, map(float, ev.values(z)))),
                  "fine_rmse": _rms(residuals_of(fine, cal, ev.tg, ev.w)),
                  "coarse_rmse": _rms(residuals_of(coarse, cal, ev.tg, ev.w))}
        records.append(record)
        if converged or k == cal.table["corrections"]:
            break                       # the fine model at the last point: measured, not assumed
        disc = between(simulated(fine, probe), simulated(coarse, probe), str(fine))
        write(Path(out) / "corrections" / f"{k:02d}.csv", disc)
        ev.discrepancy = disc
        new = least_squares_from(ev, z, cal.table["correction_iterations"] or None)
        step = float(np.max(np.abs(np.asarray(new["z"], dtype=float)[free] - z[free])))
        record |= {"discrepancy_rms": disc.rms_on(ev.tg.t), "corrected_fit_rmse": new["rms"], "step": step,
                   "corrected_fit_evaluations": new["nfev"], "corrected_fit_stop": new["message"]}
        if log:
            log(f"correction {k}: fine RMSE {record['fine_rmse']:.3f}, coarse {record['coarse_rmse']:.3f} at its "
                f"point; discrepancy {record['discrepancy_rms']:.3f} RMS; corrected fit {new['rms']:.3f}, "
                f"step {step:.2g}")
        best, z, converged = new, np.asarray(new["z"], dtype=float), step < cal.table["correction_tolerance"]
    return best, records
