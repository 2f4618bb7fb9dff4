"""The main job's oxygen, cycle by cycle: the table of docs/oxygen.md ("What the main job says"),
computed from a results directory of an oxygenated phalanx run (``probes.csv`` and
``scenario.toml``), so that the page's numbers come from a run and not from a hand copy.

    bin/fenicsx python3 -m benchmarks.oxygen_cycles results/oxygen_phalanx [--out FILE.md]

Per cycle of the LDF protocol (the windows of ``poroframe_ldf.protocol``, shifted by the run's
stabilisation time): the load plateau; the lowest mean pO2 in the LDF volume from the start of
the load to the release, with its share of the basal value and its time; the lowest pO2 in the LDF
volume; the hypoxic tissue (largest volume below ω_crit and when it is above zero); the time from
the start of the release until the mean pO2 is back to 90 % of basal; the largest mean pO2 after
the release; and the lowest LDF of the plateau. Then the basal pO2, the hypoxia dose over the
run, and how well the O2 balance closes: max over the steps (the rows after the initial one) of
|storage + advection − supply + consumption| / max(|storage|, |advection|, |supply|, |consumption|).

Times are those of the run (the protocol's time + the stabilisation), in s; pO2 in mmHg.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from poroframe.core import scenario as sc
from poroframe.run.output import read_csv
from poroframe_builtins.oxygen import MASS_FRACTION_PER_MMHG
from poroframe_ldf.protocol import CYCLES, HOLDS, RELEASES

RECOVERED = 0.9        # "back to 90 % of basal"
COLUMNS = ("time", "load", "ldf_pct", "o2_min_ldf", "pO2_mean_ldf", "hypoxic_fraction", "hypoxic_volume",
           "hypoxia_dose", "o2_storage", "o2_advection", "o2_supply", "o2_consumption")


def read_run(run_dir: Path) -> tuple[dict[str, np.ndarray], float]:
    """({column: values}, stabilisation shift [s]) of a results directory; SystemExit naming the
    file and the missing columns if it is not an oxygenated phalanx run."""
    header, data = read_csv(run_dir / "probes.csv")
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise SystemExit(f"oxygen_cycles: {run_dir / 'probes.csv'}: no column {', '.join(missing)} "
                         "(an oxygenated phalanx run, e.g. scenarios/oxygen_phalanx.toml, has them)")
    shift = sc.read_toml(run_dir / "scenario.toml").get("time", {}).get("stabilisation", 0.0)
    return {c: data[:, header.index(c)] for c in COLUMNS}, float(shift)


def _inside(t: np.ndarray, a: float, b: float) -> np.ndarray:
    return (t >= a) & (t <= b)


def cycle_rows(p: dict[str, np.ndarray], shift: float) -> tuple[list[dict], dict]:
    """The per-cycle rows and the run's totals (see the module docstring)."""
    t = p["time"]
    basal = float(np.interp(shift, t, p["pO2_mean_ldf"]))
    rows = []
    for c in CYCLES:
        hold = (HOLDS[c][0] + shift, HOLDS[c][1] + shift)
        release = (RELEASES[c][0] + shift, RELEASES[c][1] + shift)
        start = (RELEASES[c - 1][1] if c else 0.0) + shift         # the load of this cycle begins
        loaded = _inside(t, start, release[0])
        i = np.flatnonzero(loaded)[np.argmin(p["pO2_mean_ldf"][loaded])]
        cycle = _inside(t, start, release[1])
        hypoxic = np.flatnonzero(cycle & (p["hypoxic_volume"] > 0))
        after = np.flatnonzero((t >= release[0]) & (p["pO2_mean_ldf"] >= RECOVERED * basal) & (t <= release[1]))
        rel = _inside(t, *release)
        rows.append({
            "cycle": c + 1,
            "load_kPa": float(np.max(p["load"][_inside(t, *hold)])) / 1e3,
            "pO2_mean_lowest": float(p["pO2_mean_ldf"][i]),
            "pO2_mean_lowest_share": float(p["pO2_mean_ldf"][i]) / basal,
            "pO2_mean_lowest_t": float(t[i]),
            "pO2_lowest": float(np.min(p["o2_min_ldf"][loaded])) / MASS_FRACTION_PER_MMHG,
            "hypoxic_mm3": float(np.max(p["hypoxic_volume"][cycle])) * 1e9,
            "hypoxic_share": float(np.max(p["hypoxic_fraction"][cycle])),
            "hypoxic_from_to": (float(t[hypoxic[0]]), float(t[hypoxic[-1]])) if hypoxic.size else None,
            "recovered_after_s": float(t[after[0]] - release[0]) if after.size else math.nan,
            "pO2_peak": float(np.max(p["pO2_mean_ldf"][rel])),
            "ldf_lowest": float(np.nanmin(p["ldf_pct"][_inside(t, *hold)])),
        })
    terms = np.abs(np.stack([p["o2_storage"], p["o2_advection"], p["o2_supply"], p["o2_consumption"]]))
    defect = np.abs(p["o2_storage"] + p["o2_advection"] - p["o2_supply"] + p["o2_consumption"])
    scale = terms.max(axis=0)
    ok = (scale > 0) & (t > t[0])        # the first row is the initial state: no step, no balance
    totals = {"basal_pO2": basal, "dose_mm3_s": float(p["hypoxia_dose"][-1]) * 1e9,
              "balance": float(np.max(defect[ok] / scale[ok])) if ok.any() else math.nan}
    return rows, totals


