"""Tests of marine_cas_env.core.dynamics: kinematic lag model, Otter 3-DOF model, factory."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.core.dynamics import (
    DYNAMICS_REGISTRY,
    Dynamics,
    KinematicLagDynamics,
    OtterConstants,
    OtterDynamics,
    make_dynamics,
)
from marine_cas_env.core.otter_hull import crossflow_drag
from marine_cas_env.core.vessel import DYNAMICS_MODELS, VesselParams

DT = 0.1


def simulate(
    model: Dynamics,
    eta0: np.ndarray,
    nu0: np.ndarray,
    u_ref: np.ndarray,
    r_ref: np.ndarray,
    duration: float,
    dt: float = DT,
    internal0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run ``model`` with constant references; returns eta (K+1, n, 3), nu (K+1, n, 3), internal."""
    eta = np.array(eta0, dtype=float)
    nu = np.array(nu0, dtype=float)
    internal = model.initial_internal(nu) if internal0 is None else np.array(internal0, dtype=float)
    u_ref = np.asarray(u_ref, dtype=float)
    r_ref = np.asarray(r_ref, dtype=float)
    steps = int(round(duration / dt))
    etas, nus = [eta], [nu]
    for _ in range(steps):
        eta, nu, internal = model.step(eta, nu, internal, u_ref, r_ref, dt)
        etas.append(eta)
        nus.append(nu)
    return np.array(etas), np.array(nus), internal


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kasa) least-squares circle fit: centre (2,), radius."""
    x, y = xy[:, 0], xy[:, 1]
    a = np.column_stack([x, y, np.ones_like(x)])
    b = -(x * x + y * y)
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = np.array([-d / 2.0, -e / 2.0])
    return centre, float(np.sqrt(centre @ centre - f))


def hetero_params() -> list[VesselParams]:
    return [
        VesselParams(),
        VesselParams(max_speed=2.0, cruise_speed=1.0, max_yaw_rate=0.3, surge_time_constant=2.5),
        VesselParams(max_speed=4.0, max_yaw_rate=0.05, yaw_time_constant=0.4, surge_time_constant=0.7),
    ]


# ------------------------------------------------------------------------------------------------
# Kinematic model
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("u_ref, r_ref", [(1.5, 0.1), (2.5, -0.15), (0.8, 0.17)])
def test_kinematic_steady_turn_radius(u_ref: float, r_ref: float) -> None:
    model = KinematicLagDynamics([VesselParams()])
    eta0 = np.array([[10.0, -5.0, 0.7]])
    etas, nus, _ = simulate(model, eta0, np.zeros((1, 3)), [u_ref], [r_ref], duration=120.0)
    # Transients die out within ~10 time constants.
    u_ss, r_ss = nus[-1, 0, 0], nus[-1, 0, 2]
    assert u_ss == pytest.approx(u_ref, rel=1e-9)
    assert r_ss == pytest.approx(r_ref, rel=1e-9)
    tail = etas[int(20.0 / DT) :, 0, :2]
    centre, radius = fit_circle(tail)
    expected = u_ss / abs(r_ss)
    assert radius == pytest.approx(expected, rel=5e-3)
    # Every point of the steady part lies on that circle (not just on average).
    dist = np.linalg.norm(tail - centre, axis=1)
    assert np.max(np.abs(dist - expected)) < 5e-3 * expected
    # The centre is on the port side for a counter-clockwise (positive) turn.
    psi = etas[-1, 0, 2]
    to_centre = centre - etas[-1, 0, :2]
    port = np.array([-math.sin(psi), math.cos(psi)])
    assert np.sign(to_centre @ port) == np.sign(r_ref)


def test_kinematic_lag_time_constants() -> None:
    params = [
        VesselParams(),  # T_u = 1.1 s, T_r = 1.0 s (docs/design.md §2)
        VesselParams(surge_time_constant=2.0, yaw_time_constant=0.5),
    ]
    model = KinematicLagDynamics(params)
    dt = 0.01
    u_ref = np.array([2.0, 3.0])
    r_ref = np.array([0.1, -0.15])
    _, nus, _ = simulate(model, np.zeros((2, 3)), np.zeros((2, 3)), u_ref, r_ref, duration=8.0, dt=dt)
    t = np.arange(nus.shape[0]) * dt
    for i, p in enumerate(params):
        for col, ref, tau in ((0, u_ref[i], p.surge_time_constant), (2, r_ref[i], p.yaw_time_constant)):
            frac = nus[:, i, col] / ref
            # Value at t = T is 1 - 1/e = 63.2 %.
            k = int(round(tau / dt))
            assert frac[k] == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)
            # Time of crossing 63.2 % equals T.
            t63 = float(np.interp(0.632, frac, t))
            assert t63 == pytest.approx(tau, abs=0.01)
            # Monotone first-order response: no overshoot.
            assert np.all(np.diff(frac) >= 0.0) and frac.max() <= 1.0 + 1e-12


def test_kinematic_straight_line_distance_is_exact() -> None:
    p = VesselParams()
    model = KinematicLagDynamics([p])
    psi0 = 2.4
    duration = 7.3
    etas, _, _ = simulate(model, [[1.0, 2.0, psi0]], np.zeros((1, 3)), [2.0], [0.0], duration, dt=0.1)
    t_u = p.surge_time_constant
    s = 2.0 * duration - 2.0 * t_u * (1.0 - math.exp(-duration / t_u))
    expected = np.array([1.0 + s * math.cos(psi0), 2.0 + s * math.sin(psi0)])
    np.testing.assert_allclose(etas[-1, 0, :2], expected, atol=1e-10)
    assert etas[-1, 0, 2] == pytest.approx(psi0, abs=1e-12)


def test_kinematic_pose_accurate_during_transients() -> None:
    """Coarse sub-steps (0.1 s) follow a fine reference (1 ms) while u and r are still changing."""
    model = KinematicLagDynamics([VesselParams()])
    nu0 = np.array([[0.3, 0.0, -0.1]])
    eta0 = np.zeros((1, 3))
    eta_c = eta_f = eta0
    nu_c = nu_f = nu0
    empty = np.zeros((1, 0))
    # Piecewise-constant references, changed every 2 s, so the lags are always in transient.
    rng = np.random.default_rng(7)
    refs = rng.uniform([0.0, -0.17], [3.0, 0.17], size=(10, 2))
    for u_ref, r_ref in refs:
        for _ in range(20):
            eta_c, nu_c, _ = model.step(eta_c, nu_c, empty, np.array([u_ref]), np.array([r_ref]), 0.1)
        for _ in range(2000):
            eta_f, nu_f, _ = model.step(eta_f, nu_f, empty, np.array([u_ref]), np.array([r_ref]), 0.001)
        np.testing.assert_allclose(nu_c, nu_f, atol=1e-10)
        assert np.linalg.norm(eta_c[0, :2] - eta_f[0, :2]) < 2e-3
        assert abs(eta_c[0, 2] - eta_f[0, 2]) < 1e-9


# ------------------------------------------------------------------------------------------------
# Otter model
# ------------------------------------------------------------------------------------------------


def test_otter_top_speed_under_full_thrust() -> None:
    c = OtterConstants()
    assert c.top_speed == pytest.approx(2.0 * c.k_forward * c.n_max**2 / -c.x_u, rel=1e-12)
    # Fossen sets X_u so that the bollard pull 24.4 g N gives 6 knots: the top speed is 6 knots.
    assert c.top_speed == pytest.approx(6 * 0.5144, rel=1e-5)
    model = OtterDynamics([VesselParams()])
    eta = np.zeros((1, 3))
    nu = np.zeros((1, 3))
    internal = model.initial_internal(nu)
    n_cmd = np.array([[c.n_max, c.n_max]])
    for _ in range(int(60.0 / DT)):
        eta, nu, internal = model.step_propellers(eta, nu, internal, n_cmd, DT)
    assert nu[0, 0] == pytest.approx(3.08, rel=0.03)
    assert nu[0, 0] == pytest.approx(c.top_speed, rel=1e-4)
    assert abs(nu[0, 1]) < 1e-9 and abs(nu[0, 2]) < 1e-9
    np.testing.assert_allclose(internal, n_cmd, rtol=1e-9)

    # Through the controller: u_ref = max_speed (3.0 m/s) is reached, close to the top speed.
    _, nus, _ = simulate(model, np.zeros((1, 3)), np.zeros((1, 3)), [3.0], [0.0], duration=60.0)
    assert nus[-1, 0, 0] == pytest.approx(3.0, rel=1e-3)
    assert nus[-1, 0, 0] == pytest.approx(3.08, rel=0.03)


def test_otter_tracks_surge_reference() -> None:
    model = OtterDynamics([VesselParams()])
    _, nus, _ = simulate(model, np.zeros((1, 3)), np.zeros((1, 3)), [1.5], [0.0], duration=40.0)
    assert nus[-1, 0, 0] == pytest.approx(1.5, abs=5e-3)
    assert np.max(np.abs(nus[-50:, 0, 0] - 1.5)) < 5e-3
    assert np.max(np.abs(nus[:, 0, 1:])) < 1e-9  # straight: no sway, no yaw
    # Reasonable transient: reaches 90 % within 6 s and overshoots by less than 10 %.
    t90 = np.argmax(nus[:, 0, 0] >= 0.9 * 1.5) * DT
    assert 0.5 < t90 < 6.0
    assert nus[:, 0, 0].max() < 1.1 * 1.5


@pytest.mark.parametrize("u_ref, r_ref", [(1.5, 0.1), (1.5, -0.17), (0.5, 0.15), (2.5, 0.05), (0.0, 0.1)])
def test_otter_tracks_yaw_rate_reference(u_ref: float, r_ref: float) -> None:
    model = OtterDynamics([VesselParams()])
    _, nus, _ = simulate(model, np.zeros((1, 3)), [[u_ref, 0.0, 0.0]], [u_ref], [r_ref], duration=60.0)
    tail = nus[-100:, 0]
    assert np.max(np.abs(tail[:, 2] - r_ref)) < 0.02 * abs(r_ref)
    assert np.max(np.abs(tail[:, 0] - u_ref)) < 0.01 * max(u_ref, 1.0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_otter_turns_counter_clockwise_for_positive_yaw_rate(sign: float) -> None:
    model = OtterDynamics([VesselParams()])
    nu0 = np.array([[1.5, 0.0, 0.0]])
    etas, nus, internal = simulate(model, np.zeros((1, 3)), nu0, [1.5], [sign * 0.1], duration=10.0)
    # Heading east (psi = 0): a counter-clockwise turn goes north (y > 0), psi increases.
    assert sign * etas[-1, 0, 2] > 0.3
    assert sign * etas[-1, 0, 1] > 1.0
    assert sign * nus[-1, 0, 2] > 0.0
    # Positive yaw needs the starboard (right) propeller to push harder.
    assert sign * (internal[0, 1] - internal[0, 0]) > 0.0


def test_otter_frame_conversion_of_the_yaw_moment() -> None:
    """Right propeller faster than left turns the boat counter-clockwise (our frame)."""
    model = OtterDynamics([VesselParams()])
    internal = np.array([[60.0, 80.0]])  # n_L < n_R
    eta, nu, internal = model.step_propellers(np.zeros((1, 3)), np.zeros((1, 3)), internal, internal, DT)
    assert nu[0, 2] > 0.0
    thrust = model.thrust(np.array([60.0, 80.0]))
    nu_dot = model.derivatives(np.array([[0, 0, 0, 0, 0, 0, 60.0, 80.0]]), np.array([[60.0, 80.0]]))
    c = model.constants
    tau_n = c.arm * (thrust[1] - thrust[0])
    minv = np.linalg.inv(np.array([[c.m22, c.m23], [c.m23, c.m33]]))
    np.testing.assert_allclose(nu_dot[0, 4:6], minv @ np.array([0.0, tau_n]), rtol=1e-12)
    assert nu_dot[0, 3] == pytest.approx(thrust.sum() / c.m11, rel=1e-12)


def test_otter_initial_internal_holds_steady_motion() -> None:
    model = OtterDynamics([VesselParams(), VesselParams()])
    c = model.constants
    # Straight at 1.5 m/s, and a steady turn at r = 0.1 rad/s with its steady sway.
    u, r = 1.5, 0.1
    v_ss = float(model.steady_sway(np.array([u]), np.array([r]))[0])
    # The sway balance with the crossflow drag holds at v_ss; the linear root does not.
    y_cf, _ = crossflow_drag(c, np.array([v_ss]), np.array([r]))
    assert -c.m11 * u * r + c.y_v * v_ss + y_cf[0] == pytest.approx(0.0, abs=1e-9)
    assert abs(v_ss - c.m11 * u * r / c.y_v) > 1e-3
    nu0 = np.array([[1.5, 0.0, 0.0], [u, v_ss, r]])
    _, nus, _ = simulate(model, np.zeros((2, 3)), nu0, nu0[:, 0], nu0[:, 2], duration=20.0)
    np.testing.assert_allclose(nus[-1], nu0, atol=1e-9)
    np.testing.assert_allclose(np.max(np.abs(nus - nu0), axis=0), 0.0, atol=1e-9)


def test_otter_long_substep_is_split() -> None:
    model = OtterDynamics([VesselParams()] * 2)
    eta = np.array([[0.0, 0.0, 0.3], [5.0, 1.0, -2.0]])
    nu = np.array([[0.5, 0.0, 0.0], [2.0, 0.1, -0.05]])
    internal = model.initial_internal(nu)
    u_ref, r_ref = np.array([2.0, 1.0]), np.array([0.15, 0.1])
    one = model.step(eta, nu, internal, u_ref, r_ref, 1.0)
    e, n, i = eta, nu, internal
    for _ in range(10):
        e, n, i = model.step(e, n, i, u_ref, r_ref, 0.1)
    for a, b in zip(one, (e, n, i), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    # A 1 s sub-step stays stable over a long manoeuvre.
    _, nus, _ = simulate(model, eta, nu, u_ref, r_ref, duration=100.0, dt=1.0)
    np.testing.assert_allclose(nus[-1][:, [0, 2]], np.column_stack([u_ref, r_ref]), rtol=0.02)


def _propeller_run(model: OtterDynamics) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant propeller commands (new every 2 s, 30 s): eta and nu at every 0.1 s."""
    rng = np.random.default_rng(5)
    c = model.constants
    commands = rng.uniform(c.n_min, c.n_max, size=(15, 1, 2))  # surging, turning, reversing
    state = (np.zeros((1, 3)), np.array([[0.5, 0.0, 0.0]]), np.zeros((1, 2)))
    etas, nus = [], []
    for n_cmd in commands:
        for _ in range(20):
            state = model.step_propellers(*state, n_cmd, DT)
            etas.append(state[0])
            nus.append(state[1])
    return np.array(etas), np.array(nus)


