"""python -m hero_sumo.compare RUN_DIR [RUN_DIR ...] [--out DIR] [--readme README.md]
python -m hero_sumo.compare --train SCENARIO --seeds 10 --out results/merge [--algos ...] [--parallel 2]
python -m hero_sumo.compare --tune SCENARIO --out results/merge [--algos ...]
python -m hero_sumo.compare --across results/merge results/merge_traffic ... [--readme README.md]

The paper's comparison, with the statistics of Agarwal et al. (2021, ``rliable``): per method and
metric the interquartile mean (IQM) and the mean, each with a stratified-bootstrap 95% interval
(a rate's interval stays within [0, 1]); the fraction of runs that learn (greedy success >= 0.8);
the same for the last checkpoint; the probability that HERO improves on each other method (on
success); performance profiles. The rule policy on each set of skills is the reference row.

Writes summary.json, table.md, comparison.png (IQM with intervals, per-seed dots), profiles.png
and curves.png. ``--train`` trains the sets of skills (stage-2 seed s uses skills s mod
--skill-sets), then every (method, seed) run with the values ``--tune`` chose (tuning.json),
skipping runs already complete in --out, so it can be stopped and restarted. ``--tune`` runs the
same small grid for every method on tuning seeds that are never reported (see ``TUNING``).
``--across`` puts the summaries of several comparisons (one per scenario) into one table.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

METRICS = ["success_rate", "collision_rate", "off_road_rate", "mean_speed", "mean_episode_reward"]
RATES = {"success_rate", "collision_rate", "off_road_rate"}
LABELS = {"success_rate": "success", "collision_rate": "collision", "off_road_rate": "off road",
          "mean_speed": "mean speed (m/s)", "mean_episode_reward": "episode reward"}
METHODS = ["hero", "hero-noom", "hero-noom-actor", "hero-noom-target", "idqn", "coma", "maddpg", "maac", "mappo"]
ALGO_ORDER = [*METHODS, "rule"]
LEARNED = 0.8  # a run "learns" when its greedy success rate reaches this
REPS = 2000  # bootstrap resamples
REPORT_SEED0 = 0  # reporting seeds: 0, 1, ...; tuning seeds start far away and are never reported
TUNING_SEED0 = 1000

# The same grid for every method (coordinate search): the learning rate(s) over LR_GRID with the
# method's knob at its default, then the knob's alternative at the best learning rate. The knob is
# the one its reference tunes. HERO's ablations take HERO's values. HERO's opponent-model lr (0.01,
# the paper's) is not tuned.
LR_GRID = [3e-4, 1e-3, 3e-3]
TUNING = {
    "hero": {"lr": ["actor_lr", "critic_lr"], "knob": ("entropy_coef", 0.3, 0.1)},
    "idqn": {"lr": ["lr"], "knob": ("eps_decay_fraction", 0.5, 0.25)},
    "coma": {"lr": ["lr"], "knob": ("td_lambda", 0.8, 0.95)},
    "maddpg": {"lr": ["lr"], "knob": ("gumbel_temperature", 1.0, 0.5)},
    "maac": {"lr": ["critic_lr", "pi_lr"], "knob": ("reward_scale", 100.0, 10.0)},
    "mappo": {"lr": ["lr"], "knob": ("entropy_coef", 0.01, 0.05)},
}


def tuning_family(algo: str) -> str:
    return "hero" if algo.startswith("hero") else algo


# -- statistics -------------------------------------------------------------------------------------


@contextlib.contextmanager
def _seeded(seed: int):
    """A reproducible bootstrap: rliable's StratifiedBootstrap draws its resamples from numpy's global
    generator (not from the RandomState it passes to arch), so seed that one for the call and
    restore it after. Also silences arch's FutureWarning about that RandomState."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            yield np.random.RandomState(seed)
    finally:
        np.random.set_state(state)


def _iqm(x: np.ndarray) -> float:
    from scipy.stats import trim_mean

    return float(trim_mean(x, 0.25, axis=None))


