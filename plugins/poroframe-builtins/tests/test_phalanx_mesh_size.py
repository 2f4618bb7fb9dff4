"""Mesh-size control of the generated phalanx: refinement levels, a target cell count, the rim
refinement, their validation, and the mesh facts a run records in run.json."""

import hashlib
import json
import math

import numpy as np
import pytest
from mpi4py import MPI

from poroframe.cli import main
from poroframe.core.plugin import load_registry
from poroframe.errors import ScenarioError
from poroframe_builtins import phalanx
from poroframe_builtins.geometry import radius_ratio, refinement_factor, search_factor

ROOT = __import__("pathlib").Path(__file__).resolve().parents[3]
SET1 = ROOT / "scenarios" / "phalanx_set1_draft.toml"
GEOMETRY = load_registry().geometries["phalanx"]
DEFAULTS = {p.name: p.default for p in GEOMETRY.parameters}


def build(**keys):
    return GEOMETRY.build(MPI.COMM_WORLD, dict(DEFAULTS, **keys))


def cells(geometry) -> int:
    return geometry.mesh.topology.index_map(3).size_global


def fingerprint(geometry) -> str:
    """The mesh itself: coordinates, connectivity and the markers."""
    m = geometry.mesh
    parts = (m.geometry.x, m.geometry.dofmap, geometry.cell_tags.values, geometry.facet_tags.indices,
             geometry.facet_tags.values)
    return hashlib.sha1(b"".join(np.ascontiguousarray(a).tobytes() for a in parts)).hexdigest()


def scaled(facts) -> dict:
    return {key: facts[key] for key in ("size_probe", "size_inlet", "size_far")}


def test_refinement_levels_about_double_the_cells_and_are_the_scaled_sizes():
    levels = [build(refinement=k) for k in (0, 1, 2)]
    counts = [cells(g) for g in levels]
    for coarse, fine in zip(counts, counts[1:]):
        assert 1.5 < fine / coarse < 2.3, counts        # 2^k asymptotically; ~1.75 at this coarse end
    assert fingerprint(levels[0]) == fingerprint(build())    # level 0: the given sizes, unscaled
    facts = levels[2].facts
    assert facts["size_factor"] == pytest.approx(2 ** (-2 / 3)) and facts["refinement"] == 2
    assert facts["size_probe"] == pytest.approx(DEFAULTS["size_probe"] * 2 ** (-2 / 3))
    assert fingerprint(build(**scaled(facts))) == fingerprint(levels[2])


@pytest.mark.parametrize("target", [2500, 7000])
def test_target_cells_is_met_within_the_tolerance_by_the_recorded_sizes(target):
    g = build(target_cells=target)
    assert abs(cells(g) / target - 1) <= phalanx.TOLERANCE
    assert g.facts["target_cells"] == target and 1 <= g.facts["meshings"] <= phalanx.TRIES + 1
    assert g.facts["size_far"] / g.facts["size_probe"] == pytest.approx(3.0)   # one factor for all
    assert fingerprint(build(**scaled(g.facts))) == fingerprint(g)     # the sizes recorded: that mesh


def test_search_factor_steps_by_secants_and_keeps_the_closest():
    calls = []

    def count(s):                          # a smooth count whose exponent drifts from 2 to 3
        calls.append(s)
        return round(1000 * s ** -3 + 800 * s ** -2)

    s, n, meshings = search_factor(count, 200_000, exponent=2.5, tolerance=0.02)
    assert abs(n / 200_000 - 1) <= 0.02 and meshings == len(calls) <= 5 and calls[-1] == s
    steps, seen = iter([900, 950, 4000, 5000, 6000]), {}   # never within 1 %: the closest, meshed last

    def jumpy(s):
        calls.append(s)
        return seen.setdefault(s, next(steps) if s not in seen else None)

    calls.clear()
    s, n, meshings = search_factor(jumpy, 3000, 2.7, 0.01, tries=5)
    assert n == 4000 and calls[-1] == s == calls[2] and meshings == len(calls) == 6
    assert refinement_factor(0) == 1.0 and refinement_factor(3) == pytest.approx(0.5)


