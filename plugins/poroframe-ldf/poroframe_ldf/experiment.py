"""The in-vivo LDF experiment (11 volunteers, 44 recordings) analysed as the study did — levels, basal flow, sex differences — and compared with simulations."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from poroframe_ldf.corridor import corridor, median_iqr
from poroframe_ldf.metrics import cycle_levels, fit_metrics
from poroframe.errors import ScenarioError
from poroframe_ldf.protocol import BASAL, HOLDS, LOADS, RELEASES, hyperaemia, ischaemia, uncovered, window
from poroframe_ldf.recordings import GROUPS, Recording, grid, read

__all__ = ["BASAL", "GROUPS", "HOLDS", "LOADS", "RELEASES", "Recording", "STUDY", "STUDY_BASAL",
           "STUDY_RANKSUMS_P", "check", "corridor", "fit_metrics", "grid", "hyperaemia", "ischaemia", "levels",
           "median_iqr", "read", "report", "sex_difference", "simulation", "summary"]

# What the study reports from these data (data/ldf/README.md): median ± IQR. Against it, % of
# basal: medians of the levels within 1.2 % (two of the eight exact), IQRs within 4.1 %; its
# exact windows are not stated.
STUDY = {
    "men ischaemia 15 kPa [%]": (38.5, 25.8), "men ischaemia 31 kPa [%]": (22.8, 9.4),
    "men hyperaemia 15 kPa [%]": (251.8, 129.5), "men hyperaemia 31 kPa [%]": (353.0, 270.5),
    "women ischaemia 15 kPa [%]": (32.8, 24.2), "women ischaemia 31 kPa [%]": (24.3, 17.9),
    "women hyperaemia 15 kPa [%]": (255.6, 113.2), "women hyperaemia 31 kPa [%]": (336.4, 144.6),
    # the study's text (section 3.1), raw signal
    "men ischaemia 15 kPa [AU]": (8.0, 5.5), "men ischaemia 31 kPa [AU]": (5.6, 3.2),
    "men hyperaemia 15 kPa [AU]": (66.7, 76.1), "men hyperaemia 31 kPa [AU]": (94.1, 89.3),
    "women ischaemia 15 kPa [AU]": (4.9, 3.8), "women ischaemia 31 kPa [AU]": (4.3, 1.9),
    "women hyperaemia 15 kPa [AU]": (45.9, 26.1), "women hyperaemia 31 kPa [AU]": (60.3, 58.5),
}
STUDY_BASAL = {"men": (24.7, 19.9), "women": (16.6, 17.3)}
STUDY_RANKSUMS_P = {"ischaemia 15 kPa [%]": 0.34, "hyperaemia 15 kPa [%]": 0.49,
                    "ischaemia 31 kPa [%]": 0.69, "hyperaemia 31 kPa [%]": 0.64}


def levels(recordings, signal: str = "pct") -> dict[tuple[str, str, str], list[float]]:
    """{(sex, condition, load): samples} with condition 'ischaemia' or 'hyperaemia'; each
    recording contributes both cycles of a load (15 kPa = cycles 1–2, 31 kPa = cycles 3–4)."""
    out: dict[tuple[str, str, str], list[float]] = {}
    for r in recordings:
        values = getattr(r, signal)
        for load, cycles in LOADS.items():
            for c in cycles:
                out.setdefault((r.sex, "ischaemia", load), []).append(ischaemia(r.time, values, c))
                out.setdefault((r.sex, "hyperaemia", load), []).append(hyperaemia(r.time, values, c))
    return out


def summary(recordings) -> dict:
    """The study's numbers: per sex median ± IQR of the levels; basal flow [AU] (all samples of
    the 60 s before the first load, pooled over a sex's recordings); Wilcoxon rank-sum tests."""
    from scipy import stats

    result = {"basal_pu": {}, "levels": {}, "ranksums": {}}
    for sex, name in (("M", "men"), ("F", "women")):
        pooled = np.concatenate([window(r.time, r.pu, BASAL) for r in recordings if r.sex == sex])
        result["basal_pu"][name] = median_iqr(pooled)
    for signal in ("pct", "pu"):
        lv = levels(recordings, signal)
        unit = "%" if signal == "pct" else "AU"
        for (sex, condition, load), x in sorted(lv.items()):
            result["levels"][f"{'men' if sex == 'M' else 'women'} {condition} {load} [{unit}]"] = median_iqr(x) + (len(x),)
        for condition in ("ischaemia", "hyperaemia"):
            for load in LOADS:
                test = stats.ranksums(lv[("M", condition, load)], lv[("F", condition, load)])
                result["ranksums"][f"{condition} {load} [{unit}]"] = (float(test.statistic), float(test.pvalue))
    return result


