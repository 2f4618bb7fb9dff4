"""The error metrics, observed orders and Richardson projections of the space–time report.
(benchmarks/space_time/metrics.py, issue 18)"""

import math

import numpy as np
import pytest

from benchmarks.space_time import metrics


def test_errors_interpolate_the_run_onto_the_reference_times():
    t = np.arange(0.0, 10.01, 0.5)
    ref = {"time": t, "ldf_pct": 100 + t}
    coarse_t = np.arange(0.0, 10.01, 2.0)
    run = {"time": coarse_t, "ldf_pct": 100 + coarse_t + 1.0}       # linear: interpolation exact
    rmse, emax, n = metrics.errors_against(ref, run)
    assert (rmse, emax, n) == (pytest.approx(1.0), pytest.approx(1.0), 11)   # t ≥ 5 s: 5, 5.5, …, 10
    bumped = {"time": t, "ldf_pct": 100 + t + np.where(t == 7.0, 3.0, 0.0)}
    rmse, emax, n = metrics.errors_against(ref, bumped)
    assert emax == pytest.approx(3.0) and rmse == pytest.approx(3.0 / math.sqrt(11))
    short = {"time": np.arange(0.0, 8.01, 1.0), "ldf_pct": 100 + np.arange(0.0, 8.01, 1.0)}
    assert math.isnan(metrics.errors_against(ref, short)[0])
    # the study's metric is the RMSE over the window, sampled every second as its outputs, over sqrt(N)
    assert metrics.study_rmse(ref, run, window=(5.0, 10.0)) == (pytest.approx(1.0 / math.sqrt(6)), pytest.approx(1.0), 6)
    assert math.isnan(metrics.study_rmse(ref, short, window=(5.0, 10.0))[0])



def test_renormalised_at_five_seconds_removes_a_late_normalisation():
    t = np.array([0.0, 2.0, 4.0, 6.0, 8.0])
    ldf = np.array([0.0, 1.0, 2.0, 3.0, 4.0])               # linear: ldf(5 s) = 2.5
    run = {"time": t, "ldf": ldf, "ldf_pct": 100 * ldf / 3.0}  # as reported: relative to 6 s
    r = metrics.renormalised(run)
    assert r["time"].tolist() == [5.0, 6.0, 8.0]
    assert r["ldf_pct"] == pytest.approx([100.0, 120.0, 160.0])



def test_pareto_front():
    pts = [(10.0, 1.0), (5.0, 2.0), (20.0, 1.5), (30.0, 0.1), (1.0, 3.0)]
    assert metrics.pareto_front(pts) == [(1.0, 3.0), (5.0, 2.0), (10.0, 1.0), (30.0, 0.1)]



@pytest.mark.parametrize("p", [0.7, 1.0, 2.0, 3.0])
def test_observed_order_and_richardson_recover_a_power_law(p):
    h8, c = 1.0, 0.3
    err = {k: c * (h8 * 2.0 ** (k / 3)) ** p for k in (0, 2, 3)}      # k levels coarser than the finest
    d3, d2 = err[3] - err[0], err[2] - err[0]
    got = metrics.observed_order(d3, d2, 2.0, 2.0 ** (2 / 3))
    assert got == pytest.approx(p, rel=1e-6)
    assert metrics.richardson_error(d3, 2.0, got) == pytest.approx(err[0], rel=1e-5)
    assert math.isnan(metrics.observed_order(d3, d3 * 2, 2.0, 2.0 ** (2 / 3)))   # the nearer run further away
    assert math.isnan(metrics.observed_order(0.0, d2, 2.0, 1.5))
