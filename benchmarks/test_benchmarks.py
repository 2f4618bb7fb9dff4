"""Benchmarks, run only by ``make bench`` (marker ``benchmark``)."""

import pytest

pytestmark = pytest.mark.benchmark


def test_terzaghi_speed_error(tmp_path):
    from benchmarks import terzaghi_speed_error

    rows = terzaghi_speed_error.main([])
    finest = min(rows, key=lambda r: r["err_p_bottom"])
    assert finest["err_p_bottom"] < 0.005


def test_column_table():
    from benchmarks import column_table

    rows = column_table.main([])
    assert len(rows) == 4 * 5


def test_phalanx_speed_error():
    """The Pareto table of the phalanx (generated mesh, full protocol; about 1.5 hours)."""
    from benchmarks import solver_pareto

    rows = {r["label"]: r for r in solver_pareto.main(["--jobs", "2"])}
    direct, chord = rows["direct-fixed"], rows["chord-fixed"]
    assert direct["status"] == chord["status"] == "completed"
    # the default preset: the published solver's answer, faster
    assert abs(chord["rmse_ldf_pct"] - direct["rmse_ldf_pct"]) < 0.05
    assert chord["wall_s"] < direct["wall_s"] / 2
    # the converged solution is within 1 %-point of the dt/4 run (backward Euler, first order)
    assert rows["reference"]["rmse_ldf_pct"] < 1.0


def test_scaling():
    """1 and 2 ranks, time per step by phase, and the weak-scaling projection (generated mesh)."""
    from benchmarks import scaling

    rows = scaling.main(["--end", "8"])
    measured = [r for r in rows if r["status"] == "completed"]
    assert len(measured) == 4
    assert all(r["step_s"] > 0 for r in measured)


def test_checkpoint_cost():
    """Checkpoint size, write and read times on the refined phalanx; overhead on the full
    protocol of the generated one (about 15 minutes)."""
    from benchmarks import checkpoint_cost

    sizes, overhead = checkpoint_cost.main([])
    assert all(r["seconds"] > 0 and r["mb"] > 0 for r in sizes)
    assert overhead[1]["checkpoints"] == 17 and overhead[1]["write_pct"] < 5
