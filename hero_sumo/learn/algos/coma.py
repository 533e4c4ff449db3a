"""COMA (Foerster et al. 2018): a centralised critic Q(s, u_i, u_-i) giving one value per own
option, the counterfactual baseline b(s, u_-i) = Σ_a π_i(a|s_i) Q(s, (a, u_-i)) (detached), the
advantage A_i = Q(s, u) - b, actors trained by -log π_i(u_i|s_i) A_i, and the critic trained on
TD(λ) targets from a target critic, over on-policy batches of whole episodes (as pymarl does).
The critic is shared by the agents, with the agent's one-hot id as input (pymarl); each robot
has its own actor (``share_actor=True``, "coma-shared": pymarl's one actor with the id, which on
merge settles on one state-independent distribution for every robot). pymarl's exploration: while
training the policy is mixed with uniform, (1 - ε) π + ε/|A|, ε annealed from 0.5 to 0.01 over half
the run (the mixed policy is also the one in the gradient).

With asynchronous options each agent's decisions form its own SMDP sequence; TD(λ) runs along it:
  G_t = R_t + γ^{k_t} [(1 - λ) Q'(s_{t+1}, u_{t+1}) + λ G_{t+1}],  the last G_T = R_T + γ^{k_T} (1 - d) V'(s')

What it does on merge (seed 0, 600 episodes, greedy success over 100 evaluation episodes): 0.00,
every robot learning. Its exploring success is 0.30 while the rule policy drives the partners (the
curriculum's first quarter), then falls to 0.01: the partners learn to accelerate (their own
progress; 1.5 accelerations an episode at the start, 11 at the end), the merger's lane changes then
fail, and at its decisions the critic ranks lane change lowest (Q -6.8 against -5.2 for
accelerate); the merger stops changing lane (1.5 lane changes an episode, then 0.1). Exploring
longer (ε to 0.1 over the whole run) or a critic four times as wide (128 units) ends the same way.
With the partners scripted for the whole run, the same learner teaches the merger the lane change:
0.94 (0.90 at the last checkpoint). What fails is learning together on-policy: each update sees
only the current policies' episodes, in which the partners no longer make room, where the
off-policy methods' replay still holds episodes in which they did (likely the difference; not
isolated here). MAPPO, also on-policy, fails the same way.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from hero_sumo.learn.base import Learner
from hero_sumo.learn.features import choose_option
from hero_sumo.learn.heads import SoftmaxHead
from hero_sumo.learn.networks import AgentMLPs, mlp, softmax
from hero_sumo.learn.registry import Tuning
from hero_sumo.task.options import N_OPTIONS


@dataclass
class COMAConfig:
    lr: float = 5e-4  # pymarl's actor and critic lr (paper: 0.01 for all methods; far too high on-policy)
    gamma: float = 0.95  # paper
    td_lambda: float = 0.8  # pymarl
    hidden: int = 32  # paper (pymarl: 64 / 128)
    batch_episodes: int = 2  # episodes per on-policy update (pymarl: 8 parallel ones); 300 updates in 600 episodes
    critic_updates: int = 4  # critic passes over each batch before the actor's step (pymarl: 1)
    epsilon_start: float = 0.5  # pymarl's ε floor: the policy mixed with uniform, (1-ε) π + ε/|A| ...
    epsilon_finish: float = 0.01  # ... annealed to this ...
    epsilon_fraction: float = 0.5  # ... over this fraction of the run's episodes (pymarl: 100k of 2M steps)
    target_update_interval: int = 20  # batches between hard target-critic updates (pymarl: 200 episodes)
    grad_clip: float = 10.0  # pymarl
    entropy_coef: float = 0.01
    lidar_sectors: int = 36
    share_actor: bool = False  # one actor for every robot, with its one-hot id (pymarl's; "coma-shared")


def counterfactual_baseline(q_all: torch.Tensor, pi: torch.Tensor) -> torch.Tensor:
    """b = Σ_a π(a) Q(s, (a, u_-i)): q_all (B, A) holds Q for every own option, others fixed."""
    return (pi * q_all).sum(-1)


class COMA(Learner):
    name = "coma"
    off_policy = False  # on-policy: trains on its own episodes
    centralised_critic = True
    tuning = Tuning(lr=("lr",), key="td_lambda", default=0.8, alternative=0.95)
    policy_keys = ("actor",)
    config_class = COMAConfig

    def greedy_head(self, i: int):
        """Robot i's actor (the shared one with its one-hot id appended to its features)."""
        if not self.cfg.share_actor:
            return SoftmaxHead(copy.deepcopy(self.actor.nets[i]).eval()), "probabilities"
        ids = torch.nn.functional.one_hot(torch.tensor([i]), self.n).float()
        return SoftmaxHead(copy.deepcopy(self.actor).eval(), ids), "probabilities"

    def __init__(self, agents, obs_dim, cfg: COMAConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        h, n = cfg.hidden, self.n
        self.actor = (mlp([obs_dim + n, h, h, N_OPTIONS]) if cfg.share_actor
                      else AgentMLPs(n, [obs_dim, h, h, N_OPTIONS]))  # an actor per robot (see MAPPO's why)
        self.critic = mlp([n * obs_dim + n + (n - 1) * N_OPTIONS, h, h, N_OPTIONS])
        self.critic_t = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr)
        self._modules = {"actor": self.actor, "critic": self.critic, "critic_t": self.critic_t,
                        "actor_opt": self.actor_opt, "critic_opt": self.critic_opt}
        self.episode: dict[str, list[dict]] = {a: [] for a in agents}
        self.batch: list[dict[str, list[dict]]] = []
        self.batches = 0

    @property
    def epsilon(self) -> float:
        c = self.cfg
        own = self.decayed(c.epsilon_start, c.epsilon_finish, c.epsilon_fraction)
        return max(own, self.option_floor)  # the run's exploration floor, where it is higher, is COMA's ε

    def _pi(self, obs: torch.Tensor, idx: int, floor: bool = True) -> torch.Tensor:
        """Agent ``idx``'s policy, with pymarl's ε floor while training."""
        if self.cfg.share_actor:
            ids = F.one_hot(torch.full((len(obs),), idx), self.n).float()
            pi = softmax(self.actor(torch.cat([obs, ids], -1)))
        else:
            pi = softmax(self.actor.nets[idx](obs))
        return (1 - self.epsilon) * pi + self.epsilon / N_OPTIONS if floor else pi

    def _critic_in(self, all_obs: torch.Tensor, idx: int, joint: torch.Tensor) -> torch.Tensor:
        ids = F.one_hot(torch.full((len(all_obs),), idx), self.n).float()
        others = torch.cat([self.onehot(joint[:, j]) for j in range(self.n) if j != idx], -1)
        return torch.cat([all_obs, ids, others], -1)

    @torch.no_grad()
    def act(self, obs, deciding, explore: bool) -> dict[str, int]:
        out = {}
        for a in deciding:
            p = self._pi(torch.as_tensor(obs[a])[None], self.agents.index(a), floor=explore)[0].numpy()
            out[a] = choose_option(self.rng, p, explore)
        return out

    def store(self, agent: str, tr: dict) -> None:
        self.episode[agent].append({**tr, "joint": np.where(tr["joint"] < 0, 0, tr["joint"])})

    def end_episode(self) -> None:
        super().end_episode()
        self.batch.append(self.episode)
        self.episode = {a: [] for a in self.agents}

    def state_dict(self, with_buffers: bool = False) -> dict:
        return {**super().state_dict(False), "batches": self.batches}  # on-policy: nothing to keep

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.batches = state.get("batches", 0)

    def _sequences(self):
        """Per (episode, agent): tensors of its SMDP sequence."""
        for ep in self.batch:
            for i, a in enumerate(self.agents):
                seq = ep[a]
                if seq:
                    yield i, {k: torch.as_tensor(np.stack([t[k] for t in seq])) for k in
                              ("obs", "all_obs", "joint", "option", "ret", "all_next_obs", "k", "done")}

    def _lambda_returns(self, i: int, s: dict) -> torch.Tensor:
        c = self.cfg
        with torch.no_grad():
            q_t = self.critic_t(self._critic_in(s["all_obs"], i, s["joint"]))  # (T, A)
            q_taken = q_t.gather(-1, s["option"].long()[:, None]).squeeze(-1)
            nxt = s["all_next_obs"][-1:]
            pi_last = self._pi(nxt.reshape(1, self.n, -1)[:, i], i)
            v_last = (pi_last * self.critic_t(self._critic_in(nxt, i, s["joint"][-1:]))).sum(-1)[0]
            T = len(q_taken)
            g = torch.zeros(T)
            nxt_g = s["ret"][-1] + c.gamma ** s["k"][-1] * (1 - s["done"][-1]) * v_last
            g[-1] = nxt_g
            for t in range(T - 2, -1, -1):
                g[t] = s["ret"][t] + c.gamma ** s["k"][t] * ((1 - c.td_lambda) * q_taken[t + 1] + c.td_lambda * g[t + 1])
        return g

    def update(self) -> dict[str, float]:
        self.steps += 1
        c = self.cfg
        if len(self.batch) < c.batch_episodes:
            return {}
        seqs = list(self._sequences())
        if not seqs:
            self.batch = []
            return {}
        targets = [self._lambda_returns(i, s) for i, s in seqs]
        for _ in range(c.critic_updates):
            loss = 0.0
            for (i, s), g in zip(seqs, targets, strict=True):
                q = self.critic(self._critic_in(s["all_obs"], i, s["joint"])).gather(-1, s["option"].long()[:, None]).squeeze(-1)
                loss = loss + ((q - g) ** 2).sum()
            loss = loss / sum(len(g) for g in targets)
            self.critic_opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.critic.parameters(), c.grad_clip)
            self.critic_opt.step()
        actor_loss, n_items, ent = 0.0, 0, 0.0
        for i, s in seqs:
            pi = self._pi(s["obs"], i)
            with torch.no_grad():
                q_all = self.critic(self._critic_in(s["all_obs"], i, s["joint"]))
                adv = q_all.gather(-1, s["option"].long()[:, None]).squeeze(-1) - counterfactual_baseline(q_all, pi)
            logp = torch.log(pi.gather(-1, s["option"].long()[:, None]).squeeze(-1) + 1e-8)
            entropy = -(pi * torch.log(pi + 1e-8)).sum(-1)
            actor_loss = actor_loss - (logp * adv).sum() - c.entropy_coef * entropy.sum()
            n_items += len(logp)
            ent += entropy.sum().item()
        actor_loss = actor_loss / n_items
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        torch.nn.utils.clip_grad_norm_(self.actor.parameters(), c.grad_clip)
        self.actor_opt.step()
        self.batch = []
        self.batches += 1
        if self.batches % c.target_update_interval == 0:
            self.critic_t.load_state_dict(self.critic.state_dict())
        return {"critic_loss": loss.item(), "actor_loss": actor_loss.item(), "policy_entropy": ent / n_items,
                "epsilon": self.epsilon}
