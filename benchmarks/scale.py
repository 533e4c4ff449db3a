"""How the step's cost grows with robots and SUMO vehicles: ``bench --robots N --vehicles M`` on
generated straight 4-lane roads (hero_sumo.sim.generate), every robot reading a 64x64 camera and a
360-ray lidar each step.

    python benchmarks/scale.py [--robots 3 5 10 20] [--vehicles 0 50 200] [--steps 100] [--out benchmarks/results]
                               [--name scale] [--bench-arg=--lidar-cast=boxes ...]

Each (N, M) runs in a fresh process, one after the other. Prints a markdown table (ms per step,
ms per robot, steps/s and the components per robot), writes OUT/NAME.json and OUT/NAME.png
(ms per robot against N, one line per M), then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(robots: int, vehicles: int, steps: int, extra: list[str] = ()) -> dict:
    res = subprocess.run([sys.executable, "-m", "hero_sumo.bench", "--robots", str(robots), "--vehicles", str(vehicles),
                          "--steps", str(steps), "--json", *extra], cwd=ROOT, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"bench --robots {robots} --vehicles {vehicles} failed: {res.stderr.strip()[-1000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", type=int, nargs="+", default=[3, 5, 10, 20])
    p.add_argument("--vehicles", type=int, nargs="+", default=[0, 50, 200])
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    p.add_argument("--name", default="scale", help="the outputs' name: OUT/NAME.json, OUT/NAME.png")
    p.add_argument("--bench-arg", action="append", default=[], metavar="ARG", help="passed to every bench run")
    a = p.parse_args(argv)
    rows = []
    for m in a.vehicles:
        for n in a.robots:
            r = measure(n, m, a.steps, a.bench_arg)
            ms = 1e3 / r["steps_per_s"]
            rows.append({"robots": n, "vehicles": m, "ms_per_step": ms, "ms_per_robot": ms / n,
                         "steps_per_s": r["steps_per_s"],
                         "components_per_robot": {k: v / n for k, v in r["components"].items()}})
            print(f"robots {n:3d} vehicles {m:4d}: {ms:7.1f} ms/step, {ms / n:5.2f} ms per robot", file=sys.stderr, flush=True)
    names = list(rows[0]["components_per_robot"])
    print("| robots | SUMO vehicles | ms per step | ms per robot | steps/s | " + " | ".join(f"{k} / robot" for k in names) + " |")
    print("|---|---|---|---|---|" + "---|" * len(names))
    for r in rows:
        comp = " | ".join(f"{r['components_per_robot'][k]:.2f}" for k in names)
        print(f"| {r['robots']} | {r['vehicles']} | {r['ms_per_step']:.1f} | {r['ms_per_robot']:.2f} | {r['steps_per_s']:.1f} | {comp} |")
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / f"{a.name}.json").write_text(json.dumps(rows, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    for m in a.vehicles:
        sel = [r for r in rows if r["vehicles"] == m]
        ax.plot([r["robots"] for r in sel], [r["ms_per_robot"] for r in sel], "o-", label=f"{m} SUMO vehicles")
    ax.set_xlabel("robots")
    ax.set_ylabel("ms per step per robot")
    ax.set_title("step cost per robot (camera + lidar each)" + (f" {' '.join(a.bench_arg)}" if a.bench_arg else ""))
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out / f"{a.name}.png", dpi=100)
    print(json.dumps({"rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
