"""Small checks of paths no other verification test runs: snapshots, anisotropic
vascular permeability, pressure degree 2, the solver presets and the line searches.

The column tests use a held solid (u = 0 on every edge: ∇·u = 0) with p_l and p_b fixed at the
bottom and top: after a long step the pressures are steady, the IF one linear in y (exact in P1).
"""

import numpy as np
import pytest

from tests.helpers import SCENARIOS, run_cli, run_inprocess
from tests.verification.mms_phase import orders, relative_errors
from tests.verification.test_mms_strong import BOUNDARY, EXACT, FIELDS, PARAMETERS, PHASES
from tests.verification import strong_form as sf

pytestmark = pytest.mark.verification
H = 1e-4

HELD = """[metadata]
name = "held"
[geometry]
kind = "column"
height = 1e-4
width = 2e-5
cells_x = 2
cells_y = 10
[phases.solid]
E = 5000.0
nu = 0.2
[phases.interstitial_fluid]
permeability = 1e-14
[phases.vascular]
permeability = 4e-16
{vascular}
[boundary.bottom]
u = 0.0
p_l = 100.0
p_b = 300.0
[boundary.top]
u = 0.0
p_l = 0.0
p_b = 0.0
[boundary.left]
u = 0.0
[boundary.right]
u = 0.0
[time]
dt = 1e4
end = 3e4
[solver]
preset = "direct"
rtol = 1e-12
atol = 1e-30
[probes.q_b_top]
quantity = "q_b"
region = "top"
reduce = "normal_flux"
[probes.p_l_mean]
quantity = "p_l"
[output]
plot = false
{output}
"""


def held(tmp_path, name, vascular="", output="fields = []"):
    path = tmp_path / f"{name}.toml"
    path.write_text(HELD.format(vascular=vascular, output=output))
    info, probes = run_inprocess(path, tmp_path / name)
    assert info["status"] == "completed"
    return probes


def test_snapshots_write_the_fields(tmp_path):
    """``every = 0`` with two snapshot times: the field files exist and the run completes (the
    2D column cannot carry ``[output.slices]``, which cut 3D meshes only)."""
    held(tmp_path, "snap", output='fields = ["p_l", "p_b"]\nevery = 0\nsnapshots = [1e4, 2e4]')
    written = list((tmp_path / "snap" / "fields").iterdir())
    assert written, "no field files"


@pytest.mark.parametrize("factors", [(1.0, 3.0), (5.0, 1.0)])
def test_vascular_anisotropy(tmp_path, factors):
    """Steady 1D blood flow along y: ∇·(a_y k_b(p_b) ∂_y p_b) = 0 has a profile independent of
    a_y, so the outflow is a_y times the isotropic one; a factor along x changes nothing."""
    iso = held(tmp_path, "iso")["q_b_top"][-1]
    ax, ay = factors
    aniso = held(tmp_path, f"aniso{ax:g}_{ay:g}", vascular=f"anisotropy_x = {ax}\nanisotropy_y = {ay}")["q_b_top"][-1]
    assert iso > 0
    assert aniso == pytest.approx(ay * iso, rel=1e-8)


def test_pressure_degree_2(tmp_path):
    """Taylor–Hood P3/P2 (solid degree 3, pressures degree 2) on the manufactured problem of
    test_mms_strong (case ``vascular``): L2 order 3 for p_l, p_b (P2) and 4 for u (P3): measured
    2.98/2.99, 3.10/3.06 and 3.81/3.95 on 4, 8, 16 cells."""
    phases = (PHASES["vascular"].replace("[phases.solid]\n", "[phases.solid]\ndegree = 3\n")
              .replace("[phases.interstitial_fluid]\n", "[phases.interstitial_fluid]\ndegree = 2\n")
              .replace("[phases.vascular]\n", "[phases.vascular]\ndegree = 2\n"))
    form = sf.StrongForm({k: EXACT[k] for k in FIELDS["vascular"]}, PARAMETERS["vascular"])
    errors = [relative_errors(tmp_path, form, "discrete", n, 0.5, 1.0, phases, BOUNDARY["vascular"],
                              FIELDS["vascular"], tag="p2") for n in (4, 8, 16)]
    rates = orders(errors)
    print("\nP3/P2 orders:", {k: np.round(v, 2).tolist() for k, v in rates.items()}, errors[-1])
    bounds = {"u": (3.5, 4.4), "p_l": (2.6, 3.4), "p_b": (2.6, 3.4)}
    for name, r in rates.items():
        assert bounds[name][0] < r[-1] < bounds[name][1], (name, r)


COLUMN_SETS = ["time.end=16.0"]


def column(tmp_path, name, *sets):
    from tests.helpers import SCENARIOS

    info, probes = run_inprocess(SCENARIOS / "column_monophasic.toml", tmp_path / name,
                                 COLUMN_SETS + ["output.plot=false", "output.fields=[]", "solver.rtol=1e-11", *sets])
    assert info["status"] == "completed"
    return probes


def compare(a, b, rtol):
    for key in a:
        if key in ("time", "step") or not np.all(np.isfinite(a[key])):
            continue
        scale = max(np.max(np.abs(a[key])), 1e-300)
        assert np.max(np.abs(a[key] - b[key])) <= rtol * scale, key


def test_solver_presets_give_the_direct_answer(tmp_path):
    """The column through its load ramp (10–15 s) with every preset: the probes agree with
    ``direct`` to the Newton/Krylov tolerances (fieldsplit: converges to the same answer)."""
    reference = column(tmp_path, "direct", "solver.preset=direct")
    for preset, rtol in (("chord", 1e-6), ("lagged", 1e-6), ("fieldsplit", 1e-4)):
        compare(reference, column(tmp_path, preset, f"solver.preset={preset}"), rtol)


@pytest.mark.parametrize("line_search", ["bt", "l2"])
def test_line_searches_give_the_same_answer(tmp_path, line_search):
    reference = column(tmp_path, "basic", "solver.preset=direct", "solver.line_search=basic")
    compare(reference, column(tmp_path, line_search, "solver.preset=direct", f"solver.line_search={line_search}"),
            1e-6)


def test_the_critical_point_line_search_is_refused(tmp_path):
    """line_search = "cp" (for residuals that are the gradient of an objective, which these are
    not) stopped each step after one Newton iteration with |F|/R ~ 1e-3 and p_l 4 % off while
    the run said completed; the scenario refuses it, naming the key and the allowed values."""
    proc = run_cli(["check", SCENARIOS / "column_monophasic.toml", "--set", 'solver.line_search="cp"'])
    assert proc.returncode == 2
    assert "solver.line_search" in proc.stderr and "basic" in proc.stderr and "l2" in proc.stderr
