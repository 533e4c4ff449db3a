"""A series: the sets of skills, then every (method, seed) run as ``python -m hero_sumo.train``
subprocesses, ``parallel`` at a time, skipping what is complete (stop and restart at will); the
rule policy's reference rows; evaluations on scenarios the runs were not trained on."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from hero_sumo.analysis.runs import skills_set, tuning_family, values_off
from hero_sumo.rundir import RunDir, atomic_json

REPORT_SEED0 = 0  # reporting seeds: 0, 1, ...; tuning seeds start far away and are never reported


def skills_file(root: Path, k: int) -> Path:
    """Set k of the skills under ``root`` (a comparison's OUT/skills, or another's with --skills-dir)."""
    return RunDir(root / f"set-{k}").skills


def ensure_skills(scenario: str, out: Path, skill_sets: int, parallel: int = 2, eval_episodes: int = 100,
                  extra: list[str] | None = None, root: Path | None = None, train_arg_env: list[str] | None = None) -> Path:
    """The sets of skills under ``root`` (default OUT/skills): the missing ones are trained (set k:
    ``train --skills-only --seed k``, stage 1 exactly as a full run does it) unless ``root`` is
    another comparison's; then the rule policy is evaluated with each on ``scenario``
    (OUT/skills/rule-K.json)."""
    from hero_sumo.learn.run.config import make_config

    own = root is None
    root = out / "skills" if own else root
    if own:
        jobs = [([scenario, "--seed", str(k), "--skills-only", *(extra or [])], skills_file(root, k).parent) for k in range(skill_sets)]
        _run_jobs(jobs, parallel, done=lambda d: RunDir(d).skills_done())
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
    from hero_sumo.learn.run.evaluation import rule_row
    from hero_sumo.learn.skills import load_skills

    row = rule_row(scenario, load_skills(skills_path), cfg, episodes)
    row.pop("eval_seeds")  # the series' rows as they were: the evaluation seeds are the runs'
    atomic_json({"algo": "rule", **fields, **row}, path)


def _env_options(extra: list[str] | None) -> dict:
    from hero_sumo.envs.config import parse_assignments

    return parse_assignments([a.split("=", 1)[1] for a in (extra or []) if a.startswith("--env=")], "env")


def _complete(run_dir: Path) -> bool:
    return RunDir(run_dir).eval.exists()


class SeriesMismatch(ValueError):
    """A complete run in --out that the series would skip although it was trained otherwise."""


def _run_jobs(jobs: list[tuple[list[str], Path]], parallel: int, done=_complete, then=None) -> None:
    """Run ``python -m hero_sumo.train ARGS --run-dir DIR`` for every job not yet ``done``,
    ``parallel`` at a time; an interrupted run resumes from its checkpoint. Whether a job is done,
    and whether it resumes, is decided when its turn comes, not when the list is made: a run that
    another series completed meanwhile is skipped, and a run directory removed meanwhile starts
    afresh rather than failing with nothing to resume. ``then(DIR)``: the commands (ARGS, LOG) that
    follow a run that trained successfully, run before the next job (see :func:`_run_commands`)."""

    def commands():
        for args, run_dir in jobs:
            if done(run_dir):
                continue
            resume = ["--resume"] if RunDir(run_dir).has_config() else []
            yield ["hero_sumo.train", *args, "--run-dir", str(run_dir), "--no-progress", *resume], run_dir.parent / f".{run_dir.name}.log"

    def after(args: list[str]) -> list:  # a training run's follow-ups; theirs (they name no --run-dir): none
        return list(then(Path(args[args.index("--run-dir") + 1]))) if "--run-dir" in args else []

    _run_commands(commands(), parallel, after if then else None)


_ON_RAY: dict = {"address": None}  # set by ``on_ray``: where _run_commands sends its commands


@contextlib.contextmanager
def on_ray(address: str | None):
    """Within the block, every command of a series (skills, runs, tuning, evaluations) runs as a
    Ray task of one CPU on the cluster at ``address`` ("local": a Ray started here on this
    machine's cores; "auto": the cluster this machine belongs to) instead of ``parallel`` local
    processes. The tasks write into the series directory exactly what local processes would: the
    cluster's nodes must see it (a shared filesystem) and this checkout, at the same paths."""
    before = _ON_RAY["address"]
    _ON_RAY["address"] = address
    try:
        yield
    finally:
        _ON_RAY["address"] = before


def _run_commands(cmds, parallel: int, after=None) -> None:
    """``python -m ARGS`` for each (ARGS, LOG) of the iterable, ``parallel`` at a time, the output
    to LOG; the next item is drawn only when a slot is free, and a failure is reported when it
    happens. ``after(ARGS)``: the commands that follow one that exited 0 (a run's evaluations on
    other scenarios), run before the iterable's next item, so a series stopped midway holds its
    finished runs whole. Inside ``on_ray``, on the Ray cluster instead (:func:`_run_commands_ray`)."""
    if _ON_RAY["address"] is not None:
        _run_commands_ray(cmds, _ON_RAY["address"], parallel, after)
        return
    running: list[tuple[subprocess.Popen, list[str], Path]] = []
    follow: list[tuple[list[str], Path]] = []

    def reap() -> int:
        for p, args, log_path in list(running):
            if p.poll() is not None:
                running.remove((p, args, log_path))
                if p.returncode != 0:
                    print(f"failed (exit {p.returncode}): see {log_path}", flush=True)
                elif after is not None:
                    follow.extend(after(args))
        return len(running)

    items = iter(cmds)
    while True:
        while reap() >= parallel:
            time.sleep(2.0)
        item = follow.pop(0) if follow else next(items, None)
        if item is None:
            if not running:
                break
            time.sleep(2.0)  # a running command may still bring follow-ups
            continue
        args, log_path = item
        print("start:", " ".join(args), flush=True)
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, "a") as log:
            running.append((subprocess.Popen([sys.executable, "-m", *args], stdout=log, stderr=subprocess.STDOUT), args, log_path))


