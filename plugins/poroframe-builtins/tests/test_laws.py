"""The built-in laws at their extremes (positive and finite where vessels close), and their documentation."""

import math

import pytest
import ufl
from dolfinx import fem, mesh
from mpi4py import MPI

from poroframe_builtins.laws import (arctan_porosity, arctan_saturation, linear_elastic, linear_porosity,
                                    power_permeability)

DOMAIN = mesh.create_unit_square(MPI.COMM_SELF, 1, 1)


def value(expr) -> float:
    """Value of a spatially constant UFL expression (integral over the unit square)."""
    return fem.assemble_scalar(fem.form(expr * ufl.dx(domain=DOMAIN)))


def const(x):
    return fem.Constant(DOMAIN, float(x))


@pytest.mark.parametrize("gap", [-1e6, -1e3, 0.0, 1e3, 1e6, 1e12, 1e300])
def test_arctan_porosity_positive_finite_and_exact(gap):
    K, eps0 = 636.62, 0.04
    law = arctan_porosity.build({"compressibility": K})
    eps = value(law(const(gap), eps0).value)
    exact = eps0 * (1 - 2 / math.pi * math.atan(gap / K)) if gap < 1e6 else eps0 * 2 / math.pi * math.atan(K / gap)
    assert eps > 0 and math.isfinite(eps)
    assert eps == pytest.approx(exact, rel=1e-12)
    assert value(law(const(min(gap, 1e150)), eps0).derivative) <= 0


def test_linear_porosity_is_floored():
    law = linear_porosity.build({"compressibility": 1000.0, "porosity_floor": 1e-3})
    assert value(law(const(0.0), 0.04).value) == pytest.approx(0.04)
    assert value(law(const(5000.0), 0.04).value) == pytest.approx(4e-5)
    assert value(law(const(500.0), 0.04).derivative) == pytest.approx(-0.04 / 1000)
    assert value(law(const(5000.0), 0.04).derivative) == 0.0


@pytest.mark.parametrize("ratio", [1.0, 1e-3, 1e-30, 0.0])
def test_power_permeability_stays_positive(ratio):
    k = power_permeability.build({"exponent": 6.0, "permeability_floor": 1e-12})
    v = value(k(const(ratio * 0.04), 0.04, 1e-9))
    assert v == pytest.approx(1e-9 * max(ratio ** 6, 1e-12), rel=1e-12) and v > 0


def test_saturation_law_and_its_inverse():
    law = arctan_saturation.build({"capillary_scale": 600.0})
    plc0 = law.inverse(1 / 6)
    assert plc0 == pytest.approx(600 * math.tan(math.pi / 2 * 5 / 6))
    assert value(law(const(plc0)).value) == pytest.approx(1 / 6, rel=1e-12)
    h = 1e-3
    numeric = (value(law(const(plc0 + h)).value) - value(law(const(plc0 - h)).value)) / (2 * h)
    assert value(law(const(plc0)).derivative) == pytest.approx(numeric, rel=1e-6)


LAW_MODULES = (arctan_porosity, linear_porosity, power_permeability, arctan_saturation, linear_elastic)


@pytest.mark.parametrize("module", LAW_MODULES, ids=[m.__name__.rsplit(".", 1)[1] for m in LAW_MODULES])
def test_each_law_module_documents_its_equation_and_parameters(module):
    """One law per module: its class docstring has the equation and every parameter with its unit."""
    doc = type(module.LAW.build({p.name: p.example() for p in module.LAW.parameters})).__doc__
    assert "=" in doc.splitlines()[0]
    for p in module.LAW.parameters:
        assert f"``{p.name}``" in doc and f"[{p.unit}]" in doc, p.name
    assert module.__doc__.count(".") == 1                 # a one-sentence module docstring
