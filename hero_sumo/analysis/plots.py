"""The comparison's figures: IQM with intervals and per-run dots, performance profiles, and the
training curves of every run."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from hero_sumo.analysis.runs import ordered
from hero_sumo.analysis.stats import RATES, REPS, seeded
from hero_sumo.rundir import RunDir

LABELS = {"success_rate": "success", "collision_rate": "collision", "off_road_rate": "off road",
          "mean_speed": "mean speed (m/s)", "mean_episode_reward": "episode reward"}


def plots(summary: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algos = ordered(summary["algos"])
    shown = ["success_rate", "collision_rate", "mean_speed", "mean_episode_reward"]
    fig, axes = plt.subplots(1, len(shown), figsize=(4.2 * len(shown), 0.45 * len(algos) + 1.4), sharey=True)
    rng = np.random.default_rng(0)
    for ax, m in zip(axes, shown, strict=True):
        for i, a in enumerate(algos):
            s = summary["algos"][a][m]
            lo, hi = s["iqm_ci95"]
            ax.plot([lo, hi], [i, i], color=f"C{i}", lw=6, alpha=0.35, solid_capstyle="butt")
            ax.plot([s["iqm"]], [i], "|", color=f"C{i}", ms=14, mew=2)
            ax.scatter(s["per_seed"], i + rng.uniform(-0.18, 0.18, len(s["per_seed"])), s=9, color="k", zorder=3)
        ax.set_title(f"{LABELS[m]}: IQM, 95% CI, runs")
        if m in RATES:
            ax.set_xlim(-0.03, 1.03)
    axes[0].set_yticks(range(len(algos)), algos)
    axes[0].invert_yaxis()
    fig.tight_layout()
    fig.savefig(out / "comparison.png", dpi=100)
    plt.close(fig)

    from rliable import library as rly
    from rliable import plot_utils

    taus = np.linspace(0.0, 1.0, 41)
    scores = {a: np.asarray(summary["algos"][a]["success_rate"]["per_seed"]).reshape(-1, 1) for a in algos}
    with seeded(0):
        profiles, cis = rly.create_performance_profile(scores, taus, reps=REPS)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=cis,
                                         colors={a: f"C{i}" for i, a in enumerate(algos)},
                                         xlabel=r"greedy success rate $\tau$", ylabel=r"fraction of runs with success > $\tau$",
                                         ax=ax, legend=True)
    fig.tight_layout()
    fig.savefig(out / "profiles.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, a in enumerate(algos):
        curves = []
        for d in summary["algos"][a]["runs"]:
            with open(RunDir(d).metrics, newline="") as fh:
                rows = [r for r in csv.DictReader(fh) if r["stage"] == "option"]
            v = np.array([r["success"] == "True" for r in rows], float)
            if len(v) >= 25:
                curves.append(np.convolve(v, np.ones(25) / 25, mode="valid"))
        if not curves:
            continue
        n = min(len(c) for c in curves)
        c = np.stack([c[:n] for c in curves])
        x = np.arange(25, 25 + n)
        ax.plot(x, c.mean(0), color=f"C{i}", label=f"{a} ({len(curves)} runs)")
        if len(curves) > 1:
            ax.fill_between(x, np.percentile(c, 25, 0), np.percentile(c, 75, 0), color=f"C{i}", alpha=0.15)
    ax.set_xlabel("training episode")
    ax.set_ylabel("merge success (rolling 25, exploring)")
    ax.set_ylim(-0.02, 1.02)
    if ax.lines:
        ax.legend(fontsize=7, ncol=2)
    else:  # every run shorter than the rolling window
        ax.text(0.5, 0.5, "no run of 25 episodes or more", ha="center", va="center", transform=ax.transAxes)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    plt.close(fig)
