"""Did the second look choose well? For each run directory with a selection.json: the checkpoint
the periodic validation alone would have chosen (the first candidate), the one the second look
chose (best.pt) and the last one, each with its success on the 100 evaluation episodes. The first
candidate is evaluated here where it is neither of the other two (eval_ep-NNNNNN.json in the run,
``python -m hero_sumo.evaluate RUN --checkpoint checkpoints/candidates/ep-NNNNNN.pt``); the
evaluation seeds only report, they choose nothing.

    python results/selection_check.py RUN_DIR [RUN_DIR ...]      (from the repository root)
"""

import json
import sys
from pathlib import Path

from hero_sumo.learn.run.evaluation import evaluate_run
from hero_sumo.learn.run.threads import one_thread


def _success(run: Path, name: str) -> float:
    return json.loads((run / name).read_text())["success_rate"]


def check(run: Path) -> dict:
    sel = json.loads((run / "selection.json").read_text())
    first = sel["candidates"][0]
    best, last = (json.loads((run / n).read_text()) for n in ("eval.json", "eval_last.json"))
    if first["episode"] == best["checkpoint_episode"]:
        first_success = best["success_rate"]
    elif first["episode"] == last["checkpoint_episode"]:
        first_success = last["success_rate"]
    else:
        out = run / f"eval_ep-{first['episode']:06d}.json"
        if not out.exists():
            result = evaluate_run(run, episodes=best["episodes"], checkpoint=f"checkpoints/candidates/ep-{first['episode']:06d}.pt")
            out.write_text(json.dumps(result, indent=2))
        first_success = _success(run, out.name)
    return {"run": run.name, "first_round": (first["episode"], first_success),
            "second_look": (best["checkpoint_episode"], best["success_rate"]), "last": (last["checkpoint_episode"], last["success_rate"])}


def main(runs: list[str]) -> None:
    one_thread()
    print("| run | first round alone: episode, success | second look (best.pt) | last |")
    print("|---|---|---|---|")
    for r in runs:
        c = check(Path(r))
        print(f"| {c['run']} | " + " | ".join(f"{e}, {s:.2f}" for e, s in (c["first_round"], c["second_look"], c["last"])) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
