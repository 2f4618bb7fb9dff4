"""The Python API, for scripts and notebooks: load, check and run scenarios and read their results.

Everything the command line does is here as plain functions that raise exceptions instead of
returning exit codes (:class:`poroframe.errors.ScenarioError` for bad input, with the file and key;
:class:`poroframe.errors.SolveError` for a failed solve)::

    import poroframe.api as pf

    scenario = pf.load("scenarios/terzaghi_column.toml", {"time.dt": 0.25})
    result = pf.run(scenario, out="results/terzaghi_dt025")
    result.probes            # a pandas DataFrame indexed by time [s]
    result.directory         # the results directory (run.json, probes.csv, fields/ ...)

    pf.run("scenarios/terzaghi_column.toml", ranks=2)   # the same under mpirun, in a subprocess

    pf.sweep("scenarios/column_biphasic.toml")           # {label: Result} of every variant
    pf.sensitivity("scenarios/studies/phalanx_saltelli.toml", out="results/s")   # indices (dict)
    pf.calibrate("scenarios/calibrations/phalanx_all.toml", out="results/c")    # the fit (dict)
    pf.table("results/s/indices.csv")                     # any CSV a study wrote, as a DataFrame

Overrides are a mapping ``{"table.key": value}`` (the scenario's ``--set`` keys, values as Python
objects: numbers, strings, booleans, lists, dicts). A script started with ``mpirun -n N python3
script.py`` may call :func:`run` with ``ranks=1``: the run then uses every rank of that job.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

from poroframe.errors import ScenarioError

__all__ = ["Result", "registry", "load", "variants", "check", "run", "results", "overrides_of", "sweep",
           "sensitivity", "calibrate", "table"]


@dataclass(frozen=True)
class Result:
    """A results directory and what its ``run.json`` says."""

    directory: Path
    info: Mapping[str, Any]

    @property
    def status(self) -> str:
        """``completed``, ``failed``, ``interrupted`` or ``running``."""
        return self.info.get("status", "unknown")

    @property
    def statistics(self) -> Mapping[str, Any]:
        """Steps, Newton and Krylov iterations, wall time [s], peak memory [MB], ..."""
        return self.info.get("statistics", {})

    @property
    def probes(self):
        """``probes.csv`` as a pandas DataFrame indexed by ``time`` [s] (blank cells are NaN)."""
        return _frame(self.directory / "probes.csv")

    @property
    def steps(self):
        """``steps.csv`` (time, Δt, Newton and Krylov iterations, error estimate, wall time) as a
        pandas DataFrame indexed by ``time`` [s]."""
        return _frame(self.directory / "steps.csv")


def _frame(path: Path):
    import pandas as pd

    if not path.is_file():
        raise ScenarioError(str(path), "", "no such file: the run wrote none (see run.json and run.log)")
    return pd.read_csv(path, float_precision="round_trip").set_index("time")


def registry(extra_plugins: Iterable[Any] = ()):
    """A fresh registry of the installed plugins (plus ``extra_plugins``: modules or objects with
    hook implementations, e.g. a law defined in a notebook)."""
    from poroframe.core.plugin import load_registry

    return load_registry(extra_plugins)


def overrides_of(overrides: Mapping[str, Any] | None) -> list[str]:
    """``{"time.dt": 0.25}`` as the command line's ``--set`` items (``["time.dt=0.25"]``), written
    by the studies' own override builder."""
    from poroframe.studies.overrides import override

    items = []
    for key, value in (overrides or {}).items():
        try:
            items.append(override(key, value))
        except TypeError:
            raise ScenarioError("overrides", key, f"cannot write a {type(value).__name__} as a scenario value "
                                "(allowed: numbers, strings, booleans, lists, dicts)") from None
    return items


def load(path: str | Path, overrides: Mapping[str, Any] | None = None, *, plugins=None):
    """The validated scenario of ``path`` with ``overrides`` applied (a frozen
    :class:`poroframe.core.scenario.Scenario`). A scenario with a ``[sweep]`` is refused: use
    :func:`variants`."""
    from poroframe.core import scenario as sc

    reg = plugins if plugins is not None else registry()
    raw = sc.read_toml(path)
    if "sweep" in raw:
        raise ScenarioError(str(path), "sweep", "a sweep: load its variants with poroframe.api.variants")
    return sc.load(path, reg, overrides_of(overrides))


def variants(path: str | Path, overrides: Mapping[str, Any] | None = None, *, plugins=None):
    """``[(label, Scenario)]``: the variants of a scenario with a ``[sweep]`` (one, label ``""``,
    without)."""
    from poroframe.studies.sweep import load_all

    reg = plugins if plugins is not None else registry()
    return load_all(path, reg, overrides_of(overrides))


def check(scenario, overrides: Mapping[str, Any] | None = None, *, plugins=None):
    """Cross-check a scenario (a path or a loaded one) without building a mesh; returns the
    model (phases, fields, state quantities, conditions). Raises ScenarioError/PluginError."""
    from poroframe.core.model import prepare

    reg = plugins if plugins is not None else registry()
    if not hasattr(scenario, "raw"):
        scenario = _load(scenario, overrides, reg)
    elif overrides:
        raise ScenarioError(scenario.source, "", "overrides go with a path; this scenario is loaded already")
    return prepare(scenario, reg)


