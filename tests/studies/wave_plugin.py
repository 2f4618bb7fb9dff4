"""The test-only "wave" phase (an analytic multimodal curve), importable so that separate
processes — ``poroframe run`` subprocesses, Slurm elements — load it too, through an entry point
that :func:`install` declares in a directory put on their ``PYTHONPATH``."""

from __future__ import annotations

import math
from pathlib import Path

from tests.helpers import ROOT


def wave_plugin():
    """A test-only phase whose ``ldf_pct`` output is y(t) = 100 + 40 sin(2π(1 + 4a) t/100 − c) + 30 b
    + 20 c: fitting the frequency a is the classic multimodal least-squares problem. c (default 0)
    stands for a discretisation's error (a lag and an offset) in the multi-fidelity tests."""
    from poroframe.core.parameter import Parameter as P
    from poroframe.core.phase import Output
    from tests.helpers import output_phase_plugin

    params = (P("a", "-", 0.5, "frequency parameter", float, 0.0, 1.0), P("b", "-", 0.5, "offset", float, 0.0, 1.0),
              P("c", "-", 0.0, "lag and offset: a stand-in discretisation error", float, 0.0, 1.0))

    def outputs(p):
        import ufl

        def ldf(s):
            t = s.measures.time
            return 100 + 40 * ufl.sin(2 * math.pi * (1 + 4 * p["a"]) * t / 100 - p["c"]) + 30 * p["b"] + 20 * p["c"]

        return (Output("wave", ldf, "%", "y(t)"),)

    return output_phase_plugin("wave", "a multimodal test curve (test only)", params, outputs)


def __getattr__(name: str):
    if name == "PLUGIN":                # what the entry point loads (built on first use, not at import)
        return wave_plugin()
    raise AttributeError(name)


def install(site: Path) -> str:
    """Declare the plugin as an installed distribution in ``site`` (``*.dist-info`` with an entry
    point in group ``poroframe``); the ``PYTHONPATH`` with which another process loads it."""
    info = Path(site) / "poroframe_wave_test-0.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: poroframe-wave-test\nVersion: 0\n")
    (info / "entry_points.txt").write_text("[poroframe]\nwave = tests.studies.wave_plugin:PLUGIN\n")
    return f"{site}:{ROOT}"
