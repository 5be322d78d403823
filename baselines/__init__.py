"""Policies that act through the env's action space: scripted baselines and (later) learned ones."""

from baselines.base import AgentController, Policy
from baselines.registry import list_policies, make_policy

__all__ = ["AgentController", "Policy", "list_policies", "make_policy"]
