"""The study's two-compartment column (issue 4): bottom pressures and top displacement at
t = 15, 30, 60, 90, 145 s for the mono-phasic interstitium and the biphasic one with
μ_c = 1, 5, 20 Pa s, with each run's wall time; and all curves on one figure.

    bin/fenicsx python3 -m benchmarks.column_table [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.helpers import ROOT, SCENARIOS, read_probes

TIMES = (15.0, 30.0, 60.0, 90.0, 145.0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {"mono-phasic": out / "column_monophasic", "biphasic": out / "column_biphasic"}
    for name, scenario in (("column_monophasic", "mono-phasic"), ("column_biphasic", "biphasic")):
        cmd = [sys.executable, "-m", "poroframe.cli", "run", str(SCENARIOS / f"{name}.toml"),
               "--out", str(runs[scenario]), "--quiet", "--set", "output.every=0"]
        subprocess.run(cmd, check=True, cwd=ROOT)
    cases = [("mono-phasic", runs["mono-phasic"])]
    for label in json.loads((runs["biphasic"] / "sweep.json").read_text())["variants"]:
        cases.append((f"biphasic {label}", runs["biphasic"] / label))
    rows = []
    for case, path in cases:
        p = read_probes(path)
        wall = json.loads((path / "run.json").read_text())["statistics"]["wall_time_s"]
        for t in TIMES:
            i = int(np.argmin(np.abs(p["time"] - t)))
            rows.append({"case": case, "t_s": p["time"][i], "p_s_bottom_Pa": p["p_s_bottom"][i],
                         "p_l_bottom_Pa": p["p_l_bottom"][i], "u_top_m": p["u_top"][i], "wall_s": wall})
    with open(out / "column_table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"{'case':32s} {'t [s]':>6s} {'p_s_bottom [Pa]':>16s} {'p_l_bottom [Pa]':>16s} {'u_top [m]':>12s} {'wall [s]':>9s}")
    for r in rows:
        print(f"{r['case']:32s} {r['t_s']:6.1f} {r['p_s_bottom_Pa']:16.3f} {r['p_l_bottom_Pa']:16.3f} "
              f"{r['u_top_m']:12.4e} {r['wall_s']:9.2f}")
    return rows


if __name__ == "__main__":
    main()
