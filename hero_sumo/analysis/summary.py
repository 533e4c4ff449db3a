"""summary.json, table.md and the figures of a comparison, from its run directories."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hero_sumo.analysis.plots import plots
from hero_sumo.analysis.runs import load_runs, ordered, rule_rows, run_config, tuning_family, values_off
from hero_sumo.analysis.stats import LEARNED, METRICS, REPS, interval_stats, prob_improvement
from hero_sumo.analysis.tables import table, transfer_table
from hero_sumo.rundir import RunDir, atomic_text


def block(rows: list[dict], seed: int) -> dict:
    out = {}
    for m in METRICS:
        vals = [float(r[m]) for r in rows]
        out[m] = {**interval_stats(vals, seed), "per_seed": vals}
    out["learned_fraction"] = float(np.mean([r["success_rate"] >= LEARNED for r in rows]))
    return out


def summarize(run_dirs: list[Path], rule_rows: list[dict] | None = None) -> dict:
    """summary.json: per method every metric's mean, ci95, iqm, iqm_ci95 and per-seed values (best
    checkpoint; the last one under ``last``), seeds, learned_fraction; HERO's probability of
    improvement over each other method on success."""
    groups = load_runs(run_dirs)
    out: dict = {"learned_threshold": LEARNED, "bootstrap_reps": REPS, "algos": {}, "prob_improvement": {}}
    for algo, runs in groups.items():
        entry = {"seeds": [r["seed"] for r in runs], **block([r["eval"] for r in runs], seed=0),
                 "episodes": sorted({r["eval"]["episodes"] for r in runs}), "runs": [str(r["dir"]) for r in runs],
                 "checkpoint_episode": [r["eval"].get("checkpoint_episode") for r in runs],
                 "stage2_s": [r["stage2_s"] for r in runs], "protocol": sorted({r["protocol"] for r in runs})}
        lasts = [r["last"] for r in runs if r["last"] is not None]
        if len(lasts) == len(runs):
            entry["last"] = {"seeds": entry["seeds"], **block(lasts, seed=1)}
        out["algos"][algo] = entry
    if rule_rows:
        out["algos"]["rule"] = {"seeds": [r.get("skill_set", i) for i, r in enumerate(rule_rows)],
                                "seeds_are": "skill sets", **block(rule_rows, seed=0),
                                "episodes": sorted({r["episodes"] for r in rule_rows}), "runs": []}
    if "hero" in out["algos"]:
        hero = out["algos"]["hero"]["success_rate"]["per_seed"]
        for algo, entry in out["algos"].items():
            if algo != "hero":
                out["prob_improvement"][f"hero>{algo}"] = prob_improvement(hero, entry["success_rate"]["per_seed"])
    return out


def transfer(run_dirs: list[Path], out: Path, stem: str) -> dict:
    """Per method, the runs' evaluations on another scenario (RUN/eval_<stem>.json), as summarize."""
    groups: dict[str, list[tuple[int, dict]]] = {}
    for d in run_dirs:
        f = d / f"eval_{stem}.json"
        if f.exists():
            cfg = RunDir(d).read_config()
            groups.setdefault(cfg["algo"], []).append((cfg["seed"], json.loads(f.read_text())))
    res = {}
    for algo, runs in groups.items():
        runs.sort(key=lambda r: r[0])
        res[algo] = {"seeds": [s for s, _ in runs], **block([e for _, e in runs], seed=0),
                     "episodes": sorted({e["episodes"] for _, e in runs})}
    rows = rule_rows(out, stem, run_dirs)
    if rows:
        res["rule"] = {"seeds": [r["skill_set"] for r in rows], "seeds_are": "skill sets", **block(rows, seed=0),
                       "episodes": sorted({r["episodes"] for r in rows})}
    return res


def write(run_dirs: list[Path], out: Path, eval_on: list[str] | None = None, tuning: Path | None = None) -> dict:
    """OUT/summary.json, table.md and the plots of ``run_dirs``; the summary names the choices of
    ``tuning`` (default OUT/tuning.json) when it exists."""
    out.mkdir(parents=True, exist_ok=True)
    tuning = tuning or out / "tuning.json"
    summary = summarize(run_dirs, rule_rows(out, run_dirs=run_dirs))
    stems = [Path(sc).stem for sc in eval_on or []]
    if stems:
        summary["transfer"] = {stem: transfer(run_dirs, out, stem) for stem in stems}
    if tuning.exists():  # and whether each method's runs were trained with what it chose (a defaults series may sit beside)
        chosen = json.loads(tuning.read_text())["chosen"]
        use: dict[str, bool] = {}
        for d in run_dirs:
            algo = run_config(d)["algo"]
            use[algo] = use.get(algo, True) and not values_off(d, chosen.get(tuning_family(algo), {}))
        summary["tuning"] = {"file": str(tuning), "chosen": chosen, "runs_use_chosen": {a: use[a] for a in ordered(use)}}
    atomic_text(out / "summary.json", json.dumps(summary, indent=2))
    extra = "".join(f"\n\n{transfer_table(stem, res)}" for stem, res in summary.get("transfer", {}).items())
    atomic_text(out / "table.md", table(summary) + extra + "\n")
    plots(summary, out)
    return summary
