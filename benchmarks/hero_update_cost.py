"""python benchmarks/hero_update_cost.py [--robots 3 5] [--batch 1024] [--updates 20] [--repeats 5]

What one HERO update costs with each TD target, for 3 and 5 robots: the paper's (the opponent
model's probabilities into Q', one critic call per sample) and the exact expectation over the
others' 4^(N-1) joint options, each against a floor measured in the same run: hero-noom's update
(no model in the target: the same networks and batch, one critic call per sample). One thread,
the paper's batch of 1024 and 36 lidar sectors, best of --repeats. Prints a table and, last, one
JSON line.
"""

from __future__ import annotations

import argparse
import json
import time


def _batch(n: int, b: int, d: int, m: int, seed: int = 0):
    import numpy as np
    import torch

    rng = np.random.default_rng(seed)
    f = lambda *s: torch.as_tensor(rng.normal(size=s).astype(np.float32))  # noqa: E731
    onehots = torch.as_tensor(np.eye(4, dtype=np.float32)[rng.integers(0, 4, (n, b, m))].reshape(n, b, -1))
    t = {"obs": f(n, b, d), "next_obs": f(n, b, d), "ret": f(n, b), "k": torch.ones(n, b), "done": torch.zeros(n, b),
         "option": torch.as_tensor(rng.integers(0, 4, (n, b))), "others": onehots, "next_others": onehots.clone()}
    o = {"obs": f(n, b, d), "others_idx": torch.as_tensor(rng.integers(0, 4, (n, b, m)))}
    return t, o


def update_ms(n: int, batch: int, updates: int, repeats: int, **cfg) -> float:
    from hero_sumo.learn.algos.hero import Hero, HeroConfig

    d = 36 + 1 + 2  # s_h as the learners read it: 36 lidar sectors, speed, lane one-hot
    hero = Hero([f"r{i}" for i in range(n)], obs_dim=d, cfg=HeroConfig(**cfg), seed=0)
    t, o = _batch(n, batch, d, n - 1)
    hero.learn(t, o)  # warm up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(updates):
            hero.learn(t, o)
        best = min(best, (time.perf_counter() - t0) / updates)
    return best * 1e3


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, nargs="+", default=[3, 5])
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--updates", type=int, default=20)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    from hero_sumo.learn.run.threads import one_thread

    one_thread()
    rows = {}
    for n in args.robots:
        kw = dict(batch=args.batch, updates=args.updates, repeats=args.repeats)
        floor = update_ms(n, opponent_model=True, model_in_target=False, **kw)
        paper = update_ms(n, target="probabilities", **kw)
        exact = update_ms(n, target="expectation", **kw)
        rows[n] = {"floor_ms": round(floor, 3), "probabilities_ms": round(paper, 3), "expectation_ms": round(exact, 3),
                   "probabilities_ratio": round(paper / floor, 3), "expectation_ratio": round(exact / floor, 3),
                   "joint_options": 4 ** (n - 1)}
    print("| robots | joint options of the others | floor (no model in the target) | paper: probabilities into Q' | exact expectation |")
    print("|---|---|---|---|---|")
    for n, r in rows.items():
        print(f"| {n} | {r['joint_options']} | {r['floor_ms']:.2f} ms | {r['probabilities_ms']:.2f} ms "
              f"({r['probabilities_ratio']:.2f}x) | {r['expectation_ms']:.2f} ms ({r['expectation_ratio']:.2f}x) |")
    print(json.dumps({"batch": args.batch, "threads": 1, "robots": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
