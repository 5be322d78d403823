"""Obstacle trackers behind one interface (:mod:`marine_cas_env.tracking.base`)."""
