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


def test_mesh_ladder():
    """Generated phalanx meshes from ~2k to beyond 250k cells (meshing only; a few minutes)."""
    from benchmarks import mesh_ladder

    rows = mesh_ladder.main([])
    assert max(r["cells"] for r in rows) >= 250_000


def test_solver_iterations():
    """fieldsplit: Krylov iterations per Newton iteration the same (±30 % of the median) over 24×
    in cells and on 1 and 2 ranks (about 15 minutes)."""
    from benchmarks import solver_scalability

    rows = solver_scalability.main(["iterations"])
    assert all(r["status"] == "completed" for r in rows)
    k = sorted(r["krylov_per_newton"] for r in rows)
    middle = k[len(k) // 2]
    assert 0.7 * middle <= k[0] and k[-1] <= 1.3 * middle     # the same count ±30 %


def test_solver_scaling_refined():
    """fieldsplit against chord and direct on the published refined mesh, 1 and 2 ranks."""
    from benchmarks import scaling

    rows = scaling.main(["--mesh-file", "data/meshes/phalanx_refined.msh", "--end", "3",
                         "--presets", "fieldsplit", "chord", "direct"])
    fs = {r["ranks"]: r for r in rows if r["preset"] == "fieldsplit" and r["status"] == "completed"}
    assert fs[1]["step_s"] / fs[2]["step_s"] > 1.5
    assert fs[2]["peak_memory_mb"] / 2 < 1024


def test_solver_against_chord():
    """fieldsplit and chord, same step control, refined mesh, first 60 s (about 4 minutes): ldf_pct
    within the step control's tolerance of each other (Newton's rtol = 1e-5 leaves the two presets'
    iterates 1e-5 apart, and the step control then picks slightly different steps; at a fixed Δt
    and rtol 1e-9 they agree to 1e-10, tests/fem/test_solvers.py and scaling_refined)."""
    from benchmarks import solver_scalability

    rows = solver_scalability.main(["against-chord"])
    assert all(r["status"] == "completed" for r in rows)
    assert rows[0]["max_ldf_diff"] < 0.2         # %-points: the probe tolerance of FAST
    assert abs(rows[0]["steps"] - rows[1]["steps"]) <= 0.1 * rows[0]["steps"]


SPACE_TIME_TOY = ["--grid", "--sets", "1", "--levels", "-3", "0", "--dt", "1", "0.5", "--ref-level", "0", "--ref-dt", "0.5", "--ref-scheme", "bdf2",
                  "--set", "time.end=6", "--checkpoint-steps", "2"]


def test_space_time_toy_interrupted_and_resumed(tmp_path):
    """The space-time driver on a toy plan (two coarse rungs, Δt 1 and 0.5 s, both schemes, 6 s):
    interrupted (SIGTERM to the driver) during a run, run again (that run resumed), reported; the
    resumed run's probes equal an uninterrupted run's (about 2 minutes)."""
    import json
    import signal
    import subprocess
    import sys
    import time

    import numpy as np

    from benchmarks.space_time import cli, runs, store

    dirs = ["--work", str(tmp_path / "work"), "--results", str(tmp_path / "results")]
    cmd = [sys.executable, "-m", "benchmarks.space_time", "run", *SPACE_TIME_TOY, *dirs]
    driver = subprocess.Popen(cmd, cwd=runs.ROOT)
    steps = tmp_path / "work" / "set1" / "L0_1_backward_euler" / "steps.csv"
    while driver.poll() is None and not (steps.exists() and len(steps.read_text().splitlines()) >= 4):
        time.sleep(0.1)
    driver.send_signal(signal.SIGTERM)
    assert driver.wait(timeout=300) == 3                        # runs left to do
    interrupted = runs.Run(1, "L0", 1.0, "backward_euler")
    assert store.state_of(interrupted, tmp_path / "work", tmp_path / "results") == "resume"
    assert cli.main(["run", *SPACE_TIME_TOY, *dirs]) == 0
    rec = json.loads(store.result_paths(tmp_path / "results", interrupted)[1].read_text())
    assert rec["status"] == "completed" and rec["segments"] == 2
    assert cli.main(["run", "--grid", "--sets", "1", "--levels", "0", "--dt", "1", "--schemes", "backward_euler",
                    "--ref-level", "0", "--ref-dt", "1", "--ref-scheme", "bdf2", "--set", "time.end=6", "--work", str(tmp_path / "w2"),
                    "--results", str(tmp_path / "r2")]) == 0
    resumed = store.read_probes(store.result_paths(tmp_path / "results", interrupted)[0])
    straight = store.read_probes(store.result_paths(tmp_path / "r2", interrupted)[0])
    assert np.allclose(resumed["ldf"], straight["ldf"], rtol=1e-8, atol=0)
    out = cli.main(["report", *SPACE_TIME_TOY, *dirs, "--out", str(tmp_path / "report")])
    assert out["missing"] == [] and len(out["rows"]) == 8
    assert all(np.isfinite(r["rmse"]) for r in out["rows"])
    assert (tmp_path / "report" / "space_time_set1.png").exists()


def _space_time_report():
    from benchmarks.space_time import cli, store

    if not any(store.RESULTS.glob("set*/*.json")):
        pytest.skip("no space-time results committed yet: run python3 -m benchmarks.space_time run")
    out = cli.main(["report"])
    return out, (store.RESULTS.parent / "space_time.md").read_text()


def test_space_time_report():
    """The report of the committed space-time results (benchmarks/results/space_time/, filled
    session by session by ``python3 -m benchmarks.space_time run --budget-minutes M``): every run
    with a reference has its errors, and each convergence verdict agrees with its number."""
    import re

    import numpy as np

    out, text = _space_time_report()
    refs = {(r["set"]) for r in out["rows"] if r["is_reference"] and r["status"] == "completed"}
    assert all(np.isfinite(r["rmse"]) for r in out["rows"] if r["set"] in refs and r["status"] == "completed")
    verdicts = re.findall(r"(?:RMSE |= )([0-9.]+)[^(]*\([^)]*?(meets|does NOT meet) the < ([0-9.]+)", text)
    assert verdicts, "no convergence verdict in the report"
    for value, verdict, criterion in verdicts:
        assert (verdict == "meets") == (float(value) < float(criterion)), (value, verdict, criterion)


@pytest.mark.xfail(strict=True, reason="measured: halving both changes Set1's reference by at most 0.115 + 0.225 = 0.34 "
                   "%-points RMS (its time-corrected reference by 0.17, within; L5 at the coarser tolerance is "
                   "1.26 from it); Set2's reference by 0.22 (0.24 with its time error from the fixed-step ladder; its "
                   "time-corrected reference by 0.14 with the steps' change solved to Newton 1e-9 or with the increment test, 0.34 at "
                   "1e-7); Set3's reference is 0.57 from the extrapolated fixed-step solution on L3, and probe control's "
                   "tolerance halvings do not converge, at Newton 1e-9 either (its time-corrected reference by 0.48; 0.18, "
                   "within, with the quiet steps capped as the tolerance is halved; docs/accuracy.md); "
                   "strict, so meeting it is noticed")
def test_space_time_reference_is_converged():
    """The issue's criterion: each reference changes by < 0.2 %-points RMS against half its
    resolution in space and time, once both runs exist."""
    _, text = _space_time_report()
    assert "does NOT meet" not in text


def test_step_control():
    """Probe step control over the full protocol, default mesh (about 6 minutes): restarting at
    the load onsets is what brings tolerance 0.4 inside 1 %-point RMS; the reference's settings
    are within 0.2 of the truth."""
    from benchmarks import step_control

    rows = {r["label"]: r for r in step_control.main([])}
    assert all(r["status"] == "completed" for r in rows.values())
    assert rows["probe-0.05"]["rmse_ldf_pct"] < 0.2
    assert rows["probe-0.4"]["rmse_ldf_pct"] < 1.0 < rows["probe-0.4-no-onsets"]["rmse_ldf_pct"]


def test_solver_protocol_refined():
    """The refined mesh's full Set1 protocol (about 10 minutes) against its time-converged
    reference (about 45 minutes, resumable): peak memory under 1 GB per rank, ldf_pct within
    1 %-point RMS of the reference."""
    from benchmarks import solver_scalability

    info = solver_scalability.main(["reference"])
    assert info["status"] == "completed"
    r = solver_scalability.main(["protocol", "--label", "fast-sor", *[f"--set={s}" for s in solver_scalability.FAST]])
    assert r["status"] == "completed" and r["peak_memory_mb"] / r["ranks"] < 1000
    assert r["rmse_ldf_pct"] < 1.0
    assert r["wall_s"] < 600        # the 10 minutes on 2 ranks, on the otherwise idle machine


def test_calibrated_discretisation(tmp_path):
    """The calibrated model on its discretisations (about 3 h on 2 cores, the refined mesh's run
    most of it): the fit's configuration reproduces the fit, and the draft's steps, not its mesh,
    carry most of the draft's error (benchmarks/results/calibrated_discretisation/)."""
    from benchmarks import calibrated_discretisation as cd

    results = tmp_path / "results"
    assert cd.main(["run", "--work", str(tmp_path / "work"), "--results", str(results)]) == 0
    rows = {r["config"]: r for r in cd.main(["report", "--results", str(results)])["rows"]}
    assert abs(rows["fit"]["rmse"] - cd.FIT_RMSE) < 0.05
    assert rows["draft_steps"]["ldf_pct_rms"] < rows["quick_mesh"]["ldf_pct_rms"]
