"""Running a scenario: backward-Euler time loop, probes, outputs, results directory."""

from __future__ import annotations

import logging
import os
import resource
import signal
import socket
import threading
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import ufl
from mpi4py import MPI

from poroframe import fem
from poroframe.fem import solvers
from poroframe.run import checkpoint
from poroframe.environment import versions
from poroframe.errors import PoroframeError, RunStopped, ScenarioError, SolveError
from poroframe.core.model import DOMAIN, Model, prepare
from poroframe.run.output import ResultsDirectory, plot_probes, read_info
from poroframe.core.plugin import Registry
from poroframe.fem.problem import Problem
from poroframe.core.scenario import Scenario, dumps
from poroframe.run.stepping import StepControl, TimeStepper, must_points

log = logging.getLogger("poroframe")


def petsc_options(scenario: Scenario) -> dict:
    """PETSc options of the Newton solver: the scenario's preset, then raw pass-through."""
    return solvers.petsc_options(scenario.solver, scenario.petsc_options)


@dataclass(frozen=True)
class Probe:
    """A reduction over a region; an average's numerator and denominator are each summed over
    ranks before the division (the denominator is reassembled: the mesh may move)."""

    name: str
    numerator: object
    denominator: object | None   # None: an integral, not an average

    def value(self, comm, t: float) -> float:
        total = fem.assemble_global(self.numerator, comm)
        return total if self.denominator is None else total / fem.assemble_global(self.denominator, comm)


@dataclass(frozen=True)
class CurveProbe:
    """The value of a scenario curve at t (e.g. the applied load)."""

    name: str
    curve: object

    def value(self, comm, t: float) -> float:
        return self.curve(t)


@dataclass(frozen=True)
class ExtremumProbe:
    """Minimum or maximum of a quantity over a volume region, taken over the vertices of each
    cell (the quantity interpolated cell-wise into discontinuous P1), reduced over ranks."""

    name: str
    interpolate: object
    dofs: np.ndarray
    minimum: bool

    def value(self, comm, t: float) -> float:
        self.interpolate()
        values = self.interpolate.target.x.array[self.dofs]
        local = (values.min() if self.minimum else values.max()) if len(values) else \
            (np.inf if self.minimum else -np.inf)
        return comm.allreduce(float(local), op=MPI.MIN if self.minimum else MPI.MAX)


def build_probes(problem: Problem, model: Model) -> list:
    """Compiled probes of the scenario (see scenario.PROBE for the reductions)."""
    probes = []
    m = problem.measures
    for spec in model.scenario.probes:
        if spec.quantity.startswith("curve."):
            probes.append(CurveProbe(spec.name, model.scenario.curves[spec.quantity[6:]]))
            continue
        expr = problem.quantity(spec.quantity)
        volume = spec.region == DOMAIN or model.regions[spec.region].dim == model.gdim
        where = f"[probes.{spec.name}]"
        if spec.reduce in ("normal_flux", "normal_average"):
            if volume or ufl.shape(expr) != (model.gdim,):
                raise PoroframeError(f"{where}: {spec.reduce} needs a vector quantity on a boundary region")
            area = None
            if spec.reduce == "normal_average":
                area = fem.compile_form(fem.constant(m.mesh, 1.0) * m.ds(spec.region))
            probes.append(Probe(spec.name, fem.compile_form(ufl.dot(expr, m.n) * m.ds(spec.region)), area))
            continue
        if ufl.shape(expr) != ():
            raise PoroframeError(f"{where}: quantity {spec.quantity!r} is not a scalar")
        if spec.reduce in ("minimum", "maximum"):
            if not volume:
                raise PoroframeError(f"{where}: {spec.reduce} is taken over a volume region or 'domain'")
            target = fem.function(fem.dg_output_space(m.mesh), spec.name)
            cells = None if spec.region == DOMAIN else problem.geometry.cell_tags.find(model.regions[spec.region].tag)
            probes.append(ExtremumProbe(spec.name, fem.Interpolator(target, expr),
                                        fem.cell_dofs(target.function_space, cells), spec.reduce == "minimum"))
            continue
        measure = m.dx_region(spec.region) if volume else m.ds(spec.region)
        output = problem.output(spec.quantity)
        metadata = output.quadrature if output is not None else None
        numerator = fem.compile_form(expr * (measure(metadata=metadata) if metadata else measure))
        denominator = None
        if spec.reduce == "average":
            denominator = fem.compile_form(fem.constant(m.mesh, 1.0) * measure)
            if fem.assemble_global(denominator, problem.comm) <= 0:
                raise PoroframeError(f"{where}: region {spec.region!r} has zero measure")
        probes.append(Probe(spec.name, numerator, denominator))
    return probes