def _load(path, overrides, reg):
    """The validated scenario of a path with overrides."""
    from poroframe.core import scenario as sc

    return sc.load(path, reg, overrides_of(overrides))


def run(scenario, out: str | Path | None = None, overrides: Mapping[str, Any] | None = None, *,
        ranks: int = 1, quiet: bool = True, plugins=None, timeout: float | None = None,
        overwrite: bool = False) -> Result:
    """Run a scenario (a path, or a Scenario from :func:`load`) and return its :class:`Result`.

    ``out``: the results directory (default ``results/NAME``), new or empty; an existing results
    directory is replaced only with ``overwrite`` (as ``poroframe run --overwrite``).
    ``ranks > 1`` runs it under ``mpirun -n ranks`` in a subprocess (a path is then required;
    ``plugins`` must be installed ones) and raises :class:`RuntimeError` with the command's output if it fails. Otherwise the run
    is in this process, on every rank of ``MPI.COMM_WORLD``.
    """
    if ranks > 1:
        return _run_mpi(scenario, out, overrides, ranks, quiet, timeout, overwrite)
    from poroframe.run import default_out
    from poroframe.run import run as run_scenario

    reg = plugins if plugins is not None else registry()
    if not hasattr(scenario, "raw"):
        scenario = _load(scenario, overrides, reg)
    elif overrides:
        raise ScenarioError(scenario.source, "", "overrides go with a path; this scenario is loaded already")
    out = Path(out) if out is not None else default_out(scenario)
    info = run_scenario(scenario, reg, out, quiet=quiet, overwrite=overwrite)
    return Result(out, info)


def _run_mpi(path, out, overrides, ranks: int, quiet: bool, timeout, overwrite: bool = False) -> Result:
    if hasattr(path, "raw"):
        raise ScenarioError(path.source, "", "ranks > 1 runs in a subprocess: give the scenario's path "
                            "and overrides, not a loaded scenario")
    if out is None:
        from poroframe.run import default_out

        out = default_out(_load(path, overrides, registry()))
    cmd = ["mpirun", "-n", str(int(ranks)), sys.executable, "-m", "poroframe.cli", "run", str(path),
           "--out", str(out)] + [a for item in overrides_of(overrides) for a in ("--set", item)]
    if quiet:
        cmd.append("--quiet")
    if overwrite:
        cmd.append("--overwrite")
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                       env=dict(os.environ, PYTHONUNBUFFERED="1"))
    if p.returncode == 2:                    # bad input: the command's own one-line message
        said = [line for line in p.stderr.splitlines() if line.startswith("poroframe")]
        raise ScenarioError(str(path), "", said[0].split(": ", 2)[-1] if said else p.stderr.strip())
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {p.returncode}:\n{p.stdout[-2000:]}{p.stderr[-4000:]}")
    return results(out)


def results(directory: str | Path) -> Result:
    """The :class:`Result` of an existing results directory (finished or not)."""
    from poroframe.run.output import read_info

    directory = Path(directory)
    return Result(directory, read_info(directory))


def sweep(path: str | Path, out: str | Path | None = None, overrides: Mapping[str, Any] | None = None, *,
          quiet: bool = True, plugins=None) -> dict[str, Result]:
    """Run every variant of a scenario with a ``[sweep]`` (in ``out``, default ``results/NAME``);
    ``{label: Result}`` of the variants."""
    from poroframe.run import default_out
    from poroframe.studies.sweep import run_sweep

    reg = plugins if plugins is not None else registry()
    scenarios = variants(path, overrides, plugins=reg)
    out = Path(out) if out is not None else default_out(scenarios[0][1])
    run_sweep(scenarios, reg, out, quiet=quiet)
    return {label: results(out / label) for label, _ in scenarios}


def sensitivity(study: str | Path, out: str | Path | None = None, *, only: int | None = None,
                analyse_only: bool = False, quiet: bool = True, plugins=None) -> dict:
    """Run (resumably) and analyse a sensitivity study file; the summary: the method, the runs,
    the failed ones, the first-/total-order (and second-order) indices as lists of dicts. The
    tables are in ``out`` (read them with :func:`table`)."""
    from poroframe.studies import sensitivity as studies

    return studies.execute(Path(study), Path(out) if out is not None else None, only=only,
                           analyse_only=analyse_only, registry=plugins, quiet=quiet)


def calibrate(calibration: str | Path, out: str | Path | None = None, *, quiet: bool = True,
              plugins=None) -> dict:
    """Run (resumably) a calibration file; the summary: the fitted parameters with their 95 %
    intervals and identifiability, the fit metrics, the folder with fit.png and fitted.toml."""
    from poroframe.studies import calibration as studies

    return studies.execute(Path(calibration), Path(out) if out is not None else None, registry=plugins,
                           quiet=quiet)


def table(path: str | Path):
    """A CSV table a run or a study wrote (probes, indices, parameters, metrics...) as a pandas
    DataFrame, floats read back exactly."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise ScenarioError(str(path), "", "no such file")
    return pd.read_csv(path, float_precision="round_trip")
