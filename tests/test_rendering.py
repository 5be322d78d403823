"""Rendering: frames, overlays, videos, static plots, and that matplotlib stays a lazy import."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import marine_cas_env
from marine_cas_env.rendering.contact_points import infer_collision_points
from marine_cas_env.rendering.overlay import STYLE_KEYS, STYLES, Overlay, style_for
from marine_cas_env.rendering.plots import plot_formation_error, plot_trajectories
from marine_cas_env.rendering.renderer import Renderer
from marine_cas_env.rendering.shapes import covariance_ellipses, hull_polygons
from marine_cas_env.rendering.style import HULL_OUTLINE
from marine_cas_env.rendering.video import record_episode, write_video


def zero_actions(env: marine_cas_env.MarineCASParallelEnv) -> dict[str, np.ndarray]:
    return {a: np.zeros(2, dtype=np.float32) for a in env.agents}


@pytest.fixture
def env() -> Iterator[marine_cas_env.MarineCASParallelEnv]:
    e = marine_cas_env.parallel_env("paper_fig1", render_mode="rgb_array")
    e.reset(seed=0)
    yield e
    e.close()


def run_steps(env: marine_cas_env.MarineCASParallelEnv, steps: int) -> None:
    for _ in range(steps):
        if not env.agents:
            break
        env.step(zero_actions(env))


def full_overlay(env: marine_cas_env.MarineCASParallelEnv, i: int) -> Overlay:
    """An overlay that uses every documented style key with every geometry kind."""
    p = env.world.eta[i, :2]
    overlay = Overlay(label=f"STATE {i}")
    for k, key in enumerate(STYLE_KEYS):
        offset = np.array([10.0 * k, 5.0 * i])
        overlay.add_polyline(p + offset + np.array([[0.0, 0.0], [20.0, 5.0], [40.0, 0.0]]), key)
        overlay.add_polygon(
            p + offset + np.array([[0.0, -20.0], [15.0, -20.0], [15.0, -8.0], [0.0, -8.0]]), key
        )
        overlay.add_point(p + offset + np.array([5.0, 25.0]), key)
    return overlay


# ---------------------------------------------------------------------------- frames
def test_render_returns_a_frame(env: marine_cas_env.MarineCASParallelEnv) -> None:
    run_steps(env, 3)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (640, 640, 3)
    assert frame.dtype == np.uint8
    assert frame.std() > 5.0, "frame is (nearly) constant"
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50


def test_frames_differ_after_motion(env: marine_cas_env.MarineCASParallelEnv) -> None:
    first = env.render()
    run_steps(env, 10)
    second = env.render()
    assert first.shape == second.shape
    assert np.count_nonzero(np.any(first != second, axis=2)) > 100
    # Drawing the same state twice gives the same picture (the cached background is reused).
    assert np.array_equal(second, env.render())


def test_render_size_from_config() -> None:
    e = marine_cas_env.parallel_env("paper_fig1", render_mode="rgb_array", render_size=(480, 320))
    e.reset(seed=1)
    frame = e.render()
    assert frame.shape == (320, 480, 3) and frame.dtype == np.uint8
    e.close()


def test_small_frame_is_compact_but_valid() -> None:
    renderer = Renderer((96, 80))
    e = marine_cas_env.parallel_env("paper_fig1")
    e.reset(seed=0)
    frame = renderer.draw(e)
    assert frame.shape == (80, 96, 3) and frame.dtype == np.uint8
    renderer.close()
    with pytest.raises(RuntimeError, match="after close"):
        renderer.draw(e)


def test_render_after_close_recreates_the_renderer(env: marine_cas_env.MarineCASParallelEnv) -> None:
    a = env.render()
    env.close()
    b = env.render()
    assert np.array_equal(a, b)


def test_new_episode_redraws_background(env: marine_cas_env.MarineCASParallelEnv) -> None:
    run_steps(env, 20)
    late = env.render()
    env.reset(seed=0)
    fresh = env.render()
    assert not np.array_equal(late, fresh)


# ---------------------------------------------------------------------------- overlays
def test_every_style_key_draws(env: marine_cas_env.MarineCASParallelEnv) -> None:
    run_steps(env, 5)
    plain = env.render()
    env.set_overlays({a: full_overlay(env, i) for i, a in enumerate(env.possible_agents)})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # documented keys must not warn
        drawn = env.render()
    assert drawn.shape == plain.shape
    assert np.count_nonzero(np.any(drawn != plain, axis=2)) > 500
    # Overlays are cleared by the next reset.
    env.reset(seed=0)
    assert env.overlays == {}


def test_unknown_style_key_warns_once_and_draws(env: marine_cas_env.MarineCASParallelEnv) -> None:
    p = env.world.eta[0, :2]
    overlay = Overlay(label="ODD")
    overlay.add_polyline(p + np.array([[0.0, 0.0], [30.0, 30.0]]), "no_such_style_for_test")
    overlay.add_polygon(p + np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), "no_such_style_for_test")
    overlay.add_point(p + 5.0, "no_such_style_for_test")
    env.set_overlays({"asc_0": overlay})
    with pytest.warns(UserWarning, match="no_such_style_for_test"):
        frame = env.render()
    assert frame.shape == (640, 640, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.render()  # the second time the key is known to be unknown: no warning


def test_overlay_helpers_validate_geometry() -> None:
    overlay = Overlay()
    assert overlay.is_empty
    overlay.add_point([1.0, 2.0])
    assert overlay.points[0][0].shape == (1, 2)
    with pytest.raises(ValueError, match=r"shape \(P, 2\)"):
        overlay.add_polyline(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="at least 3"):
        overlay.add_polygon(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="NaN"):
        overlay.add_point([np.nan, 0.0])
    overlay.add_polygon(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), "conflict")
    assert overlay.style_keys() == {"goal", "conflict"}
    overlay.clear()
    assert overlay.is_empty
    assert set(STYLE_KEYS) == {"predicted", "plan", "replanned", "virtual_obstacle", "conflict", "goal"}
    assert style_for("predicted") is STYLES["predicted"]


def test_hull_points_along_heading() -> None:
    eta = np.array([[10.0, -5.0, math.pi / 2]])
    hull = hull_polygons(eta, np.array([2.0]), np.array([1.0]))
    assert hull.shape == (1, len(HULL_OUTLINE), 2)
    bow = hull[0, np.argmax(HULL_OUTLINE[:, 0])]
    np.testing.assert_allclose(bow, [10.0, -4.0], atol=1e-12)
    np.testing.assert_allclose(hull[0, :, 0].max() - hull[0, :, 0].min(), 1.0, atol=1e-12)  # beam across x
    w, h, ang = covariance_ellipses(np.array([[[4.0, 0.0], [0.0, 1.0]]]))
    np.testing.assert_allclose([w[0], h[0]], [8.0, 4.0])
    assert abs(math.sin(math.radians(ang[0]))) < 1e-9


# ---------------------------------------------------------------------------- videos
def test_write_gif_round_trip(env: marine_cas_env.MarineCASParallelEnv, tmp_path: Path) -> None:
    frames = []
    for _ in range(4):
        frames.append(env.render())
        run_steps(env, 3)
    out = write_video(frames, tmp_path / "episode.gif", fps=5)
    assert out == tmp_path / "episode.gif" and out.is_file()
    back = iio.imread(out, index=None)
    assert back.shape[0] == 4
    assert back.shape[1:3] == (640, 640)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode.gif"]  # no temporary left behind


def test_write_video_errors(tmp_path: Path) -> None:
    frame = np.zeros((32, 48, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="empty"):
        write_video([], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="all frames must match"):
        write_video([frame, np.zeros((32, 40, 3), dtype=np.uint8)], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="dtype float64"):
        write_video([frame.astype(float)], tmp_path / "a.gif")
    with pytest.raises(ValueError, match=r"shape \(32, 48\)"):
        write_video([frame[..., 0]], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="unsupported video file type '.avi'"):
        write_video([frame], tmp_path / "a.avi")
    with pytest.raises(ValueError, match="fps"):
        write_video([frame], tmp_path / "a.gif", fps=0)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        write_video([frame], tmp_path / "missing" / "a.gif")
    assert list(tmp_path.iterdir()) == []
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        with pytest.raises(RuntimeError, match="pip install imageio-ffmpeg"):
            write_video([frame], tmp_path / "a.mp4")
        assert list(tmp_path.iterdir()) == []
    else:
        assert write_video([frame, frame], tmp_path / "a.mp4").stat().st_size > 0


def test_write_video_failure_keeps_existing_file(tmp_path: Path) -> None:
    target = tmp_path / "keep.gif"
    target.write_bytes(b"old")
    with pytest.raises(ValueError):
        write_video([np.zeros((8, 8, 3), dtype=np.int64)], target)
    assert target.read_bytes() == b"old"


class _ScriptedPolicy:
    """Goes straight at half speed and draws a plan and a rejoin point."""

    def __init__(self, env: marine_cas_env.MarineCASParallelEnv) -> None:
        self.env = env
        self.seed: int | None = -1

    def reset(self, seed: int | None = None) -> None:
        self.seed = seed

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        return {a: np.zeros(2, dtype=np.float32) for a in observations if a in self.env.agents}

    def overlays(self) -> dict[str, Overlay]:
        out = {}
        for i, a in enumerate(self.env.possible_agents):
            p = self.env.world.eta[i, :2]
            o = Overlay(label="PATH")
            o.add_polyline(p + np.array([[0.0, 0.0], [30.0, 0.0]]), "plan")
            o.add_point(p + np.array([40.0, 0.0]), "goal")
            out[a] = o
        return out


def test_record_episode(tmp_path: Path) -> None:
    e = marine_cas_env.parallel_env("paper_fig1", render_mode="rgb_array")
    policy = _ScriptedPolicy(e)
    summary = record_episode(e, policy, tmp_path / "run.gif", seed=3, max_steps=6, every=2, fps=5)
    assert policy.seed == 3
    assert summary["steps"] == 6 and "collisions" in summary and "min_separation_m" in summary
    assert iio.imread(tmp_path / "run.gif", index=None).shape[0] == 4  # reset + steps 2, 4, 6
    summary = record_episode(e, policy, tmp_path / "run5.gif", seed=3, max_steps=5, every=2)
    assert iio.imread(tmp_path / "run5.gif", index=None).shape[0] == 4  # reset + 2, 4 + the last step
    e.close()
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        record_episode(marine_cas_env.parallel_env("paper_fig1"), policy, tmp_path / "x.gif")
    with pytest.raises(ValueError, match="every"):
        record_episode(e, policy, tmp_path / "x.gif", every=0)


# ---------------------------------------------------------------------------- static plots
def test_plot_trajectories_and_formation_error(
    env: marine_cas_env.MarineCASParallelEnv, tmp_path: Path
) -> None:
    run_steps(env, 15)
    out = plot_trajectories(env, tmp_path / "traj.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = iio.imread(out)
    assert image.ndim == 3 and image.shape[0] > 500 and image.std() > 5.0
    out = plot_trajectories(env, tmp_path / "traj_points.png", collision_points=[(100.0, 0.0)])
    assert out.is_file()
    t = np.arange(10.0)
    assert plot_formation_error(t, np.abs(np.sin(t)), tmp_path / "spread.png").is_file()
    assert plot_formation_error(t, {"a": t, "b": 2 * t}, tmp_path / "spread2.png").is_file()
    with pytest.raises(ValueError, match="expected"):
        plot_formation_error(t, t[:-1], tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "spread.png",
        "spread2.png",
        "traj.png",
        "traj_points.png",
    ]


def test_collisions_are_located() -> None:
    e = marine_cas_env.parallel_env("paper_fig1", render_mode="rgb_array")
    e.reset(seed=0)
    run_steps(e, 200)  # straight ahead: asc_0 runs into the island across the first leg
    assert e.metrics.collisions >= 1
    points = infer_collision_points(e)
    assert points, "a collision happened but none was located"
    island = e.world.static_obstacles[0].vertices
    hit = [p for p in points if p.kind == "static"]
    assert hit and all(island[:, 0].min() - 3 <= p.position[0] <= island[:, 0].max() + 3 for p in hit)
    frame = e.render()
    assert frame.shape == (640, 640, 3)
    e.close()


# ---------------------------------------------------------------------------- imports and human mode
def test_import_does_not_load_matplotlib() -> None:
    code = (
        "import sys, marine_cas_env, marine_cas_env.rendering, marine_cas_env.rendering.overlay, "
        "marine_cas_env.rendering.renderer, marine_cas_env.rendering.video, marine_cas_env.rendering.plots; "
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported at package import time'; "
        "assert 'imageio' not in sys.modules, 'imageio imported at package import time'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_human_mode_on_a_headless_backend() -> None:
    code = (
        "import numpy as np, marine_cas_env\n"
        "env = marine_cas_env.parallel_env('paper_fig1', render_mode='human')\n"
        "env.reset(seed=0)\n"
        "for _ in range(2):\n"
        "    env.step({a: np.zeros(2, dtype=np.float32) for a in env.agents})\n"
        "assert env.render() is None\n"
        "env.close()\n"
    )
    environ = {**os.environ, "MPLBACKEND": "Agg"}
    environ.pop("DISPLAY", None)
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120, env=environ)
