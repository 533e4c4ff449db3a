"""Reading run directories and comparisons (read-only): configs, evaluations, the rule policy's rows,
summaries, and the naming conventions of a series."""

from __future__ import annotations

import json
import math
from pathlib import Path

from hero_sumo.learn.registry import algos, series_methods
from hero_sumo.rundir import LEGACY_DEFAULTS, RunDir


def methods() -> list[str]:
    """The methods a series trains unless told otherwise (the registry's, variants left out)."""
    return series_methods()


def algo_order() -> list[str]:
    """The report's order: the registry's (HERO and its ablations, the baselines, the variants),
    then the rule policy."""
    return [*algos(), "rule"]


def tuning_family(algo: str) -> str:
    """The method whose tuned values ``algo`` takes (HERO's ablations and variants take HERO's)."""
    found = algos().get(algo)
    return found.tuning_family if found is not None else algo


def tuning_name(fam: str, values: dict) -> str:
    """A tuning run's name without its seed (its directory is OUT/tuning/NAME-sSEED)."""
    return "-".join([fam, *(f"{k}{v:g}" for k, v in sorted(values.items()))])


def run_config(run_dir: Path) -> dict:
    """A run's config.json ({} where it is missing or unreadable), old runs' fields as they trained."""
    return RunDir(run_dir).read_config()


def skills_set(run_dir: Path) -> str | None:
    """The name of the set of skills (``set-K``) a run's config.json says it was trained on."""
    used = run_config(run_dir).get("skills_file")
    return Path(used).parent.name if used else None


def _differs(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return not math.isclose(a, b, rel_tol=1e-9)
    return a != b


def values_off(run_dir: Path, values: dict) -> list[str]:
    """``key=had not wanted`` for each of ``values`` the run was trained with otherwise."""
    had = run_config(run_dir).get("learner_resolved", {})
    return [f"{k}={had.get(k)} not {v}" for k, v in values.items() if _differs(had.get(k), v)]


def protocol(cfg: dict) -> str:
    """How a run's stage 2 was trained, from its config.json: the curriculum and the exploration
    floor (older runs have neither: "none", no floor)."""
    floor = cfg.get("explore_floor") or LEGACY_DEFAULTS["explore_floor"]
    floor_text = "no floor" if not any(floor[:2]) else f"floor {floor[0]:g}->{floor[1]:g} over {floor[2]:g}"
    return (f"curriculum {cfg.get('curriculum', LEGACY_DEFAULTS['curriculum'])}, {floor_text}, "
            f"warm start {cfg.get('warm_start_episodes', 0)}")


def load_runs(run_dirs: list[Path]) -> dict[str, list[dict]]:
    """Complete, evaluated runs grouped by method: seed, eval (best.pt), eval_last, dir."""
    groups: dict[str, list[dict]] = {}
    for d in run_dirs:
        run = RunDir(d)
        cfg = json.loads(run.config.read_text())
        ev = json.loads(run.eval.read_text())
        if not ev.get("episodes"):
            continue  # trained, not evaluated (a tuning run)
        last = json.loads(run.eval_last.read_text()) if run.eval_last.exists() else None
        groups.setdefault(cfg["algo"], []).append({"seed": cfg["seed"], "eval": ev, "last": last, "dir": d,
                                                   "skills": cfg.get("skills_file"), "protocol": protocol(cfg),
                                                   "stage2_s": ev.get("timings", {}).get("stage2_s")})
    for runs in groups.values():
        runs.sort(key=lambda r: r["seed"])
    return groups


def _load_summary(d: Path) -> dict:
    f = d / "summary.json"
    if not f.is_file():
        raise FileNotFoundError(f"{f}: no summary; run python -m hero_sumo.compare {d}/*-s[0-9] --out {d} first")
    try:
        summary = json.loads(f.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{f}: not a summary.json ({exc}); write it again with python -m hero_sumo.compare") from exc
    if "algos" not in summary:
        raise ValueError(f"{f}: not a summary.json (no 'algos'); write it again with python -m hero_sumo.compare")
    return summary


def parse_column(spec: str) -> tuple[str, list[Path]]:
    """``DIR`` (a column named after the folder) or ``NAME=DIR[,DIR...]`` (one column from several
    comparisons of one scenario)."""
    name, eq, dirs = spec.partition("=")
    if not eq or Path(spec).is_dir():
        return Path(spec).name, [Path(spec)]
    paths = [Path(d) for d in dirs.split(",") if d]
    if not name or not paths:
        raise ValueError(f"--across {spec!r}: write DIR or NAME=DIR[,DIR...]")
    return name, paths


def load_summaries(columns: list[str | Path]) -> dict[str, dict]:
    """One summary per column of ``compare --across``: each column's DIR/summary.json, or, for
    ``NAME=DIR,DIR...``, the methods of several comparisons together, a method found in more than
    one taken from the first that has it (the rule policy's row too)."""
    out: dict[str, dict] = {}
    for spec in columns:
        name, dirs = parse_column(str(spec))
        if name in out:
            raise ValueError(f"--across: two columns named {name!r}; name them with NAME=DIR")
        algos: dict[str, dict] = {}
        for d in dirs:
            for algo, s in _load_summary(d)["algos"].items():
                algos.setdefault(algo, s)
        out[name] = {"algos": algos}
    return out


def rule_rows(out: Path, stem: str | None = None, run_dirs: list[Path] | None = None) -> list[dict]:
    """The rule policy's evaluations, one per set of skills (OUT/skills/rule-K.json, or
    rule-K_<stem>.json on another scenario); with ``run_dirs``, only the sets those runs were
    trained on (all, where a run's config.json names no set-K)."""
    used = {skills_set(d) for d in run_dirs or []}
    keep = used if used and all(u and u.startswith("set-") for u in used) else None
    rows = []
    for f in sorted((out / "skills").glob("rule-*.json")):
        k, _, where = f.stem[len("rule-"):].partition("_")
        if (where or None) == stem and (keep is None or f"set-{k}" in keep):
            rows.append({**json.loads(f.read_text()), "skill_set": int(k)})
    return rows


def ordered(algos) -> list[str]:
    """Methods in the report's order (HERO and its ablations, the baselines, the rule policy)."""
    order = algo_order()
    return sorted(algos, key=lambda a: order.index(a) if a in order else 99)
