"""The phalanx scenarios on a coarse generated mesh, first load cycle, serial and 2 ranks."""

import numpy as np
import pytest

from tests.helpers import SCENARIOS, read_probes, run_cli

pytestmark = pytest.mark.mpi


def test_first_load_cycle_serial_and_two_ranks(tmp_path):
    results = []
    for ranks in (1, 2):
        out = tmp_path / f"r{ranks}"
        coarse = ["geometry.size_probe=0.8e-3", "geometry.size_inlet=1.5e-3", "geometry.size_far=2.5e-3"]
        r = run_cli(["run", SCENARIOS / "phalanx_set1_draft.toml", "--out", out, "--quiet", "--set", "time.end=110",
                     "--set", "output.every=0", *[a for s in coarse for a in ("--set", s)]], ranks=ranks,
                    timeout=900)
        assert r.returncode == 0, r.stderr[-3000:]
        results.append(read_probes(out))
    serial, parallel = results
    for name in serial:
        a, b = serial[name], parallel[name]
        ok = np.isfinite(a)
        assert np.array_equal(ok, np.isfinite(b)), name
        np.testing.assert_allclose(b[ok], a[ok], rtol=1e-8, atol=1e-8 * np.abs(a[ok]).max(), err_msg=name)
    t = serial["time"]
    assert np.isnan(serial["ldf_pct"][t < 5]).all() and serial["ldf_pct"][t == 5][0] == 100.0
    hold = (t >= 27 + 20) & (t <= 85)                  # the 15.8 kPa plateau, after its onset
    assert np.all(serial["load"][hold] == 15800.0)
    assert np.all(serial["ldf_pct"][hold] < 80.0)       # ischaemia under the probe
    assert np.all(serial["u_probe"][hold] < -5e-5)      # the probe indents the skin (> 50 µm)
    assert serial["eps_b_ldf"][hold].max() < serial["eps_b_ldf"][t == 5][0]   # vessels squeezed
    assert serial["ldf_pct"][-1] > serial["ldf_pct"][hold].max()              # flow returns after release
