# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A first run: Terzaghi's consolidation from Python
#
# A column of solid and interstitial fluid (`scenarios/terzaghi_column.toml`) is loaded on its
# drained top by a 200 Pa ramp. We load the scenario with a finer time step, run it, read the
# probes as a pandas DataFrame and compare the bottom pressure with Terzaghi's solution
# (oedometric modulus M = E(1−ν)/((1+ν)(1−2ν)), consolidation coefficient c = (k/μ)·M).
#
# Run it as a script (`bin/fenicsx python3 examples/first_run.py`) or open it as a notebook
# (jupytext). `POROFRAME_EXAMPLE_QUICK=1` shortens the protocol (as CI does).

# %%
import math
import os
from pathlib import Path

import numpy as np

import poroframe.api as pf

QUICK = os.environ.get("POROFRAME_EXAMPLE_QUICK") == "1"
ROOT = Path(__file__).resolve().parents[1] if "__file__" in globals() else Path.cwd()
OUT = Path(os.environ.get("POROFRAME_EXAMPLE_OUT", ROOT / "results" / "examples")) / "first_run"

# %% [markdown]
# ## Load and check
# Overrides are a dict of the scenario's keys; a wrong key or value raises a `ScenarioError`
# naming it, before anything is built.

# %%
overrides = {"time.dt": 0.25, "time.end": 40.0 if QUICK else 145.0, "output.fields": []}
scenario = pf.load(ROOT / "scenarios" / "terzaghi_column.toml", overrides)
model = pf.check(ROOT / "scenarios" / "terzaghi_column.toml", overrides)
print("phases:", [p.name for p in model.phases], "fields:", [f.name for f in model.fields])

# %% [markdown]
# ## Run and read the probes

# %%
result = pf.run(scenario, OUT / "run", overwrite=True)       # replaces an earlier run of this example
print(result.status, f"in {result.statistics['wall_time_s']:.1f} s,", result.statistics["steps"], "steps")
probes = result.probes
probes.head()

# %% [markdown]
# ## Against Terzaghi's solution
# After the ramp (t > 15 s) the load is constant: the bottom pressure decays as
# p(t) = p0 Σ (4/π)(−1)^k/(2k+1) exp(−(2k+1)² π² c (t − t1)/(4h²)) with p0 the undrained
# pressure at the end of the ramp (here read from the run itself at t1 = 15 s).

# %%
E, nu, k, mu, h = 5000.0, 0.2, 1e-14, 1.0, 100e-6
M = E * (1 - nu) / ((1 + nu) * (1 - 2 * nu))
c = k / mu * M
t1 = 15.0
p0 = float(probes["p_bottom"].loc[t1])
later = probes.loc[probes.index > t1 + 5.0, "p_bottom"]
tau = later.index.to_numpy() - t1
exact = p0 * sum(4 / math.pi * (-1) ** j / (2 * j + 1) * np.exp(-((2 * j + 1) ** 2) * math.pi ** 2 * c * tau / (4 * h * h))
                 for j in range(200))
error = np.linalg.norm(later.to_numpy() - exact) / np.linalg.norm(exact)
print(f"relative L2 error of the bottom pressure after the ramp: {error:.2%}")
assert error < 0.05, error

# %%
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(probes.index, probes["p_bottom"], label="poroframe")
ax.plot(later.index, exact, "--", label="Terzaghi (from t = 15 s)")
ax.set_xlabel("time [s]")
ax.set_ylabel("bottom pressure p_l [Pa]")
ax.legend()
fig.tight_layout()
fig.savefig(OUT / "terzaghi.png", dpi=110)
