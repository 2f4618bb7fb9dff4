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


def effective_samples(n: int, rho: float) -> float:
    """The AR(1) effective sample size n_eff = n (1 − ρ)/(1 + ρ) of n residuals with lag-1
    autocorrelation ρ (as :func:`uncertainty`, ρ clipped to [0, 0.999])."""
    rho = min(max(rho, 0.0), 0.999)
    return n * (1.0 - rho) / (1.0 + rho)


def information_criteria(n: int, mean_square: float, fitted: int, rho: float) -> dict:
    """AIC, AICc and BIC of a least-squares fit with ``fitted`` parameters whose ``n`` residuals
    have the mean square ``mean_square`` = Σr²/n (fit.json: ``objective_rms_pct_points``²) and
    the lag-1 autocorrelation ``rho``, with the effective sample size in place of n.

    The residuals are taken as Gaussian with variance σ̂² = Σr²/n (its maximum-likelihood value),
    and as n_eff = n (1 − ρ)/(1 + ρ) independent samples (a smooth model against a smooth median
    has strongly correlated residuals: n samples carry the information of n_eff), so::

        ln L = −n_eff/2 · (ln(2π σ̂²) + 1),        k = fitted + 1  (the parameters and σ̂²)
        AIC  = −2 ln L + 2k
        AICc = AIC + 2k(k + 1)/(n_eff − k − 1)   (inf if n_eff ≤ k + 1)
        BIC  = −2 ln L + k ln(n_eff)

    Lower is better; a difference of more than 10 is decisive. Two models compare only on the
    same target (samples, weights); each fit has its own ρ, so for a comparison the same n_eff
    should be used for both (pass the other fit's ``rho``)."""
    n_eff = effective_samples(n, rho)
    sigma2 = float(mean_square)
    k = fitted + 1
    log_l = -0.5 * n_eff * (math.log(2 * math.pi * max(sigma2, 1e-300)) + 1.0)
    aic = -2.0 * log_l + 2.0 * k
    aicc = aic + 2.0 * k * (k + 1) / (n_eff - k - 1) if n_eff > k + 1 else math.inf
    return {"n": n, "rho_lag1": float(rho), "n_effective": n_eff, "fitted_parameters": fitted, "k": k,
            "sigma2": sigma2, "log_likelihood": log_l, "aic": aic, "aicc": aicc,
            "bic": -2.0 * log_l + k * math.log(n_eff)}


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