def interval_stats(values, seed: int = 0) -> dict:
    """IQM and mean of per-run scores, each with a 95% stratified-bootstrap (percentile) interval."""
    from rliable import library as rly

    v = np.asarray(values, float).reshape(-1, 1)
    with _seeded(seed) as rs:
        point, ci = rly.get_interval_estimates({"x": v}, lambda s: np.array([_iqm(s), float(np.mean(s))]), reps=REPS,
                                               random_state=rs)
    (iqm, mean), ((iqm_lo, mean_lo), (iqm_hi, mean_hi)) = point["x"], ci["x"]
    return {"mean": float(mean), "ci95": [float(mean_lo), float(mean_hi)], "iqm": float(iqm),
            "iqm_ci95": [float(iqm_lo), float(iqm_hi)]}


def prob_improvement(x, y, seed: int = 0) -> dict:
    """P(a run of X scores higher than a run of Y) + half the ties, with its bootstrap interval."""
    from rliable import library as rly
    from rliable import metrics

    pairs = {"x,y": (np.asarray(x, float).reshape(-1, 1), np.asarray(y, float).reshape(-1, 1))}
    with _seeded(seed) as rs:
        point, ci = rly.get_interval_estimates(pairs, metrics.probability_of_improvement, reps=REPS, random_state=rs)
    lo, hi = np.ravel(ci["x,y"])
    return {"p": float(np.ravel(point["x,y"])[0]), "ci95": [float(lo), float(hi)]}


# -- reading runs ---------------------------------------------------------------------------------------


def load_runs(run_dirs: list[Path]) -> dict[str, list[dict]]:
    """Complete, evaluated runs grouped by method: seed, eval (best.pt), eval_last, dir."""
    groups: dict[str, list[dict]] = {}
    for d in run_dirs:
        cfg = json.loads((d / "config.json").read_text())
        ev = json.loads((d / "eval.json").read_text())
        if not ev.get("episodes"):
            continue  # trained, not evaluated (a tuning run)
        last = json.loads((d / "eval_last.json").read_text()) if (d / "eval_last.json").exists() else None
        groups.setdefault(cfg["algo"], []).append({"seed": cfg["seed"], "eval": ev, "last": last, "dir": d,
                                                   "skills": cfg.get("skills_file"),
                                                   "stage2_s": ev.get("timings", {}).get("stage2_s")})
    for runs in groups.values():
        runs.sort(key=lambda r: r["seed"])
    return groups


def _block(rows: list[dict], seed: int) -> dict:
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
        entry = {"seeds": [r["seed"] for r in runs], **_block([r["eval"] for r in runs], seed=0),
                 "episodes": sorted({r["eval"]["episodes"] for r in runs}), "runs": [str(r["dir"]) for r in runs],
                 "checkpoint_episode": [r["eval"].get("checkpoint_episode") for r in runs],
                 "stage2_s": [r["stage2_s"] for r in runs]}
        lasts = [r["last"] for r in runs if r["last"] is not None]
        if len(lasts) == len(runs):
            entry["last"] = {"seeds": entry["seeds"], **_block(lasts, seed=1)}
        out["algos"][algo] = entry
    if rule_rows:
        out["algos"]["rule"] = {"seeds": [r.get("skill_set", i) for i, r in enumerate(rule_rows)],
                                "seeds_are": "skill sets", **_block(rule_rows, seed=0),
                                "episodes": sorted({r["episodes"] for r in rule_rows}), "runs": []}
    if "hero" in out["algos"]:
        hero = out["algos"]["hero"]["success_rate"]["per_seed"]
        for algo, entry in out["algos"].items():
            if algo != "hero":
                out["prob_improvement"][f"hero>{algo}"] = prob_improvement(hero, entry["success_rate"]["per_seed"])
    return out


# -- the table and the figures ----------------------------------------------------------------------


def _order(algos) -> list[str]:
    return sorted(algos, key=lambda a: ALGO_ORDER.index(a) if a in ALGO_ORDER else 99)