class Relative:
    """Probes reported relative to their value at a reference time: 100·v(t)/v(t_ref) [%], with
    t_ref the first output time at or after ``relative_to_time``; blank (None) before it."""

    def __init__(self, specs):
        self._t_ref = [s.relative_to_time for s in specs]
        self._ref: list[float | None] = [None] * len(specs)

    def __call__(self, t: float, values: list[float]) -> list[float | None]:
        out = []
        for i, v in enumerate(values):
            t_ref = self._t_ref[i]
            if t_ref < 0:
                out.append(v)
                continue
            if self._ref[i] is None and t >= t_ref - 1e-9:
                if v == 0:
                    raise PoroframeError(f"probe {i}: value 0 at the reference time {t:g} s; cannot "
                                         "report it relative to that")
                self._ref[i] = v
            out.append(None if self._ref[i] is None else 100.0 * (v / self._ref[i]))
        return out

    def state(self) -> list[float | None]:
        return list(self._ref)

    def restore(self, refs) -> None:
        self._ref = list(refs)


class Accumulate:
    """Probes with ``accumulate = true`` report Σ Δt·value over the accepted steps [unit·s]
    (the rectangle rule at t_{n+1}, as backward Euler); 0 at the start."""

    def __init__(self, specs):
        self._on = [s.accumulate for s in specs]
        self._sum = [0.0] * len(specs)

    def __call__(self, dt: float, values: list[float]) -> list[float]:
        for i, on in enumerate(self._on):
            if on:
                self._sum[i] += dt * values[i]
        return [self._sum[i] if on else v for i, (on, v) in enumerate(zip(self._on, values))]

    def state(self) -> list[float]:
        return list(self._sum)

    def restore(self, sums) -> None:
        self._sum = [float(v) for v in sums]


class FieldOutput:
    """Copies/interpolates the requested fields into output functions and writes VTX files."""

    def __init__(self, problem: Problem, model: Model, directory: Path, suffix: str = ""):
        names = model.scenario.output_fields
        if names is None:
            names = [f.name for f in model.fields]
        self._copies, self._interpolators, functions = [], [], []
        field_names = {f.name for f in model.fields}
        for name in names:
            if name in field_names:
                V, dofs = problem.field_function(name)
                f = fem.function(V, name)
                self._copies.append((f, dofs))
            else:
                expr = problem.quantity(name)
                shape = ufl.shape(expr)
                V = fem.dg_output_space(problem.measures.mesh, shape)
                f = fem.function(V, name)
                self._interpolators.append(fem.Interpolator(f, expr))
            functions.append(f)
        self._problem = problem
        self._writer = fem.FieldWriter(problem.comm, directory, functions, suffix) if functions else None

    def write(self, t: float) -> None:
        if self._writer is None:
            return
        w = self._problem.w
        for f, dofs in self._copies:
            f.x.array[:] = w.x.array[dofs]
            f.x.scatter_forward()
        for interpolate in self._interpolators:
            interpolate()
        self._writer.write(t)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()


