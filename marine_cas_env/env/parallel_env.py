"""The PettingZoo parallel environment: a team of autonomous surface craft, one agent each."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.sensor import RadarParams
from marine_cas_env.core.world import StepReport, World
from marine_cas_env.env.actions import action_space, decode_actions, encode_action, non_real_problem
from marine_cas_env.env.config import EnvConfig
from marine_cas_env.env.info import (
    broadcasts_array,
    contacts_array,
    mission_entries,
    padded_polygons,
    tracks_array,
)
from marine_cas_env.env.observation import (
    ObservationLayout,
)
from marine_cas_env.env.observe import observation_rows
from marine_cas_env.env.rewards import REWARD_TERMS, RewardInputs, weighted_reward_terms
from marine_cas_env.guidance.path import Path
from marine_cas_env.guidance.projection import Projections, project_many
from marine_cas_env.metrics import EpisodeMetrics
from marine_cas_env.scenarios.builder import build, build_paths
from marine_cas_env.scenarios.registry import get_scenario
from marine_cas_env.scenarios.spec import Scenario
from marine_cas_env.tracking.base import Tracker, TrackEstimate
from marine_cas_env.tracking.registry import TrackerContext, make_tracker, make_tracker_bank

FloatArray = NDArray[np.float64]


def _ids(nearest: NDArray[np.int64] | None, n: int) -> NDArray[np.int64]:
    """A step report's nearest-object indices, or -1 for every craft when it has none."""
    return np.full(n, -1, dtype=np.int64) if nearest is None else nearest


PROJECTION_WINDOW = 60.0
"""Half-width (m of gamma) of the window searched when projecting a craft on its path."""


