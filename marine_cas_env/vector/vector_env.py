"""The vector env: B envs of up to N craft behind one batched API (docs/vector_env.md).

::

    import marine_cas_env
    venv = marine_cas_env.vector_env("paper_fig1", num_envs=64, tracker="imm")
    obs, infos = venv.reset(seed=0)                 # obs: float32 (B, N, obs_dim)
    obs, rew, term, trunc, infos = venv.step(act)   # act: (B, N, 2) in [-1, 1]

Env ``b`` of the batch is, bit for bit, the lone :class:`MarineCASParallelEnv` of its scenario
reset with seed ``seed + b`` (docs/vector_env.md §3 has the seed scheme of later episodes): each
env runs on the same simulation code as the lone env, so nothing here re-implements dynamics,
sensing, tracking, observations or rewards.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from marine_cas_env.core.radar_batch import scan_worlds
from marine_cas_env.core.world_batch import WorldBatch, step_worlds
from marine_cas_env.env.actions import non_real_problem
from marine_cas_env.env.config import EnvConfig
from marine_cas_env.env.observe import observation_rows
from marine_cas_env.env.parallel_env import PROJECTION_WINDOW, MarineCASParallelEnv
from marine_cas_env.env.rewards import REWARD_TERMS, weighted_reward_terms
from marine_cas_env.guidance.projection import project_many
from marine_cas_env.scenarios.random_gen import RandomScenarioParams
from marine_cas_env.scenarios.spec import Scenario
from marine_cas_env.tracking.bank import BankSlice, IMMTrackerBank
from marine_cas_env.tracking.registry import TrackerContext, make_tracker_bank
from marine_cas_env.vector.samplers import as_sampler, resolve_scenario

try:  # Gymnasium >= 1.1 names the auto-reset modes
    from gymnasium.vector import AutoresetMode

    _SAME_STEP: Any = AutoresetMode.SAME_STEP
except ImportError:  # pragma: no cover - older Gymnasium
    _SAME_STEP = "same_step"

DEFAULT_MAX_AGENTS = RandomScenarioParams().team_size[1]
"""N for a sampler that states no ``max_team_size`` when ``max_agents`` is not given (6)."""

SAMPLER_STREAM = 1
"""Second entropy word of env b's sampler generator: ``default_rng([seed + b, SAMPLER_STREAM])``."""

AGENT_FLOAT_KEYS: tuple[str, ...] = ("gamma", "gamma_dot", "cross_track", "clearance") + tuple(
    f"reward_{t}" for t in REWARD_TERMS
)
"""Per-craft float entries of the lone env's infos that the vector infos stack to (B, N)."""
AGENT_BOOL_KEYS: tuple[str, ...] = ("collision", "finished")
AGENT_INT_KEYS: tuple[str, ...] = ("collision_kind",)


