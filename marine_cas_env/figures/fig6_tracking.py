"""The paper's Fig. 6, tracking part: the IMM following the turning target of ``paper_fig6``.

Runs ``paper_fig6`` (one ASC on its path, collisions not ending the episode) for ``duration``
seconds and records, at every 1 Hz radar scan, the true target state, the radar fix and the
ASC's IMM estimate. The figure shows truth, fixes and estimate in the plane with the
predicted trajectory from one estimate, the speed and turn-rate estimates against truth
(the paper reports omega = 0.0312 rad/s and v = 1.5723 m/s), and the mode probabilities.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.tracking.imm import arc_positions

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrackingRecord:
    """Per-scan series of the Fig. 6 run (rows aligned by time where the track exists).

    Attributes:
        times: (K,) scan times (s).
        truth: (K, 5) true target [x, y, theta, v, omega].
        fixes: (K, 2) radar fixes (NaN where no fix).
        estimate: (K, 4) IMM combined [x, y, theta, v] (NaN before the track starts).
        omega: (K,) IMM turn-rate estimate (rad/s).
        mode_probabilities: (K, M) model probabilities.
        omega_grid: (M,) the models' turn rates (rad/s).
        own_trail: (T, 2) the ASC's positions (m).
    """

    times: FloatArray
    truth: FloatArray
    fixes: FloatArray
    estimate: FloatArray
    omega: FloatArray
    mode_probabilities: FloatArray
    omega_grid: FloatArray
    own_trail: FloatArray


def record_tracking(duration: float = 150.0, seed: int = 0, tracker: str = "imm") -> TrackingRecord:
    """Run ``paper_fig6`` with ``path_following`` and record the tracker's view of the target."""
    import marine_cas_env
    from baselines import make_policy
    from marine_cas_env.env.info import info_view

    env = marine_cas_env.parallel_env("paper_fig6", tracker=tracker, collision_ends="none")
    obs, infos = env.reset(seed=seed)
    policy = make_policy("path_following", env)
    policy.reset(seed)
    rows: list[tuple] = []
    grid = np.zeros(0)
    while env.agents and env.world.time < duration:
        info = info_view(infos["asc_0"])
        truth = env.world.obstacle_states()[0]
        fix = next((c.position for c in info["radar_contacts"] if c.contact_id == 0), np.full(2, np.nan))
        # The env tracker's own estimates (with their extras: mode probabilities, omega grid).
        track = next((t for t in env.tracks("asc_0") if t.track_id == 0), None)
        if track is not None:
            est = np.array([*track.position, track.extras.get("heading", track.course), track.speed])
            mu = np.asarray(track.extras.get("mode_probabilities", np.zeros(0)))
            grid = np.asarray(track.extras.get("omega_grid", grid))
            omega = track.turn_rate
        else:
            est, mu, omega = np.full(4, np.nan), None, np.nan
        rows.append((info["time"], truth, fix, est, omega, mu))
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    m = len(grid)
    mus = np.array([r[5] if r[5] is not None and len(r[5]) == m else np.full(m, np.nan) for r in rows])
    return TrackingRecord(
        times=np.array([r[0] for r in rows]),
        truth=np.array([r[1] for r in rows]),
        fixes=np.array([r[2] for r in rows]),
        estimate=np.array([r[3] for r in rows]),
        omega=np.array([r[4] for r in rows]),
        mode_probabilities=mus.reshape(len(rows), m),
        omega_grid=grid,
        own_trail=env.world.trail[:, 0, :].copy(),
    )


def plot_fig6_tracking(record: TrackingRecord, path: str | Path, predict_at: float = 60.0) -> Path:
    """Draw the four-panel tracking figure to ``path`` (PNG, written atomically)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from marine_cas_env.atomic_io import atomic_path

    r = record
    fig = Figure(figsize=(12, 9), dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    ax.plot(r.own_trail[:, 0], r.own_trail[:, 1], color="#1f77b4", lw=2, label="ASC")
    ax.plot(r.truth[:, 0], r.truth[:, 1], color="k", lw=1.5, label="target truth")
    ax.plot(r.fixes[:, 0], r.fixes[:, 1], ".", color="#999999", ms=4, label="radar fixes")
    ax.plot(r.estimate[:, 0], r.estimate[:, 1], color="#d62728", lw=1.2, label="IMM estimate")
    k = int(np.searchsorted(r.times, predict_at))
    if k < len(r.times) and np.isfinite(r.estimate[k]).all():
        horizon = np.linspace(0.0, 60.0, 61)
        pred = arc_positions(r.estimate[k][None, :], np.array([r.omega[k]]), horizon)[0]
        ax.plot(
            pred[:, 0],
            pred[:, 1],
            "--",
            color="#ff7f0e",
            lw=1.5,
            label=f"predicted 60 s from t = {r.times[k]:.0f} s",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title("truth, fixes and IMM estimate")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    ax = axes[0, 1]
    ax.plot(r.times, r.truth[:, 3], "k", label="truth")
    ax.plot(r.times, r.estimate[:, 3], color="#d62728", label="IMM")
    ax.set_ylim(0.0, 3.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("speed v (m/s)")
    ax.set_title("speed estimate")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[1, 0]
    ax.plot(r.times, r.truth[:, 4], "k", label="truth")
    ax.plot(r.times, r.omega, color="#d62728", label="IMM omega_hat")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("turn rate omega (rad/s)")
    ax.set_title("turn-rate estimate")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[1, 1]
    if r.mode_probabilities.size:
        ok = np.isfinite(r.mode_probabilities).all(axis=1)
        img = ax.imshow(
            r.mode_probabilities[ok].T,
            aspect="auto",
            origin="lower",
            extent=(r.times[ok][0], r.times[ok][-1], r.omega_grid[0], r.omega_grid[-1]),
            cmap="viridis",
            vmin=0.0,
            vmax=1.0,
        )
        fig.colorbar(img, ax=ax, label="mode probability")
        ax.plot(r.times, r.truth[:, 4], "w--", lw=1, label="true omega")
        ax.legend(fontsize=8, loc="upper right")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("model turn rate omega_j (rad/s)")
    ax.set_title("IMM mode probabilities")
    fig.suptitle("paper_fig6: IMM tracking of a turning target (v = 1.5723 m/s, omega = 0.0312 rad/s)")
    fig.tight_layout()
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp)
    return target


def tracking_errors(record: TrackingRecord, after: float) -> dict[str, float]:
    """RMS speed and turn-rate errors (and mean position error) over scans after ``after`` seconds."""
    sel = (record.times >= after) & np.isfinite(record.estimate).all(axis=1)
    pos = np.linalg.norm(record.estimate[sel, :2] - record.truth[sel, :2], axis=1)
    return {
        "speed_rmse_mps": float(np.sqrt(np.mean((record.estimate[sel, 3] - record.truth[sel, 3]) ** 2))),
        "turn_rate_rmse_radps": float(np.sqrt(np.mean((record.omega[sel] - record.truth[sel, 4]) ** 2))),
        "position_error_mean_m": float(pos.mean()),
    }
