"""python -m hero_sumo.compare RUN_DIR [RUN_DIR ...] [--out DIR]
python -m hero_sumo.compare --train SCENARIO --seeds 3 --out results/merge [--algos ...] [--parallel 2]
python -m hero_sumo.compare ... --readme README.md   # also rewrite the README's results table

The paper's comparison: runs grouped by algorithm, each metric as mean ± 95% CI over seeds
(Student t), the rule policy on the same skills as a reference row. Writes table.md,
summary.json ({"algos": {name: {metric: {"mean", "ci95"}, "seeds": [...]}}}), comparison.png
and curves.png. ``--train`` first trains one set of skills and every (algorithm, seed) run on
them, skipping runs already complete in --out, so it can be stopped and restarted.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

METRICS = ["collision_rate", "success_rate", "mean_speed", "mean_episode_reward"]
LABELS = {"collision_rate": "collision rate", "success_rate": "success rate", "mean_speed": "mean speed (m/s)",
          "mean_episode_reward": "mean episode reward"}
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}
ALGO_ORDER = ["hero", "hero-noom", "idqn", "coma", "maddpg", "maac", "rule"]


def mean_ci(values: list[float]) -> dict:
    v = np.asarray(values, float)
    if len(v) < 2:
        return {"mean": float(v.mean()) if len(v) else float("nan"), "ci95": None}
    return {"mean": float(v.mean()), "ci95": float(T975.get(len(v) - 1, 1.96) * v.std(ddof=1) / np.sqrt(len(v)))}


def summarize(run_dirs: list[Path]) -> dict:
    groups: dict[str, list[tuple[int, dict, Path]]] = {}
    rule: list[tuple[int, dict]] = []
    for d in run_dirs:
        cfg = json.loads((d / "config.json").read_text())
        ev = json.loads((d / "eval.json").read_text())
        groups.setdefault(cfg["algo"], []).append((cfg["seed"], ev, d))
        if (d / "eval_rule.json").exists():
            rule.append((cfg["seed"], json.loads((d / "eval_rule.json").read_text())))
    out = {"algos": {}}
    for algo, runs in groups.items():
        out["algos"][algo] = {m: mean_ci([ev[m] for _, ev, _ in runs]) for m in METRICS}
        out["algos"][algo]["seeds"] = sorted(s for s, _, _ in runs)
        out["algos"][algo]["episodes"] = sorted({ev["episodes"] for _, ev, _ in runs})
        out["algos"][algo]["runs"] = [str(d) for _, _, d in runs]
    if rule:
        first = {json.dumps(r, sort_keys=True): r for _, r in rule}  # identical skills give identical rows
        rows = list(first.values())
        out["algos"]["rule"] = {m: mean_ci([r[m] for r in rows]) for m in METRICS}
        out["algos"]["rule"].update(seeds=[], episodes=sorted({r["episodes"] for r in rows}), runs=[])
    return out


def _fmt(x: dict, digits: int) -> str:
    return f"{x['mean']:.{digits}f}" + (f" ± {x['ci95']:.{digits}f}" if x["ci95"] is not None else "")


def table(summary: dict) -> str:
    head = "| method | seeds | " + " | ".join(LABELS[m] for m in METRICS) + " |"
    lines = [head, "|" + "---|" * (len(METRICS) + 2)]
    for algo in sorted(summary["algos"], key=lambda a: ALGO_ORDER.index(a) if a in ALGO_ORDER else 99):
        s = summary["algos"][algo]
        seeds = str(len(s["seeds"])) if s["seeds"] else "—"
        cells = [_fmt(s[m], 4 if m == "mean_speed" else 3 if "rate" in m else 2) for m in METRICS]
        lines.append(f"| {algo} | {seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plots(summary: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algos = sorted(summary["algos"], key=lambda a: ALGO_ORDER.index(a) if a in ALGO_ORDER else 99)
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4 * len(METRICS), 3.2))
    for ax, m in zip(axes, METRICS, strict=True):
        means = [summary["algos"][a][m]["mean"] for a in algos]
        errs = [summary["algos"][a][m]["ci95"] or 0.0 for a in algos]
        ax.bar(range(len(algos)), means, yerr=errs, capsize=3, color=[f"C{i}" for i in range(len(algos))])
        ax.set_xticks(range(len(algos)), algos, rotation=30, fontsize=8)
        ax.set_title(LABELS[m])
    fig.tight_layout()
    fig.savefig(out / "comparison.png", dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, a in enumerate(algos):
        curves = []
        for d in summary["algos"][a]["runs"]:
            with open(Path(d) / "metrics.csv", newline="") as fh:
                rows = [r for r in csv.DictReader(fh) if r["stage"] == "option"]
            v = np.array([r["success"] == "True" for r in rows], float)
            if len(v) >= 25:
                curves.append(np.convolve(v, np.ones(25) / 25, mode="valid"))
        if not curves:
            continue
        n = min(len(c) for c in curves)
        c = np.stack([c[:n] for c in curves])
        x = np.arange(25, 25 + n)
        ax.plot(x, c.mean(0), color=f"C{i}", label=f"{a} ({len(curves)} seeds)")
        if len(curves) > 1:
            ax.fill_between(x, c.min(0), c.max(0), color=f"C{i}", alpha=0.2)
    ax.set_xlabel("training episode")
    ax.set_ylabel("merge success (rolling 25, exploring)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    plt.close(fig)


README_BEGIN = "<!-- results table: written by python -m hero_sumo.compare --readme; do not edit by hand -->"
README_END = "<!-- end of results table -->"


def update_readme(path: Path, summary: dict) -> None:
    """Replace the block between README_BEGIN and README_END with the table of ``summary``."""
    text = path.read_text()
    if text.count(README_BEGIN) != 1 or text.count(README_END) != 1 or text.index(README_BEGIN) > text.index(README_END):
        raise ValueError(f"{path}: needs one line {README_BEGIN!r} and, after it, one line {README_END!r} "
                         "around the results table; add them where the table goes")
    head, rest = text.split(README_BEGIN)
    _, tail = rest.split(README_END)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(f"{head}{README_BEGIN}\n{table(summary)}\n{README_END}{tail}")
    os.replace(tmp, path)


def write(run_dirs: list[Path], out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(run_dirs)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "table.md").write_text(table(summary) + "\n")
    plots(summary, out)
    return summary


def train_all(scenario: str, seeds: int, out: Path, algos: list[str], parallel: int, episodes: int | None,
              skills: Path | None = None) -> list[Path]:
    """One shared set of skills (``skills``, else OUT/skills.pt, trained when missing), then every
    (algorithm, seed) stage-2 run on them; complete runs are skipped."""
    out.mkdir(parents=True, exist_ok=True)
    skills = skills or out / "skills.pt"
    if not skills.exists():
        from .learn.config import make_config, skills_scenario_for
        from .learn.sac import SACConfig, evaluate_skills, save_skills, train_skills

        sc = skills_scenario_for(make_config(scenario))
        agent = train_skills(sc, SACConfig(), seed=0)
        save_skills(agent, skills, {"eval": evaluate_skills(sc, agent), "scenario": sc})
    jobs = [(a, s, out / f"{a}-s{s}") for a in algos for s in range(seeds)]
    todo = [j for j in jobs if not (j[2] / "eval.json").exists()]
    running: list[subprocess.Popen] = []
    for algo, seed, run_dir in todo:
        while sum(p.poll() is None for p in running) >= parallel:
            time.sleep(1.0)
        cmd = [sys.executable, "-m", "hero_sumo.train", scenario, "--algo", algo, "--seed", str(seed), "--skills", str(skills),
               "--run-dir", str(run_dir), "--no-progress"]
        if (run_dir / "config.json").exists():
            cmd.append("--resume")
        if episodes is not None:
            cmd += ["--episodes", str(episodes)]
        print("start:", " ".join(cmd[2:]), flush=True)
        running.append(subprocess.Popen(cmd))
    for p in running:
        p.wait()
    return [d for _, _, d in jobs if (d / "eval.json").exists()]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m hero_sumo.compare", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="*", type=Path)
    p.add_argument("--out", type=Path, default=Path("results/merge"))
    p.add_argument("--train", metavar="SCENARIO")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--algos", nargs="+", default=["hero", "hero-noom", "idqn", "coma", "maddpg", "maac"])
    p.add_argument("--parallel", type=int, default=2)
    p.add_argument("--episodes", type=int)
    p.add_argument("--skills", type=Path, help="with --train: the shared skills (default: OUT/skills.pt, trained if missing)")
    p.add_argument("--readme", type=Path, help="also write the table into this markdown file, between its results-table markers")
    args = p.parse_args(argv)
    runs = list(args.runs)
    if args.train:
        from .scenario import Scenario, ScenarioError

        try:
            Scenario.load(args.train)
        except ScenarioError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if args.skills and not args.skills.is_file():
            print(f"error: {args.skills}: skills file not found", file=sys.stderr)
            return 2
        runs += train_all(args.train, args.seeds, args.out, args.algos, args.parallel, args.episodes, args.skills)
    bad = [d for d in runs if not ((d / "config.json").exists() and (d / "eval.json").exists())]
    if bad or not runs:
        print(f"error: not complete run directories (config.json + eval.json): {', '.join(map(str, bad)) or 'none given'}",
              file=sys.stderr)
        return 2
    summary = write(runs, args.out)
    if args.readme:
        try:
            update_readme(args.readme, summary)
        except (OSError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    print(table(summary))
    print(f"written: {args.out}/summary.json, table.md, comparison.png, curves.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