@pytest.fixture(scope="module")
def fine_propeller_run() -> tuple[np.ndarray, np.ndarray]:
    return _propeller_run(OtterDynamics([VesselParams()], method="rk4", max_step=0.005))


@pytest.mark.parametrize("method", ["rk4", "heun"])
def test_otter_integrator_accuracy(method: str, fine_propeller_run: tuple[np.ndarray, np.ndarray]) -> None:
    """Integration error against a 5 ms RK4 reference, same propeller commands held per 0.1 s."""
    etas_c, nus_c = _propeller_run(OtterDynamics([VesselParams()], method=method))
    etas_f, nus_f = fine_propeller_run
    # RK4 loses an order where a propeller reverses (k n|n| has a kink in its 2nd derivative),
    # and the crossflow drag |w| w has one too. Measured: 3.0e-3 m (RK4), 3.5e-2 m (Heun) after
    # 30 s of random full-range commands; 2.6e-4 m / 9.9e-3 m with 0.05 s steps.
    tol = 5e-3 if method == "rk4" else 5e-2
    assert np.max(np.abs(etas_c[..., :2] - etas_f[..., :2])) < tol
    assert np.max(np.abs(nus_c - nus_f)) < tol
    assert np.max(np.abs(nus_f[..., 2])) > 0.05  # it did manoeuvre


