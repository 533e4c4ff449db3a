"""The bench of an older commit and of the working tree, alternately in one run, and their ratio.

    python benchmarks/compare_commits.py REV [--rounds 3] [--new-arg ARG ...] [-- BENCH ARGS...]   (from the repository root)

REV is checked out as a git worktree (a temporary folder, removed at the end) and run on this
virtual environment; each round runs ``python -m hero_sumo.bench --json BENCH ARGS`` once in the
old tree and once in the working tree (the order alternating between rounds, so a machine that
slows down or speeds up during the run weighs on both alike); ``--new-arg`` adds an argument to the
working tree's runs only (an option the old commit lacks, e.g. ``--new-arg=--lidar-cast=boxes``).
Prints one row per run, the medians
and their ratio, then one JSON line:
{"rev", "rounds", "bench_args", "new_args", "old": [steps/s...], "new": [...], "old_median", "new_median", "ratio",
 "components_old", "components_new"} (components: the median ms per step of each part).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _bench(tree: Path, args: list[str]) -> dict:
    res = subprocess.run([sys.executable, "-m", "hero_sumo.bench", "--json", *args], cwd=tree, capture_output=True,
                         text=True, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())})
    if res.returncode != 0:
        raise RuntimeError(f"bench in {tree} failed ({res.returncode}): {res.stderr.strip()[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _components(runs: list[dict]) -> dict:
    names = sorted({k for r in runs for k in r.get("components", {})})
    return {k: statistics.median(r["components"][k] for r in runs if k in r.get("components", {})) for k in names}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("rev", help="the older commit (any git revision: a hash, a tag, HEAD~3)")
    p.add_argument("--rounds", type=int, default=3, help="runs of each tree, alternating")
    p.add_argument("--new-arg", action="append", default=[], metavar="ARG", help="a bench argument for the working tree only")
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--") if "--" in argv else len(argv)  # after --: the arguments of python -m hero_sumo.bench
    a = p.parse_args(argv[:cut])
    bench_args = argv[cut + 1:]
    sha = subprocess.run(["git", "rev-parse", "--verify", f"{a.rev}^{{commit}}"], cwd=ROOT, capture_output=True, text=True)
    if sha.returncode != 0:
        print(f"error: {a.rev}: not a commit of {ROOT}", file=sys.stderr)
        return 2
    sha = sha.stdout.strip()
    with tempfile.TemporaryDirectory(prefix="hero_sumo_old_") as tmp:
        old_tree = Path(tmp) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(old_tree), sha], cwd=ROOT, check=True, capture_output=True)
        try:
            runs: dict[str, list[dict]] = {"old": [], "new": []}
            print(f"{'round':>5}  {'tree':<6} {'steps/s':>9} {'floor':>9} {'ratio':>6}")
            for k in range(a.rounds):
                for which in (("old", "new") if k % 2 == 0 else ("new", "old")):
                    r = _bench(old_tree, bench_args) if which == "old" else _bench(ROOT, [*bench_args, *a.new_arg])
                    runs[which].append(r)
                    print(f"{k + 1:>5}  {which:<6} {r['steps_per_s']:>9.1f} {r.get('floor_steps_per_s', float('nan')):>9.1f} "
                          f"{r.get('ratio', float('nan')):>6.2f}", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old_tree)], cwd=ROOT, capture_output=True)
    old = [r["steps_per_s"] for r in runs["old"]]
    new = [r["steps_per_s"] for r in runs["new"]]
    out = {"rev": sha, "rounds": a.rounds, "bench_args": bench_args, "new_args": a.new_arg, "old": old, "new": new,
           "old_median": statistics.median(old), "new_median": statistics.median(new),
           "ratio": statistics.median(new) / statistics.median(old),
           "components_old": _components(runs["old"]), "components_new": _components(runs["new"])}
    print(f"median steps/s: {sha[:10]} {out['old_median']:.1f}, working tree {out['new_median']:.1f}: "
          f"{out['ratio']:.2f}x")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
