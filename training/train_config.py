"""The training config of ``marine-cas train``: :class:`TrainConfig` (``training/configs/*.yaml``).

The YAML config (``training/configs/*.yaml``) has these sections (every key optional unless
said otherwise; defaults in :class:`TrainConfig`)::

    name: ppo_small
    algorithm: PPO                      # the only one supported
    seed: 7                             # scenario streams and torch (through SB3's ``seed``)
    budget_agent_steps: 1000000         # required: craft decisions to train on (0: imitation only)
    n_envs: 4                           # parallel envs
    n_processes: 2                      # worker processes stepping them (1 = in-process)
    max_agents: 6                       # slots per env (>= largest generated team)
    torch_threads: 1
    scenarios:
      seed_range: [1000000, 2000000]    # generator / env seeds; must avoid the evaluation block
      generator: {path_length: [400, 900]}   # RandomScenarioParams overrides
      curriculum:                       # traffic density by training progress
        - {until: 0.3, traffic_density: [0.0, 1.5]}
        - {until: 1.0, traffic_density: [0.5, 8.0]}
    env: {collision_ends: agent, reward_weights: {near_miss: 2.0}}   # parallel_env(**env)
    normalize: {obs: true, reward: true, clip_obs: 10.0, clip_reward: 10.0}
    ppo: {learning_rate: 3.0e-4, n_steps: 256, batch_size: 512, ..., policy_kwargs: {net_arch: [64, 64]}}
    checkpoint: {every_agent_steps: 100000, keep: 3}
    evaluation: {every_agent_steps: 200000, seeds: [900000, 900001], env: {}}
    init_from: {checkpoint: ppo_small, log_std: -1.0}   # optional warm start (training/warm_start.py)
    imitation: {expert: velocity_obstacle, iterations: 8, ...}   # optional DAgger stage first
                                        # (training/imitation.py; not with init_from)
    critic_warmup_agent_steps: 150000   # PPO trains the critic alone first (needs a starting actor)
    observation_features:               # appended to the observation (docs/observation_features.md;
      heading_risk: {n_headings: 16}    # recorded in the checkpoint's features.json; not with imitation)
    weight_average:                     # an exponential moving average of the actor's weights,
      half_life_agent_steps: 250000     # written as ema/ in every checkpoint (training/weight_average.py)
    action_prior:                       # the policy's action corrects path following's (training/action_prior.py)
      kind: los_follower
      residual_scale: 2.0

Training seeds (``scenarios.seed_range``) and the held-out evaluation seeds
(``evaluation.seeds``, used by the periodic evaluation callback) are checked with
:func:`marine_cas_env.scenarios.suites.check_training_seeds`: neither may touch the block
reserved for the evaluation suites, and the held-out seeds must lie outside the training
range; a violation raises ``ValueError`` before anything runs.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import yaml

from marine_cas_env.scenarios.suites import check_training_seeds
from training.action_prior import ActionPrior
from training.imitation import ImitationConfig
from training.obs_features import ObservationFeatures
from training.vec_env import CurriculumStage, ScenarioSampler
from training.warm_start import WarmStart
from training.weight_average import WeightAverageConfig

PPO_DEFAULTS: dict[str, Any] = {
    "learning_rate": 3.0e-4,
    # None: a constant learning rate; a number: annealed linearly from learning_rate to it over
    # the budget's agent-steps (training/train.py, annealed_learning_rate).
    "learning_rate_final": None,
    "n_steps": 256,
    "batch_size": 512,
    "n_epochs": 5,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -0.5},
    # False: the PPO loss sees only the decisions of live craft, not the padded slots
    # (training/active_buffer.py); True: every slot, as SB3's own buffer (the runs before it).
    "padding_in_loss": False,
}
"""PPO hyper-parameters used where the config's ``ppo`` section is silent."""


def _curriculum_stage(raw: Any) -> CurriculumStage:
    """One ``scenarios.curriculum`` entry: ``{until, traffic_density, generator?}``."""
    if not isinstance(raw, Mapping):
        raise ValueError(f"a curriculum stage must be a mapping, got {raw!r}")
    bad = sorted(set(raw) - {"until", "traffic_density", "generator"})
    if bad or "until" not in raw or "traffic_density" not in raw:
        raise ValueError(
            f"curriculum stage {dict(raw)!r}: needs 'until' and 'traffic_density', may have "
            f"'generator'; unknown key(s) {bad}"
        )
    generator = raw.get("generator") or {}
    if not isinstance(generator, Mapping):
        raise ValueError(f"curriculum stage 'generator' must be a mapping, got {generator!r}")
    return CurriculumStage(
        until=float(raw["until"]),
        traffic_density=tuple(float(x) for x in raw["traffic_density"]),
        generator=dict(generator),
    )


