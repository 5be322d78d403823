"""An SB3 ``VecEnv`` that turns the craft of several parallel envs into sub-environments.

**Parameter sharing.** One policy acts for every craft: each parallel env
(:class:`~marine_cas_env.env.parallel_env.MarineCASParallelEnv`) owns ``max_agents`` fixed
slots of the VecEnv, agent ``asc_i`` of env ``e`` always in slot ``e * max_agents + i``, so
``num_envs = n_envs * max_agents`` and SB3 sees ordinary single-agent sub-environments.

**Slots without a craft** (a team smaller than ``max_agents``, or a craft that has already
terminated while its teammates go on) are *padded*: observation zeros, reward 0,
``done = False`` and ``info["padding"] = True``. When the slot is taken again by the next
episode's craft, that step reports ``done = True`` with ``info["padding_end"] = True``,
``terminal_observation`` zeros and ``TimeLimit.truncated = False``, so a padded stretch is a
zero-reward pseudo-episode that never bootstraps into a real one (the value of the zero
observation is learnt as 0). :class:`AgentVecMonitor` and :class:`MaskedVecNormalize` skip
padded slots, so episode statistics and normalisation statistics count only real craft.

**Episode ends.** A craft's episode ends when the parallel env terminates or truncates it:
``done = True``, ``info["terminal_observation"]`` its last observation and
``info["TimeLimit.truncated"]`` True exactly for a time-limit truncation (False for a
collision or mission completion), which is what SB3's PPO/A2C read to bootstrap the value of
truncated episodes. (SuperSuit's ``concat_vec_envs_v1`` with ``base_class="stable_baselines3"``
never sets that key and raises when an agent dies; this module replaces it.) When every
craft of a parallel env is done, that env is auto-reset with a new scenario from the
:class:`ScenarioSampler`, and the returned observations of its slots are the new episode's
first ones (the SB3 convention). Real episode ends also carry ``is_success`` (the team
completed its mission), ``collision``, ``agent`` and ``scenario_seed``; every info carries
``active`` (the returned observation belongs to a live craft) and ``acted`` (the slot held a
live craft during this step); :class:`MultiAgentVecEnv` adds ``agent_steps`` (running total
of craft decisions) at real episode ends.

**Scenarios.** Every episode draws a generator seed from the sampler's ``seed_range`` with the
env's own :class:`numpy.random.Generator` (seeded from ``SeedSequence([seed, stream, env
index])``), builds ``random_scenario(seed, params)`` with the generator ranges of the current
curriculum stage (:class:`CurriculumStage`: traffic density by training progress) and resets
the env with the same seed. The sampler refuses seed ranges that meet the evaluation block
(:func:`marine_cas_env.scenarios.suites.check_training_seeds`).

**Processes.** ``n_processes <= 1`` steps every env in this process. ``n_processes = N > 1``
starts N worker processes (``multiprocessing`` spawn context), each hosting a group of the
parallel envs; ``step_async`` sends each worker its slice of the actions and ``step_wait``
gathers the slices, so the workers step in parallel. Only the sampler (a picklable frozen
dataclass of plain values) crosses the process boundary; infos sent back are small (no
tracker or mission objects). SB3's ``SubprocVecEnv`` is not used because it wraps
single-agent envs, one per process.
"""

from __future__ import annotations

import multiprocessing as mp
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields, replace
from multiprocessing.connection import Connection
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor, VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from marine_cas_env.env.parallel_env import MarineCASParallelEnv, parallel_env
from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario
from marine_cas_env.scenarios.spec import Scenario
from marine_cas_env.scenarios.suites import check_training_seeds
from marine_cas_env.vector.slots import AgentSlots
from marine_cas_env.vector.vector_env import MarineCASVectorEnv

MONITOR_KEYWORDS: tuple[str, ...] = ("is_success", "collision", "agent_steps")
"""Info keys that :class:`AgentVecMonitor` writes to ``monitor.csv`` next to ``r, l, t``."""


