"""The vascular-tone plugin: its signal's ODE against the exact solution (order 1 in Δt), the
zero-gain limit equal to the model without the plugin, the O2 balance with the tone active, the
start-up errors without the oxygen or vascular phase, the raised post-release flux with a gain,
and the same probes on 2 MPI ranks."""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import ufl

from poroframe.core import scenario as sc
from poroframe.core.hookspecs import hookimpl
from poroframe.core.phase import Field, Phase, PhaseType, StateQuantity, Term
from poroframe.core.plugin import load_registry
from poroframe.run import run
from poroframe_builtins.oxygen import MASS_FRACTION_PER_MMHG

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"
TAU, P_REF, PERIOD = 10.0, 30.0, 20.0
LAMBDA = 2 * math.pi / PERIOD



def _draft_steps() -> list[str]:
    """The draft discretisation's steps and Newton tolerances (scenarios/discretisations/
    phalanx_draft.toml: backward Euler at a fixed Δt = 1 s): runs at different gains are compared
    at the same instants, and their O2 balance at the draft's tight tolerance."""
    import tomllib

    draft = tomllib.loads((SCENARIOS / "discretisations" / "phalanx_draft.toml").read_text())
    return [f"{t}.{k}={sc.toml_value(v)}" for t in ("time", "solver") for k, v in draft[t].items()]


# the oxygenated phalanx, small: coarse generated mesh, the draft's steps, one compressed load cycle
# (load 5-15 s, held to 35 s, released by 45 s), 70 s
SHORT = ["geometry.size_probe=1e-3", "geometry.size_inlet=2e-3", "geometry.size_far=3e-3", "output.every=0",
         "output.plot=false", "output.fields=[]", "checkpoint.every_steps=0", *_draft_steps(), "time.end=70.0",
         "curves.protocol.points=[[0.0, 0.0], [5.0, 0.0], [15.0, 15800.0], [35.0, 15800.0], [45.0, 0.0]]"]
RELEASE = 45.0


def read_probes(path):
    from poroframe.run.output import read_csv

    header, data = read_csv(Path(path) / "probes.csv")
    return {name: data[:, i] for i, name in enumerate(header)}


def run_scenario(path, out, sets=(), registry=None):
    registry = registry or load_registry()
    info = run(sc.load(path, registry, list(sets)), registry, out, quiet=True)
    assert info["status"] == "completed"
    return read_probes(out)


def cli(args, ranks=1, timeout=600):
    cmd = [sys.executable, "-m", "poroframe.cli", *map(str, args)]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env=dict(os.environ, PYTHONUNBUFFERED="1"))


# ----------------------------------------------------------------------------- the signal's ODE
def deficit(t):
    """The prescribed O2 deficit D(t) = (1 − cos λt)/2 ∈ [0, 1]."""
    return 0.5 * (1 - np.cos(LAMBDA * t))


def exact_signal(t):
    """τ s' = D − s, s(0) = 0, with D = (1 − cos λt)/2."""
    a = LAMBDA * TAU
    decay = np.exp(-t / TAU)
    return 0.5 * (1 - decay) - 0.5 * (np.cos(LAMBDA * t) + a * np.sin(LAMBDA * t) - decay) / (1 + a * a)


SOLID_PRESSURE = 500.0   # Pa, prescribed p_s (with p_b = 0: transmural pressure −500 Pa)


def prescribed_plugin(oxygenated=False):
    """Test-only phase ``prescribed``: ω(t) = β·P_ref·(1 − D(t)) (so the deficit is D(t)), or
    2·β·P_ref (no deficit) if ``oxygenated``; a constant vascular mobility, a solid pressure p_s,
    and a trivial unknown p_b = 0 so that there is a problem to solve."""
    def omega(s):
        if oxygenated:
            return 2 * MASS_FRACTION_PER_MMHG * P_REF + 0 * s.measures.time
        return MASS_FRACTION_PER_MMHG * P_REF * (1 - 0.5 * (1 - ufl.cos(LAMBDA * s.measures.time)))

    phase = Phase("prescribed", fields=(Field("p_b", "Pa", "placeholder"),),
                  quantities=(StateQuantity("oxygen.mass_fraction", omega, "-", "prescribed ω(t)"),
                              StateQuantity("vascular.mobility", lambda s: 1.0, "m^2/(Pa s)", "constant"),
                              StateQuantity("interstitium.solid_pressure",
                                            lambda s: SOLID_PRESSURE + 0 * s.field("p_b"), "Pa", "constant")),
                  terms=(Term("p_b", lambda s: s.field("p_b") * s.test("p_b") * s.measures.dx, "p_b = 0"),))

    class Plugin:
        @hookimpl
        def poroframe_register_phases(self, register):
            register(PhaseType("prescribed", "prescribed O2 history (test only)", (), lambda p, l: phase))

    return Plugin()


