"""The generalised inverse of the task Jacobian, damped near singularities: one law.

For a task Jacobian ``J`` (m, nv) and a positive definite weight ``W`` (nv, nv),

    J^+ = W^-1 J^T (J W^-1 J^T + lambda^2 s I)^-1,     s = u^T W^-1 u,

- the control law uses ``W = M_q`` (kg m^2), the dynamically consistent inverse (Khatib):
  ``M_q J^+ = J^T Lambda`` with the task inertia ``Lambda = (J M_q^-1 J^T + lambda^2 s I)^-1``,
  and task torques cause no null-space acceleration;
- inverse kinematics uses ``W = I`` (``s = 1``): damped least squares,
  ``J^+ = J^T (J J^T + lambda^2 I)^-1``.

For a square, regular J both are ``J^-1``. The scale ``s`` makes the damping act alike
for any weight: ``u`` is the unit right singular vector of J for its smallest singular
value (the joint direction the near-singular task direction ``v`` needs, ``J^T v =
sigma_min u``), so ``v^T J W^-1 J^T v = sigma_min^2 s`` where ``v^T J J^T v =
sigma_min^2``: ``lambda^2 s`` is to ``J W^-1 J^T`` what ``lambda^2`` is to ``J J^T`` in
the direction that is damped. (The average ``tr(J W^-1 J^T) / tr(J J^T)`` instead
under-damps a finger whose joints differ in inertia: applied-torque jumps at the
stretch, in the Section 5 singularity runs.)

Damping (Nakamura-Hanafusa, Maciejewski-Klein): with ``sigma_min`` the smallest singular
value of J (m/rad; for a pose task it mixes m/rad and rad/rad rows),

    lambda^2 = (1 - (sigma_min / threshold)^2) damping_max^2   if sigma_min < threshold,
    lambda^2 = 0                                              otherwise,

so the damping grows smoothly from zero inside the damping zone and reaches
``damping_max^2`` (m^2/rad^2) at the singularity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import NumericalError, ParameterError
from .validation import all_finite, as_nonnegative_scalar, as_positive_scalar


def smallest_singular_value(J: np.ndarray) -> float:
    """sigma_min of J (m, nv) with m <= nv, by a singular value decomposition (accurate
    near a singularity, where the eigenvalues of ``J J^T`` lose half the digits)."""
    return float(np.linalg.svd(J, compute_uv=False)[-1])


@dataclass(frozen=True)
class DampedInverse:
    """The damping law of the generalised inverse.

    Attributes:
        singular_threshold: sigma_min of J below which damping starts, m/rad (>= 0; 0
            turns damping off).
        damping_max: lambda at a singularity, m/rad (> 0).
    """

    singular_threshold: float = 0.01
    damping_max: float = 0.005

    def __post_init__(self) -> None:
        thr = as_nonnegative_scalar("singular_threshold", self.singular_threshold, "m/rad")
        lam = as_positive_scalar("damping_max", self.damping_max)
        object.__setattr__(self, "singular_threshold", thr)
        object.__setattr__(self, "damping_max", lam)

    def lambda2(self, sigma_min: float) -> float:
        """lambda^2 (m^2/rad^2) at ``sigma_min`` (m/rad)."""
        thr = self.singular_threshold
        if sigma_min >= thr:
            return 0.0
        return (1.0 - (sigma_min / thr) ** 2) * self.damping_max**2

    def solve(
        self, J: np.ndarray, W: np.ndarray | None = None, W_inv: np.ndarray | None = None
    ) -> GeneralisedInverse:
        """``J^+`` of J (m, nv) with weight ``W`` (nv, nv), or the identity when None.

        ``W_inv``: the weight's inverse instead of W, when the caller has it (the robot
        model's ``M_q_inv`` from Pinocchio's Cholesky factorisation).

        Raises:
            NumericalError: J has rank below m and there is no damping
                (``singular_threshold = 0``), or W is singular. W is taken as given
                (the joint-space inertia is positive definite by construction).
        """
        m, nv = J.shape
        if m > nv:
            raise ParameterError("J", J.shape, "needs at least as many columns as rows")
        if W is not None and W_inv is not None:
            raise ParameterError("W_inv", "given with W", "give the weight or its inverse")
        if W_inv is not None and (W_inv.shape != (nv, nv) or not all_finite(W_inv)):
            raise ParameterError("W_inv", W_inv, f"must be a finite ({nv}, {nv}) matrix")
        sigma = smallest_singular_value(J)
        lam2 = self.lambda2(sigma)
        if W_inv is not None:
            WinvJT = W_inv @ J.T
        elif W is None:
            WinvJT = J.T
        else:
            try:
                WinvJT = np.linalg.solve(W, J.T)
            except np.linalg.LinAlgError:
                raise NumericalError(f"singular weight {W.tolist()}") from None
        A = J @ WinvJT  # J W^-1 J^T
        scale = 0.0
        if lam2 > 0.0:
            u = np.linalg.svd(J)[2][m - 1]  # the joint direction of the smallest sigma
            if W_inv is not None:
                scale = float(u @ W_inv @ u)  # u^T W^-1 u
            elif W is not None:
                scale = float(u @ np.linalg.solve(W, u))
            else:
                scale = 1.0
            A = A + lam2 * scale * np.eye(m)
        elif sigma == 0.0:
            raise NumericalError(
                f"singular Jacobian {J.tolist()} and no damping (singular_threshold = 0)"
            )
        Lam = np.linalg.inv(A)
        return GeneralisedInverse(WinvJT @ Lam, Lam, sigma, lam2, scale)


@dataclass(frozen=True)
class GeneralisedInverse:
    """One evaluation of :meth:`DampedInverse.solve`.

    Attributes:
        J_pinv: ``J^+`` (nv, m).
        Lambda: ``(J W^-1 J^T + lambda^2 s I)^-1`` (m, m); with ``W = M_q`` the task
            inertia (kg for position rows), ``M_q J^+ = J^T Lambda``.
        scale: ``s`` (``u^T W^-1 u``; 1 for ``W = I``; 0 where lambda = 0).
        sigma_min: The smallest singular value of J, m/rad.
        lambda2: The damping lambda^2 used, m^2/rad^2.
    """

    J_pinv: np.ndarray
    Lambda: np.ndarray
    sigma_min: float
    lambda2: float
    scale: float
