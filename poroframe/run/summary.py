"""The summary figure of a run: chosen probes in panels over one time axis, every axis with its
unit, and behind a probe the band of a registered target (e.g. a plugin's corridor of measurements)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from poroframe.run.output import read_csv, readable

@dataclass(frozen=True)
class Band:
    """A reference band drawn behind ``probe``: ``median`` and the quartiles at ``t`` [s of the
    run's time axis], named ``label`` (e.g. "volunteers, median and IQR (44 recordings)")."""

    probe: str
    t: np.ndarray
    median: np.ndarray
    q25: np.ndarray
    q75: np.ndarray
    label: str


def quantity_unit(model, name: str) -> str:
    """The SI unit of a probe quantity: a phase output's, a field's (or its component's), an
    internal variable's; a curve's is the unit of the condition it drives ("" if unknown)."""
    for phase in model.phases:
        for out in phase.outputs:
            if out.name == name:
                return out.unit
        for var in phase.internal:
            if var.name == name:
                return var.unit
    for f in model.fields:
        if name == f.name or name.startswith(f.name + "_") and name[len(f.name) + 1:] in "xyz":
            return f.unit
    curve = model.scenario.curves.get(name[6:]) if name.startswith("curve.") else None
    if curve is not None:
        for spec in model.natural:
            if spec.value.curve is curve:
                return spec.condition.unit
        for spec in model.dirichlet:
            if spec.value.curve is curve:
                return next(f.unit for f in model.fields if f.name == spec.field)
    return ""


def _times(unit: str, measure: str) -> str:
    """``unit`` times ``measure`` (m^3 or m^2), cancelling a density: kg/(m^3 s)·m^3 = kg/s."""
    for density, rest in ((f"/({measure} s)", "/s"), (f"/{measure}", "")):
        if unit.endswith(density):
            return unit[: -len(density)] + rest
    return f"{unit} {measure}"


def probe_unit(model, spec) -> str:
    """The unit of a probe's column: the quantity's, times m^3 (volume) or m^2 (boundary) for an
    integral or a normal flux, % when relative to a reference time, times s when accumulated."""
    if spec.relative_to_time >= 0:
        return "%"
    unit = quantity_unit(model, spec.quantity)
    if spec.reduce in ("integral", "normal_flux"):
        volume = spec.region == "domain" or model.regions[spec.region].dim == model.gdim
        measure = "m^3" if volume and spec.reduce == "integral" else "m^2"
        unit = measure if unit in ("", "-") else _times(unit, measure)
    if spec.accumulate:
        unit = f"{unit} s" if unit not in ("", "-") else "s"
    return unit


def draw(csv_path: Path, png_path: Path, title: str, panels: Sequence[Sequence[str]],
         units: Mapping[str, str], band: Band | None = None) -> Path:
    """One panel per entry of ``panels`` (probe names sharing an axis), stacked over the time axis
    [s]; each y axis labelled with the probes' unit (``units``), converted to a readable prefix."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    header, data = read_csv(csv_path)
    probes = {name: data[:, i] for i, name in enumerate(header)}
    t = probes["time"]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8.0, 2.1 * len(panels) + 0.6), sharex=True,
                             squeeze=False)
    for ax, names in zip(axes[:, 0], panels):
        unit = units.get(names[0], "")
        factor, shown = readable(unit, np.concatenate([probes[n] for n in names]))
        if band is not None and band.probe in names:
            ax.fill_between(band.t, band.q25 * factor, band.q75 * factor, color="0.85", label=band.label)
            ax.plot(band.t, band.median * factor, color="0.45", lw=1.0, label="median")
        for name in names:
            ax.plot(t, probes[name] * factor, lw=1.4, label=name)
        ax.set_ylabel(f"{', '.join(names)}\n[{shown}]" if shown else ", ".join(names), fontsize=8)
        ax.grid(alpha=0.3)
        if len(names) > 1 or (band is not None and band.probe in names):
            ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
    return png_path


def prepared_reference(scenario, registry, resumed: bool = False):
    """The settings of the summary's reference band, its data read and checked now — before the
    run writes anything (a ScenarioError names the key). ``None`` without a reference. A resumed
    run reads its scenario from the results directory, where a relative data folder may not
    resolve: it then draws the figure without the band (and says so in run.log)."""
    spec = scenario.summary
    if spec is None or spec.reference is None:
        return None
    kind = registry.targets[spec.reference.kind]
    where = "output.summary.reference"
    try:
        return kind.prepare(spec.reference.values, Path(scenario.source).parent, scenario.blame(where), where)
    except Exception as e:
        if not resumed:
            raise
        import logging

        logging.getLogger("poroframe").warning("summary figure without its reference band: %s", e)
        return None


def draw_for_run(scenario, model, registry, settings, out: Path) -> Path | None:
    """``summary.png`` of a finished (or failed) run: the ``[output.summary]`` panels with the
    probes' units, and the reference band on the run's time axis (its data time + the run's
    stabilisation)."""
    spec = scenario.summary
    if spec is None or not (out / "probes.csv").exists():
        return None
    units = {p.name: probe_unit(model, p) for p in scenario.probes}
    band = None
    if spec.reference is not None and settings is not None:
        kind = registry.targets[spec.reference.kind]
        shift = scenario.time["stabilisation"]
        target = kind.build(settings, 0.0, scenario.time["end"] - scenario.time["start"] - shift,
                            scenario.blame("output.summary.reference"))
        band = Band(spec.reference.probe, target.t + shift + scenario.time["start"], target.median,
                    target.q25, target.q75, f"data: {target.label}, {target.recordings} recordings (median, IQR)")
    return draw(out / "probes.csv", out / "summary.png", spec.title or scenario.metadata["name"],
                spec.panels, units, band)
