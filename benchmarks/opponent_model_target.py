"""python benchmarks/opponent_model_target.py RUN_DIR [RUN_DIR ...] [--samples 20000] [--out FILE.json]

What HERO's opponent model puts into the TD target, measured on finished runs' replay buffers
(RUN/checkpoints/resume.pt, which every run keeps, uncommitted) with the run's final networks.

HERO's target takes V(s') as the expectation of Q'(s', o', o_-i) over the model's prediction
π̂(o_-i | s'); the ablation's takes the others' options as the buffer holds them at s'
(``next_others``: as last seen, an option that just ended included; in runs trained before
that fix, only the options still running at s', zeros for an agent deciding there). On the
transitions where the buffer holds every other agent's option at s', this prints per run:

- ``known``: the fraction of transitions where it does (below 1 in the older runs: there it is
  the fraction where no other agent decides at s');
- ``unchanged``: the fraction (of those) where the others' options at s' are those at s, i.e.
  what the critic's input o_-i already says (with last-seen options and partners that decide
  together with agent i, near 1 by construction: an ended option is the one that ran);
- ``p_each`` / ``p_joint``: the probability the model gives each other's option at s' / the
  joint option, and ``acc`` its argmax accuracy;
- ``v_gap``: mean |V_model(s') - V_seen(s')| with the final target critic, next to ``q_abs``, the
  mean |Q(s, o_i, o_-i)| of the same transitions (the scale of the values).

Prints a table and, last, one JSON line {"runs": {RUN: {...}}}.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(run: Path, samples: int) -> dict:
    import numpy as np
    import torch

    from hero_sumo.envs import parallel_env
    from hero_sumo.learn.algos.hero import N_OPTIONS, Hero, expected_next_value_all
    from hero_sumo.learn.checkpoints import safe_load
    from hero_sumo.learn.run.config import config_from_json
    from hero_sumo.learn.run.rollout import make_learner

    cfg = config_from_json(json.loads((run / "config.json").read_text()))
    env = parallel_env(cfg.scenario, level="option", seed=0, **cfg.env)
    try:
        learner = make_learner(cfg, env)
    finally:
        env.close()
    if not isinstance(learner, Hero) or learner.opp is None:
        raise SystemExit(f"error: {run}: a run of HERO or an ablation with an opponent model is needed, not {cfg.algo}")
    resume = run / "checkpoints" / "resume.pt"
    if not resume.exists():
        raise SystemExit(f"error: {resume} not found: the replay buffers are kept only where the run was trained")
    learner.load_state_dict(safe_load(resume)["learner"])
    n = min(int(learner.buffer.size.min()), samples)
    t = learner.buffer.sample(n, np.random.default_rng(0))
    with torch.no_grad():
        opp = learner.opp_probs(t["next_obs"])  # (N, B, M, A)
        seen = t["next_others"].reshape(*opp.shape)  # one-hots; zeros for an agent deciding at s'
        k = seen.sum(-1).min(-1).values > 0  # every other's option known at s'
        unchanged = (t["others"] == t["next_others"]).all(-1)
        p_each = (opp * seen).sum(-1)
        acc = (opp.argmax(-1) == seen.argmax(-1)).float().mean(-1)
        pi_next = learner.policy(t["next_obs"], opp)
        v_model = expected_next_value_all(learner.critic_target, pi_next, opp, t["next_obs"])
        v_seen = (pi_next * learner.critic_target(t["next_obs"], t["next_others"])).sum(-1)
        q = learner.critic(t["obs"], t["others"]).gather(-1, t["option"].long()[..., None]).squeeze(-1)
    return {"algo": cfg.algo, "seed": cfg.seed, "transitions_per_agent": n, "options": N_OPTIONS,
            "known": round(float(k.float().mean()), 3), "unchanged": round(float(unchanged[k].float().mean()), 3),
            "p_each": round(float(p_each[k].mean()), 3), "p_joint": round(float(p_each.prod(-1)[k].mean()), 3),
            "acc": round(float(acc[k].mean()), 3), "v_gap": round(float((v_model - v_seen)[k].abs().mean()), 3),
            "q_abs": round(float(q[k].abs().mean()), 3)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--samples", type=int, default=20000, help="transitions per agent drawn from each buffer")
    p.add_argument("--out", type=Path, help="also write the JSON here")
    args = p.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    res = {str(r): measure(r, args.samples) for r in args.runs}
    cols = ["algo", "seed", "known", "unchanged", "p_each", "p_joint", "acc", "v_gap", "q_abs"]
    print(" | ".join(f"{c:>10}" for c in ["run", *cols]))
    for r, m in res.items():
        print(" | ".join(f"{str(x):>10}" for x in [Path(r).name, *(m[c] for c in cols)]))
    line = json.dumps({"runs": res})
    if args.out:
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(line + "\n")
        tmp.replace(args.out)
    print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
