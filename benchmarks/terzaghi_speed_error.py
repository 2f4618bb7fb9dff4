"""Speed versus error on Terzaghi's column (issue 3): for several (mesh, Δt) pairs, the relative
L2-in-time error of p_bottom and u_top against the exact series, and the wall time of the run.

    bin/fenicsx python3 -m benchmarks.terzaghi_speed_error [--out benchmarks/results]

Writes terzaghi_speed_error.csv and .png. Wall time is the solver's own (run.json), after a
warm-up run so that form compilation (JIT) is not counted.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path


from tests.helpers import SCENARIOS, run_inprocess
from tests.verification import terzaghi

SCENARIO = SCENARIOS / "terzaghi_column.toml"
COLUMN = dict(h=100e-6, E=5000.0, nu=0.2, mobility=1e-14)
PAIRS = [(cells, dt) for cells in (5, 10, 20, 40, 80) for dt in (2.0, 1.0, 0.5, 0.25, 0.125)]


def measure(cells: int, dt: float, workdir: Path) -> dict:
    sets = [f"geometry.cells_y={cells}", f"time.dt={dt}", "output.every=0", "output.plot=false"]
    info, probes = run_inprocess(SCENARIO, workdir / f"c{cells}_dt{dt}", sets)
    p, s = terzaghi.half_cosine_ramp_exact(probes["time"], p0=200.0, t0=10.0, t1=15.0, **COLUMN)
    return {"cells_y": cells, "dt_s": dt, "dofs": info["dofs"], "steps": info["statistics"]["steps"],
            "wall_s": info["statistics"]["wall_time_s"],
            "err_p_bottom": terzaghi.relative_l2(probes["p_bottom"], p),
            "err_u_top": terzaghi.relative_l2(-probes["u_top"], s)}


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        measure(5, 2.0, Path(tmp))  # warm-up: JIT compilation
        for cells, dt in PAIRS:
            rows.append(measure(cells, dt, Path(tmp)))
            r = rows[-1]
            print(f"cells_y {cells:3d}  dt {dt:6.3f} s  dofs {r['dofs']:6d}  wall {r['wall_s']:7.2f} s  "
                  f"err p {r['err_p_bottom']:.2e}  err u {r['err_u_top']:.2e}", flush=True)
    with open(out / "terzaghi_speed_error.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    plot(rows, out / "terzaghi_speed_error.png")
    return rows


def plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key in zip(axes, ("err_p_bottom", "err_u_top")):
        for cells in sorted({r["cells_y"] for r in rows}):
            sel = [r for r in rows if r["cells_y"] == cells]
            ax.loglog([r["wall_s"] for r in sel], [r[key] for r in sel], "o-", label=f"cells_y={cells}")
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel(f"relative L2-in-time error, {key[4:]}")
        ax.axhline(0.02, color="k", lw=0.8, ls="--")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    fig.suptitle("Terzaghi column: speed versus error (points along a line: Δt = 2 ... 0.125 s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