class MarineCASVectorEnv:
    """B copies of the env with a leading batch axis (see docs/vector_env.md for the contract).

    Args:
        scenario: a registered name, a scenario file path, a :class:`Scenario`, a list of those
            (env b runs item ``b % len``), or a sampler (``sample(rng)`` method or callable
            ``rng -> Scenario | (Scenario, seed)``) that draws every episode's scenario.
        num_envs: B >= 1.
        max_agents: N, the craft rows per env; default the largest team of the fixed scenarios,
            the sampler's ``max_team_size``, or 6 (the generator's largest team) for a sampler
            without one. Must be at least the largest team.
        **config: :class:`~marine_cas_env.env.config.EnvConfig` fields, shared by every env.
    """

    metadata: dict[str, Any] = {"autoreset_mode": _SAME_STEP}

    def __init__(
        self, scenario: Any = "paper_fig1", num_envs: int = 1, max_agents: int | None = None, **config: Any
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.config = EnvConfig.from_kwargs(**config)
        self._env_kwargs = dict(config)
        self._sample = as_sampler(scenario)
        self._fixed: list[Scenario] | None = None
        if self._sample is None:
            items = list(scenario) if isinstance(scenario, (list, tuple)) else [scenario]
            if not items:
                raise ValueError("scenario list is empty; give at least one name, file or Scenario")
            many = isinstance(scenario, (list, tuple))
            resolved = [resolve_scenario(x, f"scenario[{i}]" if many else "scenario") for i, x in enumerate(items)]
            self._fixed = [resolved[b % len(resolved)] for b in range(self.num_envs)]
            largest = max(s.n_vessels for s in resolved)
        else:
            largest = getattr(scenario, "max_team_size", None)
            if largest is None and max_agents is None:
                largest = DEFAULT_MAX_AGENTS
        if max_agents is not None:
            if isinstance(max_agents, bool) or not isinstance(max_agents, (int, np.integer)) or max_agents < 1:
                raise ValueError(f"max_agents must be an integer >= 1, got {max_agents!r}")
            if largest is not None and max_agents < largest:
                raise ValueError(f"max_agents={max_agents} is below the largest team of the scenarios ({largest})")
            largest = int(max_agents)
        self.num_agents = int(largest)
        self.scenario_source = scenario
        # Envs of fixed scenarios are built once; sampled ones at every episode.
        self._shared_bank: IMMTrackerBank | None = None  # the tracker bank of all envs (a bank tracker)
        self.envs: list[MarineCASParallelEnv | None] = (
            [self._make_env(s, b) for b, s in enumerate(self._fixed[: len(resolved)])]
            if self._fixed is not None
            else [None] * self.num_envs
        )
        if self._fixed is not None:  # envs of the same scenario share its (read-only) paths
            for b in range(len(self.envs), self.num_envs):
                self.envs.append(self._make_env(self._fixed[b], b, paths=self.envs[b % len(resolved)]._paths))
        probe = self.envs[0] if self.envs[0] is not None else MarineCASParallelEnv("paper_fig1", **self._env_kwargs)
        self.observation_space: spaces.Box = probe.observation_space("asc_0")
        self.action_space: spaces.Box = probe.action_space("asc_0")
        self.single_observation_space = self.observation_space
        self.single_action_space = self.action_space
        self.obs_dim = int(self.observation_space.shape[0])
        b, n = self.num_envs, self.num_agents
        self.agent_mask = np.zeros((b, n), dtype=bool)
        self.team_sizes = np.zeros(b, dtype=np.int64)
        self.scenario_seeds: list[int | None] = [None] * b
        self.episode_counts = np.zeros(b, dtype=np.int64)
        self._sampler_rngs: list[np.random.Generator] = []
        self._needs_reset = True
        self._world_batches: dict[tuple[int, ...], WorldBatch] = {}  # the batched world step's layouts
        self.closed = False

    # ------------------------------------------------------------------ episodes
    def _make_env(self, scenario: Scenario, b: int, paths: Any = None) -> MarineCASParallelEnv:
        """Env b as a lone env in lean mode (no EpisodeMetrics; outcome arrays instead of info
        dicts) whose tracker bank is its slice of the batch's shared banks."""
        env = MarineCASParallelEnv(scenario, _paths=paths, **self._env_kwargs)
        env._lean = True
        env._batched_sensing = True
        env._bank_factory = lambda context, n: self._bank_slice(b, context, n)
        return env

    def _bank_slice(self, b: int, context: TrackerContext, n: int) -> BankSlice | None:
        """Env b's craft rows ``b N .. b N + n - 1`` of the bank shared by all envs (None: no bank).

        The bank has ``B N`` craft rows; env b's rows past its team are cleared (its previous
        episode may have had a larger team), and its slice carries its radar's range and sigma.
        """
        bank = self._shared_bank
        if bank is None:
            bank = make_tracker_bank(self.config.tracker, context, self.num_envs * self.num_agents)
            if bank is None:
                return None
            self._shared_bank = bank
        lo = b * self.num_agents
        bank.reset_crafts(range(lo + n, lo + self.num_agents))
        return bank.slice(lo, n, context.sensor_range, context.filter_sigma)

    def _update_trackers(self, envs: list[MarineCASParallelEnv]) -> None:
        """Every env's tracker update of this step, one batched bank update per shared bank."""
        requests: dict[int, tuple[IMMTrackerBank, list, list, list, list]] = {}
        for env in envs:
            view = env._bank
            if not isinstance(view, BankSlice):
                continue
            bank = view.bank
            req = requests.get(id(bank))
            if req is None:
                total = bank.n_craft
                req = requests[id(bank)] = (bank, [0.0] * total, [()] * total, [None] * total, [False] * total)
            _, times, contacts, positions, live = req
            world = env._world
            xy = world.eta[:, :2]
            t = world.time
            lo = view.offset
            for i in range(world.n):
                times[lo + i] = t
                contacts[lo + i] = env._contacts[i]
                positions[lo + i] = xy[i]
                live[lo + i] = bool(env._alive[i])
        for bank, times, contacts, positions, live in requests.values():
            bank.update(times, contacts, positions, live)
        for env in envs:
            env._track_and_broadcast()

    def _start(self, b: int, seed: int | None) -> tuple[dict, dict]:
        """Start env b's next episode: with ``seed`` (a seeded reset) or continuing its generator."""
        env = self.envs[b]
        if self._sample is not None:
            drawn = self._sample(self._sampler_rngs[b])
            scenario, fixed_seed = drawn if isinstance(drawn, tuple) else (drawn, None)
            if isinstance(scenario, (str, os.PathLike)):
                scenario = resolve_scenario(scenario, "the sampler's scenario")
            if not isinstance(scenario, Scenario):
                raise TypeError(
                    f"the sampler returned {type(scenario).__name__}, expected a Scenario, a scenario name or "
                    "file path, or (scenario, seed)"
                )
            if scenario.n_vessels > self.num_agents:
                raise ValueError(
                    f"the sampler drew a team of {scenario.n_vessels} craft, more than num_agents={self.num_agents}: "
                    "pass max_agents= (or give the sampler a max_team_size attribute)"
                )
            master = None if env is None else env._master_rng
            if env is not None:
                env.close()
            env = self._make_env(scenario, b)
            self.envs[b] = env
            if fixed_seed is not None:
                seed = int(fixed_seed)
            elif seed is None:
                # Continue env b's master generator across the rebuilt env (docs/vector_env.md §3).
                env._master_rng = master
            self.scenario_seeds[b] = seed if fixed_seed is not None else None
        assert env is not None
        obs, infos = env.reset(seed=seed)
        self.team_sizes[b] = len(env.possible_agents)
        self.episode_counts[b] += 1
        return obs, infos

    def reset(
        self, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start a new episode in every env.

        Args:
            seed: int s: env b is reset with seed ``s + b``; a sequence of B ints: env b with
                ``seed[b]``; None: a fresh random base seed on the first reset, afterwards each
                env continues its own generator.
            options: unused (Gymnasium signature).

        Returns:
            obs float32 (B, N, obs_dim) and the infos dict (docs/vector_env.md §2).
        """
        if self.closed:
            raise RuntimeError("reset() on a closed vector env")
        seeds = self._seeds(seed)
        if seeds is not None and self._sample is not None:
            self._sampler_rngs = [np.random.default_rng([s, SAMPLER_STREAM]) for s in seeds]
        self.episode_counts[:] = 0
        obs = np.zeros((self.num_envs, self.num_agents, self.obs_dim), dtype=np.float32)
        self.agent_mask[:] = False
        per_env: list[dict] = []
        for b in range(self.num_envs):
            o, _ = self._start(b, None if seeds is None else seeds[b])
            self._put_obs(obs, self.agent_mask, b, o)
            per_env.append(self._env(b).outcome)
        self._needs_reset = False
        return obs, self._stack_infos(per_env, self.agent_mask)

    def _seeds(self, seed: int | Sequence[int] | None) -> list[int] | None:
        b = self.num_envs
        if seed is None:
            if self._sampler_rngs or any(e is not None and e._master_rng is not None for e in self.envs):
                return None
            seed = int(np.random.SeedSequence().generate_state(1, np.uint32)[0])
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            if seed < 0:
                raise ValueError(f"seed must be >= 0, got {seed}")
            return [int(seed) + k for k in range(b)]
        if isinstance(seed, (list, tuple, np.ndarray)):
            values = list(seed)
            if len(values) != b or not all(
                isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) and v >= 0 for v in values
            ):
                raise ValueError(f"seed must be an int >= 0 or a list of {b} ints >= 0, got {seed!r}")
            return [int(v) for v in values]
        raise TypeError(f"seed must be None, an int >= 0 or a list of {b} ints, got {type(seed).__name__}")

    def reseed_samplers(self, rngs: Sequence[np.random.Generator | None]) -> None:
        """Replace env b's sampler generator with ``rngs[b]`` (None keeps it); from its next episode.

        For callers with their own seed scheme (training draws its episodes this way); a later
        ``reset(seed=s)`` replaces them again with the default ``default_rng([s + b, 1])``.
        """
        if self._sample is None:
            raise ValueError("reseed_samplers() needs a sampler scenario source")
        if len(rngs) != self.num_envs:
            raise ValueError(f"reseed_samplers() needs {self.num_envs} generators (or None), got {len(rngs)}")
        current = self._sampler_rngs or [None] * self.num_envs
        self._sampler_rngs = [r if r is not None else c for r, c in zip(rngs, current, strict=True)]
        if any(r is None for r in self._sampler_rngs):
            raise ValueError("reseed_samplers(): an env without a generator needs one")

    # ------------------------------------------------------------------ step
    def _check_actions(self, actions: Any) -> NDArray[np.float64]:
        problem = non_real_problem(actions)
        if problem is not None:
            raise ValueError(f"actions must be real numbers of shape {(self.num_envs, self.num_agents, 2)}, got {problem}")
        act = np.asarray(actions)
        expected = (self.num_envs, self.num_agents, 2)
        if act.shape != expected:
            raise ValueError(
                f"actions have shape {act.shape}; expected (num_envs, num_agents, 2) = {expected} "
                "([surge, yaw-rate] in [-1, 1] per craft; padded rows are ignored)"
            )
        finite = np.isfinite(act).all(axis=-1) | ~self.agent_mask
        if not finite.all():
            bad = np.argwhere(~finite)[0]
            raise ValueError(f"actions contain NaN or inf (first at env {bad[0]}, row {bad[1]}); expected finite values in [-1, 1]")
        if self.config.out_of_bounds == "raise":
            live = act[self.agent_mask]
            if live.size and np.abs(live).max() > 1.0 + 1e-6:
                bad = np.argwhere(self.agent_mask & (np.abs(act) > 1.0 + 1e-6).any(axis=-1))[0]
                raise ValueError(
                    f"actions of env {bad[0]}, row {bad[1]} are {act[bad[0], bad[1]].tolist()}, outside [-1, 1]^2 "
                    "(pass out_of_bounds='clip' to clip instead)"
                )
        return act

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """Advance every env one decision period; envs whose episode ended auto-reset (same step).

        Args:
            actions: (B, N, 2) real numbers in [-1, 1]; rows where ``agent_mask`` is False are
                ignored.

        Returns:
            obs float32 (B, N, obs_dim), rewards float64 (B, N), terminated and truncated bool
            (B, N), and the infos dict with ``final_obs``/``final_info`` for envs that
            auto-reset (docs/vector_env.md §2).
        """
        if self.closed:
            raise RuntimeError("step() on a closed vector env")
        if self._needs_reset:
            raise RuntimeError("step() called before reset(); call venv.reset(seed=...) first")
        act = self._check_actions(actions)
        b_count, n = self.num_envs, self.num_agents
        obs = np.zeros((b_count, n, self.obs_dim), dtype=np.float32)
        rew = np.zeros((b_count, n))
        term = np.zeros((b_count, n), dtype=bool)
        trunc = np.zeros((b_count, n), dtype=bool)
        acted = self.agent_mask.copy()
        new_mask = np.zeros((b_count, n), dtype=bool)
        reset_infos: dict[int, dict] = {}
        final_obs = np.zeros_like(obs)
        ended = np.zeros(b_count, dtype=bool)
        envs = [self._env(b) for b in range(b_count)]
        worlds = [env._world for env in envs]
        sizes = [w.n for w in worlds]
        refs = [env._begin_step_rows(act[b, : sizes[b]]) for b, env in enumerate(envs)]
        reports = step_worlds(worlds, [u for u, _ in refs], [r for _, r in refs], self._world_batches)
        paths = [p for env in envs for p in env.vessel_paths]
        projections = project_many(
            paths,
            np.concatenate([w.eta[:, :2] for w in worlds]),
            np.concatenate([env._gamma for env in envs]),
            PROJECTION_WINDOW,
        )
        starts = np.cumsum([0] + sizes).tolist()
        inputs = [
            env._after_world_step(reports[b], projections.rows(starts[b], starts[b + 1])) for b, env in enumerate(envs)
        ]
        for env, (terms, total) in zip(envs, weighted_reward_terms(inputs, self.config.reward_weights), strict=True):
            env._after_rewards(terms, total)
        for env, contacts in zip(envs, scan_worlds(worlds, [env._radar_rng for env in envs]), strict=True):
            env._contacts = contacts
        self._update_trackers(envs)
        rows = observation_rows(envs)
        ends = [env._end_step_rows(rows[b]) for b, env in enumerate(envs)]
        # Every env's craft rows into their (b, i) slots at once; only the acting rows are set.
        slot = np.repeat(np.arange(b_count, dtype=np.intp) * n - np.asarray(starts[:-1], dtype=np.intp), sizes)
        slot += np.arange(starts[-1], dtype=np.intp)
        acting_all = np.concatenate([e[0] for e in ends])
        target = slot[acting_all]
        obs.reshape(b_count * n, -1)[target] = np.concatenate(rows)[acting_all]
        rew.reshape(-1)[target] = np.concatenate([e[2] for e in ends])[acting_all]
        term.reshape(-1)[target] = np.concatenate([e[3] for e in ends])[acting_all]
        trunc.reshape(-1)[target] = np.concatenate([e[4] for e in ends])[acting_all]
        new_mask.reshape(-1)[slot] = np.concatenate([env._alive for env in envs])
        step_infos = [env.outcome for env in envs]
        for b, env in enumerate(envs):
            if not env.agents:
                ended[b] = True
                final_obs[b] = obs[b]
                obs[b] = 0.0
                new_mask[b] = False
                o, _ = self._start(b, None)
                self._put_obs(obs, new_mask, b, o)
                reset_infos[b] = self._env(b).outcome
        self.agent_mask = new_mask
        step_stack = self._stack_infos(step_infos, acted)
        if ended.any():
            infos = self._stack_infos(
                [reset_infos.get(b, step_infos[b]) for b in range(b_count)],
                np.where(ended[:, None], new_mask, acted),
            )
        else:
            infos = step_stack
        infos["acted"] = acted
        infos["final_obs"] = final_obs
        infos["_final_obs"] = ended
        infos["final_info"] = step_stack
        infos["_final_info"] = ended.copy()
        infos["final_observation"] = final_obs
        infos["_final_observation"] = ended.copy()
        return obs, rew, term, trunc, infos

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _put_obs(obs: NDArray[np.float32], mask: NDArray[np.bool_], b: int, per_agent: dict) -> None:
        for a, row in per_agent.items():
            i = int(a.rsplit("_", 1)[1])
            obs[b, i] = row
            mask[b, i] = True

    def _env(self, b: int) -> MarineCASParallelEnv:
        env = self.envs[b]
        assert env is not None
        return env

    def _stack_infos(self, per_env: list[dict[str, Any]], rows: NDArray[np.bool_]) -> dict[str, Any]:
        """The lone envs' outcome arrays (their infos' scalar entries) with (B,) or (B, N) axes.

        Rows outside ``rows`` (padding, craft that already ended) are zero / False.
        """
        b_count, n = self.num_envs, self.num_agents
        out: dict[str, Any] = {k: np.zeros((b_count, n)) for k in AGENT_FLOAT_KEYS}
        out.update({k: np.zeros((b_count, n), dtype=bool) for k in AGENT_BOOL_KEYS})
        out.update({k: np.zeros((b_count, n), dtype=np.int64) for k in AGENT_INT_KEYS})
        out["own_state"] = np.zeros((b_count, n, 6))
        out["time"] = np.zeros(b_count)
        out["mission_completed"] = np.zeros(b_count, dtype=bool)
        keys = (*AGENT_FLOAT_KEYS, *AGENT_BOOL_KEYS, *AGENT_INT_KEYS, "own_state")
        # Each env's craft rows are the first n_b of its N: stack them once per key and
        # scatter the selected ones into the (B, N) arrays.
        sizes = [len(outcome["gamma"]) for outcome in per_env]
        slot = np.concatenate([np.arange(b * n, b * n + size) for b, size in enumerate(sizes)])
        keep = rows.reshape(-1)[slot]
        target = slot[keep]
        for k in keys:
            stacked = np.concatenate([outcome[k] for outcome in per_env])
            out[k].reshape(b_count * n, *out[k].shape[2:])[target] = stacked[keep]
        out["time"][:] = [outcome["time"] for outcome in per_env]
        out["mission_completed"][:] = [outcome["mission_completed"] for outcome in per_env]
        out["agent_mask"] = self.agent_mask.copy()
        out["team_size"] = self.team_sizes.copy()
        return out

    def close(self) -> None:
        """Release every env (idempotent)."""
        for env in self.envs:
            if env is not None:
                env.close()
        self.closed = True

    def __repr__(self) -> str:
        return f"MarineCASVectorEnv(num_envs={self.num_envs}, num_agents={self.num_agents}, obs_dim={self.obs_dim})"


def vector_env(scenario: Any = "paper_fig1", num_envs: int = 1, **config: Any) -> MarineCASVectorEnv:
    """Create the vector env (see :class:`MarineCASVectorEnv` and docs/vector_env.md)."""
    return MarineCASVectorEnv(scenario, num_envs=num_envs, **config)
