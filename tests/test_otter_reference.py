"""The package's Otter model against Fossen's published model, rebuilt in tests/otter_reference.py.

The reference derives the 3-DOF constants from the physical data (masses, CG, radii of
gyration, added-mass ratios, damping time constants, hydrostatics, propellers) and solves the
steady motion under constant propeller speeds; here the package model is run with the same
propeller speeds (through ``step_propellers``, bypassing its controller) until steady.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.core.dynamics import OtterDynamics
from marine_cas_env.core.otter_hull import OtterConstants
from marine_cas_env.core.vessel import VesselParams
from tests.otter_reference import PROPELLER_PAIRS, OtterReference, steady_turn_3dof


def _package_steady(n_left: float, n_right: float, duration: float = 60.0) -> tuple[float, float, float]:
    """Steady (surge m/s, radius m, drift deg) of the package model at fixed propeller speeds."""
    model = OtterDynamics([VesselParams()])
    n_cmd = np.array([[n_left, n_right]])
    eta, nu, internal = np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 2))
    for _ in range(int(duration / 0.1)):
        eta, nu, internal = model.step_propellers(eta, nu, internal, n_cmd, 0.1)
    u, v, r = nu[0]
    radius = math.hypot(u, v) / abs(r) if abs(r) > 1e-12 else math.inf
    return float(u), radius, abs(math.degrees(math.atan2(v, u)))


def test_constants_are_the_reduction_of_the_published_model() -> None:
    ref = OtterReference().reduced_3dof()
    c = OtterConstants()
    for name in ("m11", "m22", "m23", "m33", "x_u", "y_v", "n_r", "n_rr", "draft", "cd_2d", "n_max", "n_min"):
        assert getattr(c, name) == pytest.approx(ref[name], rel=2e-6), name
    assert ref["m12"] == 0.0  # no surge-sway coupling: M is block-diagonal in surge
    assert c.t_prop == OtterReference().t_prop
    assert c.arm == OtterReference().y_pontoon


@pytest.mark.parametrize("pair", PROPELLER_PAIRS)
def test_steady_turn_matches_published_model(pair: tuple[float, float]) -> None:
    ref = steady_turn_3dof(*pair)
    u, radius, drift = _package_steady(*pair)
    assert u == pytest.approx(ref.surge, rel=0.01)
    assert radius == pytest.approx(ref.radius, rel=0.05)
    assert drift == pytest.approx(ref.drift_deg, rel=0.05)
    # Our frame: the right propeller faster turns counter-clockwise; Fossen's yaw is clockwise.
    assert np.sign(pair[1] - pair[0]) == -np.sign(ref.yaw_rate)


@pytest.mark.parametrize("n", [80.0, 100.0])
def test_straight_speed_matches_published_model(n: float) -> None:
    ref = steady_turn_3dof(n, n)
    u, radius, drift = _package_steady(n, n)
    assert u == pytest.approx(ref.surge, rel=0.01)
    assert math.isinf(radius) and drift == 0.0


def test_crossflow_drag_matters() -> None:
    """Without the crossflow drag the turn at (80, 100) is much tighter (the issue's 5.96 m)."""
    ref = steady_turn_3dof(80.0, 100.0)
    model = OtterDynamics([VesselParams()], constants=OtterConstants(n_strips=0))
    eta, nu, internal = np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 2))
    for _ in range(600):
        eta, nu, internal = model.step_propellers(eta, nu, internal, np.array([[80.0, 100.0]]), 0.1)
    radius = math.hypot(nu[0, 0], nu[0, 1]) / abs(nu[0, 2])
    assert radius < 0.75 * ref.radius
