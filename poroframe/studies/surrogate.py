"""Sobol indices from a polynomial-chaos surrogate fitted to the runs a study already has."""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.polynomial import legendre


def multi_indices(dim: int, degree: int) -> list[tuple[int, ...]]:
    """All α ∈ ℕ^dim with |α| ≤ degree, constant first."""
    out = [a for a in itertools.product(range(degree + 1), repeat=dim) if sum(a) <= degree]
    return sorted(out, key=lambda a: (sum(a), tuple(-x for x in a)))


def design_matrix(xi: np.ndarray, alphas) -> np.ndarray:
    """Ψ_α(ξ_k) for every run k (rows) and multi-index α (columns)."""
    degree = max(max(a) for a in alphas)
    # P_n(ξ_i) √(2n+1) for n ≤ degree, per variable
    norm = np.sqrt(2 * np.arange(degree + 1) + 1)
    P = np.stack([legendre.legvander(xi[:, i], degree) * norm for i in range(xi.shape[1])], axis=1)
    return np.column_stack([np.prod([P[:, i, a[i]] for i in range(len(a))], axis=0) for a in alphas])


def fit(xi: np.ndarray, y: np.ndarray, degree: int) -> tuple[np.ndarray, list, float]:
    """(coefficients, multi-indices, leave-one-out RMS error) of the degree-``degree`` PCE."""
    alphas = multi_indices(xi.shape[1], degree)
    A = design_matrix(xi, alphas)
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    Q, _ = np.linalg.qr(A)
    h = np.sum(Q ** 2, axis=1)                               # leverages
    loo = (y - A @ c) / np.maximum(1.0 - h, 1e-12)
    return c, alphas, float(np.sqrt(np.mean(loo ** 2)))


def indices(c: np.ndarray, alphas, names) -> dict:
    """First, total and second-order Sobol indices of a PCE."""
    D = len(names)
    a = np.array(alphas)
    c2 = c ** 2
    nonconst = a.sum(axis=1) > 0
    V = float(np.sum(c2[nonconst]))
    active = a > 0
    out = {"variance": V, "S1": {}, "ST": {}, "S2": {}}
    for i, n in enumerate(names):
        only_i = active[:, i] & (active.sum(axis=1) == 1)
        out["S1"][n] = float(np.sum(c2[only_i]) / V) if V > 0 else math.nan
        out["ST"][n] = float(np.sum(c2[active[:, i]]) / V) if V > 0 else math.nan
    for i, j in itertools.combinations(range(D), 2):
        only_ij = active[:, i] & active[:, j] & (active.sum(axis=1) == 2)
        out["S2"][(names[i], names[j])] = float(np.sum(c2[only_ij]) / V) if V > 0 else math.nan
    return out


def sobol(xi: np.ndarray, y: np.ndarray, names, max_degree: int = 3, bootstrap: int = 500, seed: int = 1) -> dict:
    """PCE Sobol indices with bootstrap intervals; the degree with the lowest leave-one-out error
    among those with at most len(y)/2 terms.

    When each model run costs tens of seconds, the Saltelli estimator needs more runs than a machine
    can give (its intervals at N ≈ 10 are wider than the indices). A polynomial chaos expansion (PCE)
    fitted by least squares to the same runs gives the indices analytically (Sudret 2008): with
    inputs ``xi`` ∈ [−1, 1]^D (uniform on the sampled ranges, log10 for log parameters) and the
    orthonormal Legendre basis Ψ_α(ξ) = Π_i √(2α_i + 1) P_{α_i}(ξ_i) of total degree ≤ p,

        f ≈ Σ_α c_α Ψ_α,   V = Σ_{α≠0} c_α²,
        S_i = Σ_{α: only α_i > 0} c_α² / V,   S_Ti = Σ_{α: α_i > 0} c_α² / V,
        S_ij = Σ_{α: only α_i, α_j > 0} c_α² / V.

    The degree is chosen by leave-one-out error (closed form through the hat matrix).
    Confidence intervals: 1.96 × the standard deviation over ``bootstrap`` resamples of the runs
    (refitted each time), the convention of SALib's intervals.
    """
    n, D = xi.shape
    candidates = [p for p in range(1, max_degree + 1) if len(multi_indices(D, p)) <= n / 2]
    if not candidates:
        raise ValueError(f"{n} runs are too few for a PCE in {D} variables (degree 1 needs {2 * (D + 1)})")
    fits = {p: fit(xi, y, p) for p in candidates}
    degree = min(fits, key=lambda p: fits[p][2])
    c, alphas, loo = fits[degree]
    result = indices(c, alphas, names)
    A = design_matrix(xi, alphas)
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(bootstrap):
        k = rng.integers(0, n, n)
        if len(np.unique(k)) <= len(alphas):
            continue
        cb, *_ = np.linalg.lstsq(A[k], y[k], rcond=None)
        boots.append(indices(cb, alphas, names))
    for key in ("S1", "ST", "S2"):
        result[key + "_conf"] = {m: float(1.96 * np.std([b[key][m] for b in boots])) for m in result[key]}
    result.update(degree=degree, terms=len(alphas), runs=n, loo_rms=loo,
                  loo_r2=float(1.0 - loo ** 2 / np.var(y)) if np.var(y) > 0 else math.nan,
                  loo_by_degree={p: fits[p][2] for p in fits})
    return result
