"""hero-sumo COMMAND [ARGS ...]  (or python -m hero_sumo COMMAND ...): the commands under one name.

    hero-sumo train merge --preset smoke      = python -m hero_sumo.train merge --preset smoke
    hero-sumo evaluate RUN_DIR                = python -m hero_sumo.evaluate RUN_DIR
    ...                                       benchmark, compare, export, bench, render, scenario
"""

from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "train": "train a run: the skills (stage 1), then the high level (stage 2)",
    "evaluate": "greedy evaluation of a run's checkpoint, a video, the rule policy on its skills",
    "benchmark": "the benchmark file: train every missing run of its tasks x methods x seeds, write the results page",
    "compare": "the comparison of many runs (rliable statistics), and the series that train them",
    "export": "a run as ONNX models for the robot-side controller",
    "bench": "the co-simulation's and training's speed against their floors",
    "render": "a video of one episode",
    "scenario": "check a scenario: what hero_sumo reads from it, a preview",
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        width = max(map(len, COMMANDS))
        lines = [__doc__.strip(), "", "commands:"] + [f"  {c:<{width}}  {h}" for c, h in COMMANDS.items()]
        if argv and argv[0] not in ("-h", "--help"):
            print(f"error: unknown command {argv[0]!r}; choose from {', '.join(COMMANDS)}", file=sys.stderr)
            return 2
        print("\n".join(lines))
        return 0
    command = importlib.import_module(f"hero_sumo.{argv[0]}")
    sys.argv = [f"hero-sumo {argv[0]}", *argv[1:]]
    return int(getattr(command, "cli", command.main)(argv[1:]) or 0)  # a command's program form where it has one


if __name__ == "__main__":
    raise SystemExit(main())
