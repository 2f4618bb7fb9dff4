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