# ------------------------------------------------------------------------------------------------
# Both models
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["kinematic", "otter"])
def test_batched_heterogeneous_equals_single(name: str) -> None:
    params = hetero_params()
    rng = np.random.default_rng(3)
    n = len(params)
    eta0 = np.column_stack([rng.uniform(-50, 50, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    nu0 = np.column_stack([rng.uniform(0.0, 1.5, n), np.zeros(n), rng.uniform(-0.05, 0.05, n)])
    u_ref = np.array([1.5, 5.0, 3.5])  # the second is above its limit
    r_ref = np.array([0.1, -0.2, 0.3])  # the third is above its limit
    batch = make_dynamics(name, params)
    etas_b, nus_b, int_b = simulate(batch, eta0, nu0, u_ref, r_ref, duration=30.0)
    for i, p in enumerate(params):
        single = make_dynamics(name, [p])
        etas_s, nus_s, int_s = simulate(
            single, eta0[i : i + 1], nu0[i : i + 1], u_ref[i : i + 1], r_ref[i : i + 1], duration=30.0
        )
        np.testing.assert_allclose(etas_b[:, i], etas_s[:, 0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(nus_b[:, i], nus_s[:, 0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(int_b[i], int_s[0], rtol=1e-12, atol=1e-12)
    # The vessels really are different (the test would be vacuous otherwise).
    assert not np.allclose(nus_b[-1, 0], nus_b[-1, 1])


@pytest.mark.parametrize("name", ["kinematic", "otter"])
def test_reference_saturation(name: str) -> None:
    params = [VesselParams(max_speed=2.0, cruise_speed=1.0, max_yaw_rate=0.1)] * 3
    model = make_dynamics(name, params)
    eta = np.zeros((3, 3))
    nu = np.array([[1.0, 0.0, 0.0]] * 3)
    internal = model.initial_internal(nu)
    over = (np.array([9.0, -1.0, 1.0]), np.array([5.0, -5.0, 0.0]))
    limits = (np.array([2.0, 0.0, 1.0]), np.array([0.1, -0.1, 0.0]))
    out_over = model.step(eta, nu, internal, *over, DT)
    out_lim = model.step(eta, nu, internal, *limits, DT)
    for a, b in zip(out_over, out_lim, strict=True):
        np.testing.assert_array_equal(a, b)
    _, nus, _ = simulate(model, eta, nu, *over, duration=60.0, internal0=internal)
    np.testing.assert_allclose(nus[-1, :, 0], [2.0, 0.0, 1.0], atol=0.02)
    np.testing.assert_allclose(nus[-1, :, 2], [0.1, -0.1, 0.0], atol=2e-3)
    if name == "kinematic":  # the kinematic states are hard-limited at every step
        assert np.all(nus[..., 0] <= 2.0) and np.all(nus[..., 0] >= 0.0)
        assert np.all(np.abs(nus[..., 2]) <= 0.1)


@pytest.mark.parametrize("name", ["kinematic", "otter"])
def test_inputs_not_mutated(name: str) -> None:
    params = hetero_params()
    model = make_dynamics(name, params)
    rng = np.random.default_rng(11)
    eta = rng.normal(size=(3, 3))
    nu = np.abs(rng.normal(size=(3, 3))) * 0.1
    internal = model.initial_internal(nu)
    u_ref = np.array([1.0, 9.0, -1.0])
    r_ref = np.array([0.5, -0.5, 0.0])
    before = [a.copy() for a in (eta, nu, internal, u_ref, r_ref)]
    out = model.step(eta, nu, internal, u_ref, r_ref, DT)
    for a, b in zip((eta, nu, internal, u_ref, r_ref), before, strict=True):
        np.testing.assert_array_equal(a, b)
    for o in out:
        for a in (eta, nu, internal, u_ref, r_ref):
            assert not np.shares_memory(o, a)
    # Mutating the outputs does not touch the inputs either.
    for o in out:
        o[...] = 123.0
    for a, b in zip((eta, nu, internal, u_ref, r_ref), before, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ["kinematic", "otter"])
def test_heading_wrapped_and_shapes(name: str) -> None:
    model = make_dynamics(name, [VesselParams(), VesselParams()])
    assert isinstance(model, Dynamics)
    assert model.name == name
    assert model.n_internal == (0 if name == "kinematic" else 2)
    eta0 = np.array([[0.0, 0.0, 3.1], [0.0, 0.0, -3.1]])
    nu0 = np.array([[1.0, 0.0, 0.17], [1.0, 0.0, -0.17]])
    internal = model.initial_internal(nu0)
    assert internal.shape == (2, model.n_internal)
    etas, nus, internal = simulate(model, eta0, nu0, [1.0, 1.0], [0.17, -0.17], duration=100.0)
    assert etas.shape == (1001, 2, 3) and nus.shape == (1001, 2, 3)
    assert np.all(etas[..., 2] <= math.pi) and np.all(etas[..., 2] > -math.pi)
    # It did spin through the wrap point several times.
    assert np.sum(np.abs(np.diff(etas[:, 0, 2])) > math.pi) >= 2
    with pytest.raises(ValueError, match="shape"):
        model.step(eta0[:1], nu0, internal, np.ones(2), np.zeros(2), DT)
    with pytest.raises(ValueError, match="shape"):
        model.step(eta0, nu0, internal, np.ones(3), np.zeros(2), DT)
    with pytest.raises(ValueError, match="dt"):
        model.step(eta0, nu0, internal, np.ones(2), np.zeros(2), 0.0)


def test_make_dynamics_factory_and_registry() -> None:
    assert set(DYNAMICS_REGISTRY) == set(DYNAMICS_MODELS)
    assert isinstance(make_dynamics("kinematic", [VesselParams()]), KinematicLagDynamics)
    assert isinstance(make_dynamics("otter", [VesselParams()]), OtterDynamics)
    with pytest.raises(ValueError, match="unknown dynamics model 'fossen'") as info:
        make_dynamics("fossen", [VesselParams()])
    assert "'kinematic'" in str(info.value) and "'otter'" in str(info.value)
    with pytest.raises(TypeError, match="VesselParams"):
        make_dynamics("kinematic", [{"max_speed": 3.0}])  # type: ignore[list-item]


def test_otter_constants_validation() -> None:
    with pytest.raises(ValueError, match="x_u"):
        OtterConstants(x_u=10.0)
    with pytest.raises(ValueError, match="positive definite"):
        OtterConstants(m23=100.0)
    with pytest.raises(ValueError, match="method"):
        OtterDynamics([VesselParams()], method="euler")  # type: ignore[arg-type]
