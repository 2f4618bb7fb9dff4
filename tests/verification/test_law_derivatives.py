"""The hand-written derivatives of the built-in laws against central finite differences of the
laws' own values (UFL expressions of numbers, evaluated with float()).

Central differences with step h have the error h²·|f'''|/6; h is chosen per point as 1e-4 of the
law's pressure scale, so the truncation error is ~1e-9 relative, and the round-off
~1e-16·|f|/h ~ 1e-12 relative: a tolerance of 1e-7 relative to the largest slope separates a
correct derivative from any wrong coefficient or sign. The points cover the flat tails and the
steep middle of the arctan laws (|gap| up to 50 K, both signs), and the linear law on both sides
of its floor's kink (the finite difference is one-sided there, so those points stay 2h away).
"""

import math

import pytest
import ufl

from poroframe_builtins.laws.arctan_porosity import ArctanPorosity
from poroframe_builtins.laws.arctan_saturation import ArctanSaturation
from poroframe_builtins.laws.linear_porosity import LinearPorosity
from poroframe_builtins.laws.power_permeability import PowerPermeability
from poroframe_builtins.oxygen import hypoxic_switch

pytestmark = pytest.mark.verification

RTOL = 1e-7


def central(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


def value(expr) -> float:
    return float(expr)


@pytest.mark.parametrize("K", [1000.0 * 2 / math.pi, 1000.0 * math.pi / 2, 500.0])
@pytest.mark.parametrize("eps0", [0.04, 0.08])
def test_arctan_porosity_derivative(K, eps0):
    law = ArctanPorosity(K)
    gaps = [s * K for s in (-50, -5, -1.5, -1, -0.3, -1e-3, 0.0, 1e-3, 0.3, 1, 1.5, 5, 50)]
    slope_scale = 2 * eps0 / (math.pi * K)                     # |C_ep| at gap 0, the largest
    for g in gaps:
        fd = central(lambda x: value(law(ufl.as_ufl(x), eps0).value), g, 1e-4 * K)
        assert value(law(ufl.as_ufl(g), eps0).derivative) == pytest.approx(fd, abs=RTOL * slope_scale), g
    # the value itself at the documented points: ε_b0 at gap 0, ε_b0/2 at gap K, → 0 and → 2ε_b0
    assert value(law(ufl.as_ufl(0.0), eps0).value) == pytest.approx(eps0, rel=1e-14)
    assert value(law(ufl.as_ufl(K), eps0).value) == pytest.approx(eps0 / 2, rel=1e-14)
    assert 0 < value(law(ufl.as_ufl(1e6 * K), eps0).value) < 1e-6 * eps0
    assert value(law(ufl.as_ufl(-1e6 * K), eps0).value) == pytest.approx(2 * eps0, rel=1e-6)


@pytest.mark.parametrize("K", [636.62, 2000.0])
def test_linear_porosity_derivative(K):
    floor, eps0 = 1e-3, 0.04
    law = LinearPorosity(K, floor)
    kink = K * (1 - floor)                                      # where the floor takes over
    h = 1e-4 * K
    for g in (-3 * K, -K, 0.0, 0.5 * K, kink - 2 * h, kink + 2 * h, 3 * K):
        fd = central(lambda x: value(law(ufl.as_ufl(x), eps0).value), g, h)
        assert value(law(ufl.as_ufl(g), eps0).derivative) == pytest.approx(fd, abs=RTOL * eps0 / K), g


@pytest.mark.parametrize("a", [600.0, 100.0])
def test_arctan_saturation_derivative_and_inverse(a):
    law = ArctanSaturation(a)
    for plc in [s * a for s in (-40, -4, -1, -0.2, 0.0, 0.2, 1, 2239.0 / 600, 4, 40)]:
        fd = central(lambda x: value(law(ufl.as_ufl(x)).value), plc, 1e-4 * a)
        assert value(law(ufl.as_ufl(plc)).derivative) == pytest.approx(fd, abs=RTOL * 2 / (math.pi * a)), plc
    for s in (0.01, 1 / 6, 0.5, 0.9, 0.99):
        assert value(law(ufl.as_ufl(law.inverse(s))).value) == pytest.approx(s, rel=1e-12)


def test_power_permeability_is_the_power_law_above_its_floor():
    """No hand-written derivative (UFL differentiates it); its value: k_b0 (ε_b/ε_b0)^α, floored."""
    law = PowerPermeability(3.0, 1e-12)
    assert value(law(ufl.as_ufl(0.02), 0.04, 4e-16)) == pytest.approx(4e-16 / 8, rel=1e-14)
    assert value(law(ufl.as_ufl(0.0), 0.04, 4e-16)) == pytest.approx(4e-28, rel=1e-14)
    # its UFL derivative (what Newton's Jacobian uses) against central differences
    eps = ufl.variable(ufl.as_ufl(0.03))
    d = value(ufl.diff(law(eps, 0.04, 4e-16), eps))
    fd = central(lambda e: value(law(ufl.as_ufl(e), 0.04, 4e-16)), 0.03, 1e-6)
    assert d == pytest.approx(fd, rel=1e-8)


def test_hypoxic_switch_is_c1():
    """f(ω) of the O2 consumption: 0 → 1 on [0, ω_crit], continuous with a continuous slope at
    both ends (one-sided differences either side agree), and its slope π/(2ω_crit)·sin(πω/ω_crit)."""
    crit = 4.45e-7
    f = lambda w: value(hypoxic_switch(ufl.as_ufl(w), crit))    # noqa: E731
    h = 1e-6 * crit
    for end in (0.0, crit):
        left, right = (f(end) - f(end - h)) / h, (f(end + h) - f(end)) / h
        assert abs(left - right) < 1e-4 / crit
        assert abs(f(end + h) - f(end - h)) < 1e-8
    for w in (0.1 * crit, 0.5 * crit, 0.9 * crit):
        exact = math.pi / (2 * crit) * math.sin(math.pi * w / crit)
        assert central(f, w, h) == pytest.approx(exact, rel=1e-6)
