"""The rotation coordinate of a pose task: the world rotation vector and its Jacobian.

A pose task controls the orientation ``R`` of the end-effector frame by the world rotation
vector ``phi`` of the rotation since the start orientation ``R_0``:

    exp([phi]x) = R R_0^T                                        (rad, world axes)

The deformation model treats ``phi`` as a linear coordinate, driven by the measured torque
(N m), so a torque impulse leaves ``phi = C_d,rot^-1 ∫tau dt`` whatever the axes.
The coordinate's rate is not the angular velocity ``omega`` (rad/s, world axes); with the
left Jacobian ``J_l`` of SO(3),

    omega = J_l(phi) dphi/dt,      dphi/dt = J_l(phi)^-1 omega,
    J_l(phi)^-1 = I - [phi]x / 2 + beta(theta) [phi]x^2,
    beta(theta) = (1 - (theta / 2) cot(theta / 2)) / theta^2,    theta = |phi|,

so the task Jacobian of the rotation rows is ``J_phi = J_l(phi)^-1 J_omega`` and its drift
term is ``dJ_phi dq = J_l(phi)^-1 (dJ_omega dq) + (d/dt J_l(phi)^-1) omega``. Both are
formed here from ``phi`` and ``omega``; tests check them against finite differences.

``phi`` is kept continuous: :func:`unwrapped_rotation_vector` picks, among the rotation
vectors of one rotation (``log3`` rotated by whole turns), the one nearest to the previous
``phi``, so a twist through pi does not jump. The chart is singular at ``theta = 2 pi``
(``J_l`` is not invertible there): a pose task keeps ``|phi|`` below about 6 rad.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

_TWO_PI = 2.0 * math.pi


def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[v]x`` of a 3-vector (``[v]x w = v x w``)."""
    return pin.skew(np.asarray(v, dtype=float))


def unwrapped_rotation_vector(rotation: np.ndarray, phi_near: np.ndarray) -> np.ndarray:
    """The rotation vector of ``rotation`` (3, 3) nearest to ``phi_near`` (rad, (3,)).

    Every ``u (theta + 2 pi k)`` (``u`` the unit axis, ``k`` an integer) is a rotation
    vector of the same rotation; this returns the one closest to ``phi_near``.
    """
    phi = pin.log3(rotation)
    theta = float(_norm(phi))
    if theta < 1e-12:  # the identity: the axis is free; a whole turn about phi_near's axis
        t_near = float(_norm(phi_near))
        if t_near < math.pi:
            return phi
        k = round(t_near / _TWO_PI)
        return phi_near * (k * _TWO_PI / t_near)
    axis = phi / theta
    # theta + 2 pi k along the axis (negative values turn the axis round)
    t_near = float(axis @ phi_near)
    k = round((t_near - theta) / _TWO_PI)
    best = phi
    best_d = math.inf
    for kk in (k - 1, k, k + 1):
        cand = axis * (theta + kk * _TWO_PI)
        d = float(np.sum((cand - phi_near) ** 2))
        if d < best_d:
            best, best_d = cand, d
    return best


def _beta(theta: float) -> tuple[float, float]:
    """beta(theta) and d beta / d theta (see the module docstring)."""
    if theta < 1e-3:  # series: 1/12 + theta^2/720 + theta^4/30240
        t2 = theta * theta
        return 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0, theta / 360.0 + t2 * theta / 7560.0
    half = 0.5 * theta
    cot = math.cos(half) / math.sin(half)
    beta = (1.0 - half * cot) / (theta * theta)
    # d/dtheta (1 - (theta/2) cot(theta/2)) = -cot/2 + (theta/4) / sin^2(theta/2)
    dnum = -0.5 * cot + 0.25 * theta / math.sin(half) ** 2
    dbeta = dnum / (theta * theta) - 2.0 * beta / theta
    return beta, dbeta


def left_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """``J_l(phi)^-1`` (3, 3): maps the world angular velocity to ``dphi/dt``."""
    beta, _ = _beta(float(_norm(phi)))
    S = skew(phi)
    return np.eye(3) - 0.5 * S + beta * (S @ S)


def left_jacobian_inverse_rate(phi: np.ndarray, dphi: np.ndarray) -> np.ndarray:
    """``d/dt J_l(phi)^-1`` (3, 3) along ``dphi/dt = dphi`` (rad/s)."""
    theta = float(_norm(phi))
    beta, dbeta = _beta(theta)
    S, dS = skew(phi), skew(dphi)
    dtheta = float(phi @ dphi) / theta if theta > 0.0 else 0.0
    return -0.5 * dS + (dbeta * dtheta) * (S @ S) + beta * (dS @ S + S @ dS)
