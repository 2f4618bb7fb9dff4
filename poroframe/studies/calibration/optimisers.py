"""The calibration optimisers (scipy.optimize) in normalised coordinates, registered by name: least squares, multi-start, differential evolution."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np


@dataclass(frozen=True)
class Optimiser:
    """A calibration optimiser, selected by ``[calibration] optimiser = NAME``:
    ``run(evaluations, z0)`` gives (the best result, every start's result)."""

    name: str
    description: str
    run: Callable[..., tuple[dict, list[dict]]]


def _step(z, j: int, h: float) -> float:
    return h if z[j] + h <= 1.0 else -h


def jacobian(ev, z: np.ndarray, columns: Sequence[int], r0: np.ndarray | None = None) -> np.ndarray:
    """Forward differences ∂r/∂z_j (backward where z_j + h > 1), the columns run in parallel."""
    h = ev.cal.table["fd_step"]
    points = []
    for j in columns:
        zj = np.array(z, dtype=float)
        step = _step(zj, j, h)
        zj[j] += step
        points.append((zj, step))
    for zj, _ in points:
        ev.submit(zj)
    r0 = ev.residuals(z) if r0 is None else r0
    return np.column_stack([(ev.residuals(zj) - r0) / step for zj, step in points])


def _embed(z_start, free):
    """The map from the free parameters' coordinates to a full point (the others from ``z_start``)."""
    def full(x):
        z = np.array(z_start, dtype=float)
        z[list(free)] = x
        return z
    return full


def least_squares_from(ev, z_start: np.ndarray, max_nfev: int | None = None) -> dict:
    """Bounded least squares (trust-region reflective) over the free parameters from ``z_start``,
    at most ``max_nfev`` residual evaluations (default: ``max_iterations``)."""
    from scipy.optimize import least_squares

    free = ev.cal.free
    n = len(ev.tg.t)
    h = ev.cal.table["fd_step"]
    full = _embed(z_start, free)
    max_nfev = max_nfev or ev.cal.table["max_iterations"]
    calls, ahead = [0], []

    def fun(x):
        z = full(x)
        for zj in ahead:            # the last point's Jacobian: a new point means its step was rejected
            ev.withdraw(zj)
        ahead.clear()
        done = ev.submit(z).done()  # first: the optimiser needs it before anything else
        calls[0] += 1               # the Jacobian's points alongside (speculative), unless no step follows
        for j in free if ev.parallel and calls[0] < max_nfev and not done else ():   # or z is on disk:
            # the step's verdict is then immediate, and a rejected one's points would already run
            zj = z.copy()
            zj[j] += _step(zj, j, h)
            ev.submit(zj, speculative=True)
            ahead.append(zj)
        return ev.residuals(z) / math.sqrt(n)

    def jac(x):
        return jacobian(ev, full(x), free) / math.sqrt(n)

    tol = ev.cal.table["tolerance"]
    x0 = np.clip(np.asarray(z_start, dtype=float)[list(free)], 0.0, 1.0)
    r = least_squares(fun, x0, jac=jac, bounds=(0.0, 1.0), method="trf", x_scale=1.0,
                      ftol=tol, xtol=tol, gtol=tol, max_nfev=max_nfev)
    return {"z": full(r.x), "rms": float(math.sqrt(2.0 * r.cost)), "nfev": int(r.nfev),
            "njev": int(r.njev or 0), "status": int(r.status), "message": str(r.message),
            "start": list(map(float, z_start))}


def least_squares(ev, z0: np.ndarray) -> tuple[dict, list[dict]]:
    r = least_squares_from(ev, z0)
    return r, [r]


def multistart(ev, z0: np.ndarray) -> tuple[dict, list[dict]]:
    """Least squares from ``z0`` and from ``starts`` scrambled Sobol points; the best kept."""
    from scipy.stats import qmc

    cal = ev.cal
    free = list(cal.free)
    sobol = qmc.Sobol(len(free), scramble=True, seed=cal.table["seed"]).random(cal.table["starts"])
    starts = [z0]
    for s in sobol:
        z = z0.copy()
        z[free] = s
        starts.append(z)
    with ThreadPoolExecutor(len(starts)) as pool:
        results = list(pool.map(lambda z: least_squares_from(ev, z), starts))
    return min(results, key=lambda r: r["rms"]), results


def differential_evolution(ev, z0: np.ndarray) -> tuple[dict, list[dict]]:
    """Differential evolution over the free parameters (a generation's points run at once), then
    least squares from its best point."""
    from scipy import optimize

    cal = ev.cal
    free = list(cal.free)
    full = _embed(z0, free)

    def cost(x):
        return float(np.mean(ev.residuals(full(x)) ** 2))

    def workers(f, xs):
        xs = list(xs)
        for x in xs:
            ev.submit(full(x))
        return [f(x) for x in xs]

    de = optimize.differential_evolution(cost, [(0.0, 1.0)] * len(free), popsize=cal.table["population"],
                                         maxiter=cal.table["generations"], seed=cal.table["seed"], polish=False,
                                         updating="deferred", workers=workers, init="sobol", x0=z0[free])
    r = least_squares_from(ev, full(de.x))
    r["global"] = {"method": "differential_evolution", "rms": float(math.sqrt(de.fun)), "nfev": int(de.nfev),
                   "z": list(map(float, full(de.x)))}
    return r, [r]


OPTIMISERS = {o.name: o for o in (
    Optimiser("least_squares", "bounded trust-region reflective least squares from the initial values",
              least_squares),
    Optimiser("multistart", "least squares from the initial point and `starts` Sobol points, the best kept",
              multistart),
    Optimiser("differential_evolution", "global differential evolution, polished by least squares",
              differential_evolution),
)}
