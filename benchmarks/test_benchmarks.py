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
    """The Pareto table of the phalanx (generated mesh, full protocol; about an hour)."""
    from benchmarks import solver_pareto

    rows = {r["label"]: r for r in solver_pareto.main(["--jobs", "2"])}
    assert rows["direct-fixed"]["status"] == "completed"
    # the default preset and step policy: within 1 %-point of the converged solution, faster
    # than the published solver
    best = rows["chord-adaptive-1e-2"]
    assert best["rmse_ldf_pct"] < 1.0
    assert best["wall_s"] < rows["direct-fixed"]["wall_s"]


def test_scaling():
    """1 and 2 ranks, time per step by phase, and the weak-scaling projection (generated mesh)."""
    from benchmarks import scaling

    rows = scaling.main(["--end", "8"])
    measured = [r for r in rows if r["status"] == "completed"]
    assert len(measured) == 4
    assert all(r["step_s"] > 0 for r in measured)
