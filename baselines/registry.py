"""Policy registry: ``make_policy(name, env)`` and ``list_policies()``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from baselines.base import Policy
from baselines.path_following import make_path_following


def _cas(env: Any) -> Policy:
    from baselines.cas import make_cas

    return make_cas(env)


def _cas_paper(env: Any) -> Policy:
    from baselines.cas import make_cas_paper

    return make_cas_paper(env)


def _velocity_obstacle(env: Any) -> Policy:
    from baselines.velocity_obstacle import make_velocity_obstacle

    return make_velocity_obstacle(env)


def _sbmpc(env: Any) -> Policy:
    from baselines.sbmpc import make_sbmpc

    return make_sbmpc(env)


def _naive_apf(env: Any) -> Policy:
    from baselines.potential_field_naive import make_naive_apf

    return make_naive_apf(env)


POLICIES: dict[str, Callable[[Any], Policy]] = {
    "cas": _cas,
    "cas_paper": _cas_paper,
    "naive_apf": _naive_apf,
    "path_following": make_path_following,
    "sbmpc": _sbmpc,
    "velocity_obstacle": _velocity_obstacle,
}
"""Policies by name: ``cas`` (the paper's collision avoidance system, with the COLREG side bias
of docs/design.md §4.6 on its re-plans), ``cas_paper`` (the same without that bias: the paper as
published), ``path_following``
(no avoidance: the lower bound), and the reference avoiders ``velocity_obstacle``,
``naive_apf`` and ``sbmpc`` (scenario-based MPC, Johansen et al. 2016)."""


def list_policies() -> list[str]:
    """Names of the available policies, sorted."""
    return sorted(POLICIES)


def make_policy(name: str, env: Any) -> Policy:
    """Build the policy ``name`` for ``env``.

    Raises:
        ValueError: unknown name (the message lists the valid ones).
    """
    try:
        factory = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}; expected one of {list_policies()}") from None
    return factory(env)