def test_rim_refinement_is_local_and_optional():
    plain, rim = build(), build(size_edge=0.2e-3)
    assert "size_edge" not in plain.facts and rim.facts["size_edge"] == 0.2e-3

    def rim_cells(g):                        # cells within 0.2 mm of the rim, in the top 0.3 mm
        x = g.mesh.geometry.x[g.mesh.geometry.dofmap].mean(axis=1)
        r = np.hypot(x[:, 0], x[:, 2] - 6e-3)
        return int(((abs(r - 2e-3) < 0.2e-3) & (x[:, 1] > phalanx.Y0 + 7.2e-3)).sum())

    assert rim_cells(rim) > 1.5 * rim_cells(plain)
    assert cells(rim) - cells(plain) < 0.5 * cells(plain)        # the rest barely changes


def test_hxt_meshes_the_thin_ldf_layer_without_slivers():
    regular = np.array([[[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], [[0, 0, 0], [1, 0, 0], [0, 1, 0],
                                                                             [1, 1, 1e-3]]], float)
    assert radius_ratio(regular) == pytest.approx([1.0, 0.0], abs=0.01)
    worst = lambda g: radius_ratio(g.mesh.geometry.x[g.mesh.geometry.dofmap]).min()
    delaunay, hxt = build(refinement=2), build(refinement=2, algorithm="hxt")
    assert worst(hxt) > 0.2 and worst(hxt) > worst(delaunay)     # delaunay: a flat tet across the layer
    assert hxt.facts["algorithm"] == "hxt" and 0.7 < cells(hxt) / cells(delaunay) < 1.0


@pytest.mark.parametrize("keys,key,words", [
    ({"refinement": 1, "target_cells": 5000}, "geometry.target_cells", "not both"),
    ({"target_cells": 100}, "geometry.target_cells", "[500, 5000000]"),
    ({"refinement": 1, "mesh_file": str(ROOT / "data" / "meshes" / "phalanx_coarse.msh")},
     "geometry.refinement", "mesh_file"),
    ({"size_edge": 1e-7}, "geometry.size_edge", "[1e-05, 0.01]"),
])
def test_conflicting_or_out_of_range_size_keys_are_refused(keys, key, words):
    with pytest.raises(ScenarioError) as e:
        GEOMETRY.regions(dict(DEFAULTS, **keys), "here.toml")
    assert e.value.where == key and words in str(e.value) and "here.toml" in str(e.value)


def test_check_refuses_both_keys_naming_the_file(tmp_path, capsys):
    path = tmp_path / "both.toml"
    path.write_text(f'extends = "{SET1}"\n[geometry]\nrefinement = 1\ntarget_cells = 5000\n')
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "geometry.target_cells" in err and "refinement" in err
    assert main(["check", str(SET1), "--set", "geometry.refinement=11"]) == 2
    assert "geometry.refinement" in capsys.readouterr().err


def test_a_run_records_the_mesh_it_got(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(SET1), "--out", str(out), "--quiet", "--set", "geometry.refinement=-1",
                 "--set", "time.end=1", "--set", "output.every=0", "--set", "output.plot=false"]) == 0
    info = json.loads((out / "run.json").read_text())
    g = build(refinement=-1)
    topology = g.mesh.topology
    topology.create_entities(1)
    vertices, edges = (topology.index_map(d).size_global for d in (0, 1))
    assert (info["cells"], info["vertices"]) == (cells(g), vertices)
    assert info["dofs"] == 3 * (vertices + edges) + 2 * vertices       # u P2, p_l P1, p_b P1
    assert info["mesh"] == pytest.approx(dict(g.facts))
    assert info["mesh"]["size_far"] == pytest.approx(DEFAULTS["size_far"] * 2 ** (1 / 3))
    assert math.isclose(info["mesh"]["size_factor"], 2 ** (1 / 3))
