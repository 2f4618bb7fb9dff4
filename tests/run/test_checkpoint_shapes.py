"""Malformed checkpoint.json of any shape (poroframe.run.checkpoint.problem_with, find): a
damaged checkpoint, skipped for the previous good one or refused naming it, never a traceback."""

import json

import pytest
from mpi4py import MPI

from poroframe.errors import ScenarioError
from poroframe.run import checkpoint

SHAPES = {"a list": [1, 2, 3], "a number": 3, "null": None, "missing keys": {"step": 10},
          "wrong types": {"format": checkpoint.FORMAT, "step": "ten", "time": [], "files": 3},
          "files not pairs": {"format": checkpoint.FORMAT, "files": {"state.bp": 3}},
          "escaping file": {"format": checkpoint.FORMAT, "files": {"../x": [1, "0" * 64]}}}


def good_manifest():
    return {"format": checkpoint.FORMAT, "step": 10, "time": 5.0, "files": {}, "problem": {},
            "observers": {"statistics": {"statistics": {}}}, "regions": {"top": [1, 2]},
            "fingerprint": "x", "plugins": {}, "layout": [], "stepper": {}}


def write(path, content, raw=False):
    path.mkdir(parents=True)
    (path / checkpoint.MANIFEST).write_text(content if raw else json.dumps(content))


@pytest.mark.parametrize("label", list(SHAPES))
def test_every_wrong_shape_is_a_damaged_checkpoint(tmp_path, label):
    d = tmp_path / "checkpoints" / "step-00000010"
    shape = SHAPES[label]
    if isinstance(shape, dict) and "step" not in shape:
        shape = dict(good_manifest(), **shape)
    write(d, shape)
    with pytest.raises(ScenarioError, match=r"no good checkpoint: step-00000010: checkpoint.json"):
        checkpoint.find(tmp_path, MPI.COMM_WORLD)


def test_a_good_manifest_is_taken(tmp_path):
    write(tmp_path / "checkpoints" / "step-00000010", good_manifest())
    assert checkpoint.find(tmp_path, MPI.COMM_WORLD).manifest["step"] == 10


def test_text_and_empty_files(tmp_path):
    for i, text in enumerate(["", "{{{ no", "\xff"]):
        d = tmp_path / f"step-{i:08d}"
        write(d, text, raw=True)
        assert "unreadable" in checkpoint.problem_with(d)


def test_find_falls_back_to_the_previous_good_one_or_refuses(tmp_path):
    write(tmp_path / "checkpoints" / "step-00000010", good_manifest())
    write(tmp_path / "checkpoints" / "step-00000020", [1, 2, 3])
    found = checkpoint.find(tmp_path, MPI.COMM_WORLD)
    assert found.path.name == "step-00000010" and "holds a list" in found.skipped[0]
    (tmp_path / "checkpoints" / "step-00000010" / checkpoint.MANIFEST).write_text('{"step": 10}')
    with pytest.raises(ScenarioError, match="no good checkpoint"):
        checkpoint.find(tmp_path, MPI.COMM_WORLD)
