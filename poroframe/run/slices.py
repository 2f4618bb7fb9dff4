"""Plane slices: a scalar quantity sampled on a grid in a plane at each snapshot time, and their plots."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import ufl
from mpi4py import MPI

from poroframe import fem
from poroframe.core.model import Model
from poroframe.errors import PoroframeError, ScenarioError
from poroframe.fem.problem import Problem
from poroframe.run.fields import Snapshots
from poroframe.run.loop import Observer, Start, StepInfo


def check_planes(geometry, slices: Mapping[str, Mapping], blame: Callable[[str], str], comm: MPI.Comm) -> None:
    """Refuse (exit 2) a slice plane that misses the mesh ``geometry``'s bounding box [m]
    (collective; before the results directory exists)."""
    if not slices:
        return
    x = geometry.mesh.geometry.x
    for name, spec in slices.items():
        axis = Slices.AXES.index(spec["normal"])
        local = (float(x[:, axis].min()), float(x[:, axis].max())) if len(x) else (np.inf, -np.inf)
        lo, hi = comm.allreduce(local[0], op=MPI.MIN), comm.allreduce(local[1], op=MPI.MAX)
        slack = 1e-9 * max(hi - lo, abs(hi), abs(lo), 1e-300)
        if not lo - slack <= spec["position"] <= hi + slack:
            where = f"output.slices.{name}.position"
            raise ScenarioError(blame(where), where, f"the plane {spec['normal']} = {spec['position']:g} m misses "
                                f"the mesh; allowed: a position in [{lo:g}, {hi:g}] m (the mesh's extent "
                                f"along {spec['normal']})")


class Slices(Observer):
    """``[output.slices.NAME]``: a scalar quantity sampled on a grid in a plane at each snapshot
    time; each sample is saved at once (``slices/NAME_tTIME.npz``, so a resumed run keeps the
    earlier ones) and :meth:`plot` draws them all (``slices/NAME.png``)."""

    AXES = "xyz"
    name = "slices"

    def __init__(self, problem: Problem, model: Model, directory: Path):
        from poroframe.run.summary import quantity_unit

        self._problem, self._directory = problem, directory
        self._units = {spec["quantity"]: quantity_unit(model, spec["quantity"]) for spec in model.scenario.slices.values()}
        self._items = []
        for name, spec in model.scenario.slices.items():
            expr = problem.quantity(spec["quantity"])
            if ufl.shape(expr) != ():
                raise PoroframeError(f"[output.slices.{name}]: quantity {spec['quantity']!r} is not a scalar")
            target = fem.function(fem.dg_output_space(problem.measures.mesh), name)
            self._items.append((name, spec, fem.Interpolator(target, expr)))
        if self._items and problem.comm.rank == 0:
            directory.mkdir(exist_ok=True)
        self._times = model.scenario.snapshots
        self._snapshots = Snapshots(self._times, 0.0)

    def on_start(self, start: Start) -> None:
        self._snapshots = Snapshots(self._times, start.t)

    def on_accept(self, step: StepInfo) -> None:
        if self._snapshots.reached(step.t):
            self.take(step.t)

    def take(self, t: float) -> None:
        for name, spec, interpolate in self._items:
            interpolate()
            lower, upper = fem.bounding_box(self._problem.measures.mesh)
            normal = self.AXES.index(spec["normal"])
            a, b = [i for i in range(3) if i != normal]
            extent = upper - lower
            n = spec["resolution"]
            na, nb = ((n, max(2, round(n * extent[b] / extent[a]))) if extent[a] >= extent[b]
                      else (max(2, round(n * extent[a] / extent[b])), n))
            ga, gb = np.linspace(lower[a], upper[a], na), np.linspace(lower[b], upper[b], nb)
            A, B = np.meshgrid(ga, gb)
            points = np.zeros((A.size, 3))
            points[:, a], points[:, b], points[:, normal] = A.ravel(), B.ravel(), spec["position"]
            values = fem.evaluate_points(interpolate.target, points)
            if values is not None:
                np.savez(self._directory / f"{name}_t{t:012.3f}.npz", time=t, a=ga, b=gb,
                         values=values.reshape(nb, na), axes=np.array([self.AXES[a], self.AXES[b]]),
                         normal=spec["normal"], position=spec["position"], quantity=spec["quantity"])

    def plot(self, title: str) -> list[Path]:
        """One PNG per slice with a panel per snapshot (rank 0)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        written = []
        for name, spec, _ in self._items:
            samples = [np.load(p) for p in sorted(self._directory.glob(f"{name}_t*.npz"))]
            if not samples:
                continue
            finite = np.concatenate([s["values"][np.isfinite(s["values"])] for s in samples])
            vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
            cols = min(4, len(samples))
            rows = (len(samples) + cols - 1) // cols
            fig, axes = plt.subplots(rows, cols, figsize=(max(3.6 * cols, 6.4), 3.0 * rows + 0.4), squeeze=False)
            for k, s in enumerate(samples):
                ax = axes[k // cols][k % cols]
                image = ax.pcolormesh(s["a"] * 1e3, s["b"] * 1e3, np.ma.masked_invalid(s["values"]),
                                      vmin=vmin, vmax=vmax, shading="auto", cmap="viridis")
                ax.set_title(f"t = {float(s['time']):g} s", fontsize=9)
                ax.set_aspect("equal")
                ax.set_xlabel(f"{s['axes'][0]} [mm]", fontsize=8)
                ax.set_ylabel(f"{s['axes'][1]} [mm]", fontsize=8)
            for k in range(len(samples), rows * cols):
                axes[k // cols][k % cols].axis("off")
            unit = self._units.get(spec["quantity"], "")
            fig.colorbar(image, ax=axes, shrink=0.8, label=f"{spec['quantity']} [{unit}]" if unit else spec["quantity"])
            fig.suptitle(f"{title}: {spec['quantity']} on the plane {spec['normal']} = "
                         f"{spec['position'] * 1e3:g} mm")
            path = self._directory / f"{name}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
        return written
