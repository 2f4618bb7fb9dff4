"""A test-only plugin phase ``mms`` that adds manufactured sources to the residual, and a runner
that solves a manufactured problem through the whole machinery (scenario, model, Newton, probes).

The phase adds, for every equation e with a source f_e from :mod:`tests.verification.strong_form`,
the term −∫ f_e·v_e dΩ (the strong-form source, independent of the phases' residuals), and the
outputs ``err_F`` = |F_h − F_exact|² and ``norm_F`` = |F_exact|² of each field F (their domain
integrals are probed).
"""

from __future__ import annotations

import math

import numpy as np
import ufl
import ufl.algorithms

from poroframe.core import scenario as sc
from poroframe.core.hookspecs import hookimpl
from poroframe.core.phase import Output, Phase, PhaseType, Term
from poroframe.core.plugin import load_registry
from poroframe import fem
from poroframe.run import run
from tests.helpers import read_probes
from tests.verification import strong_form as sf

def mms_plugin(form: sf.StrongForm, time: str, fields: tuple[str, ...], capture: dict | None = None):
    """The plugin registering phase ``mms`` for the exact fields and sources of ``form``;
    ``capture["state"]`` receives the run's mixed state function (to compare two runs)."""
    sources = form.sources(time)

    def exact(name, m):
        return sf.to_ufl(form.exact[name] if name != "u" else sf.sp.Matrix(form.exact["u"]), m.x, m.time, m.dt)

    def source(name):
        def build(s):
            m = s.measures
            f = sf.to_ufl(sources[name], m.x, m.time, m.dt)
            v = s.test(name)
            return -(ufl.dot(f, v) if name == "u" else f * v) * m.dx
        return build

    def error(name):
        def build(s):
            if capture is not None:
                capture["state"] = ufl.algorithms.extract_coefficients(s.field(name))[0]
            e = s.field(name) - exact(name, s.measures)
            return ufl.inner(e, e)
        return build

    def norm(name):
        def build(s):
            e = exact(name, s.measures)
            return ufl.inner(e, e)
        return build

    phase = Phase("mms",
                  terms=tuple(Term(n, source(n), f"manufactured source of {n}") for n in sources),
                  outputs=tuple(Output(f"err_{n}", error(n), "", "squared error") for n in fields)
                  + tuple(Output(f"norm_{n}", norm(n), "", "squared exact field") for n in fields))

    class Plugin:
        @hookimpl
        def poroframe_register_phases(self, register):
            register(PhaseType("mms", "manufactured sources (test only)", (), lambda p, l: phase))

    return Plugin()


def scenario_text(n: int, dt: float, end: float, phases: str, boundary: dict[str, float],
                  fields: tuple[str, ...], degree: int = 8, preset: str = "direct") -> str:
    """A unit-square-like column (side L = 1e-4 m, n × n cells), Dirichlet values ``boundary``
    on all four edges, the ``phases`` TOML, and the error/norm probes of ``fields``."""
    bc = "".join(f"[boundary.{e}]\n" + "".join(f"{k} = {v!r}\n" for k, v in boundary.items())
                 for e in ("bottom", "top", "left", "right"))
    probes = "".join(f'[probes.{k}_{f}]\nquantity = "{k}_{f}"\nreduce = "integral"\n'
                     for f in fields for k in ("err", "norm"))
    return (f'[metadata]\nname = "mms"\n[geometry]\nkind = "column"\nheight = 1e-4\nwidth = 1e-4\n'
            f"cells_x = {n}\ncells_y = {n}\n[discretisation]\nquadrature_degree = {degree}\n"
            f"{phases}\n[phases.mms]\n{bc}[time]\ndt = {dt!r}\nend = {end!r}\n"
            f'[solver]\npreset = "{preset}"\nrtol = 1e-11\natol = 1e-30\nstol = 0.0\n'
            f"{probes}[output]\nfields = []\nplot = false\n")


def relative_errors(tmp_path, form: sf.StrongForm, time: str, n: int, dt: float, end: float, phases: str,
                    boundary: dict[str, float], fields: tuple[str, ...], tag: str = "",
                    capture: dict | None = None) -> dict[str, float]:
    """Solve on n × n cells; the relative L2 errors ‖F_h − F‖/‖F‖ of ``fields`` at the end
    (and, with ``capture``, ``capture["values"]``: the final dof values of each field)."""
    path = tmp_path / f"mms_{tag}{n}_{dt:g}.toml"
    path.write_text(scenario_text(n, dt, end, phases, boundary, fields))
    registry = load_registry([mms_plugin(form, time, fields, capture)])
    out = tmp_path / f"out_{tag}{n}_{dt:g}"
    info = run(sc.load(path, registry), registry, out, quiet=True)
    assert info["status"] == "completed"
    if capture is not None:
        w = capture.pop("state")
        capture["values"] = {f: w.x.array[dofs].copy() for f, dofs in zip(fields, field_dofs(w, len(fields)))}
    p = read_probes(out)
    return {f: math.sqrt(p[f"err_{f}"][-1] / p[f"norm_{f}"][-1]) for f in fields}


def field_dofs(w, n: int) -> list:
    """The dof indices of each of the n fields of the mixed function w."""
    return [np.asarray(fem.collapse(fem.subspace(w.function_space, n, i))[1]) for i in range(n)]


def orders(errors: list[dict[str, float]], ratio: float = 2.0) -> dict[str, list[float]]:
    """Observed orders log(e_i/e_{i+1})/log(ratio) of each field."""
    return {f: [math.log(errors[i][f] / errors[i + 1][f]) / math.log(ratio) for i in range(len(errors) - 1)]
            for f in errors[0]}