def _ci(x: dict, key: str, digits: int) -> str:
    lo, hi = x[key + "_ci95" if key == "iqm" else "ci95"]
    return f"{x[key]:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def table(summary: dict) -> str:
    head = ("| method | runs | success IQM [95% CI] | success mean [95% CI] | last ckpt: success IQM | learned (best / last) "
            "| collision mean | off-road mean | speed (m/s) | episode reward | P(HERO > method) [95% CI] |")
    lines = [head, "|" + "---|" * 11]
    for algo in _order(summary["algos"]):
        s = summary["algos"][algo]
        last = s.get("last")
        p = summary["prob_improvement"].get(f"hero>{algo}")
        cells = [algo, f"{len(s['seeds'])}" + (" skill sets" if s.get("seeds_are") else ""),
                 _ci(s["success_rate"], "iqm", 2), _ci(s["success_rate"], "mean", 2),
                 _ci(last["success_rate"], "iqm", 2) if last else "—",
                 f"{s['learned_fraction']:.1f} / {last['learned_fraction']:.1f}" if last else f"{s['learned_fraction']:.1f}",
                 _ci(s["collision_rate"], "mean", 2), _ci(s["off_road_rate"], "mean", 2),
                 f"{s['mean_speed']['mean']:.3f}", f"{s['mean_episode_reward']['mean']:.1f}",
                 f"{p['p']:.2f} [{p['ci95'][0]:.2f}, {p['ci95'][1]:.2f}]" if p else "—"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plots(summary: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algos = _order(summary["algos"])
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
    with _seeded(0):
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
        ax.plot(x, c.mean(0), color=f"C{i}", label=f"{a} ({len(curves)} runs)")
        if len(curves) > 1:
            ax.fill_between(x, np.percentile(c, 25, 0), np.percentile(c, 75, 0), color=f"C{i}", alpha=0.15)
    ax.set_xlabel("training episode")
    ax.set_ylabel("merge success (rolling 25, exploring)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    plt.close(fig)


README_BEGIN = "<!-- results table: written by python -m hero_sumo.compare --readme; do not edit by hand -->"
README_END = "<!-- end of results table -->"


ACROSS_BEGIN = "<!-- scenarios table: written by python -m hero_sumo.compare --across --readme; do not edit by hand -->"
ACROSS_END = "<!-- end of scenarios table -->"


def update_readme(path: Path, summary: dict) -> None:
    """Replace the block between README_BEGIN and README_END with the table of ``summary``."""
    _replace_block(path, README_BEGIN, README_END, table(summary), "the results table")


def _replace_block(path: Path, begin: str, end: str, body: str, what: str) -> None:
    text = path.read_text()
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"{path}: needs one line {begin!r} and, after it, one line {end!r} "
                         f"around {what}; add them where the table goes")
    head, rest = text.split(begin)
    _, tail = rest.split(end)
    _atomic_text(path, f"{head}{begin}\n{body}\n{end}{tail}")


def load_summaries(dirs: list[Path]) -> dict[str, dict]:
    """DIR/summary.json of each comparison, by the directory's name (the scenario's, by convention)."""
    out = {}
    for d in dirs:
        f = d / "summary.json"
        if not f.is_file():
            raise FileNotFoundError(f"{f}: no summary; run python -m hero_sumo.compare {d}/*-s[0-9] --out {d} first")
        try:
            out[d.name] = json.loads(f.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{f}: not a summary.json ({exc}); write it again with python -m hero_sumo.compare") from exc
        if "algos" not in out[d.name]:
            raise ValueError(f"{f}: not a summary.json (no 'algos'); write it again with python -m hero_sumo.compare")
    return out


def across_table(summaries: dict[str, dict]) -> str:
    """One row per method, one column per comparison: success IQM [95% CI] and how many runs
    learned; the rule policy's cell is its mean over the sets of skills."""
    names = list(summaries)
    lines = ["| method | " + " | ".join(f"`{n}`" for n in names) + " |", "|" + "---|" * (len(names) + 1)]
    for algo in _order({a for s in summaries.values() for a in s["algos"]}):
        cells = []
        for n in names:
            s = summaries[n]["algos"].get(algo)
            if s is None:
                cells.append("—")
            elif s.get("seeds_are"):
                k = len(s['seeds'])
                cells.append(f"{s['success_rate']['mean']:.2f} (mean of {k} set{'s' * (k != 1)} of skills)")
            else:
                runs = len(s["seeds"])
                learned = round(s["learned_fraction"] * runs)
                cells.append(f"{_ci(s['success_rate'], 'iqm', 2)}, {learned}/{runs} learned")
        lines.append(f"| {algo} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def rule_rows(out: Path, stem: str | None = None, run_dirs: list[Path] | None = None) -> list[dict]:
    """The rule policy's evaluations, one per set of skills (OUT/skills/rule-K.json, or
    rule-K_<stem>.json on another scenario); with ``run_dirs``, only the sets those runs were
    trained on (all, where a run's config.json names no set-K)."""
    used = {_skills_set(d) for d in run_dirs or []}
    keep = used if used and all(u and u.startswith("set-") for u in used) else None
    rows = []
    for f in sorted((out / "skills").glob("rule-*.json")):
        k, _, where = f.stem[len("rule-"):].partition("_")
        if (where or None) == stem and (keep is None or f"set-{k}" in keep):
            rows.append({**json.loads(f.read_text()), "skill_set": int(k)})
    return rows


def transfer(run_dirs: list[Path], out: Path, stem: str) -> dict:
    """Per method, the runs' evaluations on another scenario (RUN/eval_<stem>.json), as summarize."""
    groups: dict[str, list[tuple[int, dict]]] = {}
    for d in run_dirs:
        f = d / f"eval_{stem}.json"
        if f.exists():
            cfg = json.loads((d / "config.json").read_text())
            groups.setdefault(cfg["algo"], []).append((cfg["seed"], json.loads(f.read_text())))
    res = {}
    for algo, runs in groups.items():
        runs.sort(key=lambda r: r[0])
        res[algo] = {"seeds": [s for s, _ in runs], **_block([e for _, e in runs], seed=0),
                     "episodes": sorted({e["episodes"] for _, e in runs})}
    rows = rule_rows(out, stem, run_dirs)
    if rows:
        res["rule"] = {"seeds": [r["skill_set"] for r in rows], "seeds_are": "skill sets", **_block(rows, seed=0),
                       "episodes": sorted({r["episodes"] for r in rows})}
    return res


def transfer_table(stem: str, res: dict) -> str:
    lines = [f"On `{stem}` (not trained on):", "",
             "| method | runs | success IQM [95% CI] | success mean [95% CI] | learned | collision mean | off-road mean |",
             "|---|---|---|---|---|---|---|"]
    for algo in _order(res):
        s = res[algo]
        lines.append(f"| {algo} | {len(s['seeds'])}{' skill sets' if s.get('seeds_are') else ''} | "
                     f"{_ci(s['success_rate'], 'iqm', 2)} | {_ci(s['success_rate'], 'mean', 2)} | {s['learned_fraction']:.1f} | "
                     f"{_ci(s['collision_rate'], 'mean', 2)} | {_ci(s['off_road_rate'], 'mean', 2)} |")
    return "\n".join(lines)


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
            algo = _run_config(d)["algo"]
            use[algo] = use.get(algo, True) and not _values_off(d, chosen.get(tuning_family(algo), {}))
        summary["tuning"] = {"file": str(tuning), "chosen": chosen, "runs_use_chosen": {a: use[a] for a in _order(use)}}
    _atomic_text(out / "summary.json", json.dumps(summary, indent=2))
    extra = "".join(f"\n\n{transfer_table(stem, res)}" for stem, res in summary.get("transfer", {}).items())
    _atomic_text(out / "table.md", table(summary) + extra + "\n")
    plots(summary, out)
    return summary


# -- running the series ------------------------------------------------------------------------------


def skills_file(root: Path, k: int) -> Path:
    """Set k of the skills under ``root`` (a comparison's OUT/skills, or another's with --skills-dir)."""
    return root / f"set-{k}" / "skills.pt"


def ensure_skills(scenario: str, out: Path, skill_sets: int, parallel: int = 2, eval_episodes: int = 100,
                  extra: list[str] | None = None, root: Path | None = None, train_arg_env: list[str] | None = None) -> Path:
    """The sets of skills under ``root`` (default OUT/skills): the missing ones are trained (set k:
    ``train --skills-only --seed k``, stage 1 exactly as a full run does it) unless ``root`` is
    another comparison's; then the rule policy is evaluated with each on ``scenario``
    (OUT/skills/rule-K.json)."""
    from .learn.config import make_config

    own = root is None
    root = out / "skills" if own else root
    if own:
        jobs = [([scenario, "--seed", str(k), "--skills-only", *(extra or [])], skills_file(root, k).parent) for k in range(skill_sets)]
        _run_jobs(jobs, parallel, done=lambda d: (d / "skills_eval.json").exists() and (d / "skills.pt").exists())
    missing = [str(skills_file(root, k)) for k in range(skill_sets) if not skills_file(root, k).exists()]
    if missing:
        raise FileNotFoundError(f"skills not found: {', '.join(missing)}")
    cfg = make_config(scenario)
    cfg.env = {**cfg.env, **_env_options(extra)}  # the runs' env: the rule row is measured on the same
    (out / "skills").mkdir(parents=True, exist_ok=True)
    for k in range(skill_sets):
        rule = out / "skills" / f"rule-{k}.json"
        if not rule.exists() and eval_episodes:
            _rule_row(rule, scenario, skills_file(root, k), cfg, eval_episodes, skills=str(skills_file(root, k)))
    return root


def _rule_row(path: Path, scenario: str, skills_path: Path, cfg, episodes: int, **fields) -> None:
    """The rule policy on the skills of ``skills_path`` in ``scenario`` (the runs' env ``cfg.env``), ``episodes`` of the
    evaluation seeds, written to ``path`` with ``fields``."""
    from .controllers import RulePolicy
    from .learn.config import EVAL_SEED0
    from .learn.rollout import option_env
    from .learn.sac import load_skills
    from .policies import run_episodes

    env = option_env(scenario, load_skills(skills_path), cfg, seed=EVAL_SEED0)
    try:
        metrics, _ = run_episodes(env, RulePolicy(), range(EVAL_SEED0, EVAL_SEED0 + episodes))
    finally:
        env.close()
    path.parent.mkdir(parents=True, exist_ok=True)  # OUT/skills may not exist where the skills are another comparison's
    _atomic_text(path, json.dumps({"algo": "rule", **fields, **metrics}, indent=2))


def _env_options(extra: list[str] | None) -> dict:
    from .train import parse_assignments

    return parse_assignments([a.split("=", 1)[1] for a in (extra or []) if a.startswith("--env=")], "env")


def _complete(run_dir: Path) -> bool:
    return (run_dir / "eval.json").exists()


class SeriesMismatch(ValueError):
    """A complete run in --out that the series would skip although it was trained otherwise."""


def _run_config(run_dir: Path) -> dict:
    """A run's config.json ({} where it is missing or unreadable)."""
    try:
        return json.loads((run_dir / "config.json").read_text())
    except (OSError, ValueError):
        return {}


def _skills_set(run_dir: Path) -> str | None:
    """The name of the set of skills (``set-K``) a run's config.json says it was trained on."""
    used = _run_config(run_dir).get("skills_file")
    return Path(used).parent.name if used else None


def _differs(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return not math.isclose(a, b, rel_tol=1e-9)
    return a != b


def _values_off(run_dir: Path, values: dict) -> list[str]:
    """``key=had not wanted`` for each of ``values`` the run was trained with otherwise."""
    had = _run_config(run_dir).get("learner_resolved", {})
    return [f"{k}={had.get(k)} not {v}" for k, v in values.items() if _differs(had.get(k), v)]


def _run_jobs(jobs: list[tuple[list[str], Path]], parallel: int, done=_complete) -> None:
    """Run ``python -m hero_sumo.train ARGS --run-dir DIR`` for every job not yet ``done``,
    ``parallel`` at a time; an interrupted run resumes from its checkpoint. Whether a job is done,
    and whether it resumes, is decided when its turn comes, not when the list is made: a run that
    another series completed meanwhile is skipped, and a run directory removed meanwhile starts
    afresh rather than failing with nothing to resume."""

    def commands():
        for args, run_dir in jobs:
            if done(run_dir):
                continue
            resume = ["--resume"] if (run_dir / "config.json").exists() else []
            yield ["hero_sumo.train", *args, "--run-dir", str(run_dir), "--no-progress", *resume], run_dir.parent / f".{run_dir.name}.log"

    _run_commands(commands(), parallel)


def _run_commands(cmds, parallel: int) -> None:
    """``python -m ARGS`` for each (ARGS, LOG) of the iterable, ``parallel`` at a time, the output
    to LOG; the next item is drawn only when a slot is free, and a failure is reported when it
    happens."""
    running: list[tuple[subprocess.Popen, Path]] = []

    def reap() -> int:
        for p, log_path in list(running):
            if p.poll() is not None:
                running.remove((p, log_path))
                if p.returncode != 0:
                    print(f"failed (exit {p.returncode}): see {log_path}", flush=True)
        return len(running)

    items = iter(cmds)
    while True:
        while reap() >= parallel:
            time.sleep(2.0)
        item = next(items, None)
        if item is None:
            break
        args, log_path = item
        print("start:", " ".join(args), flush=True)
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, "a") as log:
            running.append((subprocess.Popen([sys.executable, "-m", *args], stdout=log, stderr=subprocess.STDOUT), log_path))
    while reap():
        time.sleep(2.0)


def evaluate_elsewhere(run_dirs: list[Path], scenarios: list[str], out: Path, parallel: int, episodes: int,
                       skill_sets: int, skills_root: Path, extra: list[str] | None = None) -> None:
    """Every run's best checkpoint on each of ``scenarios`` (RUN/eval_<stem>.json, learners matched
    by role), and the rule policy there with each set of skills (OUT/skills/rule-K_<stem>.json)."""
    from .learn.config import make_config

    cmds = [(["hero_sumo.evaluate", str(d), "--scenario", sc, "--episodes", str(episodes)], d.parent / f".{d.name}.eval.log")
            for sc in scenarios for d in run_dirs if not (d / f"eval_{Path(sc).stem}.json").exists()]
    _run_commands(cmds, parallel)
    for sc in scenarios:
        cfg = make_config(sc)
        cfg.env = {**cfg.env, **_env_options(extra)}
        for k in range(skill_sets):
            rule = out / "skills" / f"rule-{k}_{Path(sc).stem}.json"
            if not rule.exists() and (skills := skills_file(skills_root, k)).exists():
                _rule_row(rule, sc, skills, cfg, episodes, skills=str(skills), skill_set=k, evaluated_on=Path(sc).stem,
                          shuffle_starts=bool(cfg.env.get("shuffle_starts", False)))


def chosen_values(path: Path, algo: str) -> dict:
    """The learner values ``--tune`` chose (``path``: a tuning.json) for the method's family, else {}."""
    if not path.exists():
        return {}
    return json.loads(path.read_text())["chosen"].get(tuning_family(algo), {})


def _assign(values: dict) -> list[str]:
    return [x for k, v in values.items() for x in ("--learner", f"{k}={json.dumps(v)}")]


def train_all(scenario: str, seeds: int, out: Path, algos: list[str], parallel: int, episodes: int | None,
              skill_sets: int = 3, extra: list[str] | None = None, eval_episodes: int = 100, skills_dir: Path | None = None,
              tuning: Path | None = None) -> list[Path]:
    """The sets of skills, then every (method, seed) run, seeds first so a stopped series is balanced."""
    tuning = tuning or out / "tuning.json"
    chosen = {algo: chosen_values(tuning, algo) for algo in algos}
    stale = []  # checked before anything is trained: skipping these would mix skills or learner values silently
    for seed in range(REPORT_SEED0, REPORT_SEED0 + seeds):
        for algo in algos:
            if not _complete(d := out / f"{algo}-s{seed}"):
                continue
            if (used := _skills_set(d)) != (want := skills_file(Path(), seed % skill_sets).parent.name):
                stale.append(f"{d} (trained on {used or 'skills of its own stage 1'}, the series gives seed {seed} {want})")
            if off := _values_off(d, chosen[algo]):
                stale.append(f"{d} (trained with {', '.join(off)} of {tuning})")
    if stale:
        raise SeriesMismatch(f"complete runs trained otherwise than this series trains them: {'; '.join(stale)}. "
                             f"Move those runs out of {out}, or keep the --skill-sets and --tuning they were trained with")
    out.mkdir(parents=True, exist_ok=True)
    root = ensure_skills(scenario, out, skill_sets, parallel, eval_episodes, extra, root=skills_dir)
    jobs = []
    for seed in range(REPORT_SEED0, REPORT_SEED0 + seeds):
        for algo in algos:
            args = [scenario, "--algo", algo, "--seed", str(seed), "--skills", str(skills_file(root, seed % skill_sets)),
                    "--eval-episodes", str(eval_episodes), *_assign(chosen[algo]), *(extra or [])]
            if episodes is not None:
                args += ["--episodes", str(episodes)]
            jobs.append((args, out / f"{algo}-s{seed}"))
    _run_jobs(jobs, parallel)
    return [d for _, d in jobs if (d / "eval.json").exists()]


def tuning_score(run_dir: Path) -> float:
    """Mean greedy validation success over the second half of the run's validations (-inf for a
    run that did not finish)."""
    if not (run_dir / "eval.json").exists():
        return -float("inf")
    with open(run_dir / "validation.csv", newline="") as fh:
        vals = [float(r["val_success"]) for r in csv.DictReader(fh) if r["stage"] == "option"]
    return float(np.mean(vals[len(vals) // 2:])) if vals else float("nan")


def tune(scenario: str, out: Path, algos: list[str], parallel: int, episodes: int | None, tuning_seeds: int = 1,
         extra: list[str] | None = None) -> dict:
    """The coordinate search of ``TUNING`` for each method family, on skills set 0 and tuning seeds;
    writes OUT/tuning.json with the grid, every run's score and the chosen values."""
    skills_root = ensure_skills(scenario, out, 1, parallel, 0, extra)
    families = sorted({tuning_family(a) for a in algos}, key=ALGO_ORDER.index)
    root = out / "tuning"
    root.mkdir(parents=True, exist_ok=True)
    record = {"lr_grid": LR_GRID, "knobs": {f: dict(zip(("key", "default", "alternative"), TUNING[f]["knob"], strict=True))
                                            for f in families},
              "lr_keys": {f: TUNING[f]["lr"] for f in families}, "seeds": list(range(TUNING_SEED0, TUNING_SEED0 + tuning_seeds)),
              "score": "mean greedy validation success over the second half of a run's validations (validation seeds)",
              "skills": str(skills_file(skills_root, 0)), "runs": {}, "chosen": {}}

    def run_dir(fam, values, seed):
        return root / f"{_tuning_name(fam, values)}-s{seed}"

    def jobs_for(fam, grid):
        jobs = []
        for values in grid:
            for seed in record["seeds"]:
                args = [scenario, "--algo", fam, "--seed", str(seed), "--skills", record["skills"], "--eval-episodes", "0",
                        *_assign(values), *(extra or [])]
                if episodes is not None:
                    args += ["--episodes", str(episodes)]
                jobs.append((args, run_dir(fam, values, seed)))
        return jobs

    def score(fam, values):
        s = [tuning_score(run_dir(fam, values, seed)) for seed in record["seeds"]]
        record["runs"][_tuning_name(fam, values)] = s
        return float(np.mean(s))

    lr_grid = {f: [{k: lr for k in TUNING[f]["lr"]} for lr in LR_GRID] for f in families}
    _run_jobs([j for f in families for j in jobs_for(f, lr_grid[f])], parallel)  # phase 1: every family's lr
    best_lr = {f: max(lr_grid[f], key=lambda v, f=f: score(f, v)) for f in families}
    knob = {f: {**best_lr[f], TUNING[f]["knob"][0]: TUNING[f]["knob"][2]} for f in families}
    _run_jobs([j for f in families for j in jobs_for(f, [knob[f]])], parallel)  # phase 2: the knob at that lr
    for f in families:
        base, alt = score(f, best_lr[f]), score(f, knob[f])
        record["chosen"][f] = knob[f] if alt > base else {**best_lr[f], TUNING[f]["knob"][0]: TUNING[f]["knob"][1]}
    _atomic_text(out / "tuning.json", json.dumps(record, indent=2))
    _atomic_text(out / "tuning.md", tuning_table(record) + "\n")
    return record


def _tuning_name(fam: str, values: dict) -> str:
    """A tuning run's name without its seed (its directory is OUT/tuning/NAME-sSEED)."""
    return "-".join([fam, *(f"{k}{v:g}" for k, v in sorted(values.items()))])


def tuning_table(record: dict) -> str:
    """A markdown table of a tuning.json: each family's score at every learning rate of the grid,
    at its knob's alternative, and the values chosen (a score per tuning seed)."""

    def scores(fam, values):
        return "/".join(f"{x:.2f}" for x in record["runs"].get(_tuning_name(fam, values), [])) or "—"

    head = " | ".join(f"lr {lr:g}" for lr in record["lr_grid"])
    rows = [f"| method | {head} | knob: alternative at the best lr | chosen |", "|---" * (len(record["lr_grid"]) + 3) + "|"]
    for fam, chosen in record["chosen"].items():
        keys, knob = record["lr_keys"][fam], record["knobs"][fam]
        lrs = [scores(fam, {k: lr for k in keys}) for lr in record["lr_grid"]]
        alt = scores(fam, {**{k: chosen[k] for k in keys}, knob["key"]: knob["alternative"]})
        values = ", ".join(f"{k}={v:g}" for k, v in chosen.items())
        rows.append(f"| {fam} | {' | '.join(lrs)} | {knob['key']}={knob['alternative']:g} (default {knob['default']:g}): {alt} | {values} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m hero_sumo.compare", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="*", type=Path)
    p.add_argument("--out", type=Path, default=Path("results/merge"))
    p.add_argument("--train", metavar="SCENARIO")
    p.add_argument("--tune", metavar="SCENARIO")
    p.add_argument("--seeds", type=int, default=10, help="with --train: reporting seeds 0..N-1")
    p.add_argument("--tuning-seeds", type=int, default=1)
    p.add_argument("--skill-sets", type=int, default=3, help="independently trained sets of skills (run s uses set s mod N)")
    p.add_argument("--algos", nargs="+", default=METHODS)
    p.add_argument("--parallel", type=int, default=2)
    p.add_argument("--episodes", type=int, help="stage-2 episodes of every run (default: the preset's)")
    p.add_argument("--eval-episodes", type=int, default=100, help="greedy evaluation episodes of every run and of the rule policy")
    p.add_argument("--train-arg", action="append", default=[], metavar="ARG",
                   help="passed to every python -m hero_sumo.train (e.g. --train-arg=--env=shuffle_starts=true)")
    p.add_argument("--skills-dir", type=Path,
                   help="with --train: use the sets of skills of another comparison (its OUT/skills) instead of training them")
    p.add_argument("--tuning", type=Path, help="the tuning.json whose choices --train gives the runs and the summary names (default OUT/tuning.json)")
    p.add_argument("--eval-on", action="append", default=[], metavar="SCENARIO",
                   help="also evaluate every run (and the rule policy) on this scenario, e.g. a held-out road (repeatable)")
    p.add_argument("--readme", type=Path, help="also write the table into this markdown file, between its results-table markers")
    p.add_argument("--across", nargs="+", type=Path, metavar="DIR",
                   help="one table of several comparisons' summary.json (e.g. one per scenario); with --readme, "
                        "between its scenarios-table markers")
    args = p.parse_args(argv)
    from .learn.config import ALGOS
    from .scenario import Scenario, ScenarioError

    unknown = [a for a in args.algos if a not in ALGOS]
    if unknown:
        print(f"error: unknown method(s) {', '.join(unknown)}; choose from {', '.join(sorted(ALGOS))}", file=sys.stderr)
        return 2
    if args.across:
        try:
            text = across_table(load_summaries(args.across))
            if args.readme:
                _replace_block(args.readme, ACROSS_BEGIN, ACROSS_END, text, "the scenarios table")
        except (OSError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(text)
        return 0
    runs = list(args.runs)
    for sc in [*filter(None, (args.train, args.tune)), *args.eval_on]:
        try:
            Scenario.load(sc)
        except ScenarioError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    if args.tune:
        rec = tune(args.tune, args.out, args.algos, args.parallel, args.episodes, args.tuning_seeds, args.train_arg)
        print("tuning chose:", json.dumps(rec["chosen"]))
    if args.train:
        try:
            runs += train_all(args.train, args.seeds, args.out, args.algos, args.parallel, args.episodes, args.skill_sets,
                              args.train_arg, args.eval_episodes, args.skills_dir, args.tuning)
        except SeriesMismatch as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    if args.tune and not args.train and not args.runs:
        return 0
    bad = [d for d in runs if not ((d / "config.json").exists() and (d / "eval.json").exists())]
    if bad or not runs:
        print(f"error: not complete run directories (config.json + eval.json): {', '.join(map(str, bad)) or 'none given'}",
              file=sys.stderr)
        return 2
    if args.eval_on:
        evaluate_elsewhere(runs, args.eval_on, args.out, args.parallel, args.eval_episodes, args.skill_sets,
                           args.skills_dir or args.out / "skills", args.train_arg)
    summary = write(runs, args.out, args.eval_on, args.tuning)
    if args.readme:
        try:
            update_readme(args.readme, summary)
        except (OSError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    print(table(summary))
    print(f"written: {args.out}/summary.json, table.md, comparison.png, profiles.png, curves.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
