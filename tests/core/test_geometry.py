"""Geometries (poroframe.core.geometry and the built-in kinds): named regions, serial and MPI."""

import numpy as np
import pytest
from mpi4py import MPI

from poroframe.core.msh import msh_physical_names
from poroframe.core.plugin import load_registry
from tests.helpers import ROOT, SCENARIOS, read_probes, run_cli
from tests.verification import terzaghi

MESHES = ROOT / "data" / "meshes"


def _area_and_lengths(geometry):
    import ufl
    from dolfinx import fem

    m = geometry.mesh
    ds = ufl.Measure("ds", domain=m, subdomain_data=geometry.facet_tags)
    one = fem.Constant(m, 1.0)
    total = lambda form: m.comm.allreduce(fem.assemble_scalar(fem.form(form)), op=MPI.SUM)
    lengths = {n: total(one * ds(r.tag)) for n, r in geometry.regions.items() if r.dim == 1}
    return total(one * ufl.dx(domain=m)), lengths


def test_generated_column_has_named_edges():
    g = load_registry().geometries["column"]
    params = {"height": 100e-6, "width": 20e-6, "cells_y": 10, "cells_x": 2}
    geometry = g.build(MPI.COMM_WORLD, params)
    assert set(geometry.regions) == {"bottom", "left", "right", "top", "Column"}
    area, lengths = _area_and_lengths(geometry)
    assert area == pytest.approx(2e-9)
    assert lengths["bottom"] == pytest.approx(20e-6) and lengths["left"] == pytest.approx(100e-6)


def test_msh_names_are_read_without_gmsh():
    assert set(msh_physical_names(MESHES / "column.msh")) == {"bottom", "left", "right", "top", "Column"}
    names = msh_physical_names(MESHES / "phalanx_refined.msh")
    assert {"Symmetry Bottom", "Symmetry", "Load_LDF", "top", "left", "right", "bone", "up_cyl",
            "Tissue", "LDF"} == set(names)
    assert names["LDF"].dim == 3 and names["Load_LDF"].dim == 2


def test_published_phalanx_mesh_is_read_with_its_regions():
    g = load_registry().geometries["file"]
    geometry = g.build(MPI.COMM_WORLD, {"path": str(MESHES / "phalanx_coarse.msh"), "dim": 0})
    m = geometry.mesh
    n = m.comm.allreduce(m.topology.index_map(3).size_local, op=MPI.SUM)
    assert n == 17127 and geometry.dim == 3
    assert len(geometry.cell_tags.find(geometry.regions["LDF"].tag)) > 0


@pytest.mark.mpi
def test_terzaghi_on_the_published_column_mesh_serial_and_two_ranks(tmp_path):
    sets = ['geometry.kind="file"', f'geometry.path="{MESHES / "column.msh"}"', "output.every=0"]
    scenario = SCENARIOS / "terzaghi_column.toml"
    # the column keys of the generator are not valid for a file: drop them through a copy
    text = scenario.read_text()
    for key in ("height", "width", "cells_y", "cells_x"):
        text = "\n".join(l for l in text.splitlines() if not l.startswith(key))
    path = tmp_path / "column_file.toml"
    path.write_text(text)
    results = []
    for ranks in (1, 2):
        r = run_cli(["run", path, "--out", tmp_path / f"r{ranks}", "--quiet",
                     *[a for s in sets for a in ("--set", s)]], ranks=ranks)
        assert r.returncode == 0, r.stderr[-2000:]
        results.append(read_probes(tmp_path / f"r{ranks}"))
    p, s = terzaghi.half_cosine_ramp_exact(results[0]["time"], p0=200.0, t0=10.0, t1=15.0,
                                           h=100e-6, E=5000.0, nu=0.2, mobility=1e-14)
    assert terzaghi.relative_l2(results[0]["p_bottom"], p) < 0.02
    assert terzaghi.relative_l2(-results[0]["u_top"], s) < 0.02
    for name in results[0]:
        np.testing.assert_allclose(results[1][name], results[0][name], rtol=1e-8,
                                   atol=1e-8 * np.abs(results[0][name]).max())


def test_generated_phalanx_has_the_published_regions_and_sizes():
    g = load_registry().geometries["phalanx"]
    params = {p.name: p.default for p in g.parameters}
    geometry = g.build(MPI.COMM_WORLD, params)
    assert set(geometry.regions) == set(msh_physical_names(MESHES / "phalanx_refined.msh"))
    assert len(geometry.regions) == 10
    import ufl
    from dolfinx import fem

    m = geometry.mesh
    one = fem.Constant(m, 1.0)
    total = lambda form: m.comm.allreduce(fem.assemble_scalar(fem.form(form)), op=MPI.SUM)
    ds = ufl.Measure("ds", domain=m, subdomain_data=geometry.facet_tags)
    dx = ufl.Measure("dx", domain=m, subdomain_data=geometry.cell_tags)
    mm = 1e-3
    assert total(one * ds(geometry.regions["Load_LDF"].tag)) == pytest.approx(np.pi * 4 / 2 * mm**2, rel=0.02)
    assert total(one * dx(geometry.regions["LDF"].tag)) == pytest.approx(np.pi * 4 / 2 * 0.5 * mm**3, rel=0.02)
    assert total(one * ds(geometry.regions["bone"].tag)) == pytest.approx(np.pi / 2 * 3.5 * 12 * mm**2, rel=0.02)
    assert total(one * ds(geometry.regions["left"].tag)) == pytest.approx(
        total(one * ds(geometry.regions["right"].tag)), rel=5e-3)   # same cross-section, other sizes
