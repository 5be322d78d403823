"""Write rendered frames to a GIF or MP4, and record a whole episode of a policy.

* :func:`write_video` writes (H, W, 3) uint8 frames to ``.gif`` (imageio's pillow plugin) or
  ``.mp4`` (imageio-ffmpeg, when installed), atomically: the file appears complete or not at
  all (a temporary file in the same directory is renamed over the target).
* :func:`record_episode` runs one episode of a policy in an ``rgb_array`` env, drawing the
  policy's overlays when it has any, and writes the video.

imageio is imported inside the functions, so importing this module is cheap.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from marine_cas_env.atomic_io import atomic_path

SUPPORTED_SUFFIXES = (".gif", ".mp4")
"""File types :func:`write_video` can write."""


def _check_suffix(target: Path) -> str:
    """The lower-case suffix of ``target``, if it is a supported video type."""
    suffix = target.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        supported = ", ".join(SUPPORTED_SUFFIXES)
        raise ValueError(
            f"unsupported video file type {target.suffix!r} for {target}; use one of {supported}"
        )
    return suffix


def _check_frames(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    if isinstance(frames, np.ndarray):
        frames = list(frames) if frames.ndim == 4 else [frames]
    frames = list(frames)
    if not frames:
        raise ValueError("write_video needs at least one frame, got an empty frame list")
    first = frames[0]
    for k, frame in enumerate(frames):
        if not isinstance(frame, np.ndarray):
            raise ValueError(f"frame {k} is a {type(frame).__name__}, expected a numpy array (H, W, 3) uint8")
        if frame.dtype != np.uint8:
            raise ValueError(
                f"frame {k} has dtype {frame.dtype}, expected uint8 (e.g. the output of env.render())"
            )
        if frame.ndim != 3 or frame.shape[2] not in (3, 4):
            raise ValueError(f"frame {k} has shape {frame.shape}, expected (H, W, 3) RGB or (H, W, 4) RGBA")
        if frame.shape != first.shape:
            raise ValueError(
                f"frame {k} has shape {frame.shape} but frame 0 has {first.shape}; all frames must match"
            )
    return [np.ascontiguousarray(f[..., :3]) for f in frames]


def write_video(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: int = 10) -> Path:
    """Write frames to ``path`` (``.gif`` or ``.mp4``), atomically; returns the path.

    Args:
        frames: (H, W, 3) (or (H, W, 4), alpha dropped) uint8 arrays, all of one shape.
        path: target file; its suffix picks the format. The directory must exist.
        fps: frames per second (> 0). GIF frame times are rounded to 10 ms by the format.

    Raises:
        ValueError: empty frame list, mismatched shapes, wrong dtype or rank, fps <= 0, or a
            suffix other than ``.gif`` / ``.mp4``.
        RuntimeError: ``.mp4`` requested but imageio-ffmpeg is not installed.
    """
    target = Path(path)
    suffix = _check_suffix(target)
    if not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a number > 0, got {fps!r}")
    images = _check_frames(frames)
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError as exc:
            raise RuntimeError(
                "writing .mp4 needs the ffmpeg plugin of imageio: pip install imageio-ffmpeg "
                "(or write a .gif instead)"
            ) from exc
    import imageio.v2 as imageio_v2
    import imageio.v3 as iio

    with atomic_path(target) as tmp:
        if suffix == ".gif":
            iio.imwrite(
                tmp,
                np.stack(images),
                extension=".gif",
                plugin="pillow",
                duration=1000.0 / float(fps),
                loop=0,
            )
        else:
            h, w = images[0].shape[:2]
            pad = ((0, h % 2), (0, w % 2), (0, 0))  # yuv420p needs even sizes
            writer = imageio_v2.get_writer(
                tmp,
                format="FFMPEG",
                mode="I",
                fps=float(fps),
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=2,
            )
            try:
                for image in images:
                    writer.append_data(np.pad(image, pad, mode="edge") if any(p[1] for p in pad) else image)
            finally:
                writer.close()
    return target


@runtime_checkable
class EpisodePolicy(Protocol):
    """What :func:`record_episode` needs of a policy (``overlays()`` is optional)."""

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]: ...


def record_episode(
    env: Any,
    policy: EpisodePolicy,
    path: str | os.PathLike[str],
    seed: int | None = None,
    max_steps: int | None = None,
    every: int = 1,
    fps: int = 10,
) -> dict[str, object]:
    """Run one episode of ``policy`` in ``env`` and write it to a GIF / MP4 at ``path``.

    The env must have been created with ``render_mode="rgb_array"``. The episode starts with
    ``env.reset(seed=seed)`` and ``policy.reset(seed)``; each step takes
    ``actions = policy.act(observations, infos)``. Before each rendered frame, a policy with an
    ``overlays()`` method has them drawn (``env.set_overlays(policy.overlays())``). A frame is
    taken after the reset, after every ``every``-th step, and after the last step.

    Args:
        env: a :class:`~marine_cas_env.env.parallel_env.MarineCASParallelEnv` in ``rgb_array`` mode.
        policy: an object with ``reset(seed)`` and ``act(observations, infos) -> actions``.
        path: the video file (``.gif`` or ``.mp4``).
        seed: episode seed.
        max_steps: stop after this many steps (default: when the episode ends).
        every: render every ``every`` steps (>= 1).
        fps: frames per second of the video.

    Returns:
        ``env.metrics.summary()`` at the end of the recorded episode.

    Raises:
        ValueError: the env is not in ``rgb_array`` mode, or ``every`` / ``max_steps`` < 1.
    """
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError(
            f"record_episode needs an env created with render_mode='rgb_array', "
            f"got render_mode={getattr(env, 'render_mode', None)!r}"
        )
    if not (isinstance(every, int) and every >= 1):
        raise ValueError(f"every must be an integer >= 1, got {every!r}")
    if max_steps is not None and not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps must be None or an integer >= 1, got {max_steps!r}")
    target = Path(path)
    _check_suffix(target)
    has_overlays = callable(getattr(policy, "overlays", None))

    def frame() -> np.ndarray:
        if has_overlays:
            env.set_overlays(policy.overlays())
        return env.render()

    observations, infos = env.reset(seed=seed)
    if callable(getattr(policy, "reset", None)):
        policy.reset(seed)
    frames = [frame()]
    steps = 0
    last_rendered = 0
    while env.agents and (max_steps is None or steps < max_steps):
        actions = policy.act(observations, infos)
        observations, _, _, _, infos = env.step(actions)
        steps += 1
        if steps % every == 0:
            frames.append(frame())
            last_rendered = steps
    if last_rendered != steps:
        frames.append(frame())
    write_video(frames, target, fps=fps)
    return env.metrics.summary()
