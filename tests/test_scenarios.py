"""Every scenario in scenarios/ runs, on a short protocol, serially and on 2 MPI ranks, with the
same probes to 1e-8 relative; one on a mesh bigger than the draft phalanx mesh runs its own scheme,
solver and outputs on the draft mesh (20 steps of the study's refined mesh on 1 and 2 ranks take
minutes), and is validated as shipped, its mesh file included. Scenarios whose short runs are the
same (a quick variant's, on the draft mesh, is its set's) are run once; the Terzaghi column, whose
full protocol is run on 1 and 2 ranks below, is not run short as well."""

import json

import numpy as np
import pytest

from poroframe.cli import main
from poroframe.core.scenario import apply_overrides, read_toml
from tests.helpers import SCENARIOS, read_probes, run_cli

pytestmark = pytest.mark.mpi
FILES = sorted(SCENARIOS.glob("*.toml"))


# the draft phalanx mesh (1,733 cells) for a phalanx scenario on a bigger one
SMALL_MESH = ('geometry.mesh_file=""', "geometry.refinement=0", "geometry.target_cells=0",
              'geometry.algorithm="delaunay"', "geometry.size_edge=0")


def on_big_mesh(path) -> bool:
    """A phalanx scenario on a mesh file or a generated mesh bigger than the draft's."""
    g = read_toml(path).get("geometry", {})
    return g.get("kind") == "phalanx" and bool(g.get("mesh_file") or g.get("refinement", 0) > 0
                                               or g.get("target_cells"))


def short(path):
    t = read_toml(path)["time"]
    end = min(t["end"], t.get("start", 0.0) + 20 * t["dt"])
    small = [a for o in SMALL_MESH for a in ("--set", o)] if on_big_mesh(path) else []
    return ["--set", f"time.end={end}", "--set", "output.every=0", *small]


def test_a_phalanx_scenario_on_a_big_mesh_is_run_on_the_draft_mesh():
    assert "geometry.refinement=0" in short(SCENARIOS / "phalanx_set1_quick.toml")
    assert 'geometry.mesh_file=""' in short(SCENARIOS / "phalanx_set2.toml")
    assert not any(a.startswith("geometry.") for a in short(SCENARIOS / "phalanx_set2_draft.toml"))


BIG = [p for p in FILES if on_big_mesh(p)]


@pytest.mark.parametrize("path", BIG, ids=[p.stem for p in BIG])
def test_a_scenario_run_on_the_draft_mesh_is_valid_as_shipped(path, capsys):
    assert main(["check", str(path)]) == 0, capsys.readouterr().err


def probe_sets(out):
    """{variant: probes} of a results directory (one entry, or one per sweep variant)."""
    if (out / "sweep.json").exists():
        variants = json.loads((out / "sweep.json").read_text())["variants"]
        return {label: read_probes(out / label) for label in variants}
    return {"": read_probes(out)}


def assert_same_probes(a, b, rtol=1e-8):
    assert list(a) == list(b)
    for name in a:
        scale = max(np.nanmax(np.abs(a[name])), 1e-300)   # blank (NaN) before a reference time
        np.testing.assert_allclose(b[name], a[name], rtol=rtol, atol=rtol * scale, err_msg=name)


def short_configuration(path):
    """What a scenario's short run runs: its content with the short protocol's overrides, its name
    aside; a phalanx's draft-mesh keys written out (their values are the generator's defaults, so a
    scenario that leaves them out runs the same mesh)."""
    raw, _ = apply_overrides(read_toml(path), short(path)[1::2])
    if raw.get("geometry", {}).get("kind") == "phalanx" and not on_big_mesh(path):
        raw, _ = apply_overrides(raw, SMALL_MESH)
    return {k: v for k, v in raw.items() if k != "metadata"}


def distinct(files):
    """The files whose short runs differ: a quick variant run on the draft mesh is its set's run."""
    seen, out = [], []
    for path in files:
        c = short_configuration(path)
        if c not in seen:
            seen.append(c)
            out.append(path)
    return out


FULL_PROTOCOL = SCENARIOS / "terzaghi_column.toml"   # its whole protocol: test_terzaghi_full_protocol_...
RUN = [p for p in distinct(FILES) if p != FULL_PROTOCOL]


def test_only_identical_short_runs_and_the_full_protocol_run_are_left_out():
    assert FULL_PROTOCOL in FILES and FULL_PROTOCOL not in RUN
    left_out = sorted(p.stem for p in set(FILES) - set(RUN) - {FULL_PROTOCOL})
    assert left_out == ["oxygen_phalanx_quick", "phalanx_set1_quick", "phalanx_set2_quick", "phalanx_set3_quick"]
    for stem in left_out:
        twin = SCENARIOS / (stem.removesuffix("_quick") + ".toml")
        assert short_configuration(SCENARIOS / f"{stem}.toml") == short_configuration(twin)


@pytest.mark.parametrize("path", RUN, ids=[p.stem for p in RUN])
def test_scenario_serial_and_two_ranks(path, tmp_path):
    results = []
    for ranks in (1, 2):
        out = tmp_path / f"r{ranks}"
        r = run_cli(["run", path, "--out", out, "--quiet", *short(path)], ranks=ranks)
        assert r.returncode == 0, r.stderr[-3000:]
        results.append(probe_sets(out))
    assert list(results[0]) == list(results[1])
    for label in results[0]:
        assert_same_probes(results[0][label], results[1][label])


def test_terzaghi_full_protocol_one_and_two_ranks(tmp_path):
    results = []
    for ranks in (1, 2):
        out = tmp_path / f"r{ranks}"
        r = run_cli(["run", FULL_PROTOCOL, "--out", out, "--quiet",
                     "--set", "output.every=0"], ranks=ranks)
        assert r.returncode == 0, r.stderr[-3000:]
        results.append(read_probes(out))
    assert len(results[0]["time"]) == 291
    assert_same_probes(*results)
