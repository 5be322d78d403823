"""The paper's Figs. 5, 6 (prediction and virtual obstacle) and 7 (bottleneck), reproduced.

* Fig. 5: the harmonic potential field of a cluttered scene, with streamlines to the goal.
* Fig. 6 (prediction): ``paper_fig6`` with the ``cas`` policy, frozen at its first re-planning
  decision: the IMM's predicted trajectory of the turning target, the conflict sweep over
  ``[t_i, t_f]``, the static virtual obstacle, the re-planned local path; and the whole run.
* Fig. 7: ``paper_fig7`` with ``cas``: the team's trajectories through the bottleneck and the
  formation error (gamma spread) against time, with path following's collision for contrast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def figure5(out: Path) -> list[Path]:
    """The field and streamlines of :func:`~marine_cas_env.cas.potential_field.fig5_scene`."""
    from marine_cas_env.cas.potential_field import HarmonicField, fig5_scene, plot_field

    real, inflated, goal, starts = fig5_scene()
    field = HarmonicField(inflated, goal)
    path = out / "fig5_potential_field.png"
    plot_field(field, path, real, starts=starts)
    return [path]


def _run(
    scenario: str, policy_name: str, seed: int, stop: Any = None
) -> tuple[Any, Any, list[float], list[float]]:
    import marine_cas_env
    from baselines import make_policy

    env = marine_cas_env.parallel_env(scenario)
    policy = make_policy(policy_name, env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    times: list[float] = []
    spreads: list[float] = []
    while env.agents:
        actions = policy.act(obs, infos)
        if stop is not None and stop(policy):
            break
        obs, _, _, _, infos = env.step(actions)
        if infos:
            g = [i["gamma"] for i in infos.values()]
            times.append(env.world.time)
            spreads.append(max(g) - min(g))
    return env, policy, times, spreads


def figure6_prediction(out: Path, seed: int = 0) -> list[Path]:
    """Fig. 6 with the CAS's prediction, static virtual obstacle and re-planned path."""
    from marine_cas_env.atomic_io import atomic_path
    from marine_cas_env.rendering.plots import plot_trajectories

    fig = prediction_figure(seed)
    first = out / "fig6_prediction.png"
    with atomic_path(first) as tmp:
        fig.savefig(tmp)
    env_full, _, _, _ = _run("paper_fig6", "cas", seed)
    second = plot_trajectories(env_full, out / "fig6_cas_run.png", title="paper_fig6 with the CAS")
    return [first, second]


def prediction_figure(seed: int = 0) -> Any:
    """The matplotlib Figure of Fig. 6 (prediction), frozen at the CAS's first re-plan."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon as PolygonPatch

    def replanning(policy: Any) -> bool:
        ctrl = policy.controller("asc_0")
        return ctrl is not None and ctrl.maneuver is not None and ctrl.maneuver.kind == "replan"

    env, policy, _, _ = _run("paper_fig6", "cas", seed, stop=replanning)
    ctrl = policy.controller("asc_0")
    t = env.world.time
    fig = Figure(figsize=(9, 6.5), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    path_pts, _ = env.vessel_paths[0].resampled(2.0)
    ax.plot(path_pts[:, 0], path_pts[:, 1], color="#888888", lw=1, label="ASC path")
    trail = env.world.trail[:, 0]
    ax.plot(trail[:, 0], trail[:, 1], color="#1f77b4", lw=2, label="ASC so far")
    truth = env.world.fleet.states_at(np.arange(0.0, t + 0.5, 1.0))[:, 0, :2]
    ax.plot(truth[:, 0], truth[:, 1], "k", lw=1.5, label="target so far (truth)")
    future = env.world.fleet.states_at(np.arange(t, t + 80.0, 1.0))[:, 0, :2]
    ax.plot(future[:, 0], future[:, 1], "k:", lw=1, label="target's future (truth)")
    maneuver = ctrl.maneuver
    for p in ctrl.last_predictions:
        if p.track_id != 0:
            continue
        ax.plot(
            p.obstacle_positions[:, 0],
            p.obstacle_positions[:, 1],
            "--",
            color="#d62728",
            lw=1.5,
            label=f"IMM prediction over the window ({p.delta:.0f} s)",
        )
        if p.collision:
            sweep = p.conflict_obstacle_positions
            ax.plot(
                sweep[:, 0],
                sweep[:, 1],
                color="#d62728",
                lw=4,
                alpha=0.5,
                label=f"conflict [t_i, t_f]: Delta_t_ob = {p.delta_t_ob:.1f} s (>= 15 s: re-plan)",
            )
    # Each kind of virtual obstacle is named once in the legend; the COLREG barrier is this
    # project's addition (baselines/cas.py), not in the paper, and says so.
    styles = {
        "sweep": ("#d62728", "//", "static virtual obstacle (swept conflict)"),
        "colreg_barrier": ("#9467bd", "\\\\", "COLREG port-side barrier (beyond the paper)"),
    }
    named: set[str] = set()
    for poly, kind in zip(maneuver.virtual_obstacles, maneuver.virtual_kinds, strict=True):
        colour, hatch, label = styles[kind]
        ax.add_patch(
            PolygonPatch(
                poly,
                closed=True,
                facecolor=colour,
                alpha=0.18,
                edgecolor=colour,
                hatch=hatch,
                label=None if kind in named else label,
            )
        )
        named.add(kind)
    local = maneuver.local_path.points
    ax.plot(local[:, 0], local[:, 1], color="#ff7f0e", lw=2.5, label="re-planned path (harmonic field)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"paper_fig6: collision prediction and re-planning at t = {t:.0f} s")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    return fig


def figure7(out: Path, seed: int = 0) -> list[Path]:
    """Fig. 7: the team through the bottleneck, and its formation error over time."""
    from marine_cas_env.rendering.plots import plot_formation_error, plot_trajectories

    env, _, times, spreads = _run("paper_fig7", "cas", seed)
    a = plot_trajectories(
        env, out / "fig7_bottleneck.png", title="paper_fig7: the CAS team through the bottleneck"
    )
    env_pf, _, times_pf, spreads_pf = _run("paper_fig7", "path_following", seed)
    b = plot_formation_error(
        times,
        {"cas": spreads},
        out / "fig7_formation_error.png",
        title=f"paper_fig7: formation error (path_following collided at t = {times_pf[-1]:.0f} s)",
    )
    return [a, b]
