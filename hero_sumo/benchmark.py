"""hero-sumo benchmark FILE [--tasks T ...] [--methods M ...] [--seeds N] [--parallel N | --ray ADDRESS] [--report | --status]

The benchmark as a file (TOML): tasks x methods x seeds, each run what ``hero-sumo train TASK
--algo METHOD --seed S`` gives with no other option. With no flag, trains every missing run
(its skills and the rule policy's reference rows first), resumably: stop it at any moment and run
the same command again. ``--report`` writes each task's summary and the results page (README.md
beside the file) from the complete runs; ``--status`` says what is complete and what is missing.
The file's format: ``python -m hero_sumo.experiments.benchmark`` (its docstring), and
results/benchmark.toml."""

from __future__ import annotations

import argparse
import sys

from hero_sumo._cli import HelpFormatter


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hero-sumo benchmark", description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("file", help="the benchmark file (TOML), e.g. results/benchmark.toml")
    p.add_argument("--tasks", nargs="+", metavar="TASK", help="only these tasks of the file")
    p.add_argument("--methods", nargs="+", metavar="METHOD", help="only these methods of the file (e.g. hero maac first)")
    p.add_argument("--seeds", type=int, metavar="N", help="only each task's first N seeds (the rest later: the same command without it)")
    p.add_argument("--parallel", type=int, default=2, help="runs at a time (with --ray local: the local Ray's CPUs)")
    p.add_argument("--ray", metavar="ADDRESS", help="run every command as a Ray task of one CPU: a cluster address, auto, "
                                                    "or local (needs .[ray]; the nodes must see the benchmark's folder)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--report", action="store_true", help="write the summaries and the results page; train nothing")
    what.add_argument("--status", action="store_true", help="print the complete and the missing runs; train nothing")
    return p


def main(argv=None) -> int:
    from hero_sumo.experiments import benchmark
    from hero_sumo.experiments.series import SeriesMismatch, on_ray

    args = build_parser().parse_args(argv)
    if args.parallel < 1 or (args.seeds is not None and args.seeds < 1):
        print("error: --parallel and --seeds must be at least 1", file=sys.stderr)
        return 2
    try:
        bench = benchmark.load(args.file)
        tasks = bench.select(args.tasks, args.methods, args.seeds)
    except benchmark.BenchmarkError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.status:
        for r in benchmark.status(bench, tasks):
            missing = f"missing seeds {', '.join(map(str, r['missing']))}" if r["missing"] else "complete"
            print(f"{r['task']:<16} {r['method']:<18} {r['complete']:>3}/{r['of']:<3} {missing}")
        off = benchmark.off_protocol(bench, tasks)
        if off:
            print(f"{len(off)} complete run(s) trained under another protocol (train refuses them): {'; '.join(off)}")
        return 0
    if not args.report:
        try:
            with on_ray(args.ray):
                benchmark.train(bench, tasks, args.parallel)
        except SeriesMismatch as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    page = benchmark.report(bench, bench.select())  # the page holds every task, whatever was trained now
    print(f"written: {page}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
