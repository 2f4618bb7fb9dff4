"""The experiment's figures: the men's and women's corridors, and simulations against the corridor of all recordings."""

from __future__ import annotations

from pathlib import Path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def corridors(path: Path, t, pct: dict) -> None:
    """``corridor.png``: median and IQR of the % of basal flow, men and women side by side."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    for ax, group in zip(axes, ("men", "women")):
        ax.fill_between(t, pct[f"{group}_q25"], pct[f"{group}_q75"], alpha=0.3, label="IQR")
        ax.plot(t, pct[f"{group}_median"], lw=1.2, label="median")
        ax.set_title(f"{group}: LDF, % of basal flow")
        ax.set_xlabel("time from the first load [s]")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def comparison(path: Path, t, pct: dict, runs) -> None:
    """``comparison.png``: simulated curves ``runs`` [(times, ldf_pct, name)] on the corridor."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(12, 4.5))
    ax.fill_between(t, pct["all_q25"], pct["all_q75"], color="grey", alpha=0.3, label="experiment IQR (44 recordings)")
    ax.plot(t, pct["all_median"], color="k", lw=1.0, label="experiment median")
    for ts, ldf, name in runs:
        ax.plot(ts, ldf, lw=1.6, label=name)
    ax.set_xlabel("time from the first load [s]")
    ax.set_ylabel("LDF [% of basal]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