def sex_difference(recordings, t: np.ndarray) -> dict:
    """Do men and women have different median curves? The statistic is the RMS distance [%-points]
    between the men's and the women's median % of basal over the times ``t``; its null
    distribution comes from reassigning the sexes among the *subjects* (each keeps their four
    recordings): an exact permutation test (``scipy.stats.permutation_test``; 462 splits for 6 men
    and 5 women). A large p-value says a sex-specific model is not supported by the data."""
    from scipy import stats

    subjects = sorted({r.subject for r in recordings})
    curves = {s: np.array([np.interp(t, r.time, r.pct) for r in recordings if r.subject == s]) for s in subjects}
    sex = {r.subject: r.sex for r in recordings}
    order = [s for s in subjects if sex[s] == "M"] + [s for s in subjects if sex[s] == "F"]
    stacked = [curves[s] for s in order]              # the samples permuted are subject numbers
    men = np.arange(sum(sex[s] == "M" for s in subjects))
    women = np.arange(len(men), len(order))

    def statistic(a, b):
        ma = np.median(np.concatenate([stacked[int(i)] for i in a]), axis=0)
        mb = np.median(np.concatenate([stacked[int(i)] for i in b]), axis=0)
        return float(np.sqrt(np.mean((ma - mb) ** 2)))

    res = stats.permutation_test((men, women), statistic, permutation_type="independent", vectorized=False,
                                 alternative="greater", n_resamples=10000, random_state=1)
    return {"rms_pct_points": float(res.statistic), "p_value": float(res.pvalue),
            "subjects": {"men": len(men), "women": len(women)}, "window_s": [float(t[0]), float(t[-1])]}


def simulation(run_dir: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """(time from the first load ramp [s], ldf_pct [%], name) of a poroframe results directory;
    one without a finite ldf_pct probe is refused naming it."""
    import tomllib

    from poroframe.run.output import read_csv

    run_dir = Path(run_dir)
    try:
        header, data = read_csv(run_dir / "probes.csv")
        raw = tomllib.loads((run_dir / "scenario.toml").read_text())
    except (OSError, ValueError, IndexError) as e:
        raise ScenarioError(str(run_dir), "", f"not a readable results directory ({e})") from None
    if "ldf_pct" not in header or "time" not in header:
        raise ScenarioError(str(run_dir / "probes.csv"), "", f"no time and ldf_pct columns; columns: "
                            f"{', '.join(header)}")
    time, ldf = data[:, header.index("time")], data[:, header.index("ldf_pct")]
    shift = raw.get("time", {}).get("stabilisation", 0.0)
    ok = np.isfinite(ldf)
    if ok.sum() < 2:
        raise ScenarioError(str(run_dir / "probes.csv"), "", "fewer than two finite ldf_pct values")
    return time[ok] - shift, ldf[ok], raw.get("metadata", {}).get("name", run_dir.name)


MIN_SUBJECTS = 2                    # per sex: a median/IQR, a rank-sum and a permutation test need two


def check(recordings, folder: Path) -> None:
    """Refuse recordings the analysis cannot use (exit 2): a sex with fewer than MIN_SUBJECTS
    subjects, a recording without samples in a protocol window, no time common to all."""
    for sex, name in (("M", "men"), ("F", "women")):
        n = len({r.subject for r in recordings if r.sex == sex})
        if n < MIN_SUBJECTS:
            raise ScenarioError(str(Path(folder) / "index.csv"), "", f"the group {name} has {n} subject"
                                f"{'s' * (n != 1)}; the statistics (median/IQR, rank-sum and permutation "
                                f"tests between the sexes) need at least {MIN_SUBJECTS} subjects of each sex")
    for r in recordings:
        gaps = uncovered(r.time)
        if gaps:
            raise ScenarioError(r.file, "", f"no samples in the protocol window{'s' * (len(gaps) > 1)} "
                                f"{', '.join(f'[{a:g}, {b:g}] s' for a, b in gaps)} (the recording covers "
                                f"[{r.time[0]:g}, {r.time[-1]:g}] s)")
    if len(grid(recordings)) < 2:
        raise ScenarioError(str(folder), "", "the recordings share no common time span")


def report(folder: Path, out: Path, simulations=()) -> dict:
    """Write corridor.csv, summary.json, corridor.png (and comparison.png, fit_metrics.csv);
    every input is read and checked before ``out`` is created."""
    from poroframe_ldf import figures

    recordings = read(folder)
    check(recordings, folder)
    runs = [simulation(run_dir) for run_dir in simulations]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t = grid(recordings)
    pct, pu = corridor(recordings, t, "pct"), corridor(recordings, t, "pu")
    _write_corridor(out / "corridor.csv", t, pct, pu)
    result = summary(recordings)
    result["recordings"] = len(recordings)
    result["sex_difference"] = sex_difference(recordings, t[t >= 0])
    figures.corridors(out / "corridor.png", t, pct)
    if simulations:
        rows = [{"simulation": name, "run": str(run_dir),
                 **fit_metrics(ts, ldf, t, pct["all_median"], pct["all_q25"], pct["all_q75"]), **cycle_levels(ts, ldf)}
                for run_dir, (ts, ldf, name) in zip(simulations, runs)]
        figures.comparison(out / "comparison.png", t, pct, runs)
        with open(out / "fit_metrics.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        result["simulations"] = rows
    (out / "summary.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def _write_corridor(path: Path, t, pct: dict, pu: dict) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + [f"pct_{k}" for k in pct] + [f"pu_{k}" for k in pu])
        for i in range(len(t)):
            w.writerow([t[i]] + [pct[k][i] for k in pct] + [pu[k][i] for k in pu])