def _command_task(args: list[str], log_path: str, cwd: str) -> int:
    """One series command in a Ray worker: ``python -m ARGS`` in ``cwd``, its output appended to
    LOG; the exit status."""
    with open(log_path, "a") as log:
        return subprocess.run([sys.executable, "-m", *args], cwd=cwd, stdout=log, stderr=subprocess.STDOUT).returncode


def _run_commands_ray(cmds, address: str, parallel: int, after=None) -> None:
    """Each (ARGS, LOG) as a Ray task of one CPU; a task that fails (a non-zero exit, or its worker
    or node lost) is run once more, resuming where it stopped, and a second failure is reported
    by name: none is dropped silently; ``after(ARGS)``'s commands are submitted when one succeeds.
    With ``local``, a Ray of ``parallel`` CPUs on this machine."""
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RuntimeError("Ray is not installed: pip install 'hero_sumo[ray]'") from exc
    owns = not ray.is_initialized()
    if owns:
        # a local Ray's workers at the priority of the rest (Ray nices its workers to 15: beside any
        # other busy process a run then took 15 times as long)
        kw = {"num_cpus": parallel, "_system_config": {"worker_niceness": 0}} if address == "local" else {"address": address}
        ray.init(include_dashboard=False, log_to_driver=False, **kw)
    task = ray.remote(num_cpus=1, max_retries=0)(_command_task)
    cwd = os.getcwd()
    pending: dict = {}
    failed: list[str] = []

    def submit(args, log_path, attempt):
        if attempt and "--run-dir" in args and "--resume" not in args:
            run_dir = Path(args[args.index("--run-dir") + 1])
            args = [*args, "--resume"] if RunDir(run_dir).has_config() else args
        log_path.parent.mkdir(parents=True, exist_ok=True)
        print(("retry: " if attempt else "start (ray): ") + " ".join(args), flush=True)
        pending[task.remote(args, str(log_path), cwd)] = (args, log_path, attempt)

    try:
        for args, log_path in cmds:
            submit(args, log_path, 0)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            args, log_path, attempt = pending.pop(ready[0])
            try:
                rc = ray.get(ready[0])
            except ray.exceptions.RayError as exc:
                rc, why = -1, type(exc).__name__
            else:
                why = f"exit {rc}"
            if rc == 0:
                for follow in after(args) if after is not None else ():
                    submit(*follow, 0)
                continue
            if attempt == 0:
                submit(args, log_path, 1)
            else:
                failed.append(f"{' '.join(args)} ({why} twice; see {log_path})")
                print(f"failed ({why}, after a retry): see {log_path}", flush=True)
    finally:
        if owns:
            ray.shutdown()
    if failed:
        print(f"{len(failed)} command(s) failed on Ray: " + "; ".join(failed), flush=True)


