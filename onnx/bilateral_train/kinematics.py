"""The Touch's kinematics (shared/src/kinematics.rs, `TouchKinematics::TOUCH`) and what the
trainer does with it: the tool tip of joint angles, and `shift_height`, a demonstration moved
up or down as if the paper stood higher or lower (`--height-shift`).

θ3 is absolute (from the vertical), as in the recordings: the tip is at radius
r = L1 cos θ2 + L2 sin θ3 from the base axis, azimuth θ1, height L1 sin θ2 − L2 cos θ3 + base."""

from __future__ import annotations

import numpy as np

L1_M, L2_M, BASE_HEIGHT_M = 0.135, 0.135, 0.16


def tip(theta: np.ndarray) -> np.ndarray:
    """Tool-tip position [..., 3] (m) of joint angles [..., 3] (rad)."""
    t1, t2, t3 = theta[..., 0], theta[..., 1], theta[..., 2]
    r = L1_M * np.cos(t2) + L2_M * np.sin(t3)
    return np.stack((-r * np.sin(t1), r * np.cos(t1), L1_M * np.sin(t2) - L2_M * np.cos(t3) + BASE_HEIGHT_M), axis=-1)


def jacobian(theta: np.ndarray) -> np.ndarray:
    """∂tip/∂θ [..., 3, 3] (rows x, y, z; columns θ1, θ2, θ3)."""
    t1, t2, t3 = theta[..., 0], theta[..., 1], theta[..., 2]
    r = L1_M * np.cos(t2) + L2_M * np.sin(t3)
    s1, c1 = np.sin(t1), np.cos(t1)
    j = np.empty(theta.shape[:-1] + (3, 3))
    j[..., 0, 0], j[..., 1, 0], j[..., 2, 0] = -r * c1, -r * s1, 0.0
    j[..., 0, 1], j[..., 1, 1], j[..., 2, 1] = L1_M * np.sin(t2) * s1, -L1_M * np.sin(t2) * c1, L1_M * np.cos(t2)
    j[..., 0, 2], j[..., 1, 2], j[..., 2, 2] = -L2_M * np.cos(t3) * s1, L2_M * np.cos(t3) * c1, L2_M * np.sin(t3)
    return j


def _elbow_angles(theta: np.ndarray, height_shift_m: np.ndarray) -> np.ndarray:
    """θ2, θ3 [..., 2] that put the tip `height_shift_m` higher at the same radius and azimuth,
    on the same elbow branch as `theta`. In absolute link angles (θ2 and ψ = θ3 − π/2 from the
    horizontal) the arm is a planar two-link arm with equal links: both links make the angle
    ±α with the line from the shoulder to the tip, cos α = d / (L1 + L2)."""
    t2, t3 = theta[..., 1], theta[..., 2]
    psi = t3 - np.pi / 2
    r = L1_M * np.cos(t2) + L2_M * np.cos(psi)
    h = L1_M * np.sin(t2) + L2_M * np.sin(psi) + height_shift_m
    d = np.hypot(r, h)
    if np.any(d >= L1_M + L2_M):
        raise ValueError(f"--height-shift: a shifted tip is out of the arm's reach ({d.max():.4f} m)")
    alpha = np.sign(t2 - psi) * np.arccos(d / (L1_M + L2_M))
    bearing = np.arctan2(h, r)
    return np.stack((bearing + alpha, bearing - alpha + np.pi / 2), axis=-1)


def shift_height(values: np.ndarray, height_shift_m: np.ndarray | float) -> np.ndarray:
    """The 18 values (contract.VALUES: slave θ, θ̇, τ then master θ, θ̇, τ) [..., 18] of the
    same motion `height_shift_m` [...] higher (negative: lower): each arm's tip moved by that
    along z (θ1 and the tip's radius kept), its tip velocity kept (θ̇' = J'^-1 J θ̇) and the
    force at its tip kept (τ' = J'^T J^-T τ). That is the demonstration the person would have
    given with the paper that much higher, to first order: what it leaves out is the
    difference in the arm's own dynamics and friction between the two postures."""
    values = np.asarray(values, dtype=np.float64)
    shift = np.broadcast_to(np.asarray(height_shift_m, dtype=np.float64), values.shape[:-1])
    shifted = values.copy()
    for arm in (0, 9):
        theta, dtheta, tau = (values[..., arm + k: arm + k + 3] for k in (0, 3, 6))
        moved = theta.copy()
        moved[..., 1:] = _elbow_angles(theta, shift)
        before, after = jacobian(theta), jacobian(moved)
        tip_velocity = np.einsum("...ij,...j->...i", before, dtheta)
        tip_force = np.linalg.solve(np.swapaxes(before, -1, -2), tau[..., None])[..., 0]
        shifted[..., arm: arm + 3] = moved
        shifted[..., arm + 3: arm + 6] = np.linalg.solve(after, tip_velocity[..., None])[..., 0]
        shifted[..., arm + 6: arm + 9] = np.einsum("...ji,...j->...i", after, tip_force)
    return shifted
