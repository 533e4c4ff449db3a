"""python -m hero_sumo.export RUN_DIR --out DIR [--checkpoint best|last]

A trained run as ONNX models and controller.json for the robot-side controller (numpy and
onnxruntime only, ``hero_sumo.deploy``); what each file holds: ``hero_sumo.deploy.export``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from hero_sumo._cli import HelpFormatter


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hero-sumo export", description=__doc__,
                                formatter_class=HelpFormatter)
    p.add_argument("run_dir", help="a run directory (config.json, checkpoints/)")
    p.add_argument("--out", required=True, help="the folder to write the ONNX models and controller.json into")
    p.add_argument("--checkpoint", default="best", choices=["best", "last"], help="which checkpoint (default: %(default)s)")
    args = p.parse_args(argv)
    from hero_sumo.deploy.export import export_run

    t0 = time.perf_counter()
    try:
        spec = export_run(args.run_dir, args.out, args.checkpoint)
    except (FileNotFoundError, ValueError, TypeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    for name in [*spec["high_level"].values(), spec["skills"], "controller.json"]:
        print(f"{out / name}: {(out / name).stat().st_size / 1024:.1f} KB")
    print(f"exported {spec['algo']} ({spec['checkpoint']}) for {', '.join(spec['learners'])} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