class Slices:
    """``[output.slices.NAME]``: a scalar quantity sampled on a grid in a plane at each snapshot
    time; each sample is saved at once (``slices/NAME_tTIME.npz``, so a resumed run keeps the
    earlier ones) and :meth:`plot` draws them all (``slices/NAME.png``)."""

    AXES = "xyz"

    def __init__(self, problem: Problem, model: Model, directory: Path):
        self._problem, self._directory = problem, directory
        self._items = []
        for name, spec in model.scenario.slices.items():
            expr = problem.quantity(spec["quantity"])
            if ufl.shape(expr) != ():
                raise PoroframeError(f"[output.slices.{name}]: quantity {spec['quantity']!r} is not a scalar")
            target = fem.function(fem.dg_output_space(problem.measures.mesh), name)
            self._items.append((name, spec, fem.Interpolator(target, expr)))
        if self._items and problem.comm.rank == 0:
            directory.mkdir(exist_ok=True)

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
            fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False)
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
            fig.colorbar(image, ax=axes, shrink=0.8, label=spec["quantity"])
            fig.suptitle(f"{title}: {spec['quantity']} on the plane {spec['normal']} = "
                         f"{spec['position'] * 1e3:g} mm")
            path = self._directory / f"{name}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
        return written


def _progress(stepper: TimeStepper, t: float, dt: float, result, started: float) -> str:
    elapsed = _time.perf_counter() - started
    done = (t - stepper.c.start) / (stepper.c.end - stepper.c.start)
    eta = elapsed / done * (1 - done) if done > 0 else 0.0
    total = f"{'~' if stepper.c.adaptive else ''}{stepper.expected_steps}"
    return (f"step {stepper.step:5d}/{total}  t = {t:10.4g} s  dt = {dt:9.3g} s  newton {result.iterations:2d}  "
            f"krylov {result.linear_iterations:4d}  |F|/R = {result.residual_norm:9.3e}  "
            f"elapsed {elapsed:7.1f} s  ETA {eta:7.1f} s")


def count(stats: dict, result) -> None:
    """Add a Newton solve's counts (accepted or not: they all cost time) to the run statistics."""
    stats["newton_iterations"] += result.iterations
    stats["linear_iterations"] += result.linear_iterations
    stats["factorisations"] += result.factorisations
    stats["max_newton_per_step"] = max(stats["max_newton_per_step"], result.iterations)


def default_out(scenario: Scenario) -> Path:
    return Path("results") / scenario.metadata["name"]


class _StopSignals:
    """SIGTERM and SIGUSR1 (what batch systems send before a wall-time kill) ask the run to
    stop at the end of the current step, after a checkpoint."""

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1)

    def __init__(self):
        self.received: int | None = None
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        self.received = signum

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def stop(self, comm) -> int:
        """The signal any rank received (0: none); collective."""
        return comm.allreduce(self.received or 0, op=MPI.MAX)


def _statistics() -> dict:
    return {"steps": 0, "rejected_steps": 0, "newton_iterations": 0, "linear_iterations": 0,
            "factorisations": 0, "max_newton_per_step": 0, "checkpoints": 0,
            "checkpoint_write_s": 0.0, "checkpoint_mb": 0.0, "wall_time_before_s": 0.0}


