"""python -m hero_sumo.compare RUN_DIR [RUN_DIR ...] [--out DIR] [--readme README.md]
python -m hero_sumo.compare --train SCENARIO --seeds 10 --out series/merge [--algos ...] [--parallel 2]
python -m hero_sumo.compare --tune SCENARIO --out series/merge [--algos ...]
python -m hero_sumo.compare --across series/merge series/merge_traffic ... [--readme README.md [--block NAME]]

The paper's comparison, with the statistics of Agarwal et al. (2021, ``rliable``): per method and
metric the interquartile mean (IQM) and the mean, each with a stratified-bootstrap 95% interval
(a rate's interval stays within [0, 1]); the fraction of runs that learn (greedy success >= 0.8);
the same for the last checkpoint; the probability that HERO improves on each other method (on
success); performance profiles. The rule policy on each set of skills is the reference row.

Writes summary.json, table.md, comparison.png (IQM with intervals, per-seed dots), profiles.png
and curves.png. ``--train`` trains the sets of skills (stage-2 seed s uses skills s mod
--skill-sets), then every (method, seed) run with the values ``--tune`` chose (tuning.json),
skipping runs already complete in --out, so it can be stopped and restarted. ``--tune`` runs the
same small grid for every method on tuning seeds that are never reported (each method's ``tuning``).
``--across`` puts the summaries of several comparisons (one per scenario) into one table; a column
``NAME=DIR,DIR...`` gathers the methods of several comparisons of one scenario (a method in more
than one is taken from the first that has it, the rule policy's row too)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hero_sumo import rundir
from hero_sumo._cli import HelpFormatter
from hero_sumo.analysis.report import across_markers, replace_block, update_readme
from hero_sumo.analysis.runs import load_summaries, methods
from hero_sumo.analysis.summary import write
from hero_sumo.analysis.tables import across_table, table
from hero_sumo.experiments.series import SeriesMismatch, evaluate_elsewhere, train_all
from hero_sumo.experiments.tuning import tune
from hero_sumo.rundir import RunDir


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hero-sumo compare", description=__doc__,
                                formatter_class=HelpFormatter)
    p.add_argument("runs", nargs="*", type=Path, help="complete run directories (config.json + eval.json) to compare")
    p.add_argument("--out", type=Path, default=Path("comparison"), help="the comparison's folder (summary.json, table.md, plots, runs of --train)")
    p.add_argument("--train", metavar="SCENARIO", help="train the whole series on SCENARIO into --out (resumable)")
    p.add_argument("--tune", metavar="SCENARIO", help="run the equal tuning grid on SCENARIO, writing --out/tuning.json")
    p.add_argument("--seeds", type=int, default=10, help="with --train: reporting seeds 0..N-1")
    p.add_argument("--tuning-seeds", type=int, default=1, help="with --tune: seeds per setting (tuning seeds, never reported)")
    p.add_argument("--skill-sets", type=int, default=3, help="independently trained sets of skills (run s uses set s mod N)")
    p.add_argument("--algos", nargs="+", default=methods(), help="the methods of --train / --tune")
    p.add_argument("--parallel", type=int, default=2, help="runs at a time (with --ray local: the local Ray's CPUs)")
    p.add_argument("--ray", metavar="ADDRESS", help="run every command of --train / --tune / --eval-on as a Ray task of one "
                                                    "CPU: a cluster address, auto, or local (needs .[ray]; the nodes must "
                                                    "see --out and this checkout at the same paths)")
    p.add_argument("--episodes", type=int, help="stage-2 episodes of every run (default: the preset's)")
    p.add_argument("--eval-episodes", type=int, default=100, help="greedy evaluation episodes of every run and of the rule policy")
    p.add_argument("--train-arg", action="append", default=[], metavar="ARG",
                   help="passed to every python -m hero_sumo.train (e.g. --train-arg=--env=shuffle_starts=true)")
    p.add_argument("--skills-dir", type=Path,
                   help="with --train: use the sets of skills of another comparison (its OUT/skills) instead of training them")
    p.add_argument("--tuning", type=Path, help="the tuning.json whose choices --train gives the runs and the summary names (default OUT/tuning.json)")
    p.add_argument("--eval-on", action="append", default=[], metavar="SCENARIO",
                   help="also evaluate every run (and the rule policy) on this scenario, e.g. a held-out road (repeatable); "
                        "with --train, each run as soon as it is trained")
    p.add_argument("--readme", type=Path, help="also write the table into this markdown file, between its results-table markers")
    p.add_argument("--across", nargs="+", metavar="DIR|NAME=DIR,DIR",
                   help="one table of several comparisons' summary.json, a column each (e.g. one per scenario), or a "
                        "column NAME of several comparisons' methods; with --readme, between the markers of --block")
    p.add_argument("--block", default="scenarios", metavar="NAME",
                   help="with --across --readme: the table between '<!-- NAME table: written by ... -->' and "
                        "'<!-- end of NAME table -->'")
    args = p.parse_args(argv)
    from hero_sumo.experiments.series import on_ray

    with on_ray(args.ray):
        return _run(args)


def _run(args) -> int:
    from hero_sumo._cli import unknown_names
    from hero_sumo.learn.registry import algos
    from hero_sumo.sim.scenario import Scenario, ScenarioError

    unknown = [a for a in args.algos if a not in algos()]
    if unknown:
        print(f"error: {unknown_names(unknown, algos(), 'method(s)')}", file=sys.stderr)
        return 2
    if args.across:
        try:
            text = across_table(load_summaries(args.across))
            if args.readme:
                replace_block(args.readme, *across_markers(args.block), text, f"the {args.block} table")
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
                              args.train_arg, args.eval_episodes, args.skills_dir, args.tuning, args.eval_on)
        except SeriesMismatch as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    if args.tune and not args.train and not args.runs:
        return 0
    bad = [d for d in runs if not RunDir(d).is_complete()]
    if bad or not runs:
        print(f"error: not complete run directories ({rundir.CONFIG} + {rundir.EVAL}): {', '.join(map(str, bad)) or 'none given'}",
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
