"""The pure parts of benchmarks/mesh_geometry.py: differences from the finest rung and the table."""

import pytest

from benchmarks import mesh_geometry as mg


def _row(rung, cells, v):
    return {"rung": rung, "cells": cells, **{c: v for c, _, _ in mg.MEASURES}}


def test_relative_differences_and_table():
    rows = mg.relative([_row("coarse", 17127, 99.0), _row("L5", 32015, 100.0)], "L5")
    col = mg.MEASURES[0][0]
    assert rows[0][f"{col} vs L5 [%]"] == pytest.approx(-1.0)
    assert rows[1][f"{col} vs L5 [%]"] == 0.0
    text = mg.table(rows, "L5").splitlines()
    assert len(text) == 4 and text[2].startswith("| coarse | 17127 | 99.0000") and "-1.000" in text[2]
