"""python benchmarks/blas_threads.py [--skills SKILLS.pt] [--calls 300] [--busy 1] [--json]

The frozen skills' numpy forward pass (``GreedySkillsNumpy``: what every rollout worker, the
validation process and the evaluation call for every robot at every control step) with numpy's
BLAS at its default thread count (one per core) and limited to one thread
(``hero_sumo.learn.run.threads.one_thread``), for 1, 3 and 5 robots' images at once. ``--busy N``
runs N processes that spin beside it, as a training run's other processes do (the learner and
the validation process beside a rollout worker on 2 cores).

Prints a table, then one JSON line: {"rows": [{"robots", "default_ms", "one_thread_ms",
"ratio"}], "busy", "blas": [threadpoolctl's pools], "identical": bool}; ``ratio`` is the default's
time over one thread's (above 1: the default is slower), ``identical`` whether both gave the same
actions bit for bit.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _spin(stop) -> None:
    x = 0
    while not stop.is_set():
        x += 1


def _time(f, calls: int) -> float:
    f()
    t = time.perf_counter()
    for _ in range(calls):
        f()
    return (time.perf_counter() - t) / calls * 1e3


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--skills", default=str(ROOT / "results/merge/skills/set-0/skills.pt"))
    p.add_argument("--calls", type=int, default=300)
    p.add_argument("--busy", type=int, default=1, help="spinning processes beside the measurement")
    p.add_argument("--json", action="store_true", help="print only the JSON line")
    args = p.parse_args(argv)
    if not Path(args.skills).is_file():
        print(f"error: {args.skills}: skills file not found; pass --skills RUN_DIR/skills.pt", file=sys.stderr)
        return 2

    import numpy as np
    from threadpoolctl import threadpool_info, threadpool_limits

    from hero_sumo.learn.skills import GreedySkillsNumpy, load_skills

    agent = load_skills(args.skills)
    g = GreedySkillsNumpy(agent)
    size = agent.cfg.image_size
    n_extras = g.mlp[0][0].shape[0] - g.head[0].shape[1]
    rng = np.random.default_rng(0)
    stop = mp.get_context("spawn").Event()
    procs = [mp.get_context("spawn").Process(target=_spin, args=(stop,), daemon=True) for _ in range(args.busy)]
    for pr in procs:
        pr.start()
    rows, identical = [], True
    try:
        for n in (1, 3, 5):
            imgs = rng.integers(0, 256, (n, 1, size, size), dtype=np.uint8)
            extras = rng.random((n, n_extras), dtype=np.float32)
            default_ms = _time(lambda: g(imgs, extras), args.calls)  # noqa: B023
            a = g(imgs, extras)
            with threadpool_limits(limits=1):
                one_ms = _time(lambda: g(imgs, extras), args.calls)  # noqa: B023
                b = g(imgs, extras)
            identical &= bool(np.array_equal(a, b))
            rows.append({"robots": n, "default_ms": round(default_ms, 3), "one_thread_ms": round(one_ms, 3),
                         "ratio": round(default_ms / one_ms, 2)})
    finally:
        stop.set()
        for pr in procs:
            pr.join(timeout=5)
    blas = [{k: i[k] for k in ("internal_api", "num_threads", "version")} for i in threadpool_info()]
    if not args.json:
        print(f"GreedySkillsNumpy, {args.calls} calls each, {args.busy} busy process(es) beside it")
        print("| robots | default BLAS threads (ms) | one thread (ms) | ratio |")
        print("|---|---|---|---|")
        for r in rows:
            print(f"| {r['robots']} | {r['default_ms']} | {r['one_thread_ms']} | {r['ratio']} |")
        print(f"same actions bit for bit: {identical}; pools: {blas}")
    print(json.dumps({"rows": rows, "busy": args.busy, "blas": blas, "identical": identical}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