class MarineCASParallelEnv(ParallelEnv):
    """Cooperative path following in formation with static and moving obstacles.

    **Description.** N autonomous surface craft (agents ``asc_0 ... asc_{N-1}``) follow their
    formation paths p_i(gamma) = p0(gamma) + R(psi0(gamma)) [m_i, d_i] along a nominal path
    while static polygons and non-cooperative vessels cross the route (docs/design.md §§2-3, 7).
    Each craft has its own radar and tracker and hears its teammates' broadcasts.

    **Action space.** ``Box(-1, 1, (2,), float32)`` for every agent: ``a = [a_u, a_r]``,
    surge-speed reference ``u_ref = (a_u + 1) / 2 * u_max`` (m/s) and yaw-rate reference
    ``r_ref = a_r * r_max`` (rad/s, + counter-clockwise), scaled to that craft's limits
    (:mod:`marine_cas_env.env.actions`). The references are held for the decision period and
    followed through the craft's dynamics (first-order lags by default, or the Otter model).
    Actions with NaN/inf, the wrong shape, or (by default) outside [-1, 1] raise ``ValueError``.

    **Observation space.** A float32 vector of ``18 + 8 K + 6 M + S`` entries (K obstacle slots,
    M teammate slots, S sectors; 92 with the defaults K=5, M=3, S=16). The full table, with
    index, meaning, unit and range, is in :mod:`marine_cas_env.env.observation` and printed by
    ``env.observation_layout.table()``. Summary with the defaults:

    =========  ==================================================================  ============
    index      meaning (unit)                                                      range
    =========  ==================================================================  ============
    0-2        surge u (m/s), sway v (m/s), yaw rate r (rad/s)                     +-10, +-10, +-2
    3-4        previous action a_u, a_r                                            [-1, 1]
    5-7        own u_max (m/s), r_max (rad/s), radius (m)                          bounded
    8          cross-track error e, + = port of own path (m)                       +-200
    9-10       sin, cos of heading minus path heading                              [-1, 1]
    11-12      curvature at gamma and 20 m ahead (1/m)                             +-1
    13-14      remaining length L - gamma (m), progress gamma / L                  [0, 5000], [-0.5, 1.5]
    15         coordination error sum_j (gamma_i - gamma_j) over broadcasts (m)   +-1000
    16-17      mission speed v_L (m/s), path speed factor h_i                      [0, 20], [0, 5]
    18-57      5 x tracked obstacle: body position (m), relative body velocity     see table
               (m/s), radius (m), DCPA (m), TCPA (s), present
    58-75      3 x teammate (from broadcasts): body position (m), relative body    see table
               velocity (m/s), gamma lead (m), present
    76-91      16 static-obstacle range sectors, CCW from the bow (m)              [0, sector_range]
    =========  ==================================================================  ============

    Tracked-obstacle features come from the craft's own tracker (``tracker`` config:
    ``"imm"``, the batched IMM of EKFs of docs/design.md §4.1, by default; ``"imm_filterpy"``, ``"kf"``
    (constant velocity) and ``"truth"`` for ablations). No feature
    uses obstacle ground truth unless ``tracker="truth"``.

    **What a policy may also read (``infos[agent]``).** A flat dict of numbers and fixed-shape
    numpy arrays (the same keys and shapes at reset and at every step; ``docs/infos.md`` has the
    table): ``"time"``, ``"own_state"`` [x, y, heading, u, v, r], ``"gamma"``, ``"gamma_dot"``,
    ``"cross_track"``; the padded arrays ``"radar_contacts"`` (this step's raw fixes),
    ``"tracks"`` (the env tracker's estimates), ``"broadcasts"`` (latest message per teammate),
    ``"static_seen"`` / ``"static_vertices"`` / ``"static_vertex_counts"`` (the polygons seen so
    far); the ``"mission_*"`` entries (nominal waypoints and fillets, formation offsets, mission
    speed, own vessel parameters); and the step outcome: ``"collision"``, ``"collision_kind"``,
    ``"clearance"``, ``"finished"``, ``"mission_completed"`` and one ``"reward_<term>"`` per
    weighted reward term. :func:`marine_cas_env.env.info.info_view` decodes them into objects
    (``view["mission"].path``, ``view["tracks"]``, ...).

    **Rewards.** ``sum_k w_k term_k`` over the named terms progress, cross_track, formation,
    collision, near_miss, control_effort (:mod:`marine_cas_env.env.rewards`), weights in the
    ``reward_weights`` config; each weighted term is reported in ``infos[agent]["reward_<term>"]``.

    **Starting state.** Each craft on its formation path at its ``start_gamma``, heading along
    it at the mission speed (times the path speed factor), plus the scenario's optional jitter
    drawn from the seeded generator.

    **Episode end.**
    * Termination (collision): a craft touches an obstacle, a polygon or a teammate. With
      ``collision_ends="all"`` (default) every agent terminates; ``"agent"`` terminates only the
      colliding craft (it is removed from the world); ``"none"`` never terminates.
    * Termination (mission complete): every remaining craft has gamma_i >= L - goal_tolerance.
    * Truncation: the step limit (``max_steps``, default the scenario's).

    **Missing actions.** With ``missing_action="hold"`` (default) a live agent absent from the
    action dict keeps its previous references (zero-order hold; at the first step the mission
    speed and zero yaw rate); ``"raise"`` makes that an error. Actions for unknown or dead
    agents always raise ``ValueError``.

    **Arguments.** ``parallel_env(scenario="paper_fig1", render_mode=None, **config)`` with
    ``scenario`` a registered name or a :class:`Scenario`, and config keys the fields of
    :class:`~marine_cas_env.env.config.EnvConfig`. ``reset(seed=...)`` seeds everything (a
    :class:`numpy.random.SeedSequence` spawns independent streams for the scenario jitter,
    radar, communication and trackers); no global RNG is touched.
    """

    metadata = {
        "name": "marine_cas_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(
        self,
        scenario: str | Scenario = "paper_fig1",
        render_mode: str | None = None,
        *,
        _paths: tuple[Path, tuple[Path, ...]] | None = None,
        **config: Any,
    ) -> None:
        # ``_paths`` (internal): the scenario's built paths, shared read-only between the envs of
        # one scenario in a vector env (they depend only on the path and the formation offsets).
        if isinstance(scenario, str):
            scenario = get_scenario(scenario)
        elif not isinstance(scenario, Scenario):
            raise TypeError(
                f"scenario must be a registered name or a Scenario, got {type(scenario).__name__}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.config = EnvConfig.from_kwargs(**config)
        self.scenario = self._apply_overrides(scenario, self.config)
        self.render_mode = render_mode
        n = self.scenario.n_vessels
        self.possible_agents = [f"asc_{i}" for i in range(n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.max_steps = self.config.max_steps or self.scenario.max_steps
        self.observation_layout = ObservationLayout(
            self.config.n_obstacle_slots,
            self.config.n_teammate_slots,
            self.config.n_sectors,
            self.config.sector_range,
        )
        obs_space = self.observation_layout.space()
        act_space = action_space()
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self._paths = build_paths(self.scenario) if _paths is None else _paths
        self.nominal_path: Path = self._paths[0]
        self.vessel_paths: tuple[Path, ...] = self._paths[1]
        d = len(self.scenario.dynamic_obstacles)
        self._state_size = 9 * n + 6 * d + 1
        self.state_space = spaces.Box(-np.inf, np.inf, shape=(self._state_size,), dtype=np.float32)
        nominal_waypoints = np.array(self.scenario.path.waypoints, dtype=float)
        fillet_radii = np.broadcast_to(
            np.asarray(self.scenario.path.fillet_radius, dtype=float), (max(len(nominal_waypoints) - 2, 0),)
        )
        self._mission_entries = {
            a: mission_entries(
                index=i,
                waypoints=nominal_waypoints,
                fillet_radii=fillet_radii,
                along_offset=spec.along_offset,
                lateral_offset=spec.lateral_offset,
                mission_speed=self.scenario.mission_speed,
                vessel=spec.params,
                goal_tolerance=self.scenario.goal_tolerance,
                decision_period=self.scenario.decision_period,
                sensor_range=self.scenario.radar.max_range,
                sensor_sigma=self.scenario.radar.noise_sigma,
                path_length=self.vessel_paths[i].length,
            )
            for i, (a, spec) in enumerate(zip(self.possible_agents, self.scenario.vessels, strict=True))
        }
        self._world: World | None = None
        self._master_rng: np.random.Generator | None = None
        # Batched use (marine_cas_env.vector): no EpisodeMetrics, and the step outcome as
        # per-craft arrays in ``outcome`` instead of per-agent info dicts (docs/vector_env.md §5).
        self._lean = False
        self.outcome: dict[str, Any] = {}
        # Vector env: the env's tracker bank is a slice of one bank shared by all envs
        # (``(context, n) -> bank`` or None; marine_cas_env.vector).
        self._bank_factory: Any = None
        self._batched_sensing = False
        self._bank: Any = None
        self._track_lists: list[list[TrackEstimate]] | None = []
        self.agents: list[str] = []
        self._overlays: dict[str, object] = {}
        self._renderer: Any = None

    # ------------------------------------------------------------------ construction helpers
    @staticmethod
    def _apply_overrides(scenario: Scenario, config: EnvConfig) -> Scenario:
        radar = scenario.radar
        radar_changes = {
            k: v
            for k, v in (
                ("noise_sigma", config.radar_noise_sigma),
                ("max_range", config.radar_range),
                ("detection_probability", config.detection_probability),
            )
            if v is not None
        }
        if radar_changes:
            radar = RadarParams(**{**radar.__dict__, **radar_changes})
        vessels = scenario.vessels
        if config.dynamics is not None:
            vessels = tuple(replace(v, params=replace(v.params, dynamics=config.dynamics)) for v in vessels)
        return replace(scenario, radar=radar, vessels=vessels)

    def observation_space(self, agent: str) -> spaces.Box:
        """The (cached, identical) observation Box of ``agent``."""
        return self.observation_spaces[self._check_agent_id(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """The (cached, identical) action Box of ``agent``."""
        return self.action_spaces[self._check_agent_id(agent)]

    def _check_agent_id(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        """Start an episode; ``seed`` makes everything that follows reproducible."""
        if seed is not None or self._master_rng is None:
            self._master_rng = np.random.default_rng(seed)
        episode_seq = np.random.SeedSequence(int(self._master_rng.integers(0, 2**63 - 1)))
        scen_seq, radar_seq, comms_seq, tracker_seq = episode_seq.spawn(4)
        self._radar_rng = np.random.default_rng(radar_seq)
        self._comms_rng = np.random.default_rng(comms_seq)
        built = build(self.scenario, np.random.default_rng(scen_seq), paths=self._paths)
        self._world = world = built.world
        world.reset(built.initial_eta, built.initial_nu)
        n = world.n
        self.agents = list(self.possible_agents)
        self._alive = np.ones(n, dtype=bool)
        self._steps = 0
        self._path_length = np.array([p.length for p in self.vessel_paths])
        self._own_limits = np.array(
            [(v.params.max_speed, v.params.max_yaw_rate, v.params.radius) for v in self.scenario.vessels]
        )
        self._gamma = np.array(
            [
                p.project(world.eta[i, :2], s_hint=spec.start_gamma, window=PROJECTION_WINDOW).s
                for i, (p, spec) in enumerate(zip(self.vessel_paths, self.scenario.vessels, strict=True))
            ]
        )
        self._gamma_dot = np.full(n, self.scenario.mission_speed)
        self._action = np.stack(
            [
                encode_action(
                    v.params,
                    self.scenario.mission_speed * float(self.vessel_paths[i].speed_factor(self._gamma[i])),
                    0.0,
                )
                for i, v in enumerate(self.scenario.vessels)
            ]
        ).astype(float)
        self._prev_action = self._action.copy()
        context = TrackerContext(
            sensor_range=self.scenario.radar.max_range,
            measurement_sigma=self.scenario.radar.noise_sigma,
            truth=lambda t: world.obstacle_states(t),
        )
        tracker_rngs = [np.random.default_rng(s) for s in tracker_seq.spawn(n)]
        # One filter bank for all craft where the tracker has one (same tracks per craft, one
        # batched filter call per step); otherwise one tracker object per craft.
        self._bank = (
            make_tracker_bank(self.config.tracker, context, n)
            if self._bank_factory is None
            else self._bank_factory(context, n)
        )
        self._trackers: list[Tracker] = (
            [] if self._bank is not None else [make_tracker(self.config.tracker, context) for _ in range(n)]
        )
        for tracker, rng in zip(self._trackers, tracker_rngs[: len(self._trackers)], strict=True):
            tracker.reset(rng)
        self._schedule_start = float(np.mean(self._gamma))
        if not self._lean:
            self.metrics = EpisodeMetrics(agents=tuple(self.possible_agents), dt=world.dt)
            self.metrics.start(
                self._gamma,
                world=world,
                paths=self.vessel_paths,
                mission_speed=self.scenario.mission_speed,
                nominal_time=float(
                    (self.nominal_path.length - self.scenario.goal_tolerance - self._schedule_start)
                    / self.scenario.mission_speed
                ),
            )
        self._mission_completed = False
        self._static_vertices, self._static_counts = padded_polygons(
            [o.vertices for o in world.static_obstacles]
        )
        self._overlays = {}
        self._update_path_state()
        self._gamma_dot = np.full(n, self.scenario.mission_speed)
        self._sense_and_communicate()
        observations = self._observations(self.agents)
        infos = self._infos(self.agents, report=None) if not self._lean else self._outcome(None)
        if self.render_mode == "human":
            self.render()
        return observations, infos

    # ------------------------------------------------------------------ step
    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Advance one decision period for all live agents (PettingZoo parallel API)."""
        if self._world is None:
            raise RuntimeError("step() called before reset(); call env.reset(seed=...) first")
        if not self.agents:
            # As PettingZoo's aec_to_parallel envs do: stepping a finished episode is a no-op.
            if actions:
                raise ValueError(
                    f"actions for {sorted(actions)} after the episode ended (no live agents); call reset()"
                )
            return {}, {}, {}, {}, {}
        u_ref, r_ref = self._begin_step(actions)
        inputs = self._after_world_step(self._world.step(u_ref, r_ref))
        self._after_rewards(*weighted_reward_terms([inputs], self.config.reward_weights)[0])
        return self._end_step(observation_rows([self])[0])

    def _begin_step(self, actions: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        """First part of :meth:`step`: check and take the actions; returns the world's (u_ref, r_ref)."""
        self._validate_actions(actions)
        for a in self.agents:
            if a in actions:
                # Saturated to [-1, 1] (np.minimum/maximum: np.clip's values, less call overhead).
                self._action[self._index[a]] = np.minimum(
                    np.maximum(np.asarray(actions[a], dtype=float).reshape(2), -1.0), 1.0
                )
        return self._references()

    def _begin_step_rows(self, actions: NDArray[np.floating]) -> tuple[FloatArray, FloatArray]:
        """The vector env's :meth:`_begin_step`: the actions as (n, 2) rows, checked by the vector
        env (rows of craft that are gone are ignored). The vector env then steps the worlds of
        all its envs at once (:func:`~marine_cas_env.core.world_batch.step_worlds`)."""
        live = self._alive
        # Saturated to [-1, 1] (np.minimum/maximum: np.clip's values, less call overhead).
        self._action[live] = np.minimum(np.maximum(np.asarray(actions, dtype=float)[live], -1.0), 1.0)
        return self._references()

    def _references(self) -> tuple[FloatArray, FloatArray]:
        """Note the step's start (acting agents, gamma, schedule); the actions decoded to (u_ref, r_ref)."""
        world = self._world
        assert world is not None
        self._step_start = (list(self.agents), self._gamma.copy(), self._schedule(world.time))
        return decode_actions(self._action, world.max_speed, world.max_yaw_rate)

    def _after_world_step(self, report: StepReport, projections: Projections | None = None) -> RewardInputs:
        """Second part of :meth:`step`: path state and metrics; returns the reward terms' inputs.

        Then the rewards (:func:`~marine_cas_env.env.rewards.weighted_reward_terms`),
        :meth:`_after_rewards` (episode ends, sensing, comms), the observation
        (:func:`~marine_cas_env.env.observe.observation_rows`) and :meth:`_end_step`; the
        vector env runs each of these batched over all its envs.
        """
        world = self._world
        assert world is not None
        acting, gamma_before, schedule_before = self._step_start
        self._steps += 1
        self._update_path_state(projections)
        collided = report.collided & self._alive
        clearance = np.minimum(
            np.minimum(report.clearance_obstacle, report.clearance_static), report.clearance_vessel
        )
        cross_track = self._cross_track
        if not self._lean:
            self.metrics.record_step(
                collided,
                report.clearance_obstacle,
                report.clearance_static,
                report.clearance_vessel,
                report.distance_travelled,
                self._gamma,
                cross_track,
                self._alive,
                kinds=(report.collided_obstacle, report.collided_static, report.collided_vessel),
                hit_ids=(
                    _ids(report.nearest_obstacle, world.n),
                    _ids(report.nearest_static, world.n),
                    _ids(report.nearest_vessel, world.n),
                ),
                time=world.time,
            )
        inputs = RewardInputs(
            gamma_before=gamma_before,
            gamma_after=self._gamma,
            cross_track=cross_track,
            collided=collided,
            clearance=clearance,
            action=self._action,
            previous_action=self._prev_action,
            active=self._alive,
            mission_speed=self.scenario.mission_speed,
            dt=world.dt,
            near_miss_distance=self.config.near_miss_distance,
            schedule_before=schedule_before,
            schedule_after=self._schedule(world.time),
            clearance_polygon=report.clearance_static,
            clearance_vessel=report.clearance_obstacle,
            clearance_teammate=report.clearance_vessel,
            clearance_distance=self.config.clearance_distance,
        )
        self._step_report = (report, collided, clearance)
        return inputs

    def _after_rewards(self, terms: dict[str, FloatArray], total: FloatArray) -> None:
        """Third part of :meth:`step`, given this step's weighted reward terms and their sum."""
        world = self._world
        assert world is not None
        report, collided, clearance = self._step_report
        self._prev_action = self._action.copy()
        # Episode end.
        terminated = np.zeros(world.n, dtype=bool)
        if self.config.collision_ends == "all" and collided.any():
            terminated[:] = True
        elif self.config.collision_ends == "agent":
            terminated |= collided
        finished = self._gamma >= self._path_length - self.scenario.goal_tolerance
        survivors = self._alive & ~terminated
        if survivors.any() and finished[survivors].all():
            self._mission_completed = True
            if not self._lean:
                self.metrics.complete(world.time)
            terminated[:] = True
        truncated = self._steps >= self.max_steps
        if not self._batched_sensing:  # else the vector env scans all its envs' radars at once
            # (scan_worlds), updates the banks and calls _track_and_broadcast
            self._sense_and_communicate()
        self._step_state = (report, terms, total, clearance, collided, terminated, truncated, finished)

    def _end_step_rows(
        self, obs: NDArray[np.float32]
    ) -> tuple[NDArray[np.bool_], NDArray[np.float32], FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
        """Last part of :meth:`step` with per-craft rows (the vector env's form of :meth:`_end_step`).

        Records the step's infos (lean mode: the outcome arrays), retires the craft whose episode
        ended, and returns ``(acting, obs, rewards, terminated, truncated)``, one row per craft;
        only the ``acting`` rows (the craft that acted this step) are meaningful.
        """
        world = self._world
        assert world is not None
        acting = self._alive.copy()  # the live craft = the agents that acted
        report, terms, total, clearance, collided, terminated, truncated, finished = self._step_state
        trunc = ~terminated & truncated
        if self._lean:
            self._step_infos = self._outcome(report, terms, clearance, finished)
        else:
            self._step_infos = self._infos(
                self._step_start[0], report=report, terms=terms, clearance=clearance, finished=finished
            )
        gone = acting & (terminated | trunc)
        if self.config.collision_ends == "agent":
            world.deactivate(collided)
        if gone.any():
            self._alive[gone] = False
            self.agents = [a for a in self.agents if not gone[self._index[a]]]
        return acting, obs, total, terminated, trunc

    def _end_step(self, obs: NDArray[np.float32]) -> tuple[dict, dict, dict, dict, dict]:
        """Last part of :meth:`step`, given every craft's observation rows (n, obs_dim): the
        per-agent dicts of :meth:`_end_step_rows`."""
        acting = self._step_start[0]
        _, obs, total, terminated, trunc = self._end_step_rows(obs)
        index = self._index
        observations = {a: obs[index[a]] for a in acting}
        rewards = {a: float(total[index[a]]) for a in acting}
        terminations = {a: bool(terminated[index[a]]) for a in acting}
        truncations = {a: bool(trunc[index[a]]) for a in acting}
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, self._step_infos

    def _schedule(self, time: float) -> FloatArray:
        """The coordinated schedule ``gamma_s(t) = gamma_s(0) + v_L t`` of every craft (m).

        ``gamma_s(0)`` is the team's mean starting path parameter, so the schedule is the team
        sailing in formation at the mission speed from where it started.
        """
        return np.full(len(self._gamma), self._schedule_start + self.scenario.mission_speed * time)

    def _validate_actions(self, actions: dict[str, Any]) -> None:
        if not isinstance(actions, dict):
            raise TypeError(
                f"actions must be a dict {{agent_id: array of shape (2,)}}, got {type(actions).__name__}"
            )
        live = set(self.agents)
        for agent, action in actions.items():
            if agent not in self._index:
                raise ValueError(f"action for unknown agent {agent!r}; agents are {self.possible_agents}")
            if agent not in live:
                raise ValueError(
                    f"action for agent {agent!r}, which is no longer live; live agents are {self.agents}"
                )
            bad_type = non_real_problem(action)
            if bad_type is not None:
                raise ValueError(
                    f"action for {agent!r} holds {bad_type}; expected shape (2,) of real numbers "
                    "(float or int; not bool, str or complex) = [surge, yaw-rate] in [-1, 1]"
                )
            a = np.asarray(action, dtype=float)
            if a.shape not in ((2,), (1, 2)):
                raise ValueError(
                    f"action for {agent!r} has shape {a.shape}; expected shape (2,) = [surge, yaw-rate] in [-1, 1]"
                )
            values = a.ravel().tolist()
            if not all(math.isfinite(v) for v in values):
                raise ValueError(
                    f"action for {agent!r} contains NaN or inf: {a.tolist()}; expected finite values in [-1, 1]"
                )
            if self.config.out_of_bounds == "raise" and any(abs(v) > 1.0 + 1e-6 for v in values):
                raise ValueError(
                    f"action for {agent!r} is {a.tolist()}, outside the action space [-1, 1]^2 "
                    "(pass out_of_bounds='clip' to clip instead)"
                )
        missing = [a for a in self.agents if a not in actions]
        if missing and self.config.missing_action == "raise":
            raise ValueError(f"no action for live agent(s) {missing} (missing_action='raise')")

    # ------------------------------------------------------------------ state updates
    def _update_path_state(self, projections: Projections | None = None) -> None:
        """Each craft's path parameter and path frame after the step (the vector env passes the
        ``projections`` of all its envs' craft, made by one :func:`project_many` call)."""
        world = self._world
        assert world is not None
        if projections is None:
            projections = project_many(self.vessel_paths, world.eta[:, :2], self._gamma, PROJECTION_WINDOW)
        gamma = projections.s.copy()
        self._gamma_dot = (gamma - self._gamma) / world.dt
        self._gamma = gamma
        self._cross_track = projections.cross_track.copy()
        self._heading_error = world.eta[:, 2] - projections.heading
        self._curvature = projections.curvature.copy()
        self._speed_factor = projections.speed_factor.copy()

    def _sense_and_communicate(self) -> None:
        """Radar scan, tracker update, then the broadcasts (the lone env's order, also at reset)."""
        self._scan()
        if self._bank is not None:
            world = self.world
            self._bank.update(world.time, self._contacts, world.eta[:, :2], self._alive)
        self._track_and_broadcast()

    def _scan(self) -> None:
        """This step's radar contacts of every craft (the vector env then updates all envs' banks at once)."""
        world = self._world
        assert world is not None
        self._contacts: list[list[RadarContact]] = world.scan_radar(self._radar_rng)

    def _track_and_broadcast(self) -> None:
        """Trackers without a bank are updated here; every craft's tracks are read; broadcasts sent."""
        world = self._world
        assert world is not None
        if self._bank is not None:
            # Built on first read (_tracks): the vector env's observations read the bank's arrays.
            self._track_lists = None
        else:
            for i, tracker in enumerate(self._trackers):
                if self._alive[i]:
                    tracker.update(world.time, self._contacts[i], world.eta[i, :2])
            self._track_lists = [tracker.tracks() for tracker in self._trackers]
        world.exchange_broadcasts(self._gamma, self._gamma_dot, self._comms_rng)

    @property
    def _tracks(self) -> list[list[TrackEstimate]]:
        """Every craft's track estimates after this step's sensing (from a bank: built on first
        read, from its state as of the step's tracker update, which is the bank's state until the
        next update)."""
        if self._track_lists is None:
            bank = self._bank
            self._track_lists = [bank.tracks(i) for i in range(self.world.n)]
        return self._track_lists

    # ------------------------------------------------------------------ observations and infos
    def _observations(self, agents: list[str]) -> dict[str, NDArray[np.float32]]:
        """The observations of ``agents`` (:func:`~marine_cas_env.env.observe.observation_rows` of this env)."""
        obs = observation_rows([self])[0]
        return {a: obs[self._index[a]] for a in agents}

    def _outcome_basics(
        self, report: StepReport | None, clearance: FloatArray | None, finished: NDArray[np.bool_] | None
    ) -> tuple[NDArray[np.int64], FloatArray, NDArray[np.bool_]]:
        """Collision kind (0 none, 1 obstacle, 2 static, 3 vessel), clearance and finished per craft."""
        n = self.world.n
        if report is None:
            kind = np.zeros(n, dtype=np.int64)
            clearance = np.full(n, np.inf)
            finished = self._gamma >= self._path_length - self.scenario.goal_tolerance
        else:
            kind = np.where(
                report.collided_obstacle, 1, np.where(report.collided_static, 2, np.where(report.collided_vessel, 3, 0))
            )
        assert clearance is not None and finished is not None
        return kind, clearance, finished

    def _outcome(
        self,
        report: StepReport | None,
        terms: dict[str, FloatArray] | None = None,
        clearance: FloatArray | None = None,
        finished: NDArray[np.bool_] | None = None,
    ) -> dict[str, dict[str, Any]]:
        """Lean mode: the scalar entries of the infos as per-craft arrays in ``self.outcome``.

        The values are those of :meth:`_infos` (docs/infos.md), row i for craft ``asc_i``;
        returns an empty infos dict.
        """
        world = self.world
        kind, clearance, finished = self._outcome_basics(report, clearance, finished)
        out: dict[str, Any] = {
            "time": float(world.time),
            "own_state": np.concatenate([world.eta, world.nu], axis=1),
            "gamma": self._gamma.copy(),
            "gamma_dot": self._gamma_dot.copy(),
            "cross_track": self._cross_track.copy(),
            "mission_completed": bool(self._mission_completed),
            "collision": kind > 0,
            "collision_kind": kind,
            "clearance": np.asarray(clearance, dtype=float).copy(),
            "finished": np.asarray(finished, dtype=bool).copy(),
        }
        n = world.n
        for name in REWARD_TERMS:
            out[f"reward_{name}"] = np.zeros(n) if terms is None else np.asarray(terms[name], dtype=float)
        self.outcome = out
        return {}

    def _infos(
        self,
        agents: list[str],
        report: StepReport | None,
        terms: dict[str, FloatArray] | None = None,
        clearance: FloatArray | None = None,
        finished: NDArray[np.bool_] | None = None,
    ) -> dict[str, dict[str, Any]]:
        """Per-agent infos in the flat format of :mod:`marine_cas_env.env.info` (``docs/infos.md``).

        Reset infos carry the same keys as step infos: the step-outcome entries are zeros there.
        """
        world = self._world
        assert world is not None
        n = world.n
        capacity = len(self.scenario.dynamic_obstacles)
        kind, clearance, finished = self._outcome_basics(report, clearance, finished)
        out: dict[str, dict[str, Any]] = {}
        for a in agents:
            i = self._index[a]
            seen = world.static_seen[i]
            info: dict[str, Any] = {
                "time": float(world.time),
                "own_state": np.concatenate([world.eta[i], world.nu[i]]),
                "gamma": float(self._gamma[i]),
                "gamma_dot": float(self._gamma_dot[i]),
                "cross_track": float(self._cross_track[i]),
                "radar_contacts": contacts_array(self._contacts[i], capacity),
                "tracks": tracks_array(self._tracks[i], capacity),
                "broadcasts": broadcasts_array(world.comms.inbox[i], n),
                "static_seen": seen.copy(),
                "static_vertices": np.where(seen[:, None, None], self._static_vertices, 0.0),
                "static_vertex_counts": np.where(seen, self._static_counts, 0),
                # Fresh copies: callers may keep or modify what they are given (Gymnasium's rule).
                **{k: v.copy() if isinstance(v, np.ndarray) else v for k, v in self._mission_entries[a].items()},
                "mission_completed": bool(self._mission_completed),
                "collision": bool(kind[i] > 0),
                "collision_kind": int(kind[i]),
                "clearance": float(clearance[i]),
                "finished": bool(finished[i]),
            }
            for name in REWARD_TERMS:
                info[f"reward_{name}"] = 0.0 if terms is None else float(terms[name][i])
            out[a] = info
        return out

    # ------------------------------------------------------------------ centralised state
    def state(self) -> NDArray[np.float32]:
        """Global state for centralised critics (ground truth; not for decentralised policies).

        Layout: per craft [x, y, cos psi, sin psi, u, v, r, gamma / L, alive] (9 N), per dynamic
        obstacle [x, y, cos theta, sin theta, v, omega] (6 D), then t / (max_steps dt).
        """
        if self._world is None:
            raise RuntimeError("state() called before reset()")
        world = self._world
        craft = np.column_stack(
            [
                world.eta[:, :2],
                np.cos(world.eta[:, 2]),
                np.sin(world.eta[:, 2]),
                world.nu,
                self._gamma / self._path_length,
                self._alive.astype(float),
            ]
        )
        obs = world.obstacle_states()
        obstacles = np.column_stack([obs[:, :2], np.cos(obs[:, 2]), np.sin(obs[:, 2]), obs[:, 3], obs[:, 4]])
        t = np.array([world.time / (self.max_steps * world.dt)])
        return np.concatenate([craft.ravel(), obstacles.ravel(), t]).astype(np.float32)

    # ------------------------------------------------------------------ rendering
    @property
    def world(self) -> World:
        """The simulation world (ground truth; for rendering, metrics and tests, not policies)."""
        if self._world is None:
            raise RuntimeError("the env has no world before reset()")
        return self._world

    def tracks(self, agent: str) -> list:
        """The env tracker's current estimates for ``agent`` (what its observation is built from)."""
        return self._tracks[self._index[self._check_agent_id(agent)]]

    @property
    def overlays(self) -> dict[str, object]:
        """The overlays last set by :meth:`set_overlays`."""
        return self._overlays

    def set_overlays(self, overlays: dict[str, object]) -> None:
        """Drawings a policy supplies for the next frames, keyed by agent id.

        Each value is a :class:`marine_cas_env.rendering.overlay.Overlay`.
        """
        self._overlays = dict(overlays)

    def render(self) -> NDArray[np.uint8] | None:
        """Draw the scene: an HxWx3 uint8 array (``rgb_array``) or a window (``human``)."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'human'"
            )
            return None
        if self._world is None:
            raise RuntimeError("render() called before reset()")
        from marine_cas_env.rendering.renderer import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.config.render_size, human=self.render_mode == "human")
        frame = self._renderer.draw(self)
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Release the renderer's figure."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def parallel_env(
    scenario: str | Scenario = "paper_fig1", render_mode: str | None = None, **config: Any
) -> MarineCASParallelEnv:
    """Create the parallel env (see :class:`MarineCASParallelEnv` for the arguments)."""
    return MarineCASParallelEnv(scenario=scenario, render_mode=render_mode, **config)