ODE = """
[metadata]
name = "tone_ode"
[geometry]
kind = "column"
height = 1e-4
width = 1e-4
cells_x = 1
cells_y = 1
[phases.prescribed]
[phases.vascular_tone]
time_constant = {tau}
reference_pO2 = {p_ref}
gain = 2.0
{extra}
[time]
dt = {dt}
end = {end}
[probes.s]
quantity = "tone_signal"
[probes.f]
quantity = "tone_factor"
[output]
fields = []
plot = false
"""


def test_signal_follows_its_ode_with_backward_euler_order_one(tmp_path):
    registry = load_registry([prescribed_plugin()])
    errors, steps = [], (10, 20, 40, 80)
    for n in steps:
        dt = PERIOD / n
        path = tmp_path / f"ode{n}.toml"
        path.write_text(ODE.format(tau=TAU, p_ref=P_REF, dt=dt, end=PERIOD, extra=""))
        p = run_scenario(path, tmp_path / f"ode{n}", registry=registry)
        t, s = p["time"], p["s"]
        assert len(t) == n + 1
        # the scheme itself: s_{k+1} = (s_k + (Δt/τ) D(t_{k+1}))/(1 + Δt/τ), to rounding
        r = dt / TAU
        np.testing.assert_allclose(s[1:], (s[:-1] + r * deficit(t[1:])) / (1 + r), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(p["f"], 1 + 2.0 * s, rtol=1e-12)          # the linear law
        errors.append(np.max(np.abs(s - exact_signal(t))))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1)]
    print(f"\nsignal ODE: Δt = {[PERIOD / n for n in steps]} s, max errors {np.array(errors)}, "
          f"observed orders {np.round(orders, 3)}")
    assert errors[-1] < 2e-2 * np.max(exact_signal(np.linspace(0, PERIOD, 201)))
    assert all(0.9 < q < 1.1 for q in orders)


