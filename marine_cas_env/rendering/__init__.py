"""Rendering for marine_cas_env: frames, policy overlays, videos and static plots.

Modules (import them directly; this package imports nothing heavy, and matplotlib / imageio
are imported only inside the functions that draw or write):

* :mod:`marine_cas_env.rendering.overlay`: :class:`~marine_cas_env.rendering.overlay.Overlay`,
  what a policy fills to have its internals drawn for one agent, and the style keys.
* :mod:`marine_cas_env.rendering.renderer`: :class:`~marine_cas_env.rendering.renderer.Renderer`,
  used by ``env.render()`` (``rgb_array`` frames or a ``human`` window).
* :mod:`marine_cas_env.rendering.video`: ``write_video`` (GIF / MP4, atomic) and
  ``record_episode`` (run a policy and write its video).
* :mod:`marine_cas_env.rendering.plots`: ``plot_trajectories`` and ``plot_formation_error``
  (static PNGs of a finished episode).

Example::

    import marine_cas_env
    from marine_cas_env.rendering.video import write_video

    env = marine_cas_env.parallel_env("paper_fig1", render_mode="rgb_array")
    env.reset(seed=0)
    frames = [env.render()]
    ...
    write_video(frames, "episode.gif", fps=10)
"""
