"""Streamlines of the harmonic field (docs/design.md §4.4), many starts integrated at once:
``dp/ds = v(p) / |v(p)|`` by the midpoint rule with local step halving and stagnation pushes to
starboard, never crossing an obstacle edge. One start runs the float version,
:func:`~marine_cas_env.cas.streamline_one.streamline_one` (bit-identical).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.cas.field_params import FieldParams
from marine_cas_env.cas.harmonic_field import HarmonicField
from marine_cas_env.cas.streamline_path import Streamline, resample_polyline

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def streamlines(
    field: HarmonicField,
    starts: ArrayLike,
    goal: ArrayLike | None = None,
    params: FieldParams | None = None,
    headings: ArrayLike | None = None,
) -> list[Streamline]:
    """Integrate streamlines from many starts (S, 2) at once (one batch, vectorised).

    ``dp/ds = v(p) / |v(p)|`` by the midpoint rule: ``d_1 = v(p) / |v(p)|``,
    ``p_mid = p + (h/2) d_1``, ``p+ = p + h v(p_mid) / |v(p_mid)|`` with ``h = step``, halved
    while the direction turns by more than ``max_turn_per_step`` or ``p -> p_mid`` or
    ``p -> p+`` would cross an obstacle edge (down to ``min_step_fraction step``).
    Stops when ``|p - goal| <= goal_tolerance`` (the goal is appended) or when the length
    budget ``length_budget_factor |goal - start| + length_budget_margin`` is spent.

    Stagnation (``|v| < stagnation_speed_fraction * |lambda_g| / (2 pi |start - goal|)``, the
    direction still reversing at the smallest step, or a step turning back on the previous
    one, i.e. jumping over a saddle): the point is pushed
    ``stagnation_perturbation`` across the direction to the goal, to its right, unless the
    craft's starboard side is the other one: its heading ``headings`` (S,) on the first step
    when given, its last direction of travel later. If that push would cross an obstacle edge,
    a quarter of it, then the other side, are tried.

    ``goal`` must be the field's goal (it is the sink; default); ``params`` default to the
    field's.
    """
    params = field.params if params is None else params
    if goal is not None and not np.allclose(np.asarray(goal, dtype=float).reshape(2), field.goal, atol=1e-9):
        raise ValueError("streamlines lead to the field's goal: build the field with this goal")
    p0 = np.atleast_2d(np.asarray(starts, dtype=float)).copy()
    if len(p0) == 1:  # the same algorithm in plain floats (bit-identical, far less call overhead)
        from marine_cas_env.cas.streamline_one import streamline_one

        heading = None if headings is None else float(np.asarray(headings, dtype=float).reshape(-1)[0])
        return [streamline_one(field, p0[0], params, heading)]
    return _streamlines_batch(field, p0, params, headings)


def _streamlines_batch(
    field: HarmonicField, p0: FloatArray, params: FieldParams, headings: ArrayLike | None
) -> list[Streamline]:
    """:func:`streamlines` with array operations over the starts ``p0`` (S, 2)."""
    goal_xy = field.goal
    n_s = len(p0)
    head = None if headings is None else np.broadcast_to(np.asarray(headings, dtype=float), (n_s,))
    step = params.step
    n_levels = max(0, int(math.floor(math.log2(1.0 / params.min_step_fraction) + 1e-9)))
    cos_turn = math.cos(params.max_turn_per_step)
    tol = max(params.goal_tolerance, step)

    dist0 = np.hypot(*(goal_xy - p0).T)
    budget = params.length_budget_factor * dist0 + params.length_budget_margin
    stag_speed = params.stagnation_speed_fraction * field.sink_speed(np.maximum(dist0, step))

    pos = p0.copy()
    length = np.zeros(n_s)
    perturb = np.zeros(n_s, dtype=np.int64)
    reached = np.zeros(n_s, dtype=bool)
    reasons = [""] * n_s
    active = np.ones(n_s, dtype=bool)
    prev_pos = np.full((n_s, 2), np.nan)  # position before the last move (direction of travel)

    inside = field.inside_obstacle(p0) if n_s else np.zeros(0, dtype=bool)
    for i in np.flatnonzero(inside):
        active[i] = False
        reasons[i] = "start inside an obstacle"
    near = active & (dist0 <= tol)
    for i in np.flatnonzero(near):
        active[i] = False
        reached[i] = True
        reasons[i] = "start within the goal tolerance"

    rec_idx: list[IntArray] = []
    rec_pos: list[FloatArray] = []

    stopped_any = [False]

    def stop(i: int, ok: bool, why: str) -> None:
        stopped_any[0] = True
        active[i] = False
        reached[i] = ok
        reasons[i] = why

    def push(idx: IntArray, q: FloatArray) -> FloatArray:
        """Move stagnated points sideways; returns their new positions (stops failures)."""
        out = q.copy()
        for k, i in enumerate(idx):
            if perturb[i] >= params.max_perturbations:
                stop(int(i), False, f"stagnation: still stuck after {perturb[i]} perturbation(s)")
                continue
            to_goal = goal_xy - q[k]
            side = np.array([to_goal[1], -to_goal[0]]) / max(float(np.hypot(*to_goal)), 1e-12)
            if not np.isnan(prev_pos[i, 0]):
                ref = q[k] - prev_pos[i]  # last direction of travel
            elif head is not None:
                ref = np.array([math.cos(head[i]), math.sin(head[i])])  # heading, at the start
            else:
                ref = np.zeros(2)
            if float(side @ np.array([ref[1], -ref[0]])) < 0.0:
                side = -side  # the starboard side of the craft
            amount = params.stagnation_perturbation
            moved = False
            for cand_dir, cand_len in ((side, amount), (side, 0.25 * amount), (-side, amount)):
                cand = q[k] + cand_len * cand_dir
                if not field.segments_hit(q[k][None], cand[None], np.array([cand_len]))[0]:
                    out[k] = cand
                    length[i] += cand_len
                    perturb[i] += 1
                    moved = True
                    break
            if not moved:
                stop(int(i), False, "stagnation: every perturbation would enter an obstacle")
        return out

    max_iter = int(np.max(budget, initial=0.0) / (step * params.min_step_fraction)) + 4 * (
        params.max_perturbations + 2
    )
    act = np.flatnonzero(active)
    for _ in range(max_iter):
        if stopped_any[0]:
            act = np.flatnonzero(active)
            stopped_any[0] = False
        if len(act) == 0:
            break
        q = pos[act]
        stag_act = stag_speed[act]
        v1 = field.velocity(q)
        s1 = np.sqrt(v1[:, 0] ** 2 + v1[:, 1] ** 2)
        new = q.copy()
        stag = s1 < stag_act
        h = np.full(len(act), step)
        d1 = v1 / np.maximum(s1, 1e-300)[:, None]
        moved = stag.copy()
        pushed = stag.copy()
        if stag.any():
            sidx = np.flatnonzero(stag)
            new[sidx] = push(act[sidx], q[sidx])
            todo = np.flatnonzero(~stag)
        else:
            todo = np.arange(len(act))
        level = 0
        while len(todo):
            qs = q[todo]
            ht = h[todo, None]
            mid = qs + 0.5 * ht * d1[todo]
            v2 = field.velocity(mid)
            s2 = np.sqrt(v2[:, 0] ** 2 + v2[:, 1] ** 2)
            d2 = v2 / np.maximum(s2, 1e-300)[:, None]
            cand = qs + ht * d2
            cosang = d1[todo, 0] * d2[:, 0] + d1[todo, 1] * d2[:, 1]
            n_t = len(todo)
            hits = field.segments_hit(
                np.vstack([qs, qs]), np.vstack([cand, mid]), np.concatenate([ht[:, 0]] * 2)
            )
            blocked = hits[:n_t] | hits[n_t:]
            weak = s2 < stag_act[todo]
            bad = (cosang < cos_turn) | blocked | weak
            if not bad.any():
                new[todo] = cand
                moved[todo] = True
                length[act[todo]] += ht[:, 0]
                break
            good = ~bad
            new[todo[good]] = cand[good]
            moved[todo[good]] = True
            length[act[todo[good]]] += ht[good, 0]
            if level >= n_levels:
                last = todo[bad]
                rev = (cosang[bad] < 0.0) | weak[bad]
                blk = blocked[bad]
                turn_only = ~rev & ~blk
                new[last[turn_only]] = cand[bad][turn_only]
                moved[last[turn_only]] = True
                length[act[last[turn_only]]] += h[last[turn_only]]
                rev_idx = last[rev]
                if len(rev_idx):
                    new[rev_idx] = push(act[rev_idx], q[rev_idx])
                    moved[rev_idx] = True
                    pushed[rev_idx] = True
                for k in last[blk & ~rev]:
                    stop(int(act[k]), False, "blocked: the streamline would enter an obstacle")
                break
            todo = todo[bad]
            h[todo] *= 0.5
            level += 1
        # A step that turns back on the previous one has jumped over a saddle: push instead.
        stepped = np.flatnonzero(moved & ~pushed)
        if len(stepped):
            before = prev_pos[act[stepped]]
            fwd = new[stepped] - q[stepped]
            back = ((fwd * (q[stepped] - before)).sum(axis=1) < 0.0) & ~np.isnan(before[:, 0])
            if back.any():
                b_idx = stepped[back]
                length[act[b_idx]] -= np.hypot(fwd[back, 0], fwd[back, 1])
                new[b_idx] = push(act[b_idx], q[b_idx])
        moved_idx = act[moved]
        prev_pos[moved_idx] = q[moved]
        pos[moved_idx] = new[moved]
        rec_idx.append(moved_idx)
        rec_pos.append(new[moved])
        live = moved_idx[active[moved_idx]]
        dg = np.hypot(goal_xy[0] - pos[live, 0], goal_xy[1] - pos[live, 1])
        arrived = dg <= tol
        broke = ~arrived & (length[live] >= budget[live])
        if arrived.any() or broke.any():
            for i in live[arrived]:
                why = "reached the goal"
                if perturb[i]:
                    why += f" after {perturb[i]} stagnation perturbation(s) to starboard"
                stop(int(i), True, why)
            for i in live[broke]:
                stop(
                    int(i),
                    False,
                    f"goal not reached within the length budget ({length[i]:.1f} m of {budget[i]:.1f} m)",
                )
    for i in np.flatnonzero(active):
        stop(int(i), False, "iteration limit reached")

    if rec_idx:
        all_idx = np.concatenate(rec_idx)
        all_pos = np.concatenate(rec_pos)
    else:
        all_idx = np.zeros(0, dtype=np.int64)
        all_pos = np.zeros((0, 2))
    order = np.argsort(all_idx, kind="stable")
    all_idx = all_idx[order]
    all_pos = all_pos[order]
    bounds = np.searchsorted(all_idx, np.arange(n_s + 1))
    spacing = params.spacing
    result = []
    for i in range(n_s):
        pts = np.vstack([p0[i][None], all_pos[bounds[i] : bounds[i + 1]]])
        total = float(length[i])
        if reached[i]:
            total += math.hypot(goal_xy[0] - pts[-1, 0], goal_xy[1] - pts[-1, 1])
            pts = np.vstack([pts, goal_xy[None]])
        result.append(
            Streamline(
                points=resample_polyline(pts, spacing),
                reached=bool(reached[i]),
                reason=reasons[i],
                length=total,
                perturbations=int(perturb[i]),
            )
        )
    return result


def streamline(
    field: HarmonicField,
    start: ArrayLike,
    goal: ArrayLike | None = None,
    params: FieldParams | None = None,
    heading: float | None = None,
) -> Streamline:
    """One streamline from ``start`` (2,) to the goal: :func:`streamlines` with one start.

    ``heading`` (rad), when given, sets the starboard side of a stagnation push at the start.
    """
    heads = None if heading is None else np.array([float(heading)])
    return streamlines(field, np.asarray(start, dtype=float).reshape(1, 2), goal, params, heads)[0]
