"""MAPPO (Yu et al., "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games", 2022)
on the option interface: an actor per robot π_i(o_i | s_i) (``share_actor=True``, "mappo-shared": one
actor for all, told apart by a one-hot id, MAPPO's default where agents are alike), a centralised
value V(s_1..s_N, id_i), PPO's clipped objective, GAE, value normalisation.

Why an actor per robot, as every other method here has: the merger and its partners want opposite
options in same-looking states, and a shared actor, told the robots apart only by an id, settles
on one state-independent distribution for all of them. It is not enough on its own: on merge the
merger's own actor still leaves the lane change for accelerate (into the blocker) within a few
hundred episodes, and greedy success stays 0 (seed 0, 600 episodes; the same with no curriculum
and with lr 3e-4). With the partners scripted for the whole run the merger's exploring success
rises from 0.28 to 0.62 by episode 600, yet the greedy policy still never changes lane (0.00): in
600 episodes its policy has not made the lane change the most probable option anywhere, where
COMA's, on the same budget, has (0.94). Learning together, the partners' learning to accelerate
undoes even that, as for COMA (see its docstring).

SMDP-aware: each agent's decisions form its own sequence of option-level transitions (its options
end on its own clock); along it, with the same discount as every learner (γ^k, k the option's
elapsed time in option durations),
  δ_t = R_t + γ^{k_t} (1 - d_t) V(s_{t+1}) - V(s_t),   A_t = δ_t + γ^{k_t} λ (1 - d_t) A_{t+1},
and the value's target is A_t + V(s_t). A time limit is not a termination (d = 0: bootstrapped).
  actor:  L = -E[min(ρ A, clip(ρ, 1 ± ε) A)] - c_H H(π),   ρ = π(o|s) / π_old(o|s)
          (π_old the policy that acted, without the run's exploration floor: ρ is 1 before the
          first step of every update, whichever option the floor drew)
  value:  Huber(V̂ - y) with the value clipped around its old prediction, on normalised targets
          (running mean and variance of the targets, as MAPPO's ValueNorm)
On-policy: ``batch_episodes`` episodes, then ``epochs`` passes in ``minibatches``; the behaviour
policy's log-probabilities are recorded when acting, so a batch stays correct even when a rollout
worker ran it with weights one update old.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from hero_sumo.learn.base import Learner
from hero_sumo.learn.heads import SoftmaxHead
from hero_sumo.learn.networks import AgentMLPs, adam, log_softmax, mlp, softmax
from hero_sumo.learn.registry import Tuning
from hero_sumo.task.options import N_OPTIONS


@dataclass
class MAPPOConfig:
    """MAPPO's published defaults (its MPE settings) where the option interface allows them."""

    lr: float = 5e-4  # MAPPO (actor and critic)
    gamma: float = 0.95  # paper (HERO's Table I), per option duration, as for every method
    gae_lambda: float = 0.95  # MAPPO
    clip: float = 0.2  # MAPPO's PPO clip
    value_clip: float = 0.2  # MAPPO clips the value around its old prediction by the same
    epochs: int = 5  # MAPPO (MPE: 10-15; fewer here, the batches are small)
    minibatches: int = 1  # MAPPO (MPE)
    batch_episodes: int = 4  # episodes per update
    entropy_coef: float = 0.01  # MAPPO
    value_coef: float = 1.0  # MAPPO
    huber_delta: float = 10.0  # MAPPO
    grad_clip: float = 10.0  # MAPPO
    hidden: int = 32  # paper (MAPPO: 64)
    share_actor: bool = False  # one actor for every robot, with its one-hot id ("mappo-shared")
    lidar_sectors: int = 36


