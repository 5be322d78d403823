"""Rendering for marine_cas_env: frames, policy overlays, videos and static plots.

Modules (import them directly; this package imports nothing heavy, and matplotlib / imageio
are imported only inside the functions that draw or write):

* :mod:`marine_cas_env.rendering.overlay`: :class:`~marine_cas_env.rendering.overlay.Overlay`,
  what a policy fills to have its internals drawn for one agent, and the style keys.
* :mod:`marine_cas_env.rendering.renderer`: :class:`~marine_cas_env.rendering.renderer.Renderer`,
  used by ``env.render()`` (``rgb_array`` frames or a ``human`` window): the frame canvas,
  title, legend and inset. It draws with :mod:`~marine_cas_env.rendering.world_layer` (the
  artists of one axes: world and overlays), reads the env through
  :mod:`~marine_cas_env.rendering.scene`, and takes glyph geometry from
  :mod:`~marine_cas_env.rendering.shapes` and colours from :mod:`~marine_cas_env.rendering.style`.
* :mod:`marine_cas_env.rendering.video`: ``write_video`` (GIF / MP4, atomic) and
  ``record_episode`` (run a policy and write its video).
* :mod:`marine_cas_env.rendering.plots`: ``plot_trajectories`` and ``plot_formation_error``
  (static PNGs of a finished episode); :mod:`~marine_cas_env.rendering.contact_points` recovers
  where collisions happened from the trail.

Example::

    import marine_cas_env
    from marine_cas_env.rendering.video import write_video

    env = marine_cas_env.parallel_env("paper_fig1", render_mode="rgb_array")
    env.reset(seed=0)
    frames = [env.render()]
    ...
    write_video(frames, "episode.gif", fps=10)
"""