def run(scenario: Scenario, registry: Registry, out: Path | None = None, comm: MPI.Comm = MPI.COMM_WORLD,
        quiet: bool = False, resume: checkpoint.Found | None = None,
        previous: dict | None = None) -> dict:
    """Validate, build and run ``scenario``; write its results directory; return run.json's dict.

    With ``resume`` (a checkpoint of ``out``, whose run.json is ``previous``) the run continues
    from that checkpoint instead of starting afresh (see :func:`resume_run`).

    Raises ScenarioError/PluginError (bad input, nothing written), SolveError (the results
    directory then holds everything up to the failure, with status ``failed``) or RunStopped
    (a stop signal; status ``interrupted``, a checkpoint written if any is scheduled).
    """
    wall0 = _time.perf_counter()
    model = prepare(scenario, registry)
    out = Path(out) if out is not None else default_out(scenario)
    schedule = checkpoint.Schedule.from_table(scenario.checkpoint)
    m = resume.manifest if resume is not None else None
    if resume is not None:
        checkpoint.check_compatible(resume, scenario, registry, model)
    info = {"scenario": scenario.metadata["name"], "source": scenario.source,
            "versions": versions(), "plugins": dict(registry.plugins)}
    segment = None
    if resume is not None:
        segment = {"from_step": m["step"], "from_time": m["time"], "checkpoint": resume.path.name,
                   "skipped_checkpoints": list(resume.skipped), "overrides": list(scenario.overridden),
                   "fields_suffix": f".part{len(previous.get('segments', [])) + 1}"}
    results = ResultsDirectory(out, comm, info, dumps(scenario.raw), resume=segment, previous=previous)
    if comm.rank == 0:
        handler = logging.FileHandler(out / "run.log", encoding="utf-8")   # appends on resume
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        log.setLevel(logging.INFO)
    else:
        handler = logging.NullHandler()   # logs from rank 0 only (no last-resort stderr per rank)
    log.addHandler(handler)
    stats = dict(_statistics(), **(m["statistics"] if m else {}))
    this_segment = {"checkpoints": 0, "checkpoint_write_s": 0.0}
    stepper = None
    profile0: dict = {}
    problem = writer = slices = None
    status, message = "failed", ""
    signals = _StopSignals()
    try:
        signals.__enter__()
        if resume is None:
            log.info("scenario %s on %d rank(s)", scenario.source, comm.size)
            geometry = registry.geometries[scenario.geometry.kind].build(comm, scenario.geometry.parameters)
        else:
            log.info("resuming %s from %s (step %d, t = %.17g s) on %d rank(s)%s", scenario.source,
                     resume.path, m["step"], m["time"], comm.size,
                     "".join(f"; skipped {s}" for s in resume.skipped))
            read0 = _time.perf_counter()
            geometry = checkpoint.read_geometry(resume, comm)
            read_s = _time.perf_counter() - read0
        n_cells = comm.allreduce(geometry.mesh.topology.index_map(geometry.mesh.topology.dim).size_local)
        problem = Problem(model, geometry, petsc_options(scenario))
        n_dofs = problem.W.dofmap.index_map.size_global * problem.W.dofmap.index_map_bs
        results.info.update(cells=n_cells, dofs=n_dofs)
        log.info("mesh: %d cells; %d unknowns; fields %s", n_cells, n_dofs,
                 ", ".join(f.name for f in model.fields))
        probes = build_probes(problem, model)
        rates = {i for i, spec in enumerate(model.scenario.probes)   # rate outputs: before accept
                 if (o := problem.output(spec.quantity)) is not None and o.rate}
        slices = Slices(problem, model, out / "slices")
        snapshots = scenario.snapshots
        writer = FieldOutput(problem, model, results.fields_dir, segment["fields_suffix"] if segment else "")
        tm = scenario.time
        stepper = TimeStepper(StepControl.from_time_table(tm), must_points(scenario))
        linear_predictor = tm["predictor"] == "linear"
        every = scenario.output["every"]
        relative = Relative(model.scenario.probes)
        accumulate = Accumulate(model.scenario.probes)
        steps_header = ["time", "dt", "newton", "krylov", "factorisations", "error", "rejected", "wall_s"]
        if resume is None:
            start = tm["start"]
            problem.set_time(start, tm["dt"])
            results.open_probes([p.name for p in probes])
            results.probe_row(start, relative(start, accumulate(0.0, [p.value(comm, start) for p in probes])))
            results.open_log("steps", steps_header)
            writer.write(start)
            loop_offset = 0.0
        else:
            load0 = _time.perf_counter()
            checkpoint.load_problem(resume, problem)
            stats["checkpoint_read_s"] = round(read_s + _time.perf_counter() - load0, 3)
            stepper.restore(m["stepper"])
            relative.restore(m["relative"])
            accumulate.restore(m["accumulated"])
            problem.set_time(stepper.t, m["stepper"]["dt"])
            results.open_probes([p.name for p in probes], resume.path / "probes.csv")
            results.open_log("steps", steps_header, resume.path / "steps.csv")
            loop_offset = m["loop_wall_s"]
            stats["wall_time_before_s"] = m["wall_s"]
        wall_before = stats["wall_time_before_s"]
        next_snapshot = sum(1 for s_ in snapshots if s_ <= stepper.t + 1e-9 * max(1.0, abs(stepper.t)))

        def write_checkpoint(why: str) -> None:
            manifest = {"scenario": scenario.metadata["name"], "fingerprint": checkpoint.fingerprint(scenario.raw),
                        "plugins": checkpoint.used_plugins(scenario, registry), "layout": checkpoint.layout(model),
                        "poroframe": info["versions"]["poroframe"], "time": stepper.t,
                        "stepper": stepper.state(), "relative": relative.state(),
                        "accumulated": accumulate.state(),
                        "statistics": dict(stats, rejected_steps=stepper.rejected),
                        "wall_s": wall_before + _time.perf_counter() - wall0,
                        "loop_wall_s": loop_offset + _time.perf_counter() - loop0,
                        "segment": len(results.info["segments"]), "reason": why}
            try:
                size, seconds = checkpoint.write(out, stepper.step, problem, geometry, manifest, schedule.keep)
            except OSError as e:
                log.warning("%s; the run goes on (the previous checkpoints are kept)", e)
                return
            problem.solver.refresh()      # a resumed run starts without a kept factorisation
            schedule.start(stepper.step, stepper.t, _time.perf_counter())
            for d in (stats, this_segment):
                d["checkpoints"] += 1
                d["checkpoint_write_s"] += seconds
            stats["checkpoint_mb"] = round(size, 3)
            log.info("checkpoint %s: step %d, t = %g s, %.2f MB in %.2f s (%s)",
                     checkpoint.DIRECTORY, stepper.step, stepper.t, size, seconds, why)

        fem.start_profiling()
        profile0 = fem.profile()          # PETSc's log is per process: count this run only
        loop0 = _time.perf_counter()
        schedule.start(stepper.step, stepper.t, loop0)
        try:
            while not stepper.done:
                t, dt = stepper.propose()
                step = stepper.step + 1
                problem.set_time(t, dt)
                problem.predict(dt, linear_predictor)
                try:
                    result = problem.solve(step, t)
                except SolveError as e:
                    if not stepper.reject():
                        raise
                    log.warning("%s; retrying with dt = %g s", e, stepper.propose()[1])
                    problem.restore()
                    continue
                error = problem.error_estimate() if tm["adaptive"] else None
                count(stats, result)
                if not stepper.accept(result.iterations, error):
                    log.info("t = %g s: error estimate %.3g > 2 x tolerance; redoing with dt = %g s",
                             t, error, stepper.propose()[1])
                    problem.restore()
                    continue
                before = {i: probes[i].value(comm, t) for i in rates}
                problem.accept()
                stats["steps"] = stepper.step
                results.probe_row(t, relative(t, accumulate(dt, [before[i] if i in before else p.value(comm, t)
                                                                 for i, p in enumerate(probes)])))
                snapshot = False
                while next_snapshot < len(snapshots) and t >= snapshots[next_snapshot] - 1e-9 * max(1.0, abs(t)):
                    snapshot, next_snapshot = True, next_snapshot + 1
                if (every and stepper.step % every == 0) or stepper.done or snapshot:
                    writer.write(t)
                if snapshot:
                    slices.take(t)
                results.log_row("steps", [t, dt, result.iterations, result.linear_iterations,
                                          result.factorisations, "" if error is None else error,
                                          stepper.rejected, loop_offset + _time.perf_counter() - loop0])
                line = _progress(stepper, t, dt, result, loop0)
                log.info(line)
                if not quiet and comm.rank == 0:
                    print(line, flush=True)
                stop = signals.stop(comm)
                if stop and schedule.enabled and schedule.on_failure and not stepper.done:
                    write_checkpoint(f"signal {signal.Signals(stop).name}")
                if stop and not stepper.done:
                    raise RunStopped(f"stopped by {signal.Signals(stop).name} after step {stepper.step} "
                                     f"(t = {stepper.t:g} s); continue with: poroframe run --resume {out}")
                if not stepper.done and schedule.enabled and \
                        schedule.due(stepper.step, stepper.t, _time.perf_counter(), comm):
                    write_checkpoint("schedule")
        except SolveError:
            if schedule.enabled and schedule.on_failure and stepper.step > schedule.last[0]:
                write_checkpoint("failed solve: the last accepted step")
            raise
        status = "completed"
    except SolveError as e:
        message = str(e)
        log.error(message)
        raise
    except RunStopped as e:
        status, message = "interrupted", str(e)
        log.warning(message)
        raise
    except KeyboardInterrupt:
        status, message = "interrupted", "interrupted by the user"
        raise
    except Exception as e:  # recorded, then re-raised: a crash never reads as complete
        message = f"{type(e).__name__}: {e}"
        log.exception("run failed")
        raise
    finally:
        signals.__exit__()
        if writer is not None:
            writer.close()
        stats["wall_time_s"] = round(_time.perf_counter() - wall0, 3)
        if stepper is not None:
            stats["rejected_steps"] = stepper.rejected
            stats["profile_s"] = {k: round(comm.allreduce(v - profile0.get(k, 0.0), op=MPI.MAX), 3)
                                  for k, v in fem.profile().items()}
            stats["checkpoint_write_s"] = round(stats["checkpoint_write_s"], 3)
            if this_segment["checkpoints"]:
                stats["checkpoint_overhead_pct"] = round(
                    100 * this_segment["checkpoint_write_s"] / stats["wall_time_s"], 2)
        stats["peak_memory_mb"] = round(comm.allreduce(
            resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, op=MPI.SUM), 1)
        results.finish(status, message, statistics=stats)
        if comm.rank == 0 and scenario.output["plot"] and (out / "probes.csv").exists():
            try:
                plot_probes(out / "probes.csv", out / "probes.png", scenario.metadata["name"])
                if slices is not None:
                    slices.plot(scenario.metadata["name"])
            except Exception as e:  # a plot failure must not hide the run's own status
                log.warning("plot failed: %s", e)
        if problem is not None:
            problem.destroy()
        log.removeHandler(handler)
        handler.close()
    return results.info