@dataclass(frozen=True)
class TrainConfig:
    """A parsed and checked training config (see the module docstring for the YAML)."""

    name: str
    budget_agent_steps: int
    sampler: ScenarioSampler
    algorithm: str = "PPO"
    seed: int = 0
    n_envs: int = 4
    n_processes: int = 1
    max_agents: int = 6
    torch_threads: int = 1
    normalize: dict[str, Any] = field(default_factory=lambda: {"obs": True, "reward": True})
    ppo: dict[str, Any] = field(default_factory=dict)
    checkpoint_every: int = 100_000
    checkpoint_keep: int = 3
    eval_every: int = 0
    eval_seeds: tuple[int, ...] = ()
    eval_env: dict[str, Any] = field(default_factory=dict)
    init_from: WarmStart | None = None
    imitation: ImitationConfig | None = None
    critic_warmup_agent_steps: int = 0
    features: ObservationFeatures = field(default_factory=ObservationFeatures)
    weight_average: WeightAverageConfig | None = None
    action_prior: ActionPrior | None = None
    raw: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any]) -> TrainConfig:
        """Parse a config mapping (the YAML document).

        Raises:
            ValueError: unknown keys, bad values, or seeds that meet the evaluation block.
        """
        known = {
            "name",
            "algorithm",
            "seed",
            "budget_agent_steps",
            "n_envs",
            "n_processes",
            "max_agents",
            "torch_threads",
            "scenarios",
            "env",
            "normalize",
            "ppo",
            "checkpoint",
            "evaluation",
            "init_from",
            "imitation",
            "critic_warmup_agent_steps",
            "observation_features",
            "weight_average",
            "action_prior",
        }
        unknown = sorted(set(raw) - known)
        if unknown:
            raise ValueError(f"unknown training config key(s) {unknown}; valid: {sorted(known)}")
        if "budget_agent_steps" not in raw:
            raise ValueError("training config needs 'budget_agent_steps' (craft decisions to train on)")
        algorithm = str(raw.get("algorithm", "PPO"))
        if algorithm.upper() != "PPO":
            raise ValueError(f"algorithm {algorithm!r} is not supported; use PPO")
        scen = dict(raw.get("scenarios") or {})
        bad = sorted(set(scen) - {"seed_range", "generator", "curriculum"})
        if bad:
            raise ValueError(
                f"unknown scenarios key(s) {bad}; valid: ['curriculum', 'generator', 'seed_range']"
            )
        seed_range = tuple(int(s) for s in scen.get("seed_range", (1_000_000, 2_000_000)))
        if len(seed_range) != 2:
            raise ValueError(f"scenarios.seed_range must be [start, stop], got {scen.get('seed_range')!r}")
        curriculum = tuple(_curriculum_stage(s) for s in scen.get("curriculum") or ())
        sampler = ScenarioSampler(
            seed_range=(seed_range[0], seed_range[1]),
            generator=dict(scen.get("generator") or {}),
            curriculum=curriculum,
            env_config=dict(raw.get("env") or {}),
        )
        ppo = dict(raw.get("ppo") or {})
        bad = sorted(set(ppo) - set(PPO_DEFAULTS))
        if bad:
            raise ValueError(f"unknown ppo key(s) {bad}; valid: {sorted(PPO_DEFAULTS)}")
        ckpt = dict(raw.get("checkpoint") or {})
        ev = dict(raw.get("evaluation") or {})
        eval_seeds = tuple(int(s) for s in ev.get("seeds", ()))
        cfg = cls(
            name=str(raw.get("name", "ppo")),
            algorithm="PPO",
            budget_agent_steps=int(raw["budget_agent_steps"]),
            sampler=sampler,
            seed=int(raw.get("seed", 0)),
            n_envs=int(raw.get("n_envs", 4)),
            n_processes=int(raw.get("n_processes", 1)),
            max_agents=int(raw.get("max_agents", 6)),
            torch_threads=int(raw.get("torch_threads", 1)),
            normalize={"obs": True, "reward": True, **dict(raw.get("normalize") or {})},
            ppo={**PPO_DEFAULTS, **ppo},
            checkpoint_every=int(ckpt.get("every_agent_steps", 100_000)),
            checkpoint_keep=int(ckpt.get("keep", 3)),
            eval_every=int(ev.get("every_agent_steps", 0)),
            eval_seeds=eval_seeds,
            eval_env=dict(ev.get("env") or {}),
            init_from=None if raw.get("init_from") is None else WarmStart.from_raw(raw["init_from"]),
            imitation=None if raw.get("imitation") is None else ImitationConfig.from_raw(raw["imitation"]),
            critic_warmup_agent_steps=int(raw.get("critic_warmup_agent_steps", 0)),
            features=ObservationFeatures.from_raw(raw.get("observation_features")),
            weight_average=(
                None if raw.get("weight_average") is None else WeightAverageConfig.from_raw(raw["weight_average"])
            ),
            action_prior=ActionPrior.from_raw(raw.get("action_prior")),
            raw=dict(raw),
        )
        cfg.check()
        return cfg

    @classmethod
    def from_yaml(cls, path: str | os.PathLike[str]) -> TrainConfig:
        """Read and parse a YAML config file."""
        with open(path) as fh:
            raw = yaml.safe_load(fh)
        if not isinstance(raw, dict):
            raise ValueError(f"{path}: a training config must be a YAML mapping")
        return cls.from_dict(raw)

    def check(self) -> None:
        """Validate numbers and seeds.

        Raises:
            ValueError: a bad value, or seeds that meet the evaluation block or the training range.
        """
        for name in ("n_envs", "n_processes", "max_agents", "torch_threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"training config {name} must be >= 1, got {getattr(self, name)}")
        if self.budget_agent_steps < (0 if self.imitation is not None else 1):
            raise ValueError(
                f"training config budget_agent_steps must be >= 1 (>= 0 with an imitation stage), "
                f"got {self.budget_agent_steps}"
            )
        activation = (self.ppo.get("policy_kwargs") or {}).get("activation_fn")
        if activation is not None:
            from training.policy_format import ACTIVATIONS

            if activation not in ACTIVATIONS:
                raise ValueError(
                    f"ppo.policy_kwargs.activation_fn {activation!r} is unknown; expected one of {list(ACTIVATIONS)}"
                )
        if not 0 <= self.critic_warmup_agent_steps < max(self.budget_agent_steps, 1):
            raise ValueError(
                f"critic_warmup_agent_steps must lie in [0, budget_agent_steps), got {self.critic_warmup_agent_steps}"
            )
        if self.critic_warmup_agent_steps and self.init_from is None and self.imitation is None:
            raise ValueError("critic_warmup_agent_steps needs a starting actor (init_from or an imitation stage)")
        if self.imitation is not None and self.init_from is not None:
            raise ValueError(
                "a config has either init_from or an imitation stage (which starts PPO itself), not both"
            )
        if self.features and self.imitation is not None:
            raise ValueError(
                "observation_features cannot be combined with an imitation stage (its samples hold the plain observation)"
            )
        if self.action_prior is not None and (self.imitation is not None or self.init_from is not None):
            raise ValueError(
                "action_prior cannot be combined with init_from or an imitation stage "
                "(their actors output whole actions, not residuals on the prior)"
            )
        if self.checkpoint_every < 1 or self.checkpoint_keep < 1:
            raise ValueError("checkpoint.every_agent_steps and checkpoint.keep must be >= 1")
        if self.eval_every < 0:
            raise ValueError("evaluation.every_agent_steps must be >= 0")
        if self.eval_every and not self.eval_seeds:
            raise ValueError("evaluation.every_agent_steps is set but evaluation.seeds is empty")
        if self.sampler.max_team_size > self.max_agents:
            raise ValueError(
                f"max_agents={self.max_agents} is smaller than the largest generated team "
                f"({self.sampler.max_team_size}); raise max_agents or lower generator.team_size"
            )
        check_training_seeds([self.seed])
        check_training_seeds(self.eval_seeds)
        lo, hi = self.sampler.seed_range
        overlap = sorted(s for s in self.eval_seeds if lo <= s < hi)
        if overlap:
            raise ValueError(
                f"held-out evaluation seeds {overlap[:5]} lie in the training seed range [{lo}, {hi}); "
                "choose seeds outside it"
            )
        if not isinstance(self.ppo.get("padding_in_loss"), bool):
            raise ValueError(f"ppo.padding_in_loss must be true or false, got {self.ppo.get('padding_in_loss')!r}")
        final = self.ppo.get("learning_rate_final")
        if final is not None and (isinstance(final, bool) or not isinstance(final, (int, float)) or not 0 < final < math.inf):
            raise ValueError(f"ppo.learning_rate_final must be None or a number > 0, got {final!r}")
        bad = sorted(k for k in self.normalize if k not in ("obs", "reward", "clip_obs", "clip_reward"))
        if bad:
            raise ValueError(f"unknown normalize key(s) {bad}; valid: clip_obs, clip_reward, obs, reward")
