"""The built-in constitutive laws at their extremes: positive and finite where vessels close."""

import math

import pytest
import ufl
from dolfinx import fem, mesh
from mpi4py import MPI

from poroframe_builtins import cells, vascular

DOMAIN = mesh.create_unit_square(MPI.COMM_SELF, 1, 1)


def value(expr) -> float:
    """Value of a spatially constant UFL expression (integral over the unit square)."""
    return fem.assemble_scalar(fem.form(expr * ufl.dx(domain=DOMAIN)))


def const(x):
    return fem.Constant(DOMAIN, float(x))


@pytest.mark.parametrize("gap", [-1e6, -1e3, 0.0, 1e3, 1e6, 1e12, 1e300])
def test_arctan_porosity_positive_finite_and_exact(gap):
    K, eps0 = 636.62, 0.04
    porosity, derivative = vascular.arctan_porosity({"compressibility": K})
    eps = value(porosity(const(gap), eps0))
    exact = eps0 * (1 - 2 / math.pi * math.atan(gap / K)) if gap < 1e6 else eps0 * 2 / math.pi * math.atan(K / gap)
    assert eps > 0 and math.isfinite(eps)
    assert eps == pytest.approx(exact, rel=1e-12)
    assert value(derivative(const(min(gap, 1e150)), eps0)) <= 0


def test_linear_porosity_is_floored():
    porosity, derivative = vascular.linear_porosity({"compressibility": 1000.0, "porosity_floor": 1e-3})
    assert value(porosity(const(0.0), 0.04)) == pytest.approx(0.04)
    assert value(porosity(const(5000.0), 0.04)) == pytest.approx(4e-5)
    assert value(derivative(const(500.0), 0.04)) == pytest.approx(-0.04 / 1000)
    assert value(derivative(const(5000.0), 0.04)) == 0.0


@pytest.mark.parametrize("ratio", [1.0, 1e-3, 1e-30, 0.0])
def test_power_permeability_stays_positive(ratio):
    k = vascular.power_permeability({"exponent": 6.0, "permeability_floor": 1e-12})
    v = value(k(const(ratio * 0.04), 0.04, 1e-9))
    assert v == pytest.approx(1e-9 * max(ratio ** 6, 1e-12), rel=1e-12) and v > 0


def test_saturation_law_and_its_inverse():
    s, ds, inverse = cells.arctan_saturation({"capillary_scale": 600.0})
    plc0 = inverse(1 / 6)
    assert plc0 == pytest.approx(600 * math.tan(math.pi / 2 * 5 / 6))
    assert value(s(const(plc0))) == pytest.approx(1 / 6, rel=1e-12)
    h = 1e-3
    numeric = (value(s(const(plc0 + h))) - value(s(const(plc0 - h)))) / (2 * h)
    assert value(ds(const(plc0))) == pytest.approx(numeric, rel=1e-6)
