"""The benchmark as a file: tasks x methods x seeds under the protocol ``train`` gives by default,
trained where missing (resumably) and reported as one page.

A benchmark file (TOML) names what to train; everything about how is the default protocol (the
task files' ``[train]`` tables, the trainer's defaults), so that each run of the benchmark is
``hero-sumo train TASK --algo METHOD --seed S`` with nothing else::

    [benchmark]
    methods = ["hero", "idqn", "maac"]   # every task's, unless the task names its own
    seeds = 5                            # reporting seeds 0..N-1
    eval_episodes = 100
    # preset = "smoke"                   # every run at a preset (a test's benchmark); default: none

    [tasks.merge]
    seeds = 10                           # a task may also name its methods, episodes, description

    [tasks.bend_heldout]                 # trained on merge and s_bend, reported on bend_heldout
    scenario = "merge"
    mix = ["s_bend"]
    episodes = 1500
    eval_on = ["bend_heldout"]

Run s of a task uses the skills of stage 1 with seed s (``OUT/TASK/skills/set-S``, trained once
and shared by the task's methods): stage 1 is a function of the seed alone, so a run with those
skills is the run ``train`` makes from scratch: the same episodes, rewards and losses
(``tests/commands/test_benchmark.py`` compares every row).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hero_sumo._cli import table_problem, tomllib, unknown_names
from hero_sumo.rundir import RunDir

BENCHMARK_KEYS = {"methods": list, "seeds": int, "eval_episodes": int, "preset": str}
TASK_KEYS = {"scenario": str, "mix": list, "episodes": int, "seeds": int, "methods": list, "eval_on": list,
             "description": str}
# what a complete run must have been trained with to count as this benchmark's (config.json
# against the config train makes today; older runs' missing fields read as they were trained)
PROTOCOL_FIELDS = ("episodes", "curriculum", "explore_floor", "learn_from_scripted", "warm_start_episodes", "val_every",
                   "val_episodes", "select_top", "select_episodes", "select_from", "discount_unit", "env", "learner")


class BenchmarkError(ValueError):
    """A benchmark file that cannot be read as one: the message names the file and the fix."""

    def __init__(self, path, reason: str):
        super().__init__(f"{path}: {reason}")


@dataclass
class Task:
    name: str  # its folder under the benchmark's: OUT/NAME
    scenario: str  # trained on
    seeds: int
    methods: list[str]
    mix: list[str] = field(default_factory=list)  # more scenarios trained on (train --mix)
    episodes: int | None = None  # None: the task file's budget
    eval_on: list[str] = field(default_factory=list)  # reported on these (held out), not on the scenario
    preset: str = "default"  # a smoke benchmark (the tests'): "smoke"
    description: str = ""

    def args(self) -> list[str]:
        """What the runs are given beyond task, method and seed."""
        return [*(x for m in self.mix for x in ("--mix", m)), *(["--preset", self.preset] if self.preset != "default" else [])]

    def config(self, method: str, seed: int):
        """The TrainConfig ``train`` makes for this run."""
        from hero_sumo.learn.run.config import make_config

        return make_config(self.scenario, self.preset, algo=method, seed=seed, mix=list(self.mix),
                           **({"episodes": self.episodes} if self.episodes else {}))

    def runs(self, out: Path) -> list[tuple[str, int, Path]]:
        """(method, seed, run directory) of every run, seeds first."""
        return [(m, s, out / self.name / f"{m}-s{s}") for s in range(self.seeds) for m in self.methods]


@dataclass
class Benchmark:
    path: Path
    tasks: list[Task]
    eval_episodes: int = 100

    @property
    def out(self) -> Path:
        """Where the benchmark lives: the file's folder (OUT/TASK/METHOD-sSEED, OUT/README.md)."""
        return self.path.parent

    def select(self, tasks: list[str] | None = None, methods: list[str] | None = None, seeds: int | None = None) -> list[Task]:
        """The tasks named (all by default), each with only the methods named among its own and at
        most ``seeds`` of its seeds."""
        for kind, given, valid in (("task(s)", tasks, [t.name for t in self.tasks]),
                                   ("method(s)", methods, sorted({m for t in self.tasks for m in t.methods}))):
            unknown = set(given or []) - set(valid)
            if unknown:
                raise BenchmarkError(self.path, unknown_names(unknown, valid, f"{kind} of this benchmark"))
        return [Task(**{**t.__dict__, "methods": [m for m in t.methods if not methods or m in methods],
                        "seeds": min(t.seeds, seeds or t.seeds)})
                for t in self.tasks if not tasks or t.name in tasks]


