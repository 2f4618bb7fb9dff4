"""What a calibration's optimum says: linearised uncertainty, identifiability and fit metrics."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from poroframe.studies.ranges import spans

DETERMINED = 0.25                   # 1.96·SE below this fraction of the range: determined


def uncertainty(cal, r: np.ndarray, J_z: np.ndarray, columns: Sequence[int]) -> dict:
    """Linearised covariance of the parameters ``columns`` (transformed units) from the
    residuals ``r`` and their Jacobian ``J_z`` (∂r/∂z over those columns).

    cov(θ) = s² (JᵀJ)⁻¹ (1 + ρ)/(1 − ρ), J = ∂r/∂θ, s² = Σr²/(n − p), ρ the lag-1
    autocorrelation of the residuals (the AR(1) effective sample size: the residuals of a smooth
    model against a smooth median are strongly correlated in time). Also the singular values and
    vectors of J_z/√n (flat directions) and the correlation matrix.
    """
    _, span = spans(cal.parameters)
    J = J_z / span[list(columns)]
    n, p = J.shape
    rho = float(np.clip(np.corrcoef(r[:-1], r[1:])[0, 1], 0.0, 0.999)) if n > 2 and np.std(r) > 0 else 0.0
    inflation = (1.0 + rho) / (1.0 - rho)
    s2 = float(np.sum(r ** 2) / max(n - p, 1))
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    tiny = sv <= sv[0] * 1e-10
    inv_sv2 = np.where(tiny, np.inf, 1.0 / np.where(tiny, 1.0, sv) ** 2)
    with np.errstate(invalid="ignore"):
        cov = (Vt.T * inv_sv2) @ Vt * s2 * inflation if not tiny.any() else np.full((p, p), np.inf)
    se = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    Uz, svz, Vtz = np.linalg.svd(J_z / math.sqrt(n), full_matrices=False)
    return {"n": n, "rho_lag1": rho, "n_effective": n / inflation, "s": math.sqrt(s2), "cov": cov, "se": se,
            "corr": corr, "singular_values_pct_per_range": svz, "singular_vectors": Vtz}


def parameter_row(cal, i: int, values, z_best, unc: dict, unc_all: dict, J_all: np.ndarray) -> dict:
    """Parameter ``i`` at the optimum: value, 95 % interval, identifiability (parameters.csv)."""
    free = list(cal.free)
    p = cal.parameters[i]
    _, span = spans(cal.parameters)
    k = free.index(i) if i in free else None
    se = float(unc["se"][k]) if k is not None else math.nan
    se_if_free = float(unc_all["se"][i])
    theta = math.log10(values[i]) if p.log else values[i]
    lo, hi = (theta - 1.96 * se, theta + 1.96 * se) if k is not None else (math.nan, math.nan)
    back = (lambda v: 10.0 ** v) if p.log else (lambda v: v)
    rel = (se if k is not None else se_if_free) / span[i]
    return {
        "parameter": p.name, "key": p.key, "fitted": k is not None, "value": float(values[i]),
        "initial": p.nominal, "minimum": p.minimum, "maximum": p.maximum, "log": p.log,
        "se" + ("_log10" if p.log else ""): se,
        "ci95_low": max(back(lo), p.minimum), "ci95_high": min(back(hi), p.maximum),
        "ci95_clipped_to_bounds": bool(back(lo) < p.minimum or back(hi) > p.maximum),
        "at_bound": bool(k is not None and min(z_best[i], 1 - z_best[i]) < 1e-3),
        "se_if_fitted_with_all": se_if_free,
        "curve_rms_change_over_range_pct_points": float(np.linalg.norm(J_all[:, i]) / math.sqrt(J_all.shape[0])),
        "determined": bool(1.96 * rel < DETERMINED),
        "fixed_by": p.fixed_by or ("fixed = true" if p.fixed else ""),
    }


def matrix(names, M) -> dict:
    """A matrix as {row name: {column name: value}}."""
    return {a: {b: float(M[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}


def identifiability(names, unc_all: dict) -> dict:
    """Singular values and vectors of the Jacobian over every parameter, its correlations, and the
    flat directions (below 1 % of the largest singular value)."""
    sv, vectors = unc_all["singular_values_pct_per_range"], unc_all["singular_vectors"]
    return {
        "parameters": list(names),
        "singular_values_pct_points_per_range": list(map(float, sv)),
        "singular_vectors": [dict(zip(names, map(float, v))) for v in vectors],
        "correlation_all": matrix(list(names), unc_all["corr"]),
        "flat": [dict(zip(names, map(float, v))) for s, v in zip(sv, vectors) if s < 0.01 * sv[0]],
    }


def metrics(t: np.ndarray, y: np.ndarray, tg, w: np.ndarray, kind) -> dict:
    """Fit metrics of a simulated curve (time [s], probe values) against the target: RMSE and
    weighted RMSE against the median, the fraction of the time inside the band, then the target
    kind's own."""
    s = np.interp(tg.t, t, y)
    out = {"rmse_pct_points": float(np.sqrt(np.mean((s - tg.median) ** 2))),
           "weighted_rmse_pct_points": float(np.sqrt(np.mean(((s - tg.median) / w) ** 2))),
           "fraction_in_iqr": float(np.mean((s >= tg.q25) & (s <= tg.q75)))}
    return out | kind.metrics(t, y, tg)
