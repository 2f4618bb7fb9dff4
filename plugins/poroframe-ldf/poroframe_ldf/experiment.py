"""The in-vivo LDF experiment (11 volunteers, 44 recordings) and its comparison with simulations.

Data: a folder in the format of ``data/ldf`` (``index.csv`` + one CSV per recording,
2 Hz, t = 0 at the start of the first load ramp). Definitions (the study does not state its
windows; these reproduce its numbers to within the differences listed in the README of the
analysis, see ``poroframe experiment --help``):

- % of basal flow: the recordings' ``ldf_pct_baseline`` (= 100·ldf_pu/baseline_pu);
- corridor: median and interquartile range across recordings at each time of a common 0.5 s grid
  (all recordings, men, women), of the % of basal and of the raw signal [AU];
- ischaemia level of a cycle: the median of the signal over that cycle's hold plateau;
- hyperaemia peak of a cycle: the maximum from the start of unloading to the next load ramp;
- 15 kPa = cycles 1–2, 31 kPa = cycles 3–4, each recording contributing both cycles;
- basal flow [AU]: median ± IQR of all samples of the 60 s before the first load, pooled over a
  sex's recordings (this reproduces the study's medians to 0.2 AU; its IQRs are 3.5 AU (men)
  and 0.7 AU (women) narrower, which its unstated window may explain);
- sex differences: Wilcoxon rank-sum tests (``scipy.stats.ranksums``) of the levels, and an exact
  permutation test of the distance between the men's and women's median curves, sexes
  reassigned among subjects (``sex_difference``).

Against the study (``STUDY``), % of basal: medians of the levels within 1.2 % of its values
(two of the eight exact) and IQRs within 4.1 %; its exact windows are not stated.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

BASAL = (-60.0, -0.5)                                                         # s, before the first load
HOLDS = ((22.0, 80.0), (187.0, 249.0), (389.0, 452.0), (590.0, 664.0))       # s, load plateaus
RELEASES = ((80.0, 167.0), (249.0, 350.0), (452.0, 557.0), (664.0, 780.0))   # s, unload → next load
LOADS = {"15 kPa": (0, 1), "31 kPa": (2, 3)}
GROUPS = {"all": ("M", "F"), "men": ("M",), "women": ("F",)}


@dataclass(frozen=True)
class Recording:
    subject: str
    sex: str
    day: int
    session: int
    baseline_pu: float
    time: np.ndarray        # s
    pu: np.ndarray          # AU
    pct: np.ndarray         # % of basal


def read(folder: Path) -> list[Recording]:
    folder = Path(folder)
    index = folder / "index.csv"
    if not index.is_file():
        from poroframe.errors import ScenarioError

        raise ScenarioError(str(folder), "", "no index.csv: not a folder of LDF recordings")
    out = []
    with open(index, newline="") as f:
        for row in csv.DictReader(f):
            d = np.genfromtxt(folder / row["file"], delimiter=",", names=True)
            out.append(Recording(row["subject"], row["sex"], int(row["day"]), int(row["session"]),
                                 float(row["baseline_pu"]), d["time_s"], d["ldf_pu"], d["ldf_pct_baseline"]))
    return out


def grid(recordings, step: float = 0.5) -> np.ndarray:
    """Times covered by every recording, every ``step`` s."""
    start = max(r.time[0] for r in recordings)
    end = min(r.time[-1] for r in recordings)
    return np.arange(np.ceil(start / step) * step, end + 1e-9, step)


def corridor(recordings, t: np.ndarray, signal: str = "pct") -> dict[str, np.ndarray]:
    """Median and quartiles across recordings at times ``t`` for every group."""
    out = {}
    for group, sexes in GROUPS.items():
        values = np.array([np.interp(t, r.time, getattr(r, signal)) for r in recordings if r.sex in sexes])
        q25, q50, q75 = np.percentile(values, [25, 50, 75], axis=0)
        out.update({f"{group}_q25": q25, f"{group}_median": q50, f"{group}_q75": q75})
    return out


def _window(time, values, window):
    mask = (time >= window[0]) & (time <= window[1])
    return values[mask]


def ischaemia(time, values, cycle: int) -> float:
    return float(np.median(_window(time, values, HOLDS[cycle])))


def hyperaemia(time, values, cycle: int) -> float:
    return float(np.max(_window(time, values, RELEASES[cycle])))


def levels(recordings, signal: str = "pct") -> dict[tuple[str, str, str], list[float]]:
    """{(sex, condition, load): samples} with condition 'ischaemia' or 'hyperaemia'."""
    out: dict[tuple[str, str, str], list[float]] = {}
    for r in recordings:
        values = getattr(r, signal)
        for load, cycles in LOADS.items():
            for c in cycles:
                out.setdefault((r.sex, "ischaemia", load), []).append(ischaemia(r.time, values, c))
                out.setdefault((r.sex, "hyperaemia", load), []).append(hyperaemia(r.time, values, c))
    return out


def median_iqr(x) -> tuple[float, float]:
    q25, q50, q75 = np.percentile(x, [25, 50, 75])
    return float(q50), float(q75 - q25)


def summary(recordings) -> dict:
    """The study's numbers: per sex median ± IQR of levels, basal flow, Wilcoxon tests."""
    result = {"basal_pu": {}, "levels": {}, "ranksums": {}}
    for sex, name in (("M", "men"), ("F", "women")):
        pooled = np.concatenate([_window(r.time, r.pu, BASAL) for r in recordings if r.sex == sex])
        result["basal_pu"][name] = median_iqr(pooled)
    for signal in ("pct", "pu"):
        lv = levels(recordings, signal)
        for (sex, condition, load), x in sorted(lv.items()):
            key = f"{'men' if sex == 'M' else 'women'} {condition} {load} [{'%' if signal == 'pct' else 'AU'}]"
            result["levels"][key] = median_iqr(x) + (len(x),)
        for condition in ("ischaemia", "hyperaemia"):
            for load in LOADS:
                test = stats.ranksums(lv[("M", condition, load)], lv[("F", condition, load)])
                result["ranksums"][f"{condition} {load} [{'%' if signal == 'pct' else 'AU'}]"] = (
                    float(test.statistic), float(test.pvalue))
    return result


