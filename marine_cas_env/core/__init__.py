"""Simulation core: vessels, dynamics, obstacles, sensors, communication, the world step.

Knows nothing of rewards, observation spaces or policies.
"""