def load(path: str | Path) -> Benchmark:
    """A benchmark file, checked before anything is trained: keys (with the nearest valid one),
    types, methods in the registry, scenarios that load."""
    from hero_sumo.learn.registry import algos
    from hero_sumo.sim.scenario import Scenario, ScenarioError

    path = Path(path)
    if not path.is_file():
        raise BenchmarkError(path, "no such file (a benchmark file is TOML: a [benchmark] table and one [tasks.NAME] per task)")
    try:
        d = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise BenchmarkError(path, f"not a valid TOML file ({exc})") from None
    _keys(d, {"benchmark": dict, "tasks": dict}, path, "")
    top = d.get("benchmark", {})
    _keys(top, BENCHMARK_KEYS, path, "benchmark.")
    if not d.get("tasks"):
        raise BenchmarkError(path, "no task: add a table [tasks.NAME] (NAME a shipped scenario, or give scenario = PATH)")
    tasks = []
    for name, t in d["tasks"].items():
        if not isinstance(t, dict):
            raise BenchmarkError(path, f"tasks.{name} must be a table [tasks.{name}]")
        _keys(t, TASK_KEYS, path, f"tasks.{name}.")
        task = Task(name=name, scenario=t.get("scenario", name), seeds=t.get("seeds", top.get("seeds", 5)),
                    methods=list(t.get("methods", top.get("methods", ["hero"]))), mix=list(t.get("mix", [])),
                    episodes=t.get("episodes"), eval_on=list(t.get("eval_on", [])),
                    preset=top.get("preset", "default"), description=t.get("description", ""))
        unknown = set(task.methods) - set(algos())
        if unknown:
            raise BenchmarkError(path, f"tasks.{name}: " + unknown_names(unknown, algos(), "method(s)"))
        if task.seeds < 1 or (task.episodes is not None and task.episodes < 1) or not task.methods:
            raise BenchmarkError(path, f"tasks.{name}: seeds and episodes must be at least 1, methods not empty")
        from hero_sumo.learn.run.config import PRESETS

        if task.preset not in PRESETS:
            raise BenchmarkError(path, "benchmark." + unknown_names({task.preset}, PRESETS, "preset"))
        for sc in (task.scenario, *task.mix, *task.eval_on):
            try:
                Scenario.load(_scenario_path(sc, path))
            except ScenarioError as exc:
                raise BenchmarkError(path, f"tasks.{name}: {exc}") from None
        task.scenario = _scenario_path(task.scenario, path)
        task.mix = [_scenario_path(m, path) for m in task.mix]
        task.eval_on = [_scenario_path(m, path) for m in task.eval_on]
        tasks.append(task)
    eval_episodes = top.get("eval_episodes", 100)
    if eval_episodes < 1:
        raise BenchmarkError(path, f"benchmark.eval_episodes must be at least 1, got {eval_episodes}")
    return Benchmark(path=_relative(path), tasks=tasks, eval_episodes=eval_episodes)


def _relative(path: Path) -> Path:
    """``path`` relative to the working directory where it lies below it: what the benchmark writes
    (the rule policy's rows name their skills, the page its command) then names no machine's folders."""
    try:
        return path.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return path.resolve()


def _scenario_path(name: str, path: Path) -> str:
    """A scenario as the file names it: a shipped one by name, else a path relative to the file."""
    from hero_sumo.sim.scenario import shipped_scenarios

    if name in shipped_scenarios() or name.removesuffix(".sumocfg") in shipped_scenarios():
        return name.removesuffix(".sumocfg")
    return str((path.parent / name).resolve())


def _keys(d: dict, keys: dict, path: Path, prefix: str) -> None:
    problem = table_problem(d, keys, prefix)
    if problem:
        raise BenchmarkError(path, problem)


def status(bench: Benchmark, tasks: list[Task]) -> list[dict]:
    """Per task and method: the runs complete (an eval.json) and the seeds missing."""
    rows = []
    for t in tasks:
        missing = {m: [] for m in t.methods}
        for m, s, d in t.runs(bench.out):
            if not RunDir(d).eval.exists():
                missing[m].append(s)
        rows += [{"task": t.name, "method": m, "complete": t.seeds - len(ms), "of": t.seeds, "missing": ms}
                 for m, ms in missing.items()]
    return rows


def off_protocol(bench: Benchmark, tasks: list[Task]) -> list[str]:
    """The complete runs of ``tasks`` trained otherwise than ``train`` trains them today, each with
    the fields that differ."""
    import dataclasses

    off = []
    for t in tasks:
        for m, s, d in t.runs(bench.out):
            if not RunDir(d).eval.exists():
                continue
            want, have = dataclasses.asdict(t.config(m, s)), RunDir(d).read_config()
            fields = [f for f in PROTOCOL_FIELDS if have.get(f) != want[f]]
            if fields:
                off.append(f"{d.relative_to(bench.out)} ({', '.join(fields)})")
    return off


def train(bench: Benchmark, tasks: list[Task], parallel: int) -> list[Path]:
    """Every missing run of ``tasks``, task by task (each: its sets of skills, the rule policy's
    rows, then the runs, seeds first), resumably: a stopped benchmark continues where it stopped.
    Complete runs trained under another protocol are refused before anything is trained."""
    from hero_sumo.experiments.series import SeriesMismatch, train_all

    off = off_protocol(bench, tasks)
    if off:
        raise SeriesMismatch(f"{len(off)} complete run(s) in {bench.out} were trained otherwise than train trains them "
                             f"today: {'; '.join(off[:5])}{' ...' if len(off) > 5 else ''}. Move them out (git keeps them), "
                             "or remove them to train them again")
    done = []
    for t in tasks:
        if t.methods:
            done += train_all(t.scenario, t.seeds, bench.out / t.name, t.methods, parallel, t.episodes, skill_sets=t.seeds,
                              extra=t.args(), eval_episodes=bench.eval_episodes, eval_on=t.eval_on)
    return done


