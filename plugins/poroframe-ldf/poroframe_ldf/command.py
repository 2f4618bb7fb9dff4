"""The ``poroframe experiment`` command: the LDF corridors, levels and tests of a folder of recordings (by default the bundled ones), and their comparison with runs."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from poroframe.cli import Command
from poroframe.errors import ScenarioError

ENVIRONMENT = "POROFRAME_LDF_DATA"
BUNDLED = Path(__file__).resolve().parents[3] / "data" / "ldf"   # the repository's, for an editable install


def default_data() -> Path:
    """The folder of recordings when none is given: ``$POROFRAME_LDF_DATA``, else the repository's
    ``data/ldf``; exit 2 naming both when neither holds an index.csv."""
    given = os.environ.get(ENVIRONMENT)
    candidates = ([Path(given)] if given else []) + [BUNDLED]
    for folder in candidates:
        if (folder / "index.csv").is_file():
            return folder
    env = f"{ENVIRONMENT}={given}" if given else f"{ENVIRONMENT} (not set)"
    raise ScenarioError("poroframe experiment", "", f"no folder of LDF recordings: neither {env} nor the "
                        f"bundled {BUNDLED} holds an index.csv; give the folder: poroframe experiment DATA")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", nargs="?", help=f"folder of LDF recordings with index.csv (default: ${ENVIRONMENT}, "
                   "else the repository's data/ldf)")
    p.add_argument("--out", default="results/experiment", help="output folder")
    p.add_argument("--simulations", nargs="*", metavar="RUN", help="results directories with an ldf_pct probe")


def run(args) -> int:
    from poroframe_ldf import experiment

    data = Path(args.data) if args.data else default_data()
    result = experiment.report(data, Path(args.out), args.simulations or ())
    print(f"{'quantity':34s} {'poroframe':>18s} {'study':>18s}")
    for key, (median, iqr, n) in result["levels"].items():
        study = experiment.STUDY.get(key)
        ref = f"{study[0]:7.1f} ± {study[1]:6.1f}" if study else ""
        print(f"{key:34s} {median:7.1f} ± {iqr:6.1f}  {ref:>18s}   (n = {n})")
    for group, (median, iqr) in result["basal_pu"].items():
        s = experiment.STUDY_BASAL[group]
        print(f"{'basal flow ' + group + ' [AU]':34s} {median:7.1f} ± {iqr:6.1f}  {s[0]:7.1f} ± {s[1]:6.1f}")
    for key, (stat, p) in result["ranksums"].items():
        ref = experiment.STUDY_RANKSUMS_P.get(key)
        print(f"{'rank-sum ' + key:34s} t = {stat:5.2f}, p = {p:.2g}" + (f"   (study p = {ref})" if ref else ""))
    sd = result["sex_difference"]
    print(f"{'men vs women median curves':34s} RMS {sd['rms_pct_points']:.1f} %-points, permutation p = "
          f"{sd['p_value']:.2f} (sexes reassigned among {sd['subjects']['men'] + sd['subjects']['women']} subjects)")
    for row in result.get("simulations", []):
        print(f"{row['simulation']}: RMSE {row['rmse_pct_points']:.1f} %-points against the median, "
              f"{100 * row['fraction_in_iqr']:.0f} % of the time inside the IQR")
    print(f"poroframe: experiment written to {args.out}/")
    return 0


EXPERIMENT = Command(
    "experiment", "analyse the in-vivo LDF recordings; compare simulations", add_arguments, run,
    "Median/IQR corridors, ischaemia and hyperaemia levels, Wilcoxon rank-sum tests between sexes "
    "(see poroframe_ldf.experiment), and with --simulations the comparison figure and fit metrics.")
