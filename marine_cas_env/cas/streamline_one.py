"""One streamline of a harmonic field in plain floats: the single-start case of ``streamlines``.

:func:`marine_cas_env.cas.streamlines.streamlines` integrates many starts at once with
array operations; a local re-plan integrates one, and then every array operation of the batch
code works on one point and costs its call overhead (about a microsecond each, some 60 per
step besides the field evaluations). :func:`streamline_one` runs the same algorithm (midpoint
rule ``d_1 = v(p) / |v(p)|``, ``p_mid = p + (h/2) d_1``, ``p+ = p + h v(p_mid) / |v(p_mid)|``,
step halving, edge-crossing tests, stagnation pushes to starboard, saddle detection, goal and
length-budget stops; see ``streamlines``) with the point's coordinates as Python floats.

Every arithmetic operation is the one of the batch code on the same numbers, in the same
order: ``+ - * /`` and ``sqrt`` are correctly rounded in both, and the operations whose result
could depend on the implementation (the field's panel sums, ``hypot``, the edge tests) still go
through the same numpy calls. The result is bit-identical to ``streamlines`` with one start
(``tests/test_streamline_one.py``).

The field velocity at one point (:func:`field_velocity_one`) is ``_velocity`` of the field for a
(1, 2) array, with the sink term in floats:

    v = k lambda_g (p - p_g) / max(|p - p_g|^2, 1e-300) + V_inf + sum_j [ln(r_A / r_B) lt_j + beta_j ln_j]

(``k = 1 / (2 pi)``, ``lt_j = k lambda_j t_j``, ``ln_j = k lambda_j n_L,j``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.cas import dense
from marine_cas_env.cas.panel_kernels import INV_2PI, TINY_R2, panel_terms_rows
from marine_cas_env.cas.streamline_path import Streamline, resample_polyline

if TYPE_CHECKING:
    from marine_cas_env.cas.field_params import FieldParams
    from marine_cas_env.cas.harmonic_field import HarmonicField

FloatArray = NDArray[np.float64]


def field_velocity_one(field: HarmonicField, px: float, py: float) -> tuple[float, float]:
    """``field._velocity(np.array([[px, py]]))[0]`` as two floats (m/s, field units), bit-identical."""
    gx, gy = field.goal_xy
    dx = px - gx
    dy = py - gy
    r2 = max(dx * dx + dy * dy, TINY_R2)
    c = INV_2PI * field.sink_strength / r2
    sx, sy = field.stream_xy
    vx = c * dx + sx
    vy = c * dy + sy
    rows = field.panel_rows
    if rows is not None:
        log_ratio, beta = panel_terms_rows(px, py, *rows)
        w = dense.matmul(log_ratio, field._lt) + dense.matmul(beta, field._ln)
        vx = vx + float(w[0, 0])
        vy = vy + float(w[0, 1])
    return vx, vy


def streamline_one(
    field: HarmonicField, start: FloatArray, params: FieldParams, heading: float | None
) -> Streamline:
    """``streamlines(field, start[None], params=params, headings=[heading])[0]``, in floats.

    Args:
        field: the harmonic field (its goal is the sink).
        start: start point (2,) (m).
        params: streamline parameters.
        heading: the craft's heading (rad) for the starboard side of a push at the start.
    """
    goal_xy = field.goal
    gx, gy = float(goal_xy[0]), float(goal_xy[1])
    p0 = np.asarray(start, dtype=float).reshape(1, 2).copy()
    step = params.step
    n_levels = max(0, int(math.floor(math.log2(1.0 / params.min_step_fraction) + 1e-9)))
    cos_turn = math.cos(params.max_turn_per_step)
    tol = max(params.goal_tolerance, step)
    dist0_arr = np.hypot(*(goal_xy - p0).T)
    dist0 = float(dist0_arr[0])
    budget = float(params.length_budget_factor * dist0_arr[0] + params.length_budget_margin)
    stag_speed = float((params.stagnation_speed_fraction * field.sink_speed(np.maximum(dist0_arr, step)))[0])

    px, py = float(p0[0, 0]), float(p0[0, 1])
    length = 0.0
    perturb = 0
    reached = False
    reason = ""
    active = True
    prev: tuple[float, float] | None = None  # position before the last move
    rec: list[tuple[float, float]] = []

    if field.inside_obstacle(p0)[0]:
        active, reason = False, "start inside an obstacle"
    elif dist0 <= tol:
        active, reached, reason = False, True, "start within the goal tolerance"

    def push(qx: float, qy: float) -> tuple[float, float]:
        """Move a stagnated point sideways (``streamlines``' push, same operations)."""
        nonlocal active, reached, reason, length, perturb
        if perturb >= params.max_perturbations:
            active, reached, reason = False, False, f"stagnation: still stuck after {perturb} perturbation(s)"
            return qx, qy
        q = np.array([qx, qy])
        to_goal = goal_xy - q
        side = np.array([to_goal[1], -to_goal[0]]) / max(float(np.hypot(*to_goal)), 1e-12)
        if prev is not None:
            ref = q - np.array(prev)
        elif heading is not None:
            ref = np.array([math.cos(heading), math.sin(heading)])
        else:
            ref = np.zeros(2)
        if float(side @ np.array([ref[1], -ref[0]])) < 0.0:
            side = -side
        amount = params.stagnation_perturbation
        for cand_dir, cand_len in ((side, amount), (side, 0.25 * amount), (-side, amount)):
            cand = q + cand_len * cand_dir
            if not field.segments_hit(q[None], cand[None], np.array([cand_len]))[0]:
                length += cand_len
                perturb += 1
                return float(cand[0]), float(cand[1])
        active, reached, reason = False, False, "stagnation: every perturbation would enter an obstacle"
        return qx, qy

    max_iter = int(max(budget, 0.0) / (step * params.min_step_fraction)) + 4 * (params.max_perturbations + 2)
    for _ in range(max_iter):
        if not active:
            break
        v1x, v1y = field_velocity_one(field, px, py)
        s1 = math.sqrt(v1x * v1x + v1y * v1y)
        nx, ny = px, py
        stag = s1 < stag_speed
        h = step
        m1 = max(s1, 1e-300)
        d1x, d1y = v1x / m1, v1y / m1
        moved = pushed = stag
        if stag:
            nx, ny = push(px, py)
        level = 0
        while not stag:
            half = 0.5 * h
            mx, my = px + half * d1x, py + half * d1y
            v2x, v2y = field_velocity_one(field, mx, my)
            s2 = math.sqrt(v2x * v2x + v2y * v2y)
            m2 = max(s2, 1e-300)
            d2x, d2y = v2x / m2, v2y / m2
            cx, cy = px + h * d2x, py + h * d2y
            cosang = d1x * d2x + d1y * d2y
            hits = field.segments_hit(
                np.array([[px, py], [px, py]]), np.array([[cx, cy], [mx, my]]), np.array([h, h])
            )
            blocked = bool(hits[0] or hits[1])
            weak = s2 < stag_speed
            if not (cosang < cos_turn or blocked or weak):
                nx, ny, moved = cx, cy, True
                length += h
                break
            if level >= n_levels:
                rev = cosang < 0.0 or weak
                if not rev and not blocked:
                    nx, ny, moved = cx, cy, True
                    length += h
                if rev:
                    nx, ny = push(px, py)
                    moved = pushed = True
                if blocked and not rev:
                    active, reached, reason = False, False, "blocked: the streamline would enter an obstacle"
                break
            h *= 0.5
            level += 1
        # A step that turns back on the previous one has jumped over a saddle: push instead.
        if moved and not pushed and prev is not None:
            fx, fy = nx - px, ny - py
            if fx * (px - prev[0]) + fy * (py - prev[1]) < 0.0:
                length -= float(np.hypot(fx, fy))
                nx, ny = push(px, py)
        if not moved:
            continue
        prev = (px, py)
        px, py = nx, ny
        rec.append((px, py))
        if not active:
            continue
        dg = float(np.hypot(gx - px, gy - py))
        if dg <= tol:
            why = "reached the goal"
            if perturb:
                why += f" after {perturb} stagnation perturbation(s) to starboard"
            active, reached, reason = False, True, why
        elif length >= budget:
            active, reached = False, False
            reason = f"goal not reached within the length budget ({length:.1f} m of {budget:.1f} m)"
    if active:
        active, reached, reason = False, False, "iteration limit reached"

    pts = np.vstack([p0, np.array(rec).reshape(-1, 2)])
    total = length
    if reached:
        total += math.hypot(goal_xy[0] - pts[-1, 0], goal_xy[1] - pts[-1, 1])
        pts = np.vstack([pts, goal_xy[None]])
    return Streamline(
        points=resample_polyline(pts, params.spacing),
        reached=reached,
        reason=reason,
        length=float(total),
        perturbations=perturb,
    )


__all__ = ["field_velocity_one", "streamline_one"]