@dataclass(frozen=True)
class CurriculumStage:
    """One stage of the curriculum (traffic density, and optionally any generator range).

    Attributes:
        until: the stage applies while training progress (agent-steps done / budget) is below
            this fraction; the last stage also applies beyond it.
        traffic_density: (min, max) dynamic obstacles per km of path in this stage.
        generator: further :class:`RandomScenarioParams` overrides for this stage (e.g.
            ``static_count``, ``team_size``, ``static_lateral_extent``), applied over the
            sampler's own ``generator`` overrides; empty = none.
    """

    until: float
    traffic_density: tuple[float, float]
    generator: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        lo, hi = self.traffic_density
        if not (0.0 < self.until <= 1.0):
            raise ValueError(f"curriculum stage 'until' must be in (0, 1], got {self.until!r}")
        if not (0.0 <= lo <= hi):
            raise ValueError(
                f"curriculum traffic_density must be (min, max) with 0 <= min <= max, got {lo, hi}"
            )


@dataclass(frozen=True)
class ScenarioSampler:
    """Picklable source of training episodes: random scenarios with a density curriculum.

    Attributes:
        seed_range: ``(start, stop)``: generator and env seeds are drawn in ``range(start, stop)``,
            which must not meet the evaluation block.
        generator: overrides of :class:`RandomScenarioParams` fields (plain values; lists are
            turned into tuples).
        curriculum: stages sorted by ``until``; empty = the generator's own ``traffic_density``.
        env_config: keyword arguments of :func:`marine_cas_env.parallel_env` (EnvConfig fields).
    """

    seed_range: tuple[int, int]
    generator: dict[str, Any] = field(default_factory=dict)
    curriculum: tuple[CurriculumStage, ...] = ()
    env_config: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        start, stop = self.seed_range
        if not (isinstance(start, int) and isinstance(stop, int) and 0 <= start < stop):
            raise ValueError(
                f"seed_range must be (start, stop) integers with 0 <= start < stop, got {self.seed_range}"
            )
        check_training_seeds(_evaluation_overlap(range(start, stop)))
        untils = [s.until for s in self.curriculum]
        if untils != sorted(untils):
            raise ValueError(f"curriculum stages must be sorted by 'until', got {untils}")
        for stage in self.curriculum:  # validates the generator and every stage's overrides
            self.params_at(max(stage.until - 1e-9, 0.0))
        self.params_at(0.0)

    def params_at(self, progress: float) -> RandomScenarioParams:
        """Generator ranges at training ``progress`` (fraction of the budget done)."""
        overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in self.generator.items()}
        valid = sorted(f.name for f in fields(RandomScenarioParams))
        unknown = sorted(set(overrides) - set(valid))
        if unknown:
            raise ValueError(f"unknown generator option(s) {unknown}; valid: {valid}")
        params = replace(RandomScenarioParams(), **overrides)
        for stage in self.curriculum:
            if progress < stage.until or stage is self.curriculum[-1]:
                staged = {k: tuple(v) if isinstance(v, list) else v for k, v in stage.generator.items()}
                unknown = sorted(set(staged) - set(valid))
                if unknown:
                    raise ValueError(f"unknown curriculum generator option(s) {unknown}; valid: {valid}")
                return replace(
                    params, **staged, traffic_density=tuple(float(x) for x in stage.traffic_density)
                )
        return params

    @property
    def max_team_size(self) -> int:
        """Largest team the generator can draw, over every curriculum stage."""
        progress = [0.0] + [max(s.until - 1e-9, 0.0) for s in self.curriculum]
        return max(int(self.params_at(p).team_size[1]) for p in progress)

    def sample(self, rng: np.random.Generator, progress: float) -> tuple[Scenario, int]:
        """A training scenario and its env seed, drawn with ``rng`` at training ``progress``."""
        seed = int(rng.integers(self.seed_range[0], self.seed_range[1]))
        return random_scenario(seed, self.params_at(progress), name=f"train_{seed}"), seed

    def observation_space(self) -> spaces.Box:
        """The per-craft observation Box of the envs this sampler makes."""
        return self._probe_env().observation_space("asc_0")

    def observation_layout(self) -> Any:
        """The :class:`~marine_cas_env.env.observation.ObservationLayout` of the envs this sampler makes."""
        return self._probe_env().observation_layout

    def _probe_env(self) -> MarineCASParallelEnv:
        config = {k: v for k, v in self.env_config.items() if k != "max_steps"}
        return parallel_env("paper_fig1", **config)


