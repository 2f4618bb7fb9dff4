"""The strong form of MODEL.md's balance equations, written in sympy from MODEL.md alone (no
poroframe code is used here), and the manufactured source terms it gives for chosen exact fields.

Strong forms (2D, x = (x, y) [m], t [s]; D is the time derivative, see below)::

    momentum  f_u = −∇·( σ_eff(u) − ((1 − ε_b) p_s + ε_b p_b) I ),  σ_eff = 2μ sym∇u + λ (∇·u) I
    IF        f_l = ∇·q_b + ∇·q_l + ∇·q_c + D(∇·u)
    blood     f_b = C_ep (D p_l − C_state D p_lc − D p_b) + ∇·q_b + ε_b D(∇·u)
    cells     f_c = C_mc D p_lc + ∇·q_c + ∇·(S_c q_b) + S_c D(∇·u)
    O2        f_ω = ε_l Dω + q_l·∇ω − ∇·(ε_l D_0 ε_l^δ ∇ω) − (h_v ε_b (ω_b − ω) − γ_0 ε_c f(ω))/ρ_l

    q_l = −(k_l/μ_l)∇p_l,  q_c = −(k_c/μ_c)(∇p_l − ∇p_lc),  q_b = −(k_b/μ_b) A ∇p_b (A diagonal),
    k_b = k_b0 (ε_b/ε_b0)^α,  ε_b = ε_b0 (1 − (2/π) atan((p_s − p_b)/K)),  C_ep = dε_b/d(p_s − p_b),
    S_c = 1 − (2/π) atan(p_lc/a),  C_state = d(S_c p_lc)/dp_lc,  C_mc = ε dS_c/dp_lc,
    p_s = p_l − S_c p_lc (p_l without cells),  ε_l = (1 − S_c) ε,
    f(ω) = ½(1 − cos(π ω/ω_crit)) (the exact ω stays in 0 < ω < ω_crit).

The derivatives C_ep, C_state, dS_c/dp_lc are sympy's, not the hand-written ones of the laws.

Two readings of D (``time = "continuous"`` or ``"discrete"``):

- ``continuous``: D = ∂/∂t and every coefficient at t (the PDE itself); the porosity ε follows
  the continuous limit of MODEL.md's update, ∂_t(ε + ε_b) = (1 − ε − ε_b) ∂_t(∇·u), i.e.
  1 − ε − ε_b = (1 − ε0 − ε_b0)·exp(−∇·u). The discrete solution then carries backward Euler's
  O(Δt) error: the temporal-order tests.
- ``discrete``: MODEL.md's backward Euler as it is written (D x = (x(t) − x(t − Δt))/Δt,
  coefficients at t_{n+1}, the internal variable ε at the previous step, t − Δt): the exact
  fields are then the exact time-discrete solution at every time level, for any Δt, and only
  the spatial error remains: the spatial-order tests. ε_n is the ODE's solution at t − Δt; the
  update's recurrence ε_s,n+1 = ε_s,n/(1 + ∇·Δu) differs from it by O(Δt·|∇·Δu|²) (≈ 1e-6
  in the manufactured fields used here, far below the spatial errors measured).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

import sympy as sp

x, y, t, dt = sp.symbols("x y t dt", real=True)
COORDS = (x, y)


def grad(f):
    return sp.Matrix([sp.diff(f, c) for c in COORDS])


def div(v):
    return sum(sp.diff(v[i], c) for i, c in enumerate(COORDS))


def div_tensor(s):
    return sp.Matrix([sum(sp.diff(s[i, j], COORDS[j]) for j in range(2)) for i in range(2)])


@dataclass(frozen=True)
class Parameters:
    """Material parameters (SI) of the manufactured problems; None: the phase is absent."""

    E: float = 5000.0
    nu: float = 0.2
    k_l: float = 1e-12           # m^2, with mu_l
    mu_l: float = 1.0
    eps0: float = 0.5
    k_b0: float | None = None    # m^2; None: no vascular phase
    mu_b: float = 4e-3
    eps_b0: float = 0.04
    K: float = 1000.0 * 2 / math.pi
    alpha: float = 3.0
    anisotropy: tuple[float, float] = (1.0, 1.0)
    k_c: float | None = None     # m^2; None: no cells
    mu_c: float = 1.0
    a: float = 600.0
    D0: float | None = None      # m^2/s; None: no oxygen
    delta: float = 2.0
    h_v: float = 25000.0
    omega_b: float = 4e-6
    gamma0: float = 1e-2
    eps_c: float = 0.1
    rho: float = 1000.0
    omega_crit: float = 2e-6


@dataclass
class StrongForm:
    """The exact fields (sympy expressions of x, y, t) and the parameters; ``sources(time)``."""

    exact: Mapping[str, object]
    p: Parameters
    _cache: dict = field(default_factory=dict)

    def at_previous(self, e):
        return e.subs(t, t - dt)

    def D(self, e, time):
        if time == "continuous":
            return sp.diff(e, t)
        return (e - self.at_previous(e)) / dt

    def laws(self):
        """(p_s, S_c, C_state, dS_c/dp_lc) of the exact fields."""
        p, ex = self.p, self.exact
        if p.k_c is None:
            return ex["p_l"], sp.Integer(0), sp.Integer(0), sp.Integer(0)
        s = sp.Symbol("s", real=True)
        S = 1 - 2 / sp.pi * sp.atan(s / p.a)
        plc = ex["p_lc"]
        return (ex["p_l"] - S.subs(s, plc) * plc, S.subs(s, plc), sp.diff(S * s, s).subs(s, plc),
                sp.diff(S, s).subs(s, plc))

    def vascular(self, p_s):
        """(ε_b, C_ep, mobility tensor k_b/μ_b·A) of the exact fields (zeros without vessels)."""
        p = self.p
        if p.k_b0 is None:
            return sp.Integer(0), sp.Integer(0), sp.zeros(2, 2)
        g = sp.Symbol("g", real=True)
        law = p.eps_b0 * (1 - 2 / sp.pi * sp.atan(g / p.K))
        gap = p_s - self.exact["p_b"]
        eps_b = law.subs(g, gap)
        mob = p.k_b0 / p.mu_b * (eps_b / p.eps_b0) ** p.alpha
        return eps_b, sp.diff(law, g).subs(g, gap), mob * sp.diag(*p.anisotropy)

    def porosity(self, eps_b, time):
        """ε seen by the step at t: at t (continuous), at t − Δt (discrete: the internal variable
        is updated after the step)."""
        p = self.p
        eps_b0 = p.eps_b0 if p.k_b0 is not None else 0.0
        eps = 1 - eps_b - (1 - p.eps0 - eps_b0) * sp.exp(-div(sp.Matrix(self.exact["u"])))
        return self.at_previous(eps) if time == "discrete" else eps

    def sources(self, time: str) -> dict[str, object]:
        """The source f of every equation (sympy), for ``time`` = "continuous" or "discrete"."""
        if time in self._cache:
            return self._cache[time]
        p, ex = self.p, self.exact
        u = sp.Matrix(ex["u"])
        mu, lmbda = p.E / (2 * (1 + p.nu)), p.E * p.nu / ((1 + p.nu) * (1 - 2 * p.nu))
        p_s, S_c, C_state, dS = self.laws()
        eps_b, C_ep, Mb = self.vascular(p_s)
        strain = sp.Rational(1, 2) * (u.jacobian(COORDS) + u.jacobian(COORDS).T)
        total = (1 - eps_b) * p_s + (eps_b * ex["p_b"] if p.k_b0 is not None else 0)
        stress = 2 * mu * strain + (lmbda * div(u) - total) * sp.eye(2)
        f = {"u": -div_tensor(stress)}
        q_l = -p.k_l / p.mu_l * grad(ex["p_l"])
        q_b = -Mb * grad(ex["p_b"]) if p.k_b0 is not None else sp.zeros(2, 1)
        q_c = -p.k_c / p.mu_c * (grad(ex["p_l"]) - grad(ex["p_lc"])) if p.k_c is not None else sp.zeros(2, 1)
        rate = self.D(div(u), time)
        f["p_l"] = div(q_b) + div(q_l) + div(q_c) + rate
        if p.k_b0 is not None:
            dps = self.D(ex["p_l"], time) - (C_state * self.D(ex["p_lc"], time) if p.k_c is not None else 0)
            f["p_b"] = C_ep * (dps - self.D(ex["p_b"], time)) + div(q_b) + eps_b * rate
        eps = self.porosity(eps_b, time)
        if p.k_c is not None:
            f["p_lc"] = eps * dS * self.D(ex["p_lc"], time) + div(q_c) + div(S_c * q_b) + S_c * rate
        if p.D0 is not None:
            w = ex["omega"]
            eps_l = (1 - S_c) * eps
            switch = sp.Rational(1, 2) * (1 - sp.cos(sp.pi * w / p.omega_crit))
            supply = p.h_v * eps_b * (p.omega_b - w)
            consumption = p.gamma0 * p.eps_c * switch
            f["omega"] = (eps_l * self.D(w, time) + (q_l.T * grad(w))[0]
                          - div(eps_l * p.D0 * eps_l ** p.delta * grad(w)) - (supply - consumption) / p.rho)
        self._cache[time] = f
        return f


UFL_FUNCTIONS = ("sin", "cos", "exp", "atan", "sqrt", "tan", "ln")


def to_ufl(expr, X, time, step) -> Callable:
    """The sympy expression as a UFL expression of the spatial coordinate ``X``, the time
    ``time`` (t_{n+1}) and the step ``step`` (Δt)."""
    import ufl

    module = {name: getattr(ufl, name) for name in UFL_FUNCTIONS}
    module["pi"] = math.pi
    module["log"] = ufl.ln
    scalar = not isinstance(expr, sp.MatrixBase)
    items = [expr] if scalar else list(expr)
    fn = sp.lambdify((x, y, t, dt), items, modules=[module], cse=True)
    values = fn(X[0], X[1], time, step)
    return values[0] if scalar else ufl.as_vector(values)
