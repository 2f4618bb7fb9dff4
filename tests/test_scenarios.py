"""Every scenario in scenarios/ runs, on a short protocol, serially and on 2 MPI ranks, with the
same probes to 1e-8 relative."""

import json

import numpy as np
import pytest

from poroframe.core.scenario import read_toml
from tests.helpers import SCENARIOS, read_probes, run_cli

pytestmark = pytest.mark.mpi
FILES = sorted(SCENARIOS.glob("*.toml"))


def short(path):
    t = read_toml(path)["time"]
    end = min(t["end"], t.get("start", 0.0) + 20 * t["dt"])
    return ["--set", f"time.end={end}", "--set", "output.every=0"]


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


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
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
        r = run_cli(["run", SCENARIOS / "terzaghi_column.toml", "--out", out, "--quiet",
                     "--set", "output.every=0"], ranks=ranks)
        assert r.returncode == 0, r.stderr[-3000:]
        results.append(read_probes(out))
    assert len(results[0]["time"]) == 291
    assert_same_probes(*results)
