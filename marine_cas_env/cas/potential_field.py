"""Path re-planning with a harmonic potential field built by the panel method (docs/design.md §4.4, paper 4.1).

Sign convention (docs/design.md §4.4; the paper's signs are not consistent): the velocity field is the
gradient of the potential, ``v = grad(phi)``; streamlines climb ``phi`` to the goal.

Field terms, with ``p`` a point, ``p_g`` the goal and ``1 / (2 pi)`` written ``k``:

* goal sink, strength ``lambda_g < 0``::

      phi_g(p) = k lambda_g ln|p - p_g|,     v_g(p) = k lambda_g (p - p_g) / |p - p_g|^2

* optional uniform stream (default ``U = 0``)::

      phi_u(p) = V_inf . p,     V_inf = U (cos alpha, sin alpha)

* constant-strength source panels from ``A`` to ``B`` (length ``L``, unit tangent
  ``t = (B - A) / L``, left normal ``n_L = (-t_y, t_x)``), per unit strength::

      v_panel(p) = k [ ln(|p - A| / |p - B|) t + beta n_L ],
      beta = atan2((p - A) x (p - B), (p - A) . (p - B))      (signed angle the panel subtends)
      phi_panel(p) = k [ (L - xi) ln|p - B| + xi ln|p - A| - L + eta beta ],
      xi = (p - A) . t,  eta = (p - A) . n_L

  (the closed forms of ``k int_0^L (p - s) / |p - s|^2 dl`` and ``k int_0^L ln|p - s| dl``).

Boundary condition (paper eq. 7) at each control point ``c_i`` (panel midpoint, outward unit
normal ``n_i``), all panels of all obstacles in one system::

    sum_j A_ij lambda_j = V_i - (v_g(c_i) + V_inf) . n_i,
    A_ii = 1/2,  A_ij = v_panel_j(c_i) . n_i  (i != j).

Automatic ``V_i`` (after Fahimi 2009, as the paper does): all ``V_i = c``. ``lambda`` is affine in
``c``: one factorisation of ``A`` (one ``solve`` with several right-hand sides) gives
``A x_1 = 1``, ``A x_g = b_g`` and ``A x_u = b_u``
(``b_g = v_g(c_i) . n_i / lambda_g``, ``b_u = V_inf . n_i``), so::

    lambda = c x_1 - lambda_g x_g - x_u,
    S = sum_j lambda_j L_j = c s_1 - lambda_g s_g - s_u      (s_* = L . x_*),
    c = ((-lambda_g) (kappa - s_g) + s_u) / s_1              gives S = kappa (-lambda_g),

which meets the convergence condition (paper eq. 8) ``0 < S < -lambda_g`` for ``0 < kappa < 1``.
``c`` must stay positive (with ``V_i = 0`` the boundary is a streamline and paths graze or cross
thin obstacles). If ``c`` would fall below the floor ``c_min = f kappa (-lambda_g) / s_1``
(``f = min_normal_speed_fraction``), the sink is strengthened to the ``lambda_g`` that gives
``c = c_min``: ``-lambda_g = -s_u / (kappa (1 - f) - s_g)``. When ``kappa (1 - f) <= s_g`` no sink
strength helps: the goal is enclosed by obstacles (``s_g ~ 1`` for a goal inside a polygon),
and the field refuses to build.

Panels. The union boundary of the obstacles is split into panels no longer than
``max_panel_length``; then, locally, every panel longer than ``thickness_factor`` times the
local size of the body is split again, the size being the shorter of two rays cast from the
panel midpoint along the normal: inwards (the body's thickness) and outwards (the gap to the
next boundary, e.g. across a U cavity or to a nearby obstacle), floored at
``min_panel_length``. A 0.2 m thick plate therefore gets 0.2 m panels. Outward normals come from
each polygon's signed area, so either vertex orientation works. Overlapping obstacles: edges
are cut where they cross other obstacles' edges and the pieces whose outer side lies inside
another obstacle are dropped, so the panels describe the boundary of the union (coincident
same-side pieces are kept once; a polygon inside another contributes nothing).

Leak refinement. Constant-strength panels induce ``(lambda_1 t_1 - lambda_2 t_2) ln(1/r) / (2 pi)``
next to a joint; where that points into the body (concave corners where ``lambda > 0``, convex
ones where ``lambda < 0``, typically on the side facing a close goal) the flow enters the body
over a stretch proportional to the panel length, although ``v . n = V_i`` holds at every
control point. After each solve the normal speed is probed along every panel and the panels
whose inflow stretch exceeds ``leak_tolerance`` are halved (``leak_refinements`` rounds).

Streamlines integrate ``dp/ds = v(p) / |v(p)|`` (unit speed in arc length ``s``) with the
midpoint (RK2) rule at a fixed step, halved locally (down to ``min_step_fraction``) where the
direction turns more than ``max_turn_per_step`` within a step or the step would cross an
obstacle edge, then resample the result by arc length.

What the method guarantees: ``phi`` is harmonic outside the obstacles, so it has no local
maximum except the goal, and condition (8) makes the far field a net sink: every streamline
ends at the goal unless it runs into a stagnation point (a saddle of ``phi``, met only from a
set of starts of measure zero, e.g. the dividing streamline in front of an obstacle); those are
detected (vanishing speed or a reversing direction) and the point is pushed to starboard. A
start inside a U's cavity flows out of the mouth and round to the goal, because the cavity
walls are sources (``V_i > 0``) and the only sink is outside. The discrete field meets
``V_i > 0`` exactly at the control points only: the panel-length rule and the leak refinement
keep the walls repelling elsewhere except in stretches shorter than ``leak_tolerance`` next to
joints, and the integrator never crosses an obstacle edge: a streamline that heads into such a
stretch (only starts hugging the wall next to a corner do) stops with ``reached=False`` and
reason ``"blocked: ..."``, which the local planner reports as a fallback.

The code is split by job, and this module re-exports the public names:
:mod:`~marine_cas_env.cas.field_params` (parameters), :mod:`~marine_cas_env.cas.polygon_ops`
(polygon cleaning, union, inflation, swept disks), :mod:`~marine_cas_env.cas.panels` (kernels
and panels), :mod:`~marine_cas_env.cas.harmonic_field` (the solve),
:mod:`~marine_cas_env.cas.streamlines` and :mod:`~marine_cas_env.cas.streamline_one`
(integration), :mod:`~marine_cas_env.cas.local_planner` and
:mod:`~marine_cas_env.cas.field_plot` (Fig. 5).
"""

from __future__ import annotations

from marine_cas_env.cas.field_params import FieldParams
from marine_cas_env.cas.field_plot import fig5_scene, plot_field
from marine_cas_env.cas.harmonic_field import HarmonicField
from marine_cas_env.cas.local_planner import LocalPlan, plan_local_path
from marine_cas_env.cas.panels import Panels, build_panels, panel_potential, panel_velocity
from marine_cas_env.cas.polygon_ops import inflate_polygon, swept_disk_polygon
from marine_cas_env.cas.streamline_path import Streamline
from marine_cas_env.cas.streamlines import streamline, streamlines

__all__ = [
    "FieldParams",
    "HarmonicField",
    "LocalPlan",
    "Panels",
    "Streamline",
    "build_panels",
    "fig5_scene",
    "inflate_polygon",
    "panel_potential",
    "panel_velocity",
    "plan_local_path",
    "plot_field",
    "streamline",
    "streamlines",
    "swept_disk_polygon",
]
