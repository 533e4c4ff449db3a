"""hero-sumo scenario check SCENARIO [--preview out.png] | hero-sumo scenario new FOLDER [choices]

For scenario authors: validates a .sumocfg the way training does, prints what hero_sumo reads from
it (the learners and their roles, lanes and routes, SUMO's own vehicles and flows, the SUMO
settings forced on the command line), warns about the likely mistakes at robot scale
(``hero_sumo.task.lint``: car-scale lanes or vehicles, starts too close, traffic faster than the
robots entering behind them, curves too tight) and, with --preview, writes a bird's-eye picture of the
initial state. ``new`` writes a robot-scale task from a few choices (lanes, length, a curve,
learners, the blocker, traffic) as plain SUMO files: nodes and edges built by netconvert, routes, a
.sumocfg, stage 1's road beside it and a task file. Bad input: one line on stderr and exit status
2, as the train CLI.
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
    new = sub.add_parser("new", help="write a robot-scale task as plain SUMO files, ready to check and train",
                         formatter_class=HelpFormatter)
    new.add_argument("folder", help="where to write it (made if missing)")
    new.add_argument("--name", help="the files' stem (default: the folder's name)")
    new.add_argument("--lanes", type=int, default=2, help="lanes, 0.3 m wide")
    new.add_argument("--length", type=float, default=8.0, help="the road's length along its centre line, m")
    new.add_argument("--curve", type=float, metavar="RADIUS", help="a curve of this radius (m) after 1.5 m of straight road")
    new.add_argument("--angle", type=float, default=60.0, help="the curve's angle, degrees (negative: to the right)")
    new.add_argument("--learners", type=int, default=3, help="robots that learn: the merger behind the blocker, the partners beside")
    new.add_argument("--no-blocker", action="store_true", help="no slow blocker (and so no merger)")
    new.add_argument("--traffic", type=float, metavar="PERIOD", help="SUMO cars entering the partners' lane behind the robots every PERIOD s")
    new.add_argument("--traffic-speed", type=float, default=0.05, help="their speed, m/s")
    args = p.parse_args(argv)
    if args.command == "new":
        return _new(args)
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


def _new(args) -> int:
    from hero_sumo.sim.generate import task_road
    from hero_sumo.task.lint import DRIVE_V_MAX, MIN_RADIUS

    folder = Path(args.folder)
    name = args.name or folder.resolve().name
    problem = None
    if args.curve is not None and args.curve < MIN_RADIUS:
        problem = f"--curve {args.curve:g}: a robot keeping its lane follows a radius of {MIN_RADIUS:.1f} m or more at its speeds"
    elif args.traffic is not None and (args.traffic <= 0 or not 0 < args.traffic_speed <= DRIVE_V_MAX):
        problem = (f"--traffic needs a positive period and --traffic-speed in (0, {DRIVE_V_MAX:g}] m/s: faster cars entering "
                   "behind the robots close in on them whatever they do")
    elif not name.isidentifier():
        problem = f"{name!r} is not a name for a task's files; give --name with letters, digits and _"
    elif (folder / f"{name}.sumocfg").exists():
        problem = f"{folder / (name + '.sumocfg')} exists; choose another --name or folder"
    if problem is None:
        try:
            cfg = task_road(folder, name, args.lanes, args.length, args.curve, args.angle, args.learners, not args.no_blocker,
                            args.traffic, args.traffic_speed)
        except ValueError as exc:
            problem = str(exc)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    sc = Scenario.load(cfg)
    print(report(sc))
    for w in lint(sc):
        print(f"warning: {w}")
    print(f"written: {', '.join(sorted(p.name for p in folder.iterdir() if p.name.startswith((name, 'skills_' + name))))}")
    print(f"next: hero-sumo scenario check {cfg} --preview {folder / (name + '.png')}; hero-sumo train {cfg}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
