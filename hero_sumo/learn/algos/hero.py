"""Stage 2: HERO's high level — option selection with opponent models (paper §III-C, Algorithm 1).

Each agent i keeps, on its own observation s = s_h^i (lidar, speed, lane, the others' last options):
  opponent model  π̂_i(o_-i | s): one categorical per other agent, trained by
                  L = -E[log π̂(o_-i | s) + λ H(π̂)]          on the options the others were seen to run;
  critic          Q_i(s, o_i, o_-i): one head per own option, the others' options as one-hots;
  actor           π_i(o_i | s, ô_-i): sees the opponent model's probabilities, never the true options.

Transitions are option-level (SMDP), written when agent i's own option ends:
  (s, o_i, o_-i, R = Σ_{j<k} γ^j r_j, s', k, d),  target  y = R + γ^k (1 - d) V(s'),
  V(s') = Σ_{o'_i} π_i(o'_i | s', π̂(s')) Q'_i(s', o'_i, π̂(o_-i | s'))
— the opponent model's probabilities for the others go into Q' as its input for o_-i, "rather than
sampling" (paper §IV-B): one critic call per sample, whatever the number of robots. The variant
``target="expectation"`` takes instead the exact expectation over the others' joint options,
Σ_{o'_-i} Π_j π̂_j(o'_j | s') Q'_i(s', o'_i, o'_-i) (4^(N-1) critic rows per sample; beyond
``exact_max`` the probabilities again). d is 1 only for a termination (collision, off road, task
done), never a time limit.
The actor follows the policy gradient with the critic (paper eq. for ∇J), in its all-option form
Σ_o π(o|s) Q(s, o, o_-i) (the same expectation with lower variance), plus an entropy bonus.

``opponent_model=False`` is the ablation "hero-noom": the actor sees no predictions and the
target uses the others' options as last observed (``others_at_next="last_seen"``: for an agent
deciding at s', the option that just ended; ``"running"``, a variant: only the options still
running at s', no option, i.e. zeros, for an agent deciding there). The two uses the paper claims are ablated on
their own too: ``model_in_actor=False`` ("hero-noom-actor": the model trains and shapes only the
target) and ``model_in_target=False`` ("hero-noom-target": the actor sees the predictions, the
target takes the others' options as last observed). ``critic_obs="all"`` ("hero-central", a variant
that is not the paper's) gives the critic every robot's s_h, as MADDPG's and MAAC's critics have it,
while the actor and the opponent model stay on s_h^i: it asks whether the decentralised critic is
what keeps HERO behind the centralised baselines. Two variants share the networks, because with
shuffled starts a robot is the merger in only a fraction of its episodes: ``share="robots"``
("hero-shared") gives every robot the same three networks (``networks.SharedMLP``, the robot's
one-hot id in their input), trained on every robot's transitions; ``share="roles"`` ("hero-roles",
with the env's ``observe_role``) one set for the merger and one for the partners
(``networks.RoleMLP``), each trained on every robot's transitions in that role — what the paper's
per-vehicle networks are when each vehicle keeps its role.

All agents' networks are evaluated as one (``networks.batched_mlp``: stacked weights, one batched
matmul per layer), so an update is one forward and one backward pass for every agent; each
agent's parameters, gradients (clipped per agent) and Adam moments stay its own, so the
mathematics is that of N separate learners (tests/learn/test_learners.py checks it against them).
Updates start once every agent holds ``learning_starts`` transitions.
"""

from __future__ import annotations

import copy
import functools
import itertools
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from hero_sumo.learn.base import Learner
from hero_sumo.learn.buffers import AgentReplay
from hero_sumo.learn.features import onehots
from hero_sumo.learn.heads import OpponentModelHead, RowsOf, plain_member
from hero_sumo.learn.networks import (
    BatchedLinear,
    MemberAdam,
    RoleMLP,
    SharedMLP,
    batched_mlp,
    clip_grad_norm_per_member_,
    log_softmax,
    polyak_update,
    softmax,
)
from hero_sumo.learn.registry import Tuning
from hero_sumo.task.options import N_OPTIONS


