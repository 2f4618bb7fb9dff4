"""Checks a run makes on its mesh before the results directory exists (slice planes outside the
mesh, empty probe regions) and the warnings of an absurd step count or field output
(poroframe.run.slices.check_planes, poroframe.run.probes.check_regions, poroframe.run.lifecycle)."""

from types import MappingProxyType

import pytest
from mpi4py import MPI

from poroframe.cli import main
from poroframe.core import scenario as sc
from poroframe.core.geometry import Geometry, Region
from poroframe.core.plugin import load_registry
from poroframe.errors import RunStopped, ScenarioError
from poroframe.run import lifecycle
from poroframe.run.probes import check_regions
from tests.helpers import SCENARIOS

TERZAGHI = SCENARIOS / "terzaghi_column.toml"


def test_a_slice_plane_outside_the_mesh_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(SCENARIOS / "oxygen_phalanx.toml"), "--out", str(out), "--quiet",
                 "--set", "output.slices.pO2.position=0.5"]) == 2
    err = capsys.readouterr().err
    assert "[output.slices.pO2.position]" in err and "misses the mesh" in err and "allowed: a position in" in err
    assert not out.exists()


def test_an_empty_probe_region_is_refused_naming_the_probe():
    registry = load_registry()
    s = sc.load(TERZAGHI, registry)
    g = registry.geometries["column"].build(MPI.COMM_WORLD, s.geometry.parameters)
    check_regions(g, s.probes, s.blame, MPI.COMM_WORLD)          # the real regions: fine
    regions = dict(g.regions, bottom=Region("bottom", g.regions["bottom"].dim, 999))
    empty = Geometry(g.mesh, g.cell_tags, g.facet_tags, MappingProxyType(regions))
    with pytest.raises(ScenarioError, match=r"\[probes.p_bottom.region\].*empty"):
        check_regions(empty, s.probes, s.blame, MPI.COMM_WORLD)


def test_an_absurd_step_count_is_warned_of_not_refused(capsys):
    assert main(["check", str(TERZAGHI), "--set", "time.dt=1e-4"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "1.45e+06 steps" in err and "time.dt" in err
    assert main(["check", str(TERZAGHI)]) == 0
    assert "warning" not in capsys.readouterr().err


def test_the_field_output_estimate_scales_with_writes_and_nodes():
    registry = load_registry()
    from poroframe.core.model import prepare

    s = sc.load(TERZAGHI, registry, ["time.dt=1e-3", "output.every=1"])
    model = prepare(s, registry)
    # 145000 steps, u (2 components) and p_l: 3 values per node, 8 bytes each
    assert lifecycle.field_bytes(s, model, 1000) == pytest.approx(8 * 3 * 1000 * 145001)


def test_a_stop_without_a_checkpoint_does_not_advise_resume(tmp_path):
    """The stop observer words the stop: --resume only when a checkpoint exists."""
    import signal as sig
    from types import SimpleNamespace

    from poroframe.run.loop import StepInfo
    from poroframe.run.signals import StopOnSignal

    stopper = StopOnSignal(SimpleNamespace(stop=lambda comm: int(sig.SIGTERM)), MPI.COMM_WORLD, tmp_path,
                           lambda reason: None)
    step = StepInfo(1.5, 0.5, 3, None, None, 0, False)
    outcome = lifecycle.Outcome()
    with pytest.raises(RunStopped) as e:
        with lifecycle.recorded(outcome):
            stopper.on_accept(step)
    assert "--resume" not in str(e.value) and "no checkpoint" in str(e.value)
    assert outcome.status == "interrupted"
    (tmp_path / "checkpoints" / "step-00000003").mkdir(parents=True)
    with pytest.raises(RunStopped, match="--resume"):
        with lifecycle.recorded(lifecycle.Outcome()):
            stopper.on_accept(step)