def evaluate_elsewhere(run_dirs: list[Path], scenarios: list[str], out: Path, parallel: int, episodes: int,
                       skill_sets: int, skills_root: Path, extra: list[str] | None = None) -> None:
    """Every run's best checkpoint on each of ``scenarios`` (RUN/eval_<stem>.json, learners matched
    by role), and the rule policy there with each set of skills (OUT/skills/rule-K_<stem>.json)."""
    from hero_sumo.learn.run.config import make_config

    _run_commands([cmd for d in run_dirs for cmd in _eval_commands(d, scenarios, episodes)], parallel)
    for sc in scenarios:
        cfg = make_config(sc)
        cfg.env = {**cfg.env, **_env_options(extra)}
        for k in range(skill_sets):
            rule = out / "skills" / f"rule-{k}_{Path(sc).stem}.json"
            if not rule.exists() and (skills := skills_file(skills_root, k)).exists():
                _rule_row(rule, sc, skills, cfg, episodes, skills=str(skills), skill_set=k, evaluated_on=Path(sc).stem,
                          shuffle_starts=bool(cfg.env.get("shuffle_starts", False)))


def _eval_commands(run_dir: Path, scenarios: list[str], episodes: int) -> list[tuple[list[str], Path]]:
    """The evaluations of ``run_dir``'s best checkpoint on ``scenarios`` that it does not hold yet."""
    return [(["hero_sumo.evaluate", str(run_dir), "--scenario", sc, "--episodes", str(episodes)], run_dir.parent / f".{run_dir.name}.eval.log")
            for sc in scenarios if not (run_dir / f"eval_{Path(sc).stem}.json").exists()]


def chosen_values(path: Path, algo: str) -> dict:
    """The learner values ``--tune`` chose (``path``: a tuning.json) for the method's family, else {}."""
    if not path.exists():
        return {}
    return json.loads(path.read_text())["chosen"].get(tuning_family(algo), {})


def _assign(values: dict) -> list[str]:
    return [x for k, v in values.items() for x in ("--learner", f"{k}={json.dumps(v)}")]


def train_all(scenario: str, seeds: int, out: Path, algos: list[str], parallel: int, episodes: int | None,
              skill_sets: int = 3, extra: list[str] | None = None, eval_episodes: int = 100, skills_dir: Path | None = None,
              tuning: Path | None = None, eval_on: list[str] | None = None) -> list[Path]:
    """The sets of skills, then every (method, seed) run, seeds first so a stopped series is balanced;
    each run, once trained, is evaluated on the scenarios of ``eval_on`` before the next run starts."""
    tuning = tuning or out / "tuning.json"
    chosen = {algo: chosen_values(tuning, algo) for algo in algos}
    stale = []  # checked before anything is trained: skipping these would mix skills or learner values silently
    for seed in range(REPORT_SEED0, REPORT_SEED0 + seeds):
        for algo in algos:
            if not _complete(d := out / f"{algo}-s{seed}"):
                continue
            if (used := skills_set(d)) != (want := skills_file(Path(), seed % skill_sets).parent.name):
                stale.append(f"{d} (trained on {used or 'skills of its own stage 1'}, the series gives seed {seed} {want})")
            if off := values_off(d, chosen[algo]):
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
    _run_jobs(jobs, parallel, then=lambda d: _eval_commands(d, eval_on or [], eval_episodes))
    return [d for _, d in jobs if _complete(d)]