@dataclass
class HeroConfig:
    """Defaults are the paper's Table I where it has the value."""

    buffer_size: int = 100_000  # paper
    batch_size: int = 1024  # paper
    lr: float = 0.01  # paper (opponent model)
    critic_lr: float = 1e-3  # paper: 0.01; at 0.01 the critic diverged in 2 of 3 seeds (TD loss 1e2 -> 2e5, Q ~ 350 for returns < 20)
    actor_lr: float = 1e-3  # paper: 0.01 for all; at 0.01 the actor collapsed to one option within ~100 updates
    gamma: float = 0.95  # paper, per option-level step
    hidden: int = 32  # paper
    tau: float = 0.01  # paper (target network update rate, every update)
    entropy_coef: float = 0.3  # actor entropy bonus (the actor tends to softmax(Q / coef)); not in the paper
    opp_entropy: float = 0.01  # λ of the opponent model's loss; the paper does not give it
    learning_starts: int = 256  # transitions per agent before updates begin
    update_every: int = 1  # option-level steps between updates
    grad_clip: float = 1.0
    opponent_model: bool = True  # False: no opponent model at all ("hero-noom")
    model_in_actor: bool = True  # the actor sees the model's predictions (False: "hero-noom-actor")
    model_in_target: bool = True  # the TD target's expectation is over the model (False: "hero-noom-target")
    # where the target does not use the model: the others' options at s' as "last_seen" (a running
    # option, or for an agent deciding at s' the one that just ended) or "running" (only the options
    # still running at s'; zeros for an agent deciding there: the hero-noom runs of before that fix)
    others_at_next: str = "last_seen"
    # the TD target's use of the model: "probabilities", the paper's: π̂(o_-i | s') goes into Q' as its
    # input for o_-i ("rather than sampling", §IV-B), one critic call per sample whatever the number of
    # robots; "expectation", a variant: the exact expectation over every joint option of the others,
    # Σ_{o_-i} Π_j π̂_j(o_j | s') Q'(s', o', o_-i), 4^(N-1) critic rows per sample (the committed series
    # before this default were trained with it)
    target: str = "probabilities"
    exact_max: int = 256  # "expectation": enumerate joint options up to this many, beyond it the probabilities
    # what the critic Q_i sees of the state: "own", the paper's, s_h^i alone; "all", a variant
    # ("hero-central"): every robot's s_h (in agent order), as MADDPG's and MAAC's critics do, while the
    # actor and the opponent model stay on s_h^i (decentralised execution)
    critic_obs: str = "own"
    # who shares the networks: "none", the paper's, one actor, critic and opponent model per robot;
    # "robots" ("hero-shared", a variant): one set for every robot (networks.SharedMLP), with the
    # robot's one-hot id in their input when ``agent_id``; "roles" ("hero-roles", a variant; needs
    # the env's observe_role): one set for the merger and one for the partners (networks.RoleMLP).
    # Shared, the loss is the mean over the robots that learn
    share: str = "none"
    agent_id: bool = True
    lidar_sectors: int = 36  # the 360 lidar rays min-pooled into this many sectors (0: all rays)
    imitation_lr: float = 3e-3  # warm start: cross-entropy fit of the actor to a teacher's options
    # warm start: the actor loss keeps a cross-entropy term to the teacher's options, its weight
    # falling linearly from bc_weight to 0 over bc_fade of the run (no effect without demonstrations)
    bc_weight: float = 1.0
    bc_fade: float = 0.5
    # warm start: α of a conservative term in the critic loss (CQL(H), Kumar et al. 2020),
    # α (logsumexp_o Q(s, o, o_-i) - Q(s, o_data, o_-i)) over the replay's rows, so that the critic
    # fitted to the teacher's transitions does not overrate the options the teacher did not take; α
    # falls with the teacher term (bc_fade); 0: none, the default (no effect without demonstrations)
    conservative: float = 0.0

    def __post_init__(self):
        if self.others_at_next not in ("last_seen", "running"):
            raise ValueError(f"others_at_next must be 'last_seen' or 'running', got {self.others_at_next!r}")
        if self.target not in ("probabilities", "expectation"):
            raise ValueError(f"target must be 'probabilities' (the paper's) or 'expectation', got {self.target!r}")
        if self.critic_obs not in ("own", "all"):
            raise ValueError(f"critic_obs must be 'own' (the paper's) or 'all' (every robot's s_h), got {self.critic_obs!r}")
        if self.share not in ("none", "robots", "roles"):
            raise ValueError(f"share must be 'none' (the paper's), 'robots' or 'roles', got {self.share!r}")
        if self.share != "none" and self.target == "expectation":
            raise ValueError("target='expectation' needs per-robot critics; use share='none' or the paper's target='probabilities'")
        if self.conservative < 0:
            raise ValueError(f"conservative must be >= 0 (0: no conservative term), got {self.conservative!r}")
        if self.share == "roles" and self.critic_obs != "own":
            raise ValueError("share='roles' reads the role from the robot's own s_h: it needs critic_obs='own'")