def _alive(info: dict) -> bool:
    """Whether the run.json's process is still running on this host."""
    if info.get("host") != socket.gethostname() or not info.get("pid"):
        return False
    try:
        cmdline = Path(f"/proc/{int(info['pid'])}/cmdline").read_bytes()
    except OSError:
        return False
    return b"poroframe" in cmdline and int(info["pid"]) != os.getpid()


def resume_run(out: Path, registry: Registry, comm: MPI.Comm = MPI.COMM_WORLD, overrides=(),
               scenario_file: Path | None = None, quiet: bool = False) -> dict:
    """Continue the run of the results directory ``out`` from its newest good checkpoint, on
    any number of ranks. ``overrides`` may change the [solver] and [checkpoint] tables only;
    ``scenario_file``, if given, must be the scenario the run was started with. A completed
    run is left as it is (its run.json is returned, status ``completed``)."""
    from poroframe.core import scenario as sc

    out = Path(out)
    previous, error = None, None
    if comm.rank == 0:
        try:
            previous = read_info(out)
            if (out / "sweep.json").exists():
                error = ScenarioError(str(out), "", "a sweep directory: resume one variant's directory")
            elif previous.get("status") == "running" and _alive(previous):
                error = ScenarioError(str(out / "run.json"), "status", f"the run is still going (pid "
                                      f"{previous['pid']}); stop it before resuming")
        except ScenarioError as e:
            error = e
    previous, error = comm.bcast((previous, error), root=0)
    if error is not None:
        raise error
    if previous.get("status") == "completed":
        return previous
    for item in overrides:
        if item.split(".", 1)[0].strip() not in checkpoint.RESUMABLE_TABLES:
            raise ScenarioError(f"--set {item}", item.split("=", 1)[0].strip(), "on resume only keys of "
                                f"[{'], ['.join(checkpoint.RESUMABLE_TABLES)}] may change")
    scenario = sc.load(out / "scenario.toml", registry, list(overrides))
    if scenario_file is not None:
        given = sc.load(scenario_file, registry)
        if checkpoint.fingerprint(given.raw) != checkpoint.fingerprint(scenario.raw):
            raise ScenarioError(str(scenario_file), "", f"not the scenario the run in {out} was started "
                                f"with ({out / 'scenario.toml'})")
    found = checkpoint.find(out, comm)
    if found is None:
        raise ScenarioError(str(out), "", "no checkpoint to resume from (none was written: set a "
                            "[checkpoint] schedule); run it again from the start")
    return run(scenario, registry, out, comm, quiet, resume=found, previous=previous)