def _evaluation_overlap(seeds: range) -> Iterable[int]:
    """The seeds of ``seeds`` inside the evaluation block (computed without scanning ``seeds``)."""
    from marine_cas_env.scenarios.suites import EVALUATION_SEED_BLOCK

    lo = max(seeds.start, EVALUATION_SEED_BLOCK.start)
    hi = min(seeds.stop, EVALUATION_SEED_BLOCK.stop)
    return range(lo, hi) if lo < hi else ()


# ---------------------------------------------------------------------------------- env groups


class _Episodes:
    """The vector env's sampler for one :class:`EnvGroup`: the group's curriculum stage applies."""

    def __init__(self, group: EnvGroup) -> None:
        self.group = group
        self.max_team_size = group.max_agents

    def sample(self, rng: np.random.Generator) -> tuple[Scenario, int]:
        return self.group.sampler.sample(rng, self.group.progress)


class EnvGroup:
    """Several parallel envs and their agent slots, stepped in one process.

    The envs live in one :class:`marine_cas_env.vector.MarineCASVectorEnv`, flattened to slots
    by :class:`marine_cas_env.vector.slots.AgentSlots` (the module docstring's semantics).

    Args:
        sampler: source of the episodes.
        env_indices: global indices of the envs (they seed each env's generator).
        max_agents: slots per env.
        seed: base seed.
        stream: extra seed component (a resumed run uses a new stream so it sees new scenarios).
    """

    def __init__(
        self,
        sampler: ScenarioSampler,
        env_indices: Sequence[int],
        max_agents: int,
        seed: int,
        stream: int = 0,
    ) -> None:
        if sampler.max_team_size > max_agents:
            raise ValueError(
                f"the generator draws teams of up to {sampler.max_team_size} craft but max_agents={max_agents}"
            )
        self.sampler = sampler
        self.env_indices = list(env_indices)
        self.max_agents = max_agents
        self.stream = stream
        self.progress = 0.0
        self.venv = MarineCASVectorEnv(
            _Episodes(self), num_envs=len(self.env_indices), max_agents=max_agents, **sampler.env_config
        )
        self.venv.reseed_samplers([self._rng(seed, i) for i in self.env_indices])
        self.slots = AgentSlots(self.venv)
        self.obs_dim = self.slots.obs_dim
        self.n_slots = self.slots.n_slots

    @property
    def envs(self) -> list[MarineCASParallelEnv | None]:
        """The parallel env of each env index (the current episode's)."""
        return self.venv.envs

    def _rng(self, seed: int, env_index: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([int(seed), int(self.stream), int(env_index)]))

    def reseed(self, seeds: Sequence[int | None]) -> None:
        """Re-seed each env's generator (``None`` keeps it); takes effect at the next episode."""
        self.venv.reseed_samplers(
            [None if s is None else self._rng(int(s), self.env_indices[k]) for k, s in enumerate(seeds)]
        )

    def set_progress(self, progress: float) -> None:
        """Training progress in [0, 1] for the curriculum (applies from the next episode)."""
        self.progress = float(progress)

    def reset(self) -> tuple[NDArray[np.float32], list[dict[str, Any]]]:
        """Start a new episode in every env; returns the slot observations and reset infos."""
        return self.slots.reset()

    def step(
        self, actions: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_], list[dict[str, Any]], int]:
        """Step every env with the actions of its live slots.

        Returns:
            observations, rewards, dones and infos per slot, and the number of craft that acted.
        """
        return self.slots.step(actions)

    def get_attr(self, name: str, slots: Sequence[int]) -> list[Any]:
        """Attribute ``name`` of the parallel env hosting each of ``slots`` (local indices)."""
        return [getattr(self.envs[s // self.max_agents], name) for s in slots]

    def set_attr(self, name: str, value: Any, slots: Sequence[int]) -> None:
        """Set attribute ``name`` on the parallel env hosting each of ``slots``."""
        for s in slots:
            setattr(self.envs[s // self.max_agents], name, value)

    def env_method(self, name: str, args: tuple, kwargs: dict, slots: Sequence[int]) -> list[Any]:
        """Call method ``name`` of the parallel env hosting each of ``slots``."""
        return [getattr(self.envs[s // self.max_agents], name)(*args, **kwargs) for s in slots]

    def close(self) -> None:
        """Close every env."""
        self.venv.close()


def _worker(conn: Connection, kwargs: dict[str, Any]) -> None:
    """Worker process: host one :class:`EnvGroup` and answer commands over ``conn``."""
    try:
        group = EnvGroup(**kwargs)
    except Exception:  # reported to the parent, which raises
        conn.send(("error", traceback.format_exc()))
        conn.close()
        return
    conn.send(("ok", group.obs_dim))
    while True:
        try:
            cmd, data = conn.recv()
        except EOFError:
            break
        try:
            if cmd == "step":
                result: Any = group.step(data)
            elif cmd == "reset":
                result = group.reset()
            elif cmd == "reseed":
                result = group.reseed(data)
            elif cmd == "progress":
                group.set_progress(data)
                continue
            elif cmd == "get_attr":
                result = group.get_attr(*data)
            elif cmd == "set_attr":
                result = group.set_attr(*data)
            elif cmd == "env_method":
                result = group.env_method(*data)
            elif cmd == "close":
                group.close()
                conn.send(("ok", None))
                break
            else:
                raise ValueError(f"unknown worker command {cmd!r}")
            conn.send(("ok", result))
        except Exception:
            conn.send(("error", traceback.format_exc()))
    conn.close()


class _RemoteGroup:
    """Parent-side handle of an :class:`EnvGroup` living in a spawned worker process."""

    def __init__(self, ctx: Any, kwargs: dict[str, Any]) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker, args=(child, kwargs), daemon=True)
        self.process.start()
        child.close()
        self.n_slots = len(kwargs["env_indices"]) * kwargs["max_agents"]
        self.max_agents = kwargs["max_agents"]
        self.obs_dim = self._receive()

    def _receive(self) -> Any:
        try:
            status, payload = self.conn.recv()
        except EOFError:
            raise RuntimeError(
                f"env worker process {self.process.pid} died (exit code {self.process.exitcode})"
            ) from None
        if status != "ok":
            raise RuntimeError(f"env worker failed:\n{payload}")
        return payload

    def send(self, cmd: str, data: Any = None) -> None:
        self.conn.send((cmd, data))

    def call(self, cmd: str, data: Any = None) -> Any:
        self.send(cmd, data)
        return self._receive()

    def close(self) -> None:
        if self.process.is_alive():
            try:
                self.call("close")
            except (EOFError, BrokenPipeError, RuntimeError):
                pass
        self.process.join(timeout=10)
        if self.process.is_alive():
            self.process.terminate()


# ---------------------------------------------------------------------------------- the VecEnv


class MultiAgentVecEnv(VecEnv):
    """The agent-flattening VecEnv (see the module docstring).

    Args:
        sampler: source of the training episodes.
        n_envs: number of parallel envs.
        max_agents: slots per env (at least the generator's largest team).
        seed: base seed of the scenario streams.
        n_processes: ``<= 1``: step in this process; ``N > 1``: N spawned worker processes.
        stream: extra seed component (use a new one per resumed run).
        agent_steps: initial value of the craft-decision counter (for resumed runs).
    """

    def __init__(
        self,
        sampler: ScenarioSampler,
        n_envs: int,
        max_agents: int,
        seed: int = 0,
        n_processes: int = 1,
        stream: int = 0,
        agent_steps: int = 0,
    ) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        n_processes = max(1, min(int(n_processes), n_envs))
        self.sampler = sampler
        self.max_agents = int(max_agents)
        self.n_parallel_envs = int(n_envs)
        self.n_processes = n_processes
        self.agent_steps = int(agent_steps)
        self.closed = False
        chunks = [list(c) for c in np.array_split(np.arange(n_envs), n_processes)]
        kwargs = [
            {
                "sampler": sampler,
                "env_indices": [int(i) for i in c],
                "max_agents": self.max_agents,
                "seed": seed,
                "stream": stream,
            }
            for c in chunks
        ]
        self._local: EnvGroup | None = None
        self._remotes: list[_RemoteGroup] = []
        if n_processes == 1:
            self._local = EnvGroup(**kwargs[0])
        else:
            ctx = mp.get_context("spawn")
            self._remotes = [_RemoteGroup(ctx, kw) for kw in kwargs]
        self._slot_counts = [len(c) * self.max_agents for c in chunks]
        self._offsets = np.cumsum([0] + self._slot_counts)
        self._actions: NDArray[np.float32] | None = None
        obs_space = sampler.observation_space()
        act_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        super().__init__(n_envs * self.max_agents, obs_space, act_space)

    # -------------------------------------------------------------- helpers
    def _groups(self) -> list[EnvGroup | _RemoteGroup]:
        return [self._local] if self._local is not None else list(self._remotes)

    def set_progress(self, progress: float) -> None:
        """Training progress in [0, 1] (curriculum stage of the next episodes)."""
        if self._local is not None:
            self._local.set_progress(progress)
        for r in self._remotes:
            r.send("progress", float(progress))

    # -------------------------------------------------------------- VecEnv API
    def reset(self) -> VecEnvObs:
        """Start a new episode in every parallel env (seeds from :meth:`seed` apply here)."""
        per_env = [self._seeds[e * self.max_agents] for e in range(self.n_parallel_envs)]
        if any(s is not None for s in per_env):
            start = 0
            for group, count in zip(self._groups(), self._slot_counts, strict=True):
                n_env = count // self.max_agents
                seeds = per_env[start : start + n_env]
                start += n_env
                if isinstance(group, EnvGroup):
                    group.reseed(seeds)
                else:
                    group.call("reseed", seeds)
        self._reset_seeds()
        self._reset_options()
        obs_parts, info_parts = [], []
        if self._local is not None:
            o, i = self._local.reset()
            obs_parts.append(o)
            info_parts += i
        else:
            for r in self._remotes:
                r.send("reset")
            for r in self._remotes:
                o, i = r._receive()
                obs_parts.append(o)
                info_parts += i
        self.reset_infos = info_parts
        return np.concatenate(obs_parts)

    def step_async(self, actions: np.ndarray) -> None:
        """Send the actions (one row per slot; padded slots' rows are ignored)."""
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        for r, lo, hi in zip(self._remotes, self._offsets[:-1], self._offsets[1:], strict=False):
            r.send("step", self._actions[lo:hi])

    def step_wait(self) -> VecEnvStepReturn:
        """Gather the step results of every slot."""
        assert self._actions is not None, "step_wait() without step_async()"
        if self._local is not None:
            results = [self._local.step(self._actions)]
        else:
            results = [r._receive() for r in self._remotes]
        self._actions = None
        obs = np.concatenate([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos: list[dict[str, Any]] = [i for r in results for i in r[3]]
        self.agent_steps += sum(r[4] for r in results)
        for info, done in zip(infos, dones, strict=True):
            if done and not info.get("padding_end"):
                info["agent_steps"] = self.agent_steps
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Close the envs and stop the workers."""
        if self.closed:
            return
        if self._local is not None:
            self._local.close()
        for r in self._remotes:
            r.close()
        self.closed = True

    def _split(self, indices: VecEnvIndices) -> list[tuple[int, list[int]]]:
        out: list[tuple[int, list[int]]] = []
        for idx in self._get_indices(indices):
            g = int(np.searchsorted(self._offsets, idx, side="right") - 1)
            local = int(idx - self._offsets[g])
            if out and out[-1][0] == g:
                out[-1][1].append(local)
            else:
                out.append((g, [local]))
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the parallel env hosting each slot (``render_mode`` is always None)."""
        if attr_name == "render_mode":
            return [None for _ in self._get_indices(indices)]
        out: list[Any] = []
        groups = self._groups()
        for g, slots in self._split(indices):
            group = groups[g]
            if isinstance(group, EnvGroup):
                out += group.get_attr(attr_name, slots)
            else:
                out += group.call("get_attr", (attr_name, slots))
        return out

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute on the parallel env hosting each slot."""
        groups = self._groups()
        for g, slots in self._split(indices):
            group = groups[g]
            if isinstance(group, EnvGroup):
                group.set_attr(attr_name, value, slots)
            else:
                group.call("set_attr", (attr_name, value, slots))

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the parallel env hosting each slot."""
        out: list[Any] = []
        groups = self._groups()
        for g, slots in self._split(indices):
            group = groups[g]
            if isinstance(group, EnvGroup):
                out += group.env_method(method_name, method_args, method_kwargs, slots)
            else:
                out += group.call("env_method", (method_name, method_args, method_kwargs, slots))
        return out

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """No slot is a Gymnasium env, so none is wrapped."""
        return [False for _ in self._get_indices(indices)]


def unwrap_multi_agent(venv: VecEnv) -> MultiAgentVecEnv:
    """The :class:`MultiAgentVecEnv` under any SB3 VecEnv wrappers."""
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    if not isinstance(venv, MultiAgentVecEnv):
        raise TypeError(f"expected a MultiAgentVecEnv under the wrappers, got {type(venv).__name__}")
    return venv


# ---------------------------------------------------------------------------------- wrappers


def _base_reset_infos(venv: VecEnv) -> list[dict[str, Any]]:
    """``reset_infos`` of the innermost VecEnv (wrappers do not forward them)."""
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return list(venv.reset_infos)


class AgentVecMonitor(VecMonitor):
    """``VecMonitor`` that records only real craft episodes (skips padded pseudo-episodes)."""

    def __init__(
        self, venv: VecEnv, filename: str | None = None, info_keywords: tuple[str, ...] = MONITOR_KEYWORDS
    ) -> None:
        super().__init__(venv, filename=filename, info_keywords=info_keywords)

    def step_wait(self) -> VecEnvStepReturn:
        """Step; at a real episode end add ``info["episode"] = {r, l, t, ...}`` and log a row."""
        obs, rewards, dones, infos = self.venv.step_wait()
        self.episode_returns += rewards
        self.episode_lengths += 1
        new_infos = list(infos)
        for i in np.flatnonzero(dones):
            info = dict(infos[i])
            if not info.get("padding_end"):
                episode_info = {
                    "r": float(self.episode_returns[i]),
                    "l": int(self.episode_lengths[i]),
                    "t": round(time.time() - self.t_start, 6),
                }
                for key in self.info_keywords:
                    episode_info[key] = info.get(key)
                info["episode"] = episode_info
                self.episode_count += 1
                if self.results_writer:
                    self.results_writer.write_row(episode_info)
                new_infos[i] = info
            self.episode_returns[i] = 0
            self.episode_lengths[i] = 0
        return obs, rewards, dones, new_infos


class MaskedVecNormalize(VecNormalize):
    """``VecNormalize`` whose running statistics ignore padded slots.

    Observation statistics are updated only with observations of live craft
    (``info["active"]``), return statistics only with the returns of slots whose craft acted
    (``info["acted"]``); normalisation itself is applied to every slot as usual. With
    ``freeze_obs_stats`` set the observation statistics are held (the critic warm-up of
    ``training/train.py``: a held actor must keep seeing the inputs it was trained on).
    """

    freeze_obs_stats: bool = False

    def reset(self) -> VecEnvObs:
        """Reset; update the observation statistics with the live craft's first observations."""
        obs = self.venv.reset()
        self.old_obs = obs
        self.returns = np.zeros(self.num_envs)
        reset_infos = _base_reset_infos(self.venv)
        active = np.array([bool(i.get("active", True)) for i in reset_infos], dtype=bool)
        if self.training and self.norm_obs and not self.freeze_obs_stats and active.any():
            self.obs_rms.update(obs[active])
        return self.normalize_obs(obs)

    def step_wait(self) -> VecEnvStepReturn:
        """Step, update masked statistics, normalise observations, rewards, terminal observations."""
        obs, rewards, dones, infos = self.venv.step_wait()
        self.old_obs = obs
        self.old_reward = rewards
        active = np.array([bool(i.get("active", True)) for i in infos], dtype=bool)
        acted = np.array([bool(i.get("acted", True)) for i in infos], dtype=bool)
        if self.training and self.norm_obs and not self.freeze_obs_stats and active.any():
            self.obs_rms.update(obs[active])
        obs = self.normalize_obs(obs)
        if self.training:
            self.returns = self.returns * self.gamma + rewards
            if acted.any():
                self.ret_rms.update(self.returns[acted])
        rewards = self.normalize_reward(rewards)
        for idx in np.flatnonzero(dones):
            if "terminal_observation" in infos[idx]:
                infos[idx]["terminal_observation"] = self.normalize_obs(infos[idx]["terminal_observation"])
        self.returns[dones] = 0
        return obs, rewards, dones, infos


class FeatureVecEnv(VecEnvWrapper):
    """Appends :class:`ObservationFeatures` to every slot's observation (and terminal observation)."""

    def __init__(self, venv: VecEnv, features: Any, layout: Any) -> None:
        if venv.observation_space.shape != (layout.size,):
            raise ValueError(
                f"observations of shape {venv.observation_space.shape} do not match the layout's ({layout.size},)"
            )
        self.features = features
        self.layout = layout
        super().__init__(venv, observation_space=features.space(venv.observation_space))

    def reset(self) -> VecEnvObs:
        """Reset and append the features."""
        return self.features.augment(self.venv.reset(), self.layout)

    def step_wait(self) -> VecEnvStepReturn:
        """Step and append the features to the observations and terminal observations."""
        obs, rewards, dones, infos = self.venv.step_wait()
        for idx in np.flatnonzero(dones):
            terminal = infos[idx].get("terminal_observation")
            if terminal is not None:
                infos[idx]["terminal_observation"] = self.features.augment(terminal.reshape(1, -1), self.layout)[0]
        return self.features.augment(obs, self.layout), rewards, dones, infos


class ActionPriorVecEnv(VecEnvWrapper):
    """Executes the policy's actions as residuals on an :class:`~training.action_prior.ActionPrior`.

    Keeps the observations it last returned (the env's own, before features and normalisation:
    wrap it directly around the :class:`MultiAgentVecEnv` or its monitor) and sends
    ``prior.apply(last_obs, actions)`` to the env. After an auto-reset the returned observation
    is the new episode's first, so the next action is a residual on the new episode's prior.
    Padded slots' actions are ignored by the env either way.
    """

    def __init__(self, venv: VecEnv, prior: Any) -> None:
        self.prior = prior
        self._last_obs: NDArray[np.float32] | None = None
        super().__init__(venv)

    def reset(self) -> VecEnvObs:
        """Reset and remember the observations."""
        obs = self.venv.reset()
        self._last_obs = np.asarray(obs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Send ``clip(prior(last observation) + scale * actions, -1, 1)``."""
        if self._last_obs is None:
            raise RuntimeError("step_async() before reset(): the action prior needs an observation")
        self.venv.step_async(self.prior.apply(self._last_obs, actions))

    def step_wait(self) -> VecEnvStepReturn:
        """Step and remember the returned observations."""
        obs, rewards, dones, infos = self.venv.step_wait()
        self._last_obs = np.asarray(obs)
        return obs, rewards, dones, infos
