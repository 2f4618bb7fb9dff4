"""Terzaghi's one-dimensional consolidation, written independently of the solver.

A column of height h, drained at the top (p = 0), impermeable and fixed at the bottom,
loaded on top by a total vertical stress L(t) (L(0) = 0); incompressible constituents.
With c = (k/μ)·M, M = E(1 − ν)/((1 + ν)(1 − 2ν)) (oedometric modulus), ζ the depth below the
drained top, a_m = (2m+1)²π²c/(4h²), φ_m(ζ) = sin((2m+1)πζ/(2h)):

    p(ζ, t) = Σ_m  4/((2m+1)π) φ_m(ζ) ∫_0^t e^{−a_m (t−τ)} L'(τ) dτ
    S(t)    = (h/M) [ L(t) − Σ_m 8/((2m+1)²π²) ∫_0^t e^{−a_m (t−τ)} L'(τ) dτ ]   (settlement)

``backward_euler`` gives the same series advanced exactly in space and by backward Euler in
time (amplitude P_m^{n+1} (1 + a_m Δt) = P_m^n + 4/((2m+1)π) (L^{n+1} − L^n)): the solution an
exact spatial discretisation would give with the solver's time step, so that a finite-element
solution can be compared with it to isolate the spatial error.
"""

from __future__ import annotations

import numpy as np

MODES = 4000


def oedometric_modulus(E: float, nu: float) -> float:
    return E * (1 - nu) / ((1 + nu) * (1 - 2 * nu))


def _modes(h: float, c: float, n: int = MODES):
    k = 2 * np.arange(n) + 1
    return k, k**2 * np.pi**2 * c / (4 * h**2)


def half_cosine_ramp_exact(t, *, h, E, nu, mobility, p0, t0, t1):
    """(p at the bottom ζ = h [Pa], settlement S [m]) for L = p0·½(1 − cos(π(t−t0)/(t1−t0)))."""
    M = oedometric_modulus(E, nu)
    k, a = _modes(h, mobility * M)
    w = np.pi / (t1 - t0)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    p, s = np.zeros_like(t), np.zeros_like(t)
    for i, ti in enumerate(t):
        if ti <= t0:
            continue
        T = min(ti, t1) - t0                      # ramp time elapsed
        # I_m = ∫_0^T e^{-a (ti - t0 - σ)} sin(wσ) dσ, written without overflow
        I = (np.exp(-a * (ti - t0 - T)) * (a * np.sin(w * T) - w * np.cos(w * T))
             + np.exp(-a * (ti - t0)) * w) / (a**2 + w**2)
        J = p0 * 0.5 * w * I                      # ∫ e^{-a(t-τ)} L'(τ) dτ
        load = p0 * 0.5 * (1 - np.cos(w * T))
        p[i] = np.sum(4 / (k * np.pi) * (-1.0) ** np.arange(len(k)) * J)
        s[i] = h / M * (load - np.sum(8 / (k**2 * np.pi**2) * J))
    return p, s


def backward_euler(times, loads, *, h, E, nu, mobility):
    """(p at the bottom, settlement) at ``times`` for the load values ``loads`` at those times,
    exact in space, backward Euler in time (``times[0]`` is the initial state, load 0)."""
    M = oedometric_modulus(E, nu)
    k, a = _modes(h, mobility * M)
    coef = 4 / (k * np.pi)
    sign = (-1.0) ** np.arange(len(k))
    P = np.zeros_like(a)
    p, s = [0.0], [h / M * loads[0]]
    for n in range(1, len(times)):
        dt = times[n] - times[n - 1]
        P = (P + coef * (loads[n] - loads[n - 1])) / (1 + a * dt)
        p.append(np.sum(sign * P))
        s.append(h / M * (loads[n] - np.sum(P * 2 / (k * np.pi))))
    return np.array(p), np.array(s)


def relative_l2(numerical, exact) -> float:
    """‖numerical − exact‖ / ‖exact‖ over the time samples (uniform steps: the L2-in-time norm)."""
    return float(np.linalg.norm(numerical - exact) / np.linalg.norm(exact))