def test_exponential_law_and_myogenic_drive(tmp_path):
    """No O2 deficit, p_b − p_s = −500 Pa below Π_ref = 1500 Pa: M = c_m·2000 = 0.4 constant, so
    s_{k+1} = (s_k + r M)/(1 + r), and f = exp(g s)."""
    registry = load_registry([prescribed_plugin(oxygenated=True)])
    path, dt = tmp_path / "myo.toml", 2.0
    extra = 'law = "exponential"\nmyogenic_gain = 2e-4\nmyogenic_reference = 1500.0'
    path.write_text(ODE.format(tau=TAU, p_ref=P_REF, dt=dt, end=PERIOD, extra=extra))
    p = run_scenario(path, tmp_path / "myo", registry=registry)
    s, r, m = p["s"], dt / TAU, 2e-4 * (1500.0 + SOLID_PRESSURE)
    assert s[-1] > 0.5 * m
    np.testing.assert_allclose(s[1:], (s[:-1] + r * m) / (1 + r), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(p["f"], np.exp(2.0 * s), rtol=1e-12)


# ----------------------------------------------------------------------------- the phalanx
@pytest.fixture(scope="module")
def phalanx(tmp_path_factory):
    """Probes of the short oxygenated phalanx: without the plugin, with it at g = 0 and at g = 10."""
    root = tmp_path_factory.mktemp("phalanx")
    tone = SCENARIOS / "phalanx_tone.toml"
    return {"plain": run_scenario(SCENARIOS / "phalanx_oxygen.toml", root / "plain", SHORT),
            "g0": run_scenario(tone, root / "g0", SHORT + ["phases.vascular_tone.gain=0.0"]),
            "g10": run_scenario(tone, root / "g10", SHORT + ["phases.vascular_tone.gain=10.0"]),
            "g10m4": run_scenario(tone, root / "g10m4", SHORT + ["phases.vascular_tone.gain=10.0",
                                                                 "phases.vascular_tone.openness_exponent=4.0"])}


def test_zero_gain_is_the_model_without_the_plugin(phalanx):
    plain, g0 = phalanx["plain"], phalanx["g0"]
    assert np.nanmax(g0["tone_signal_ldf"]) > 0.01        # the signal is produced, and has no effect
    assert np.all(g0["tone_factor_ldf"][1:] == 1.0)
    assert set(plain) < set(g0)
    for name, a in plain.items():
        scale = max(np.nanmax(np.abs(a)), 1e-300)
        np.testing.assert_allclose(g0[name], a, rtol=1e-10, atol=1e-10 * scale, err_msg=name)


def balance_closure(p):
    """Largest relative closure per step of storage + advection = supply − consumption (the
    oxygenated phalanx has no O2 boundary flux)."""
    terms = np.array([p["o2_storage"], p["o2_advection"], -p["o2_supply"], p["o2_consumption"]])[:, 1:]
    return float(np.max(np.abs(terms.sum(axis=0)) / np.max(np.abs(terms), axis=0)))


def test_oxygen_mass_balance_closes_with_the_tone_active(phalanx):
    g10 = phalanx["g10"]
    assert np.nanmax(g10["tone_factor_ldf"]) > 1.5                        # the tone is at work
    plain, tone = balance_closure(phalanx["plain"]), balance_closure(g10)
    print(f"\nO2 balance: largest relative closure per step {plain:.2e} without, {tone:.2e} with the tone")
    assert tone < 1e-7 and plain < 1e-7


def test_a_gain_raises_the_post_release_flux(phalanx):
    g0, g10 = phalanx["g0"], phalanx["g10"]
    t = g0["time"]
    before = np.isfinite(g0["ldf_pct"]) & (g10["tone_signal_ldf"] < 1e-4)      # no deficit yet
    after = t > RELEASE
    assert before.sum() >= 3
    np.testing.assert_allclose(g10["ldf_pct"][before], g0["ldf_pct"][before], rtol=1e-3)
    peak0, peak10 = np.nanmax(g0["ldf_pct"][after]), np.nanmax(g10["ldf_pct"][after])
    print(f"\npost-release LDF peak: {peak0:.1f} % at g = 0, {peak10:.1f} % at g = 10")
    assert peak10 > 1.1 * peak0
    assert np.all(g10["ldf_pct"][after] > g0["ldf_pct"][after])


def test_the_openness_gate_keeps_the_dilation_off_the_compressed_vessels(phalanx):
    """With m > 0 the dilation acts on open vessels only: under the load (compressed vessels,
    signal building) the gated flux stays below the ungated one at the same gain; after the
    release the gated tone still raises the flux above the model without tone."""
    g0, g10, gated = phalanx["g0"], phalanx["g10"], phalanx["g10m4"]
    t = g0["time"]
    load, after = (t > 25.0) & (t < 35.0), t > RELEASE + 5.0
    assert np.nanmax(g10["tone_factor_ldf"][load]) > 1.2                 # dilated, ungated
    assert np.all(gated["tone_factor_ldf"][load] < g10["tone_factor_ldf"][load])
    assert np.all(gated["ldf_pct"][load] < g10["ldf_pct"][load])
    assert np.all(gated["ldf_pct"][after] > g0["ldf_pct"][after])
    print(f"\nLDF under load (25-35 s): {np.mean(g0['ldf_pct'][load]):.1f} % without tone, "
          f"{np.mean(g10['ldf_pct'][load]):.1f} ungated, {np.mean(gated['ldf_pct'][load]):.1f} gated (m = 4)")


# ----------------------------------------------------------------------------- start-up errors
def test_without_oxygen_the_start_up_error_names_the_phase_to_add(tmp_path):
    path = tmp_path / "no_oxygen.toml"
    path.write_text('extends = "{}"\n[phases.vascular_tone]\ngain = 1.0\n'.format((SCENARIOS / "phalanx_set2_draft.toml").as_posix()))
    r = cli(["check", path])
    assert r.returncode == 2, r.stdout + r.stderr
    assert "phase 'vascular_tone' requires state quantity 'oxygen.mass_fraction'" in r.stderr
    assert "provided by phase oxygen): add [phases.oxygen] to the scenario" in r.stderr


def test_without_vascular_the_start_up_error_names_the_phase_to_add(tmp_path):
    path = tmp_path / "no_vascular.toml"
    path.write_text('extends = "{}"\n[phases.oxygen]\n[phases.vascular_tone]\n'.format(
        (SCENARIOS / "terzaghi_column.toml").as_posix()))
    r = cli(["check", path])
    assert r.returncode == 2, r.stdout + r.stderr
    assert "of phase 'vascular_tone' requires state quantity 'vascular.mobility'" in r.stderr
    assert "provided by phase vascular): add [phases.vascular] to the scenario" in r.stderr


def test_registered_and_documented():
    registry = load_registry()
    assert registry.provider[("phase", "vascular_tone")] == "vascular_tone"
    doc = registry.phases["vascular_tone"].build.__doc__
    for p in registry.phases["vascular_tone"].parameters:      # each parameter stated, with its unit
        assert f"``{p.name}``" in doc and p.description, p.name
        assert p.unit == "-" or f"[{p.unit}]" in doc, p.name


# ----------------------------------------------------------------------------- MPI
@pytest.mark.mpi
def test_two_ranks_give_the_serial_probes(phalanx, tmp_path):
    out = tmp_path / "r2"
    sets = [a for s in SHORT + ["phases.vascular_tone.gain=10.0"] for a in ("--set", s)]
    r = cli(["run", SCENARIOS / "phalanx_tone.toml", "--out", out, "--quiet", *sets], ranks=2)
    assert r.returncode == 0, r.stderr[-3000:]
    two = read_probes(out)
    for name, a in phalanx["g10"].items():
        scale = max(np.nanmax(np.abs(a)), 1e-300)
        np.testing.assert_allclose(two[name], a, rtol=1e-8, atol=1e-8 * scale, err_msg=name)
