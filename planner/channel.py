"""Line-of-sight channel: squared distances and spectral efficiencies (MODEL.md "Conventions").

Pure numpy functions; positions are (..., 2) arrays of (east, north) in metres, the UAV at the
fixed altitude ``H`` and every ground node at 0 m.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "squared_distance_m2",
    "worst_case_squared_distance_m2",
    "min_worst_case_squared_distance_m2",
    "spectral_efficiency",
    "adversary_spectral_efficiency",
]


def squared_distance_m2(q_m: np.ndarray, node_m: np.ndarray | tuple[float, float], altitude_m: float) -> np.ndarray:
    """Squared 3-D distance from the UAV to a ground node, ``D[n] = |q[n] - w|^2 + H^2`` [m^2]."""
    diff = np.asarray(q_m, dtype=float) - np.asarray(node_m, dtype=float)
    return np.sum(diff * diff, axis=-1) + altitude_m**2


def worst_case_squared_distance_m2(
    q_m: np.ndarray, center_m: np.ndarray | tuple[float, float], radius_m: float, altitude_m: float
) -> np.ndarray:
    """Least squared distance from the UAV to any point of an adversary disk [m^2].

    ``D_a[n] = max(|q[n] - c_a| - R_a, 0)^2 + H^2``: the exact minimum over the disk (MODEL.md,
    replacing the paper's ``(sqrt(d) - R_a^2)^2``, which is wrong).
    """
    diff = np.asarray(q_m, dtype=float) - np.asarray(center_m, dtype=float)
    horizontal = np.maximum(np.hypot(diff[..., 0], diff[..., 1]) - radius_m, 0.0)
    return horizontal**2 + altitude_m**2


def min_worst_case_squared_distance_m2(
    q_m: np.ndarray, disks: "list[tuple[tuple[float, float], float]]", altitude_m: float
) -> np.ndarray:
    """The worst case over every adversary disk, ``D_e[n] = min_a D_a[n]`` [m^2] (MODEL.md).

    ``disks``: a non-empty sequence of (centre [m], radius [m]); the result has the shape of
    ``q_m`` without its last axis.
    """
    return np.min([worst_case_squared_distance_m2(q_m, c, r, altitude_m) for c, r in disks], axis=0)


def spectral_efficiency(power_W: np.ndarray, squared_distance: np.ndarray, gamma_m2_per_W: float) -> np.ndarray:
    """Shannon spectral efficiency of a free-space link, ``log2(1 + gamma p / D)`` [bit/s/Hz]."""
    return np.log2(1.0 + gamma_m2_per_W * np.asarray(power_W, dtype=float) / np.asarray(squared_distance, dtype=float))


def adversary_spectral_efficiency(
    q_m: np.ndarray,
    power_W: np.ndarray,
    disks: "list[tuple[tuple[float, float], float]]",
    altitude_m: float,
    gamma_m2_per_W: float,
) -> np.ndarray:
    """Worst-case eavesdropper spectral efficiency ``R_e[n] = max_a log2(1 + gamma p_u[n] / D_a[n])``.

    ``disks`` is a sequence of (centre, radius). With no adversary the result is all zeros.
    """
    q = np.asarray(q_m, dtype=float)
    if not disks:
        return np.zeros(q.shape[:-1])
    d_min = min_worst_case_squared_distance_m2(q, disks, altitude_m)
    return spectral_efficiency(power_W, d_min, gamma_m2_per_W)