class ValueNorm:
    """Running mean and variance of the value targets (MAPPO's ValueNorm, debiased EMA)."""

    def __init__(self, beta: float = 0.99999, eps: float = 1e-5):
        self.beta, self.eps = beta, eps
        self.mean = self.sq = self.debias = 0.0

    def update(self, x: torch.Tensor) -> None:
        self.mean = self.beta * self.mean + (1 - self.beta) * float(x.mean())
        self.sq = self.beta * self.sq + (1 - self.beta) * float((x**2).mean())
        self.debias = self.beta * self.debias + (1 - self.beta)

    def stats(self) -> tuple[float, float]:
        d = max(self.debias, self.eps)
        mean, sq = self.mean / d, self.sq / d
        return mean, max(sq - mean**2, 1e-2) ** 0.5

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.stats()
        return (x - mean) / std

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.stats()
        return x * std + mean

    def state_dict(self) -> dict:
        return {"mean": self.mean, "sq": self.sq, "debias": self.debias}

    def load_state_dict(self, s: dict) -> None:
        self.mean, self.sq, self.debias = s["mean"], s["sq"], s["debias"]


class MAPPO(Learner):
    name = "mappo"
    off_policy = False  # on-policy: trains on its own episodes
    centralised_critic = True
    tuning = Tuning(lr=("lr",), key="entropy_coef", default=0.01, alternative=0.05)
    policy_keys = ("actor",)
    config_class = MAPPOConfig

    def greedy_head(self, i: int):
        """The shared actor with robot i's one-hot id appended to its features."""
        if not self.cfg.share_actor:
            return SoftmaxHead(copy.deepcopy(self.actor.nets[i]).eval()), "probabilities"
        ids = torch.nn.functional.one_hot(torch.tensor([i]), self.n).float()
        return SoftmaxHead(copy.deepcopy(self.actor).eval(), ids), "probabilities"

    def __init__(self, agents, obs_dim, cfg: MAPPOConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        h, n = cfg.hidden, self.n
        self.actor = (mlp([obs_dim + n, h, h, N_OPTIONS]) if cfg.share_actor  # shared, with the agent's one-hot id
                      else AgentMLPs(n, [obs_dim, h, h, N_OPTIONS]))
        self.critic = mlp([n * obs_dim + n, h, h, 1])  # centralised: every agent's view, and whose value
        self.actor_opt = adam(self.actor.parameters(), lr=cfg.lr)
        self.critic_opt = adam(self.critic.parameters(), lr=cfg.lr)
        self.value_norm = ValueNorm()
        self._modules = {"actor": self.actor, "critic": self.critic, "actor_opt": self.actor_opt,
                        "critic_opt": self.critic_opt}
        self.episode: dict[str, list[dict]] = {a: [] for a in agents}
        self.batch: list[dict[str, list[dict]]] = []
        self.last_logp: dict[str, float] = {}

    def _ids(self, idx: torch.Tensor) -> torch.Tensor:
        return F.one_hot(idx, self.n).float()

    def _logits(self, obs: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        if self.cfg.share_actor:
            return self.actor(torch.cat([obs, self._ids(idx)], -1))
        return self.actor(obs, idx)

    def _value(self, all_obs: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        return self.critic(torch.cat([all_obs, self._ids(idx)], -1)).squeeze(-1)

    @torch.no_grad()
    def act(self, obs, deciding, explore: bool) -> dict[str, int]:
        if not deciding:
            return {}
        idx = torch.tensor([self.agents.index(a) for a in deciding])
        logits = self._logits(torch.as_tensor(np.stack([obs[a] for a in deciding])), idx)
        probs = softmax(logits).numpy()
        out = self.sample_options({a: probs[k] for k, a in enumerate(deciding)}, explore)
        logp = log_softmax(logits).numpy()  # the policy's own, the ratio's denominator (not the floor's mixture)
        self.last_logp = {a: float(logp[k, out[a]]) for k, a in enumerate(deciding)}
        return out

    def store(self, agent: str, tr: dict) -> None:
        self.episode[agent].append(tr)

    def end_episode(self) -> None:
        super().end_episode()
        self.batch.append(self.episode)
        self.episode = {a: [] for a in self.agents}

    def state_dict(self, with_buffers: bool = False) -> dict:
        return {**super().state_dict(False), "value_norm": self.value_norm.state_dict()}  # on-policy: no buffer

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        if "value_norm" in state:  # a policy-only checkpoint has none: acting does not need it
            self.value_norm.load_state_dict(state["value_norm"])

    def _flatten(self) -> dict[str, torch.Tensor] | None:
        """Every transition of the batch with its agent's index and where its sequence ends."""
        rows = []
        for ep in self.batch:
            for i, a in enumerate(self.agents):
                seq = ep[a]
                for t, tr in enumerate(seq):
                    rows.append({**tr, "agent": i, "last": float(t == len(seq) - 1)})
        if not rows:
            return None
        out = {k: torch.as_tensor(np.stack([r[k] for r in rows]).astype(np.float32))
               for k in ("obs", "all_obs", "logp", "ret", "all_next_obs", "k", "done", "last")}
        out.update({k: torch.as_tensor(np.array([r[k] for r in rows], np.int64)) for k in ("option", "agent")})
        return out

    def advantages(self, b: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE along each agent's option sequence; returns (advantages, value targets), denormalised."""
        c = self.cfg
        with torch.no_grad():
            v = self.value_norm.denormalize(self._value(b["all_obs"], b["agent"]))
            v_next = self.value_norm.denormalize(self._value(b["all_next_obs"], b["agent"]))
            disc = c.gamma ** b["k"] * (1 - b["done"])
            delta = b["ret"] + disc * v_next - v
            adv = torch.zeros_like(delta)
            carry = 0.0
            for t in range(len(delta) - 1, -1, -1):  # rows of one sequence are consecutive, in order
                if b["last"][t]:
                    carry = 0.0
                carry = delta[t] + disc[t] * c.gae_lambda * carry
                adv[t] = carry
        return adv, adv + v

    def update(self) -> dict[str, float]:
        self.steps += 1
        c = self.cfg
        if len(self.batch) < c.batch_episodes:
            return {}
        b = self._flatten()
        self.batch = []
        if b is None:
            return {}
        adv, target = self.advantages(b)
        self.value_norm.update(target)
        target_n = self.value_norm.normalize(target)
        with torch.no_grad():
            v_old = self._value(b["all_obs"], b["agent"])
        adv = (adv - adv.mean()) / (adv.std() + 1e-8) if len(adv) > 1 else adv
        stats: dict[str, list[float]] = {}
        n = len(adv)
        for _ in range(c.epochs):
            order = torch.from_numpy(self.rng.permutation(n))
            for mb in order.chunk(c.minibatches):
                logits = self._logits(b["obs"][mb], b["agent"][mb])
                logp_all = log_softmax(logits)
                logp = logp_all.gather(-1, b["option"][mb, None].long()).squeeze(-1)
                ratio = (logp - b["logp"][mb]).exp()
                a = adv[mb]
                actor_loss = -torch.min(ratio * a, ratio.clamp(1 - c.clip, 1 + c.clip) * a).mean()
                entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
                self.actor_opt.zero_grad(set_to_none=True)
                (actor_loss - c.entropy_coef * entropy).backward()
                torch.nn.utils.clip_grad_norm_(self.actor.parameters(), c.grad_clip)
                self.actor_opt.step()
                value = self._value(b["all_obs"][mb], b["agent"][mb])
                clipped = v_old[mb] + (value - v_old[mb]).clamp(-c.value_clip, c.value_clip)
                value_loss = torch.max(F.huber_loss(value, target_n[mb], delta=c.huber_delta, reduction="none"),
                                       F.huber_loss(clipped, target_n[mb], delta=c.huber_delta, reduction="none")).mean()
                self.critic_opt.zero_grad(set_to_none=True)
                (c.value_coef * value_loss).backward()
                torch.nn.utils.clip_grad_norm_(self.critic.parameters(), c.grad_clip)
                self.critic_opt.step()
                for k, v in (("actor_loss", actor_loss), ("value_loss", value_loss), ("policy_entropy", entropy)):
                    stats.setdefault(k, []).append(v.item())
        return {k: float(np.mean(v)) for k, v in stats.items()}