def markdown(rows: list[dict], totals: dict, source: str) -> str:
    lines = [f"Basal pO2 in the LDF volume: {totals['basal_pO2']:.1f} mmHg. Computed by "
             f"`benchmarks/oxygen_cycles.py` from `{source}`.", "",
             "| cycle | load | mean pO2 in Ω_LDF: lowest | lowest pO2 in Ω_LDF | hypoxic tissue | back to 90 % of "
             "basal after the release starts | peak after release | LDF lowest |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["hypoxic_from_to"] is None:
            hyp = "none"
        else:
            a, b = r["hypoxic_from_to"]
            hyp = f"up to {r['hypoxic_mm3']:.2g} mm³ ({100 * r['hypoxic_share']:.2g} % of the tissue), {a:.0f}–{b:.0f} s"
        back = "not within the release" if math.isnan(r["recovered_after_s"]) else f"{r['recovered_after_s']:.0f} s"
        lines.append(f"| {r['cycle']} | {r['load_kPa']:.1f} kPa | {r['pO2_mean_lowest']:.1f} mmHg "
                     f"({100 * r['pO2_mean_lowest_share']:.0f} %) at {r['pO2_mean_lowest_t']:.0f} s | "
                     f"{r['pO2_lowest']:.1f} mmHg | {hyp} | {back} | {r['pO2_peak']:.1f} mmHg | {r['ldf_lowest']:.0f} % |")
    lines += ["", f"Hypoxia dose over the run: {totals['dose_mm3_s']:.3g} mm³·s. The O2 balance closes to "
              f"{totals['balance']:.1e} relative per step (largest over the steps)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="results directory of an oxygenated phalanx run")
    parser.add_argument("--out", type=Path, help="write the table here (default: print it)")
    args = parser.parse_args(argv)
    if not (args.run / "probes.csv").is_file():
        print(f"oxygen_cycles: {args.run}: no probes.csv (a results directory of poroframe run is expected)",
              file=sys.stderr)
        return 2
    status = json.loads((args.run / "run.json").read_text()).get("status") if (args.run / "run.json").is_file() else None
    if status != "completed":
        print(f"oxygen_cycles: {args.run}: the run is {status or 'not a poroframe run'} (run.json), not completed: "
              "its cycles are not all there", file=sys.stderr)
        return 2
    text = markdown(*cycle_rows(*read_run(args.run)), str(args.run))
    if args.out:
        args.out.write_text(text)
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
