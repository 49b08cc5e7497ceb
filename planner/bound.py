"""Upper bounds on worst-case secrecy and energy efficiency (MODEL.md item 11).

Per slot, with forwarded rate ``zeta <= R_u`` and the UAV's power ``p <= P_peak``, the worst-case
secrecy spectral efficiency is at most

    h_P(q) = max(log2(1 + gamma P / D_u(q)) - max_a log2(1 + gamma P / D_a(q)), 0)      (1)

at ``P = P_peak`` (``h_P`` increases with ``P`` wherever ``min_a D_a > D_u`` and is 0 elsewhere),
and for any power at most the power-free supremum (the limit ``P -> inf`` of (1))

    h_inf(q) = max(log2(min_a D_a(q) / D_u(q)), 0).                                    (2)

MODEL.md item 11 writes (2) as ``log2(max_a D_a / D_u)``; the eavesdropper that counts is the
*closest* one, so the ratio takes the least ``D_a`` over the adversaries, as implemented here
(``D_a`` is the exact worst case over each disk, planner.channel). With no adversary (2) is
unbounded and only (1) is finite.

Energy: ``P(v, a) >= c1 v^3 + c2 / v >= P_min = min over v in [v_min, v_max]``, attained at
``v* = (c2 / (3 c1))^(1/4)`` clipped to the speed limits (the function is convex in v > 0). For a
periodic mission the kinetic term vanishes, so ``E >= E_min = T P_min``; otherwise the kinetic term
is at least ``m (max(v_min - a_max dt, 0)^2 - v_max^2) / 2`` and ``E_min`` includes it: the launch
speed is at most ``v_max``, and the speed after the last slot, ``|v[N] + a[N] dt|``, is bounded
below only through ``|v[N]| >= v_min`` and ``|a[N]| <= a_max`` (no limit applies to it itself).

Secrecy over the mission: ``S <= B T_fwd max_q h(q)`` with ``T_fwd`` the forwarding time,
``(N - 1) dt`` when the BS relays (the UAV cannot forward in slot 1) and ``T`` otherwise. So

    EE <= B T_fwd max_q h_{P_peak}(q) / E_min.                                          (3)

For the paper preset this is about 1 bit/s/Hz near (0, -70) m and about 9.9 kbit/J, far below
the paper's Table I (74.55 kbit/J): the paper's numbers cannot be reached in its geometry.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import maximum_filter
from scipy.optimize import minimize

from .channel import squared_distance_m2
from .evaluate import min_adversary_distance_m2
from .scenario import Scenario
from .errors import InputError

__all__ = [
    "Bound",
    "secrecy_se_map",
    "best_secrecy_point",
    "min_propulsion_power",
    "ee_upper_bound",
    "ratio_to_bound",
]

_GRID_POINTS = 241  # per axis of the coarse search grid
_REFINE_STARTS = 8  # local maxima of the grid refined with Nelder-Mead


def secrecy_se_map(scenario: Scenario, xs_m: np.ndarray, ys_m: np.ndarray, power_W: float | None = None) -> np.ndarray:
    """Per-point worst-case secrecy spectral efficiency [bit/s/Hz], eq. (1) or (2) above.

    ``xs_m``, ``ys_m``: east and north [m], any broadcastable shapes (e.g. from ``np.meshgrid``);
    the result has their broadcast shape. ``power_W``: the UAV's transmit power [W], default its
    peak ``scenario.uav_peak_W``; ``math.inf`` gives the power-free supremum (2), which is
    ``inf`` everywhere when there is no adversary.
    """
    x, y = np.broadcast_arrays(np.asarray(xs_m, dtype=float), np.asarray(ys_m, dtype=float))
    q = np.stack([x, y], axis=-1)
    p = scenario.uav_peak_W if power_W is None else float(power_W)
    if not p > 0:
        raise InputError(f"secrecy_se_map: power_W = {p!r}, expected > 0 (or None for the peak power)")
    d_u = squared_distance_m2(q, scenario.user_m, scenario.altitude_m)
    d_a = min_adversary_distance_m2(scenario, q)
    if math.isinf(p):
        if d_a is None:
            return np.full(x.shape, np.inf)
        return np.maximum(np.log2(d_a / d_u), 0.0)
    g = scenario.gamma_m2_per_W * p
    r_u = np.log2(1.0 + g / d_u)
    r_e = np.zeros_like(r_u) if d_a is None else np.log2(1.0 + g / d_a)
    return np.maximum(r_u - r_e, 0.0)


def _search_box_m(scenario: Scenario) -> tuple[float, float, float, float]:
    """A box around every node (user, BS, disks, start), widened by max(its size, 2 H) [m]."""
    pts = [scenario.user_m, scenario.start_m]
    if scenario.bs_m is not None:
        pts.append(scenario.bs_m)
    for d in scenario.adversaries:
        cx, cy = d.center_m
        pts += [(cx - d.radius_m, cy - d.radius_m), (cx + d.radius_m, cy + d.radius_m)]
    arr = np.asarray(pts, dtype=float)
    lo, hi = arr.min(axis=0), arr.max(axis=0)
    margin = max(float(np.max(hi - lo)), 2.0 * scenario.altitude_m)
    return lo[0] - margin, hi[0] + margin, lo[1] - margin, hi[1] + margin


def best_secrecy_point(scenario: Scenario, power_W: float | None = None) -> tuple[np.ndarray, float]:
    """The point of the plane maximising :func:`secrecy_se_map`, and the maximum [m], [bit/s/Hz].

    A coarse grid (241 x 241) over a box around the nodes (see ``_search_box_m``; far from the
    nodes ``D_a / D_u -> 1`` and the map vanishes), then Nelder-Mead from the grid's best local
    maxima (the map has kinks where the closest adversary changes, so a derivative-free method).
    ``power_W`` as in :func:`secrecy_se_map`; with ``math.inf`` and no adversary the supremum is
    unbounded and ``(user position, inf)`` is returned.
    """
    if power_W is not None and math.isinf(power_W) and not scenario.adversaries:
        return np.asarray(scenario.user_m, dtype=float), math.inf
    x0, x1, y0, y1 = _search_box_m(scenario)
    xs = np.linspace(x0, x1, _GRID_POINTS)
    ys = np.linspace(y0, y1, _GRID_POINTS)
    grid = secrecy_se_map(scenario, xs[None, :], ys[:, None], power_W)  # [iy, ix]
    peaks = (grid == maximum_filter(grid, size=3, mode="nearest")) & (grid > 0)
    iy, ix = np.nonzero(peaks)
    if len(iy) == 0:  # nowhere positive: every point is a maximiser; report the user's position
        return np.asarray(scenario.user_m, dtype=float), 0.0
    order = np.argsort(grid[iy, ix])[::-1][:_REFINE_STARTS]
    step = max(xs[1] - xs[0], ys[1] - ys[0])

    def negative(p: np.ndarray) -> float:
        return -float(secrecy_se_map(scenario, p[0], p[1], power_W))

    best_p, best_h = np.array([xs[ix[order[0]]], ys[iy[order[0]]]]), float(grid[iy[order[0]], ix[order[0]]])
    for k in order:
        start = np.array([xs[ix[k]], ys[iy[k]]])
        res = minimize(
            negative, start, method="Nelder-Mead",
            options={"xatol": 1e-4, "fatol": 1e-12, "initial_simplex": [start, start + [step, 0], start + [0, step]]},
        )
        if -res.fun > best_h:
            best_p, best_h = np.asarray(res.x, dtype=float), float(-res.fun)
    return best_p, best_h


def min_propulsion_power(scenario: Scenario) -> tuple[float, float]:
    """Least straight-and-level propulsion power and its speed, ``(P_min [W], v* [m/s])``.

    ``min over v in [v_min, v_max] of c1 v^3 + c2 / v`` (Zeng & Zhang 2017 eq. (7) with a = 0,
    a lower bound on the power at any acceleration); ``v* = (c2 / (3 c1))^(1/4)`` clipped.
    """
    c1, c2 = scenario.c1_kg_per_m, scenario.c2_kg_m3_per_s4
    v = min(max((c2 / (3.0 * c1)) ** 0.25, scenario.v_min_mps), scenario.v_max_mps)
    return c1 * v**3 + c2 / v, v


@dataclass(frozen=True, eq=False)
class Bound:
    """Upper bounds on what any feasible plan of a scenario can achieve (eqs. (1)-(3) above).

    ``secrecy_se_max`` [bit/s/Hz]: max over the plane of (1) at the UAV's peak power, attained at
    ``point_m`` (2,) [m]; ``secrecy_se_sup`` [bit/s/Hz]: max of the power-free supremum (2) at
    ``sup_point_m`` (``inf`` without adversaries). ``min_power_W`` at ``min_power_speed_mps``;
    ``min_energy_J`` the least mission energy; ``forwarding_time_s`` the time the UAV can forward.
    ``ee_max_bit_per_J``: (3) with ``secrecy_se_max``; ``ee_max_power_free_bit_per_J``: the same
    with ``secrecy_se_sup`` (MODEL.md item 11's form, looser).
    """

    secrecy_se_max: float
    point_m: np.ndarray
    secrecy_se_sup: float
    sup_point_m: np.ndarray
    min_power_W: float
    min_power_speed_mps: float
    min_energy_J: float
    forwarding_time_s: float
    ee_max_bit_per_J: float
    ee_max_power_free_bit_per_J: float

    def as_dict(self) -> dict[str, object]:
        """Plain JSON-ready values (points as lists; an infinite value as None)."""
        out: dict[str, object] = {}
        for k, v in asdict(self).items():
            if isinstance(v, np.ndarray):
                out[k] = [float(x) for x in v]
            elif isinstance(v, float) and not math.isfinite(v):
                out[k] = None
            else:
                out[k] = v
        return out


def ee_upper_bound(scenario: Scenario) -> Bound:
    """Energy-efficiency upper bound of a scenario, eq. (3): ``B T_fwd h_max / E_min`` [bit/J]."""
    s = scenario
    point, h_max = best_secrecy_point(s)
    sup_point, h_sup = best_secrecy_point(s, math.inf)
    p_min, v_star = min_propulsion_power(s)
    e_min = s.horizon_s * p_min
    if not s.periodic:
        v_end_min = max(s.v_min_mps - s.a_max_mps2 * s.dt_s, 0.0)
        # (valid for every energy model: E_eta >= E_1, the paper's, for any eta <= 1)
        e_min += 0.5 * s.mass_kg * (v_end_min**2 - s.v_max_mps**2)
    t_fwd = (s.slots - 1) * s.dt_s if s.has_bs else s.horizon_s
    if e_min <= 0:
        ee, ee_free = math.inf, math.inf
    else:
        ee = s.bandwidth_Hz * t_fwd * h_max / e_min
        ee_free = s.bandwidth_Hz * t_fwd * h_sup / e_min if math.isfinite(h_sup) else math.inf
    return Bound(
        secrecy_se_max=h_max,
        point_m=point,
        secrecy_se_sup=h_sup,
        sup_point_m=sup_point,
        min_power_W=p_min,
        min_power_speed_mps=v_star,
        min_energy_J=e_min,
        forwarding_time_s=t_fwd,
        ee_max_bit_per_J=ee,
        ee_max_power_free_bit_per_J=ee_free,
    )


def ratio_to_bound(ee_bit_per_J: float, bound: Bound) -> float:
    """A plan's energy efficiency as a fraction of the bound, ``EE / ee_max_bit_per_J`` (<= 1)."""
    if not math.isfinite(bound.ee_max_bit_per_J) or bound.ee_max_bit_per_J <= 0:
        return math.nan
    return float(ee_bit_per_J) / bound.ee_max_bit_per_J
