"""python -m hero_sumo.scenario check SCENARIO [--preview out.png]

For scenario authors: validates a .sumocfg the way training does, prints what hero_sumo reads from
it (the learners and their roles, lanes and routes, SUMO's own vehicles and flows, the SUMO
settings forced on the command line), warns about the likely mistakes at robot scale
(``hero_sumo.task.lint``: car-scale lanes or vehicles, starts too close, traffic faster than the
robots entering behind them, curves too tight) and, with --preview, writes a bird's-eye picture of the
initial state. Bad input: one line on stderr and exit status 2, as the train CLI.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from hero_sumo._cli import HelpFormatter
from hero_sumo.sim.scenario import Scenario, ScenarioError, ScenarioWarning
from hero_sumo.task.lint import lint
from hero_sumo.task.roles import report


def preview(sc: Scenario, out: Path) -> Path:
    """A bird's-eye picture of the whole network at the initial state (reset with seed 0): the robots
    coloured and labelled, the blocker labelled, SUMO's cars apart from the option colours."""
    import cv2

    from hero_sumo.envs import parallel_env
    from hero_sumo.envs.render import BirdsEye

    env = parallel_env(sc, level="option", seed=0, render_mode="rgb_array", render_cameras=True, render_lidar=False)
    try:
        env.reset(seed=0)
        frame = BirdsEye(env, whole=True).frame()  # the whole network, not the window around the robots
    finally:
        env.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hero-sumo scenario", description=__doc__,
                                formatter_class=HelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    check = sub.add_parser("check", help="validate a scenario and show what hero_sumo reads from it")
    check.add_argument("scenario", help="a .sumocfg, or a shipped scenario's name (e.g. merge)")
    check.add_argument("--preview", help="also write a bird's-eye picture of the initial state (.png; default: none)")
    args = p.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ScenarioWarning)
            sc = Scenario.load(args.scenario)
        print(report(sc))
        for w in [*(str(c.message) for c in caught), *lint(sc)]:
            print(f"warning: {w}")
        if args.preview:
            print(f"preview: {preview(sc, Path(args.preview))}")
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
