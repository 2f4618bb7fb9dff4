# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # The phalanx against the volunteers' data
#
# The indented mid-phalanx with the study's parameter Set2 (`scenarios/phalanx_set2_quick.toml`: a
# 9,488-cell mesh, 1.20 (3.02) %-points RMS from the converged reference; `scenarios/phalanx_set2.toml`
# is within 1 %-point but takes about an hour on 2 cores) under
# the 4-cycle protocol of the laser-Doppler (LDF) experiment, compared with the 44 recordings of
# the 11 volunteers bundled in `data/ldf` (CC0): their median and interquartile range of the
# flow in % of basal, and the fit metrics the calibration uses (RMSE against the median, time
# inside the IQR). `POROFRAME_EXAMPLE_QUICK=1` runs the first load cycle of the draft discretisation
# (`scenarios/phalanx_set2_draft.toml`) on a coarser mesh.

# %%
import os
from pathlib import Path

import numpy as np

import poroframe.api as pf
from poroframe_ldf import recordings
from poroframe_ldf.corridor import quartiles
from poroframe_ldf.metrics import fit_metrics

QUICK = os.environ.get("POROFRAME_EXAMPLE_QUICK") == "1"
ROOT = Path(__file__).resolve().parents[1] if "__file__" in globals() else Path.cwd()
OUT = Path(os.environ.get("POROFRAME_EXAMPLE_OUT", ROOT / "results" / "examples")) / "phalanx_vs_data"

# %% [markdown]
# ## The recordings: median and IQR on a common 0.5 s grid
# Time 0 is the start of the first load ramp.

# %%
data = recordings.read(ROOT / "data" / "ldf")
t = recordings.grid(data)
t = t[t >= 0]
q25, median, q75 = quartiles(data, t)
print(f"{len(data)} recordings of {len({r.subject for r in data})} subjects, {t[-1]:.0f} s")

# %% [markdown]
# ## The model
# The scenario's time includes a 5 s stabilisation before the first ramp: the model's
# `ldf_pct` at time τ is compared with the data at τ − 5 s.

# %%
overrides = {"output.fields": [], "output.plot": False, "checkpoint.every_steps": 0}
name = "phalanx_set2_quick.toml"
if QUICK:
    name = "phalanx_set2_draft.toml"
    overrides.update({"time.end": 110.0, "geometry.size_probe": 1e-3, "geometry.size_inlet": 2e-3,
                      "geometry.size_far": 3e-3})
scenario = pf.load(ROOT / "scenarios" / name, overrides)
result = pf.run(scenario, OUT / "run", overwrite=True)
shift = scenario.time["stabilisation"]
probes = result.probes.dropna(subset=["ldf_pct"])
model_t = probes.index.to_numpy() - shift
print(result.status, f"{result.statistics['steps']} steps in {result.statistics['wall_time_s']:.0f} s")

# %%
window = (t >= 5.0) & (t <= model_t[-1])
metrics = fit_metrics(model_t, probes["ldf_pct"].to_numpy(), t[window], median[window], q25[window], q75[window])
for key, value in metrics.items():
    print(f"{key:28s} {value:8.3f}")
assert np.isfinite(metrics["rmse_pct_points"])

# %%
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(8, 3.5))
ax.fill_between(t, q25, q75, color="0.85", label="volunteers: IQR")
ax.plot(t, median, color="0.4", lw=1, label="volunteers: median")
ax.plot(model_t, probes["ldf_pct"], lw=1.6, label="model (Set2)")
ax.set_xlim(0, model_t[-1])
ax.set_xlabel("time from the first load ramp [s]")
ax.set_ylabel("LDF [% of basal]")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "ldf.png", dpi=110)