PROTOCOL = """\
Every run is `hero-sumo train TASK --algo METHOD --seed S` with no other option (held-out tasks:
`--mix` and `--episodes` as the benchmark file gives them). What that means:
- each robot keeps its role (the scenario's starts, each jittered by up to 0.15 m); the rule
  policy drives the merger's partners for the first quarter of stage 2, then every robot learns;
  an exploration floor on every learner that samples options, 0.2 falling to 0.05 over half the run;
- the task file's `[train]` table gives the stage-2 budget and the scenario the skills learn on;
  run s uses the skills of stage 1 with seed s (`TASK/skills/set-S`), shared by the methods;
- each method at its defaults; checkpoints validated greedily every 50 episodes on 20 episodes
  (seeds 50,000+), the 3 best after the handover and the last validated again on 100 (70,000+):
  the best of those is the chosen checkpoint;
- the chosen and the last checkpoint each evaluated greedily on 100 episodes (seeds 100,000+),
  never used in training or selection; the rule policy on the same skills is the reference row;
- rliable's IQM and mean over seeds with stratified-bootstrap 95% intervals; "learned": greedy
  success at least 0.8; P(HERO > method) on success, ties counted half."""


def report(bench: Benchmark, tasks: list[Task], page: Path | None = None) -> Path:
    """Each task's summary (OUT/TASK/summary.json, table.md, plots) from its complete runs, and the
    results page (OUT/README.md): the protocol, one table across tasks, each task's table with the
    chosen and the last checkpoint and P(HERO > method), and what is still missing."""
    from hero_sumo.analysis.summary import write
    from hero_sumo.analysis.tables import across_table, table, transfer_table
    from hero_sumo.experiments.series import evaluate_elsewhere
    from hero_sumo.rundir import atomic_text
    from hero_sumo.sim.scenario import Scenario

    page = page or bench.out / "README.md"
    rows = status(bench, tasks)
    total, complete = sum(r["of"] for r in rows), sum(r["complete"] for r in rows)
    headline, sections = {}, []
    for t in tasks:
        out = bench.out / t.name
        runs = [d for _, _, d in t.runs(bench.out) if RunDir(d).eval.exists()]
        shown_on = t.eval_on[0] if t.eval_on else t.scenario
        shown = Scenario.load(shown_on)
        trained_on = ", ".join(Path(s).stem for s in (t.scenario, *t.mix))
        title = f"## `{t.name}` ({shown.task_id})"
        if t.eval_on:
            title += f": trained on {trained_on}, evaluated on {Path(shown_on).stem}"
        text = [title, "", t.description or shown.task.get("description", ""), ""]
        if not runs:
            sections.append("\n".join([*text, "No run is complete yet.", ""]))
            continue
        if t.eval_on:
            evaluate_elsewhere(runs, t.eval_on, out, 1, bench.eval_episodes, t.seeds, out / "skills", t.args())
        summary = write(runs, out, t.eval_on)
        held = summary.get("transfer", {}).get(Path(shown_on).stem) if t.eval_on else None
        headline[t.name] = {"algos": held} if held is not None else summary
        text += [f"On {trained_on}, trained on:" if t.eval_on else
                 f"{len(runs)} run{'s' * (len(runs) != 1)}:", "", table(summary), ""]
        if held is not None:
            text += [transfer_table(Path(shown_on).stem, held), ""]
        text += [f"![{t.name}]({t.name}/comparison.png)", ""]
        missing = [f"{r['method']} (seeds {', '.join(map(str, r['missing']))})" for r in rows if r["task"] == t.name and r["missing"]]
        if missing:
            text += ["Not yet trained: " + "; ".join(missing) + ".", ""]
        sections.append("\n".join(text))
    head = ["# Results", "",
            f"Written by `hero-sumo benchmark {bench.path} --report` from the run directories beside it; do not edit by hand. "
            f"{complete} of {total} runs complete.", "", "## The protocol", "", PROTOCOL, "",
            *([f"These runs use the preset `{tasks[0].preset}`, whose budgets replace the ones above.", ""]
              if tasks and tasks[0].preset != "default" else []),
            "## Every task", "", "Success rate of the chosen checkpoints (IQM over seeds, 95% interval) and the runs that learned; "
            "a held-out task's column is its evaluation on the road no run trained on.", ""]
    head += [across_table(headline) if headline else "No run is complete yet.", ""]
    tail = ["## Before this benchmark", "", "The series trained under earlier protocols, what each asked and found, and the commit "
            "that holds it: [HISTORY.md](HISTORY.md).", ""] if (page.parent / "HISTORY.md").exists() else []
    atomic_text(page, "\n".join([*head, *sections, *tail]))
    return page