def sex_difference(recordings, t: np.ndarray) -> dict:
    """Do men and women have different median curves? The statistic is the RMS distance [%-points]
    between the men's and the women's median % of basal over the times ``t``; its null
    distribution comes from reassigning the sexes among the *subjects* (each keeps their four
    recordings): an exact permutation test (``scipy.stats.permutation_test``; 462 splits for 6 men
    and 5 women). A large p-value says a sex-specific model is not supported by the data."""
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


def fit_metrics(t_sim, ldf_pct, t, median, q25, q75) -> dict[str, float]:
    """RMSE [%-points] against the median and the fraction of time inside the IQR band, on the
    experimental grid restricted to the simulated interval (t ≥ 0)."""
    mask = (t >= max(0.0, t_sim[0])) & (t <= t_sim[-1])
    sim = np.interp(t[mask], t_sim, ldf_pct)
    return {"rmse_pct_points": float(np.sqrt(np.mean((sim - median[mask]) ** 2))),
            "fraction_in_iqr": float(np.mean((sim >= q25[mask]) & (sim <= q75[mask])))}


# What the study reports from these data (data/ldf/README.md): median ± IQR.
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


def simulation(run_dir: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """(time from the first load ramp [s], ldf_pct [%], name) of a poroframe results directory."""
    import tomllib

    run_dir = Path(run_dir)
    data = np.genfromtxt(run_dir / "probes.csv", delimiter=",", names=True)
    raw = tomllib.loads((run_dir / "scenario.toml").read_text())
    shift = raw.get("time", {}).get("stabilisation", 0.0)
    ok = np.isfinite(data["ldf_pct"])
    return data["time"][ok] - shift, data["ldf_pct"][ok], raw.get("metadata", {}).get("name", run_dir.name)


def report(folder: Path, out: Path, simulations=()) -> dict:
    """Write corridor.csv, summary.json, corridor.png (and comparison.png, fit_metrics.csv)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recordings = read(folder)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t = grid(recordings)
    pct, pu = corridor(recordings, t, "pct"), corridor(recordings, t, "pu")
    with open(out / "corridor.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + [f"pct_{k}" for k in pct] + [f"pu_{k}" for k in pu])
        for i in range(len(t)):
            w.writerow([t[i]] + [pct[k][i] for k in pct] + [pu[k][i] for k in pu])
    result = summary(recordings)
    result["recordings"] = len(recordings)
    result["sex_difference"] = sex_difference(recordings, t[t >= 0])

    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    for ax, group in zip(axes, ("men", "women")):
        ax.fill_between(t, pct[f"{group}_q25"], pct[f"{group}_q75"], alpha=0.3, label="IQR")
        ax.plot(t, pct[f"{group}_median"], lw=1.2, label="median")
        ax.set_title(f"{group}: LDF, % of basal flow")
        ax.set_xlabel("time from the first load [s]")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(out / "corridor.png", dpi=110)
    plt.close(fig)

    if simulations:
        rows = []
        fig, ax = plt.subplots(figsize=(12, 4.5))
        ax.fill_between(t, pct["all_q25"], pct["all_q75"], color="grey", alpha=0.3, label="experiment IQR (44 recordings)")
        ax.plot(t, pct["all_median"], color="k", lw=1.0, label="experiment median")
        for run_dir in simulations:
            ts, ldf, name = simulation(run_dir)
            ax.plot(ts, ldf, lw=1.6, label=name)
            metrics = fit_metrics(ts, ldf, t, pct["all_median"], pct["all_q25"], pct["all_q75"])
            for c in range(4):
                metrics[f"ischaemia_{c + 1}_pct"] = ischaemia(ts, ldf, c)
                metrics[f"hyperaemia_{c + 1}_pct"] = hyperaemia(ts, ldf, c) if ts[-1] >= RELEASES[c][0] else float("nan")
            rows.append({"simulation": name, "run": str(run_dir), **metrics})
        ax.set_xlabel("time from the first load [s]")
        ax.set_ylabel("LDF [% of basal]")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "comparison.png", dpi=110)
        plt.close(fig)
        with open(out / "fit_metrics.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        result["simulations"] = rows
    (out / "summary.json").write_text(json.dumps(result, indent=2) + "\n")
    return result
