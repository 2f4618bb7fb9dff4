"""The oxygen phase: its hypoxic switch, its unit conversion, and the state quantities it needs
from the other phases (a scenario without them fails at start-up naming them)."""

import math

import pytest
import ufl
from dolfinx import fem, mesh
from mpi4py import MPI

from poroframe.cli import main
from poroframe_builtins import oxygen

ROOT = __import__("pathlib").Path(__file__).resolve().parents[3]
DOMAIN = mesh.create_unit_square(MPI.COMM_SELF, 1, 1)


def value(expr) -> float:
    return fem.assemble_scalar(fem.form(expr * ufl.dx(domain=DOMAIN)))


@pytest.mark.parametrize("omega,expected", [(-1e-7, 0.0), (0.0, 0.0), (0.25, 0.5 * (1 - math.cos(math.pi / 4))),
                                            (0.5, 0.5), (1.0, 1.0), (3.0, 1.0)])
def test_hypoxic_switch(omega, expected):
    f = oxygen.hypoxic_switch(fem.Constant(DOMAIN, omega), 1.0)
    assert value(f) == pytest.approx(expected, abs=1e-15)


def test_partial_pressure_conversion():
    # Henry's law: 0.0031 mL O2 / (dL mmHg) = 1.39e-6 mol/(L mmHg); 32 g/mol; 1 kg/L
    assert oxygen.MASS_FRACTION_PER_MMHG == pytest.approx(4.448e-8, rel=1e-3)
    assert 95 * oxygen.MASS_FRACTION_PER_MMHG == pytest.approx(4.2e-6, rel=0.01)


BASE = """
[metadata]
name = "o2"
[geometry]
kind = "column"
height = 1e-4
width = 2e-5
[phases.solid]
E = 5000.0
nu = 0.2
[phases.interstitial_fluid]
{extra}
[phases.oxygen]
[time]
dt = 1.0
end = 2.0
"""


@pytest.mark.parametrize("extra,missing", [("", "vascular.porosity"),
                                           ("[phases.vascular]\n[phases.cells]", None)])
def test_the_quantities_oxygen_needs(tmp_path, capsys, extra, missing):
    path = tmp_path / "o2.toml"
    path.write_text(BASE.format(extra=extra))
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    if missing:
        assert code == 2 and missing in err and "oxygen" in err
    else:
        assert code == 0, err          # the biphasic interstitium: ε_c = S_c·ε from the cells
