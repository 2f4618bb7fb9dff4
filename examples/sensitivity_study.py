# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A sensitivity study
#
# Which parameter of Terzaghi's column matters for the mean bottom pressure after the ramp — the
# drained Young's modulus E or the permeability k? Consolidation theory says both enter through
# one group, the consolidation coefficient c = (k/μ)·M with M the oedometric modulus, so over
# equal spans of log E and log k they should weigh about the same. We check it with Saltelli
# sampling and Sobol indices (SALib), plus the polynomial-chaos indices of the same runs.
#
# A study is a TOML file naming the base scenario, the parameters with their ranges (a log scale
# for k) and the quantity of interest — a probe reduced over a time window. Runs are ordinary
# results directories under `runs/`; a killed study resumes where it stopped.

# %%
import os
from pathlib import Path

import poroframe.api as pf

QUICK = os.environ.get("POROFRAME_EXAMPLE_QUICK") == "1"
ROOT = Path(__file__).resolve().parents[1] if "__file__" in globals() else Path.cwd()
OUT = Path(os.environ.get("POROFRAME_EXAMPLE_OUT", ROOT / "results" / "examples")) / "sensitivity"
OUT.mkdir(parents=True, exist_ok=True)

study = OUT / "terzaghi_study.toml"
study.write_text(f"""
[study]
name = "terzaghi_study"
scenario = "{ROOT / 'scenarios' / 'terzaghi_column.toml'}"
method = "saltelli"
samples = {4 if QUICK else 32}
second_order = false
surrogate_degree = 2
seed = 7
jobs = 0                       # one by one in this process
set = ["time.end=60.0", "time.dt=1.0", "output.fields=[]", "output.plot=false"]

[parameters.E]
key = "phases.solid.E"
minimum = 2500.0               # Pa: a factor 4 around the scenario's 5 kPa
maximum = 10000.0
log = true
[parameters.k]
key = "phases.interstitial_fluid.permeability"
minimum = 5e-15                # m^2: the same factor 4 in log
maximum = 2e-14
log = true

[quantities.p_mean]
probe = "p_bottom"
reduce = "mean"
start = 15.0
""")

# %%
summary = pf.sensitivity(study, OUT / "runs_and_indices")
print(f"{summary['method']}: {summary['runs']} runs, {len(summary['failed_or_missing'])} failed")
for row in summary["indices"]:
    print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()})

# %% [markdown]
# With few runs (the quick form: N = 4, 17 runs) the Saltelli estimator's intervals are wider
# than the indices themselves; the polynomial-chaos indices of the same runs (`*_pce`) already
# say what theory says: E and k weigh the same (first-order ≈ 0.47 each, here), because the
# pressure depends on them only through c = (k/μ)·M. The full form runs N = 32 (129 runs) to
# give the Saltelli estimator itself a chance.
#
# Every table the study wrote is a CSV file; `pf.table` reads any of them as a DataFrame.

# %%
indices = pf.table(OUT / "runs_and_indices" / "indices.csv")
print(indices.to_string())
assert summary["runs"] > 0 and not summary["failed_or_missing"]
