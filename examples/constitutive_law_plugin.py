# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Writing a constitutive-law plugin
#
# The vessels of the `vascular` phase collapse under the pressure gap p_s − p_b between the solid
# and the blood through a swappable *porosity law* (slot `porosity_law`). Here we write a new
# one — an exponential collapse ε_b = ε_b0·exp(−(p_s − p_b)/K_e) — in this script, register it
# without installing anything, and compare it with the default arctan law on the study's column.
#
# The law must satisfy the slot's contract `PorosityLaw` (printed by `poroframe schema`):
# `law(gap, initial_porosity) -> Porosity(value, derivative)`, the derivative being
# C_ep = ∂ε_b/∂p_s [1/Pa]. As a distribution, the same module gets an entry point in the group
# `poroframe` (see `docs/plugins.md`).

# %%
import os
from dataclasses import dataclass
from pathlib import Path

import ufl

import poroframe.api as pf
from poroframe.core import Law, Parameter, hookimpl
from poroframe_builtins.laws.contracts import POROSITY_LAW, Porosity

QUICK = os.environ.get("POROFRAME_EXAMPLE_QUICK") == "1"
ROOT = Path(__file__).resolve().parents[1] if "__file__" in globals() else Path.cwd()
OUT = Path(os.environ.get("POROFRAME_EXAMPLE_OUT", ROOT / "results" / "examples")) / "law_plugin"

# %%
DECAY = Parameter("decay_pressure", "Pa", 1000.0, "pressure scale K_e of the collapse", float, 0.0, None,
                  open_minimum=True)


@dataclass(frozen=True)
class ExponentialPorosity:
    """ε_b = ε_b0·exp(−gap/K_e) and C_ep = −ε_b/K_e, gap = p_s − p_b [Pa]."""

    decay_pressure: float

    def __call__(self, gap, initial_porosity) -> Porosity:
        eps_b = initial_porosity * ufl.exp(-gap / self.decay_pressure)
        return Porosity(eps_b, -eps_b / self.decay_pressure)


class ExponentialPlugin:
    @hookimpl
    def poroframe_register_laws(self, register):
        register(Law(POROSITY_LAW, "exponential", "ε_b0·exp(−(p_s − p_b)/K_e)", (DECAY,),
                     lambda p: ExponentialPorosity(p["decay_pressure"])))


plugins = pf.registry([ExponentialPlugin()])
print(sorted(name for kind, name in plugins.laws if kind == POROSITY_LAW))

# %% [markdown]
# ## The column with both laws
# The study's mono-phasic column (solid, interstitial fluid, vessels) under a 200 Pa ramp; we
# read the vascular porosity probed at the bottom (`eps_b_bottom`). Both runs differ only in the law.

# %%
# The arctan law's own parameter (`compressibility`) is not a parameter of the exponential law:
# a law's parameters join its phase's table only while it is chosen, so the variant is written
# as a scenario file of its own.
from poroframe.core.scenario import dumps, read_toml  # noqa: E402

base = ROOT / "scenarios" / "column_monophasic.toml"
raw = read_toml(base)
vascular = raw["phases"]["vascular"]
vascular.pop("compressibility", None)
vascular.update(porosity_law="exponential", decay_pressure=800.0)       # K_e [Pa]
OUT.mkdir(parents=True, exist_ok=True)
(OUT / "column_exponential.toml").write_text(dumps(raw))

common = {"time.end": 40.0 if QUICK else 145.0, "output.fields": [], "output.plot": False}
runs = {}
for law, path in (("arctan", base), ("exponential", OUT / "column_exponential.toml")):
    runs[law] = pf.run(path, OUT / law, common, plugins=plugins, overwrite=True)
    final = runs[law].probes["eps_b_bottom"].iloc[-1]
    print(f"{law:12s}: {runs[law].status}, final vascular porosity at the bottom {final:.4f}")
assert all(r.status == "completed" for r in runs.values())

# %%
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(6, 3.5))
for law, result in runs.items():
    ax.plot(result.probes.index, result.probes["eps_b_bottom"], label=law)
ax.set_xlabel("time [s]")
ax.set_ylabel("vascular porosity ε_b at the bottom [-]")
ax.legend(title="porosity law")
fig.tight_layout()
fig.savefig(OUT / "porosity.png", dpi=110)
