"""The learner interface that the trainer, the workers and the export use; every stage-2 algorithm
(HERO too) subclasses :class:`Learner` (BenchMARL's ``Algorithm`` shape)."""

from __future__ import annotations

import abc

import numpy as np
import torch

from hero_sumo.learn.buffers import AgentReplay
from hero_sumo.learn.features import flatten_obs
from hero_sumo.task.options import N_OPTIONS


def linear_decay(start: float, end: float, t: float, span: float) -> float:
    """``start`` falling linearly to ``end`` over ``span`` (at least 1), ``end`` from then on: every
    schedule of stage 2 (IDQN's and COMA's ε, the exploration floor, the warm start's teacher term)."""
    return end + (start - end) * max(0.0, 1.0 - t / max(1.0, span))


class Learner(abc.ABC):
    """A set of per-agent (or central) networks over the option interface.

    A subclass implements :meth:`act` and :meth:`update` and names its networks and optimizers in
    :meth:`modules` (what a checkpoint holds) and its replay buffers in :meth:`buffers` (what a
    resumable checkpoint adds). The trainer calls ``store`` with each SMDP transition an agent
    closes, ``end_episode`` after each episode, and ``update`` after each stored transition."""

    name: str = ""
    config_class: type | None = None
    policy_keys: tuple[str, ...] = ()  # the modules greedy acting needs: what checkpoints/policy.pt holds
    # what the rest of the package reads through the registry (hero_sumo.learn.registry.AlgoSpec):
    off_policy: bool = True  # learns from a replay of any behaviour's transitions (not only its own episodes')
    centralised_critic: bool = False  # its critic reads every robot's state (training only)
    decentralised: bool = True  # each robot decides from its own s_h: greedy_head exports it
    warm_start: bool = False  # store_demo / imitate / fit_critic learn from the rule policy's episodes
    tuning = None  # a hero_sumo.learn.registry.Tuning: the options the equal tuning searches
    # SMDP discount: per option duration (elapsed control steps) or per decision of the joint process
    # (TrainConfig.discount_unit, set by make_learner)
    discount_unit: str = "option_duration"

    def __init__(self, agents: list[str], obs_dim: int, cfg, seed: int):
        self.cfg, self.agents, self.obs_dim = cfg, list(agents), obs_dim
        self.n = len(self.agents)
        self.rng = np.random.default_rng(seed)
        torch.manual_seed(seed)
        self.steps = 0
        self.episodes = 0  # finished training episodes
        self.budget_episodes = 0  # the run's length, set by make_learner (schedules relative to it)
        # the exploration floor of the episode being played (set by the rollout from the run's
        # schedule, TrainConfig.explore_floor): while exploring, each option is drawn uniformly
        # with this probability instead of from the policy, so no option's probability reaches 0
        self.option_floor = 0.0
        self.last_logp: dict[str, float] = {}  # the behaviour's log-probability of each sampled option
        self.critic_only = False  # a warm start's critic fitting: updates leave the actors as they are
        self.buffer: AgentReplay | None = None
        self._modules: dict = {}

    # -- what every algorithm defines ---------------------------------------------------------------
    @abc.abstractmethod
    def act(self, obs: dict[str, np.ndarray], deciding: list[str], explore: bool) -> dict[str, int]:
        """An option for each deciding agent, from the featurised observations ``obs``."""

    @abc.abstractmethod
    def update(self) -> dict[str, float]:
        """One gradient step (or none before ``learning_starts``); the losses by name."""

    def modules(self) -> dict:
        """Name -> ``nn.Module`` or optimizer: everything a checkpoint holds."""
        return self._modules

    def buffers(self) -> dict[str, AgentReplay]:
        """Name -> replay buffer: what a resumable checkpoint adds."""
        return {"buffer": self.buffer} if self.buffer is not None else {}

    def greedy_head(self, i: int) -> tuple[torch.nn.Module, str]:
        """Agent i's greedy decision as a plain module, features (B, obs_dim) -> option scores (B, 4)
        whose argmax is the option it takes, and what the scores are ("probabilities" or
        "q_values"): what the ONNX export traces. A method without a decentralised policy has none."""
        raise NotImplementedError(f"{self.name or type(self).__name__} has no decentralised policy to export")

    # -- exploration ----------------------------------------------------------------------------------
    def decayed(self, start: float, end: float, fraction: float) -> float:
        """A schedule over the run: ``start`` to ``end`` over ``fraction`` of its episodes (600 when the
        run's length is not set), at the episodes finished so far."""
        return linear_decay(start, end, self.episodes, fraction * (self.budget_episodes or 600))

    def sample_options(self, probs: dict[str, np.ndarray], explore: bool) -> dict[str, int]:
        """An option per agent from its policy's probabilities: the argmax when not exploring, else
        a draw from (1 - ε) π + ε / |O| with ε the floor; ``last_logp`` holds the log-probability of
        each draw under that behaviour distribution (what an on-policy learner's ratio needs)."""
        if not explore:
            return {a: int(p.argmax()) for a, p in probs.items()}
        eps = self.option_floor
        out, self.last_logp = {}, {}
        for a, p in probs.items():
            p = np.asarray(p, np.float64)
            p = (1.0 - eps) * p / p.sum() + eps / N_OPTIONS
            out[a] = int(self.rng.choice(N_OPTIONS, p=p))
            self.last_logp[a] = float(np.log(p[out[a]]))
        return out

    def floored(self, choices: dict[str, int], explore: bool) -> dict[str, int]:
        """The floor for learners that choose by argmax (IDQN's ε-greedy, MADDPG's Gumbel-argmax):
        each choice replaced by a uniform option with probability ε, the same mixture as
        :meth:`sample_options`."""
        if not explore or self.option_floor <= 0:
            return choices
        return {a: int(self.rng.integers(N_OPTIONS)) if self.rng.random() < self.option_floor else o
                for a, o in choices.items()}

    # -- shared defaults ---------------------------------------------------------------------------------
    def featurize(self, o: dict) -> np.ndarray:
        return flatten_obs(o, self.cfg.lidar_sectors)

    def store(self, agent: str, tr: dict) -> None:
        tr = {**tr, "joint": np.maximum(tr["joint"], 0), "next_joint": np.maximum(tr["next_joint"], 0)}  # -1: none yet
        self.buffer.add(agent, **{k: tr[k] for k in self.buffer.data})

    def end_episode(self) -> None:
        self.episodes += 1

    def store_opponents(self, agent, obs, others) -> None:  # noqa: B027 - optional: only learners with an opponent model
        """No opponent model."""

    def store_demo(self, agent, obs, option) -> None:  # noqa: B027 - optional: only learners with a warm start
        """No warm start."""

    def imitate(self, updates: int, batch: int = 256) -> float:
        return 0.0

    def fit_critic(self, updates: int) -> float:
        """A warm start's critic fitting on the teacher's transitions (learners with a warm start)."""
        return 0.0

    # -- helpers for the centralised baselines ---------------------------------------------------------
    def central_buffer(self, capacity: int) -> AgentReplay:
        """Per agent, its SMDP transitions with every agent's observation and the joint options."""
        n, d = self.n, self.obs_dim
        return AgentReplay(self.agents, capacity, {
            "all_obs": ((n * d,), np.float32), "joint": ((n,), np.int64), "option": ((), np.int64),
            "ret": ((), np.float32), "all_next_obs": ((n * d,), np.float32), "k": ((), np.float32), "done": ((), np.float32),
            "next_joint": ((n,), np.int64), "next_running": ((n,), np.float32),  # the options still running at s'
        })  # fmt: skip

    def stacked(self, obs: dict[str, np.ndarray], deciding: list[str]) -> torch.Tensor:
        """(n, 1, d): the deciding agents' observations in their rows (the others' rows unused)."""
        x = np.zeros((self.n, 1, self.obs_dim), np.float32)
        for a in deciding:
            x[self.agents.index(a), 0] = obs[a]
        return torch.from_numpy(x)

    def onehot(self, idx: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.one_hot(idx.long(), N_OPTIONS).float()

    # -- checkpoints ------------------------------------------------------------------------------------
    def state_dict(self, with_buffers: bool = False) -> dict:
        state = {"modules": {k: m.state_dict() for k, m in self.modules().items()}, "steps": self.steps,
                 "episodes": self.episodes, "rng": self.rng.bit_generator.state}
        if with_buffers:
            state["buffers"] = {k: b.state_dict() for k, b in self.buffers().items()}
        return state

    def policy_state(self) -> dict:
        """The greedy policy alone (``policy_keys``): a checkpoint of a few tens of KB that evaluation,
        videos and the export load like a full one."""
        mods = self.modules()
        return {"modules": {k: mods[k].state_dict() for k in self.policy_keys if k in mods}, "steps": self.steps,
                "episodes": self.episodes, "rng": self.rng.bit_generator.state, "policy_only": True}

    def load_state_dict(self, state: dict) -> None:
        if "modules" not in state:
            raise ValueError(f"this checkpoint holds no 'modules' (a {self.name or type(self).__name__} checkpoint of "
                             "an older hero_sumo); train the run again with this version")
        saved = state["modules"]
        needed = {k: m for k, m in self.modules().items() if not state.get("policy_only") or k in self.policy_keys}
        missing = [k for k, m in needed.items() if k not in saved and not isinstance(m, torch.optim.Optimizer)]
        if missing:
            raise ValueError(f"the checkpoint has no {', '.join(missing)} for {self.name or type(self).__name__}: "
                             "it was written by another algorithm or configuration")
        for k, m in self.modules().items():
            if k in saved:  # an optimizer added later may be absent from an older checkpoint
                m.load_state_dict(saved[k])
        self.steps = state["steps"]
        self.episodes = state.get("episodes", 0)
        self.rng.bit_generator.state = state["rng"]
        buffers = dict(state.get("buffers", {}))
        if "buffer" in state:  # the baselines' resume.pt before the layers
            buffers["buffer"] = state["buffer"]
        for k, b in buffers.items():
            self.buffers()[k].load_state_dict(b)