class HeroCritic(torch.nn.Module):
    """Q_i(s, o_i, o_-i) for all agents i at once: (n, B, obs), (n, B, others) -> (n, B, options)."""

    def __init__(self, n: int, obs_dim: int, others_dim: int, hidden: int, make=batched_mlp):
        super().__init__()
        self.obs_dim = obs_dim
        self.net = make(n, [obs_dim + others_dim, hidden, hidden, N_OPTIONS])  # expected/_hidden: batched_mlp only

    def forward(self, obs: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, others], -1))

    def forward_combos(self, obs: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
        """Q for every (sample, joint option) pair, (n, B, C, A) for obs (n, B, d) and the C joint
        options' one-hots (C, od)."""
        n, b = obs.shape[:2]
        x = self._hidden(obs, others)
        return self.net[-1](x.reshape(n, -1, x.shape[-1])).reshape(n, b, len(others), -1)

    def expected(self, obs: torch.Tensor, others: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """Σ_c w_c Q(s, ·, o_c), (n, B, A), for joint options o_c (C, od) with weights (n, B, C).

        The first layer is linear, so W [s, o] = W_s s + W_o o is formed once per sample and once
        per joint option; the last is affine, so it is applied once to Σ_c w_c h_c. The joint
        options go one at a time: (n, B, H) tensors stay in cache, where (n, B, C, H) ones did not."""
        first, d = self.net[0], self.obs_dim
        h = torch.baddbmm(first.bias, obs, first.weight[:, :d])  # (n, B, H)
        ho = others @ first.weight[:, d:]  # (n, C, H)
        middle = [m for m in self.net[2:-1] if isinstance(m, BatchedLinear)]
        mixed = torch.zeros_like(h)
        for c in range(len(others)):
            x = torch.relu_(h + ho[:, None, c, :])
            for layer in middle:
                x = torch.relu_(layer(x))
            mixed.addcmul_(weights[:, :, c : c + 1], x)
        last = self.net[-1]
        return torch.baddbmm(last.bias * weights.sum(-1, keepdim=True), mixed, last.weight)

    def _hidden(self, obs: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
        """The last hidden layer for every (sample, joint option): (n, B, C, H). The first layer is
        linear, so W [s, o] = W_s s + W_o o is formed once per sample and once per joint option."""
        first, d = self.net[0], self.obs_dim
        n, b = obs.shape[:2]
        h = torch.baddbmm(first.bias, obs, first.weight[:, :d])  # (n, B, H)
        ho = others @ first.weight[:, d:]  # (n, C, H)
        x = torch.relu_(h[:, :, None, :] + ho[:, None, :, :]).reshape(n, -1, h.shape[-1])
        for layer in self.net[2:-1]:
            x = torch.relu_(layer(x)) if isinstance(layer, BatchedLinear) else x
        return x.reshape(n, b, len(others), -1)


@functools.lru_cache(maxsize=8)
def _joint_options(m: int, a: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Every joint option of m others, as indices (C, M) and one-hots (C, M*A)."""
    combos = torch.tensor(list(itertools.product(range(a), repeat=m)))
    return combos, F.one_hot(combos, a).float().reshape(len(combos), m * a)


def expected_next_value_all(critic_t: HeroCritic, pi_next: torch.Tensor, opp_probs: torch.Tensor,
                            obs_next: torch.Tensor) -> torch.Tensor:
    """V(s') = Σ_a π(a|s') Σ_{o_-i} Π_j p_j(o_j) Q'(s', a, o_-i), exact over the joint options, for all
    agents at once: pi_next (n, B, A), opp_probs (n, B, M, A)."""
    n, b, m, a = opp_probs.shape
    _, others = _joint_options(m, a)
    return (pi_next * critic_t.expected(obs_next, others, joint_weights(opp_probs))).sum(-1)


def joint_weights(opp_probs: torch.Tensor) -> torch.Tensor:
    """Π_j p_j(o_j) for every joint option, (..., M, A) -> (..., A^M), in the order of
    ``itertools.product`` (the last agent's option varies fastest): M - 1 outer products."""
    w = opp_probs[..., 0, :]
    for j in range(1, opp_probs.shape[-2]):
        w = (w[..., :, None] * opp_probs[..., j, None, :]).flatten(-2)
    return w


class Hero(Learner):
    """All agents' HERO learners behind the interface the trainer drives (shared by the baselines):
    ``act``, ``store``, ``store_opponents``, ``update``, ``state_dict``/``load_state_dict``."""

    name = "hero"
    policy_keys = ("actor", "opp")
    config_class = HeroConfig
    warm_start = True
    tuning = Tuning(lr=("actor_lr", "critic_lr"), key="entropy_coef", default=0.3, alternative=0.1)

    def __init__(self, agents: list[str], obs_dim: int, cfg: HeroConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        n, m, h = len(agents), len(agents) - 1, cfg.hidden
        self.n, self.m = n, m
        od = m * N_OPTIONS
        make = {"none": batched_mlp, "robots": functools.partial(SharedMLP, agent_id=cfg.agent_id),
                "roles": functools.partial(RoleMLP, role_at=obs_dim - 2)}[cfg.share]  # the role: s_h's last two
        self.opp = make(n, [obs_dim, h, h, od]) if m else None
        self.actor = make(n, [obs_dim + od, h, h, N_OPTIONS])
        self.central = cfg.critic_obs == "all"
        self.critic = HeroCritic(n, obs_dim * n if self.central else obs_dim, od, h, make)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = MemberAdam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = MemberAdam(self.critic.parameters(), lr=cfg.critic_lr)
        self.opp_opt = MemberAdam(self.opp.parameters(), lr=cfg.lr) if self.opp is not None else None
        self.imitation_opt = MemberAdam(self.actor.parameters(), lr=cfg.imitation_lr)
        spec = {"obs": ((obs_dim,), np.float32), "option": ((), np.int64), "others": ((od,), np.float32),
                "ret": ((), np.float32), "next_obs": ((obs_dim,), np.float32), "next_others": ((od,), np.float32),
                "k": ((), np.float32), "done": ((), np.float32)}
        if self.central:  # every robot's view at s and s' (the rollout records them for the centralised learners)
            spec.update(all_obs=((n * obs_dim,), np.float32), all_next_obs=((n * obs_dim,), np.float32))
        self.buffer = AgentReplay(agents, cfg.buffer_size, spec)
        self.opp_buffer = AgentReplay(agents, cfg.buffer_size, {"obs": ((obs_dim,), np.float32), "others_idx": ((m,), np.int64)})
        self.demos = AgentReplay(agents, 20_000, {"obs": ((obs_dim,), np.float32), "option": ((), np.int64)})

    # -- the three networks of every agent -----------------------------------------------------------
    def opp_probs(self, obs: torch.Tensor) -> torch.Tensor:
        """π̂(o_-i | s) as (n, B, M, A) for obs (n, B, d)."""
        if self.opp is None:
            return obs.new_zeros(*obs.shape[:2], 0, N_OPTIONS)
        return softmax(self.opp(obs).reshape(*obs.shape[:2], self.m, N_OPTIONS))

    @property
    def uses_model(self) -> tuple[bool, bool]:
        """(in the actor, in the target): where the opponent model's predictions are used."""
        c = self.cfg
        on = bool(c.opponent_model and self.m)
        return on and c.model_in_actor, on and c.model_in_target

    def policy(self, obs: torch.Tensor, opp: torch.Tensor | None = None) -> torch.Tensor:
        """π(o_i | s, ô_-i) probabilities (n, B, A), given the model's predictions ``opp`` for obs
        (computed when not given); without the model in the actor, zeros stand for them."""
        if self.uses_model[0]:
            pred = (self.opp_probs(obs) if opp is None else opp).detach().flatten(2)
        else:
            pred = obs.new_zeros(*obs.shape[:2], self.m * N_OPTIONS)
        return softmax(self.actor(torch.cat([obs, pred], -1)))

    def greedy_head(self, i: int):
        """The actor with the opponent model's predictions from the robot's own s, as in acting."""
        od, h, d = self.m * N_OPTIONS, self.cfg.hidden, self.obs_dim
        if self.cfg.share == "roles":  # the networks of both roles: the role one-hot in s picks one, as in acting
            opp = RowsOf(copy.deepcopy(self.opp)) if self.opp is not None else None
            return OpponentModelHead(opp, RowsOf(copy.deepcopy(self.actor)), self.m, self.uses_model[0]), "probabilities"
        opp = plain_member(self.opp, i, [d, h, h, od]) if self.opp is not None else None
        actor = plain_member(self.actor, i, [d + od, h, h, N_OPTIONS])
        return OpponentModelHead(opp, actor, self.m, self.uses_model[0]), "probabilities"

    # -- acting and storing -----------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: dict[str, np.ndarray], deciding: list[str], explore: bool) -> dict[str, int]:
        if not deciding:
            return {}
        x = np.zeros((self.n, 1, len(obs[deciding[0]])), np.float32)  # every agent's network runs; rows of the others unused
        for a in deciding:
            x[self.agents.index(a), 0] = obs[a]
        probs = self.policy(torch.from_numpy(x))[:, 0].numpy()
        return self.sample_options({a: probs[self.agents.index(a)] for a in deciding}, explore)

    def store(self, agent: str, tr: dict) -> None:
        """An SMDP transition; ``next_others``: the others' options at s' as ``others_at_next`` says
        (``last_joint``: as last seen; ``next_joint``: only those still running; -1: none)."""
        at_next = tr["last_joint"] if self.cfg.others_at_next == "last_seen" else tr["next_joint"]
        self.buffer.add(agent, **{k: tr[k] for k in self.buffer.data if k != "next_others"},
                        next_others=onehots([o for j, o in enumerate(at_next) if j != self.agents.index(agent)], self.m))

    def store_opponents(self, agent: str, obs: np.ndarray, others_idx: np.ndarray) -> None:
        self.opp_buffer.add(agent, obs=obs, others_idx=others_idx)

    def store_demo(self, agent: str, obs: np.ndarray, option: int) -> None:
        self.demos.add(agent, obs=obs, option=option)

    def end_episode(self) -> None:
        self.episodes += 1

    def imitate(self, updates: int, batch: int = 256) -> float:
        """Fit every agent's actor to the stored teacher options; returns the last mean loss."""
        if not (self.demos.size > 0).any():
            return float("nan")
        loss = torch.zeros(())
        for _ in range(updates):
            b = self.demos.sample(batch, self.rng)
            logp = torch.log(self.policy(b["obs"]) + 1e-8)  # (n, B, A)
            loss = F.nll_loss(logp.flatten(0, 1), b["option"].flatten(), reduction="none").reshape(self.n, -1).mean(1)
            has = torch.from_numpy(self.demos.size > 0)
            self.imitation_opt.zero_grad(set_to_none=True)
            self.total(loss, has.float()).backward()
            self.imitation_opt.step(self.members(has, b["obs"]))
        return loss.mean().item()

    # -- learning --------------------------------------------------------------------------------------
    def critic_input(self, t: dict[str, torch.Tensor], next_: bool = False) -> torch.Tensor:
        """What the critic sees of s (or of s'): s_h^i, or every robot's s_h (``critic_obs="all"``)."""
        if self.central:
            return t["all_next_obs"] if next_ else t["all_obs"]
        return t["next_obs"] if next_ else t["obs"]

    @torch.no_grad()
    def next_value(self, t: dict[str, torch.Tensor]) -> torch.Tensor:
        """V(s') of the TD target, (n, B): Σ_o' π(o'|s', π̂(s')) Q'(s', o', x) with x the model's
        probabilities π̂(o_-i | s') (the paper's), the exact expectation over the joint options
        (``target="expectation"``), or, without the model in the target, the others' options as
        last observed."""
        in_actor, in_target = self.uses_model
        opp_next = self.opp_probs(t["next_obs"]) if in_actor or in_target else None
        pi_next = self.policy(t["next_obs"], opp_next)
        if in_target and self.cfg.target == "expectation" and N_OPTIONS**self.m <= self.cfg.exact_max:
            return expected_next_value_all(self.critic_target, pi_next, opp_next, self.critic_input(t, next_=True))
        others_next = opp_next.flatten(2) if in_target else t["next_others"]
        return (pi_next * self.critic_target(self.critic_input(t, next_=True), others_next)).sum(-1)

    def update(self) -> dict[str, float]:
        """One update of every agent that holds ``learning_starts`` transitions (the others wait,
        as separate learners would)."""
        self.steps += 1
        cfg = self.cfg
        active = torch.from_numpy(self.buffer.size >= cfg.learning_starts)
        if self.steps % cfg.update_every or not active.any():
            return {}
        batch = self.buffer.sample(cfg.batch_size, self.rng)
        opp_active = torch.from_numpy(self.opp_buffer.size >= cfg.learning_starts) & active
        opp_batch = self.opp_buffer.sample(cfg.batch_size, self.rng) if opp_active.any() else None
        return self.learn(batch, opp_batch, active, opp_active)

    def learn(self, t: dict[str, torch.Tensor], opp_batch: dict[str, torch.Tensor] | None,
              active: torch.Tensor | None = None, opp_active: torch.Tensor | None = None) -> dict[str, float]:
        """One update of the ``active`` agents' three networks on (n, B, ...) batches (all when None);
        the mean over them of each loss."""
        cfg = self.cfg
        out = {}
        active = torch.ones(self.n, dtype=torch.bool) if active is None else active
        opp_active = active if opp_active is None else opp_active
        on, opp_on = active.float(), opp_active.float()
        in_actor, in_target = self.uses_model
        # opponent model: log-likelihood of the others' options + entropy bonus
        if self.opp is not None and opp_batch is not None and (in_actor or in_target) and opp_active.any():
            seen = opp_batch["others_idx"].long()  # (n, B, M)
            logits = self.opp(opp_batch["obs"]).reshape(*seen.shape, N_OPTIONS)
            logp = log_softmax(logits)
            nll = -logp.gather(-1, seen[..., None]).squeeze(-1).mean((1, 2))  # (n,)
            entropy = -(logp.exp() * logp).sum(-1).mean((1, 2))
            self.opp_opt.zero_grad(set_to_none=True)
            self.total(nll - cfg.opp_entropy * entropy, opp_on).backward()
            clip_grad_norm_per_member_(self.opp.parameters(), cfg.grad_clip)
            self.opp_opt.step(self.members(opp_active, opp_batch["obs"]))
            acc = (logits.argmax(-1) == seen).float().mean((1, 2))
            out.update(opp_loss=nll[opp_active].mean().item(), opp_acc=acc[opp_active].mean().item())
        # critic: SMDP target with γ^k; the opponent model's probabilities for o_-i (or its exact expectation)
        with torch.no_grad():
            y = t["ret"] + cfg.gamma ** t["k"] * (1.0 - t["done"]) * self.next_value(t)
        q_all = self.critic(self.critic_input(t), t["others"])
        q = q_all.gather(-1, t["option"].long()[..., None]).squeeze(-1)
        critic_loss = ((q - y) ** 2).mean(1)  # (n,)
        has_demos = torch.from_numpy(self.demos.size > 0)
        cql_w = self.conservative_weight()
        loss = critic_loss
        if cql_w > 0 and has_demos.any():  # the conservative term of a warm start (CQL(H))
            gap = (torch.logsumexp(q_all, -1) - q).mean(1)  # (n,)
            loss = critic_loss + cql_w * gap * has_demos.float()
            out["cql_gap"] = gap[active & has_demos].mean().item() if (active & has_demos).any() else 0.0
        self.critic_opt.zero_grad(set_to_none=True)
        self.total(loss, on).backward()
        clip_grad_norm_per_member_(self.critic.parameters(), cfg.grad_clip)
        self.critic_opt.step(self.members(active, t["obs"]))
        polyak_update(self.critic, self.critic_target, cfg.tau, self.members(active, t["obs"]))
        out.update(critic_loss=critic_loss[active].mean().item())
        if self.critic_only:  # a warm start's critic fitting: the actor stays the imitated one
            return out
        # actor: Σ_o π(o|s, ô_-i) Q(s, o, o_-i) + entropy (+ the fading cross-entropy to a teacher)
        pi = self.policy(t["obs"])
        q_det = q_all.detach()
        entropy = -(pi * torch.log(pi + 1e-8)).sum(-1).mean(1)
        actor_loss = -(pi * q_det).sum(-1).mean(1) - cfg.entropy_coef * entropy
        bc_w = self.bc_weight()
        if bc_w > 0 and has_demos.any():
            d = self.demos.sample(min(cfg.batch_size, 256), self.rng)
            logp_d = torch.log(self.policy(d["obs"]) + 1e-8)
            bc = F.nll_loss(logp_d.flatten(0, 1), d["option"].flatten(), reduction="none").reshape(self.n, -1).mean(1)
            actor_loss = actor_loss + bc_w * bc * has_demos.float()
            out["bc_loss"] = bc[has_demos].mean().item()
        self.actor_opt.zero_grad(set_to_none=True)
        self.total(actor_loss, on).backward()
        clip_grad_norm_per_member_(self.actor.parameters(), cfg.grad_clip)
        self.actor_opt.step(self.members(active, t["obs"]))
        out.update(actor_loss=actor_loss[active].mean().item(), policy_entropy=entropy[active].mean().item())
        return out

    def total(self, loss: torch.Tensor, on: torch.Tensor) -> torch.Tensor:
        """What backward() takes of the per-robot losses (n,): their sum over the robots that learn
        (each member's gradient is its own loss's), or, shared, their mean (one network's loss)."""
        if self.cfg.share != "none":
            return (loss * on).sum() / on.sum().clamp(min=1.0)
        return (loss * on).sum()

    def members(self, active: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """The networks' members that an update of the ``active`` robots on rows ``obs`` (n, B, d)
        moves: those robots'; shared by the robots, the one member when any of them learns; by
        role, each role's that has a row among the active robots'."""
        if self.cfg.share == "robots":
            return active.any().reshape(1)
        if self.cfg.share == "roles":
            return (self.actor.roles(obs[active]) > 0).flatten(0, -2).any(0)
        return active

    def bc_weight(self) -> float:
        """The weight of the cross-entropy to the teacher in the actor loss after a warm start."""
        return self.decayed(self.cfg.bc_weight, 0.0, self.cfg.bc_fade)

    def conservative_weight(self) -> float:
        """α of the critic's conservative term after a warm start, falling with the teacher term."""
        return self.decayed(self.cfg.conservative, 0.0, self.cfg.bc_fade)

    def fit_critic(self, updates: int) -> float:
        """A warm start's policy evaluation: ``updates`` critic-only updates on the replay (the
        teacher's transitions) with the actors as imitated, so that RL starts from a critic of the
        imitated policy instead of one of the untrained actors; the last critic loss."""
        loss, self.critic_only = 0.0, True  # 0.0: no update (no transition stored)
        try:
            for _ in range(updates):
                active = torch.from_numpy(self.buffer.size > 0)
                if not active.any():
                    break
                batch = self.buffer.sample(self.cfg.batch_size, self.rng)
                opp_active = torch.from_numpy(self.opp_buffer.size > 0) & active
                opp_batch = self.opp_buffer.sample(self.cfg.batch_size, self.rng) if opp_active.any() else None
                loss = self.learn(batch, opp_batch, active, opp_active)["critic_loss"]
        finally:
            self.critic_only = False
        return loss

    # -- checkpoints ------------------------------------------------------------------------------------
    def modules(self) -> dict:
        mods = {"actor": self.actor, "critic": self.critic, "critic_target": self.critic_target,
                "actor_opt": self.actor_opt, "critic_opt": self.critic_opt, "imitation_opt": self.imitation_opt}
        if self.opp is not None:
            mods.update(opp=self.opp, opp_opt=self.opp_opt)
        return mods

    def buffers(self) -> dict:
        return {"buffer": self.buffer, "opp_buffer": self.opp_buffer, "demos": self.demos}
