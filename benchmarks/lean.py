"""The law with nothing but its arithmetic: a measuring stick for the speed targets.

The library's control step checks its inputs, keeps a read-only record of every term, the
next reference and the task coordinates, and (the hand) one set of each per fingertip.
How much of a step is that, and how fast could eq. 12 be at all with numpy on this
machine? The closures here compute the same torque as
:meth:`PlasticDeformationController.step` and :meth:`MultiFingertipController.step` (the
tests check it to round-off at seeded states) from the same Pinocchio calls, the same
rotation helpers and the same damped inverse, with no input check, no record and no
reference step: what is left is Pinocchio, LAPACK and the fewest numpy operations the
law needs. It is a benchmark tool, not a controller (nothing here is safe to run a
robot with).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from maxwell_control.controller import PlasticDeformationController
from maxwell_control.hand import MultiFingertipController
from maxwell_control.rotation import (
    left_jacobian_inverse,
    left_jacobian_inverse_rate,
    unwrapped_rotation_vector,
)

_LWA = pin.LOCAL_WORLD_ALIGNED


def _generalised_inverse(inverse, J: np.ndarray, M_inv: np.ndarray) -> np.ndarray:
    """``M_q J^+ = J^T Lambda`` by the controllers' own :class:`DampedInverse` (W = M_q)."""
    return J.T @ inverse.solve(J, W_inv=M_inv).Lambda


def lean_single_law(ctrl: PlasticDeformationController, q_posture: np.ndarray) -> Callable:
    """``law(q, dq, F, x_c, dx_c, w, phi_near) -> tau`` (N m): eq. 12 (eq. 9 when the
    controller is nominal) of ``ctrl`` after its reset, for the reference state
    ``(x_c, dx_c, w)`` and the rotation vector ``phi_near`` (rad) of the last step;
    ``q_posture`` (rad) is the pose ``ctrl`` was reset at. Task rows in order (position
    rows first)."""
    robot = ctrl.robot
    model, data, fid, rows = robot.model, robot.model.createData(), robot.frame_id, robot.task_rows
    if not robot.rows_sorted:
        raise NotImplementedError("task rows out of order")
    p0 = ctrl.placement_0.translation.copy()
    R0T = ctrl.placement_0.rotation.T.copy()
    d = ctrl.deformation
    M_d_inv, (F_x, F_dx, F_w) = d.M_d_inv, d.force_maps()
    G_v, G_p, ipl = ctrl.G_v, ctrl.G_p, ctrl.ipl
    K_ns, D_ns = ctrl.nullspace_stiffness, ctrl.nullspace_damping
    upper = np.triu(np.ones((robot.nv, robot.nv), dtype=bool))
    rotation = robot.has_rotation

    def law(q, dq, F, x_c, dx_c, w, phi_near):
        pin.computeAllTerms(model, data, q, dq)
        M = np.where(upper, data.M, data.M.T)
        pin.cholesky.decompose(model, data)
        M_inv = pin.cholesky.computeMinv(model, data)
        J6 = pin.getFrameJacobian(model, data, fid, _LWA)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        oMf = data.oMf[fid]
        r6 = np.zeros(6)
        r6[:3] = oMf.translation - p0
        J_w = J6[rows]
        if rotation:
            phi = unwrapped_rotation_vector(oMf.rotation @ R0T, phi_near)
            A = left_jacobian_inverse(phi)
            omega = J6[3:] @ dq
            r6[3:] = phi
            acc[3:] = A @ acc[3:] + left_jacobian_inverse_rate(phi, A @ omega) @ omega
            J6 = J6.copy()
            J6[3:] = A @ J6[3:]
        J, dJdq, r = J6[rows], acc[rows], r6[rows]
        MJp = _generalised_inverse(ctrl.inverse, J, M_inv)
        E = MJp @ M_d_inv
        dr = J @ dq
        a_fb = G_v @ (dx_c - dr) + G_p @ (x_c - r) if ipl else 0.0
        tau = data.nle + model.damping * dq + MJp @ (a_fb - dJdq)
        tau += E @ (F_x @ r + F_dx @ dr + F + F_w @ w) - J_w.T @ F
        if ctrl.redundant:
            a_0 = K_ns * pin.difference(model, q, q_posture) - D_ns * dq
            tau += M @ a_0 - MJp @ (J @ a_0)
        return tau

    return law


def lean_hand_law(ctrl: MultiFingertipController, q_posture: np.ndarray) -> Callable:
    """``law(q, dq, F, x_c, dx_c, w) -> tau`` (N m): the stacked eq. 12 (eq. 9 when
    nominal) of the hand controller ``ctrl`` after its reset at ``q_posture`` (rad), with
    every fingertip's force, reference position, velocity and internal state stacked in
    the order of the tasks (``F``, ``x_c``, ``dx_c``, ``w``: (sum m_i,)). Position rows
    and modelled (not tracked) fingertips only."""
    model, data = ctrl.model, ctrl.model.createData()
    tasks = ctrl.tasks
    if any(t.tracked or (t.rows >= 3).any() for t in tasks):
        raise NotImplementedError("tracked fingertips or rotation rows")
    fids = [model.getFrameId(r.model.frames[r.frame_id].name) for r in ctrl.robots]
    p0 = [ctrl.placement_0(f).translation.copy() for f in ctrl.frames]
    m = ctrl.task_dim

    def blocks(get) -> np.ndarray:
        out, o = np.zeros((m, m)), 0
        for t in tasks:
            out[o : o + t.dim, o : o + t.dim] = get(t)
            o += t.dim
        return out

    M_d_inv = blocks(lambda t: t.deformation.M_d_inv)
    F_x, F_dx, F_w = (blocks(lambda t, k=k: t.deformation.force_maps()[k]) for k in range(3))
    G_v, G_p = blocks(lambda t: t.G_v), blocks(lambda t: t.G_p)
    K_ns, D_ns = ctrl.nullspace_stiffness, ctrl.nullspace_damping
    upper = np.triu(np.ones((ctrl.nv, ctrl.nv), dtype=bool))
    tips = list(zip(fids, p0, [t.rows for t in tasks], strict=True))

    def law(q, dq, F, x_c, dx_c, w):
        pin.computeAllTerms(model, data, q, dq)
        M = np.where(upper, data.M, data.M.T)
        pin.cholesky.decompose(model, data)
        M_inv = pin.cholesky.computeMinv(model, data)
        J = np.concatenate([pin.getFrameJacobian(model, data, f, _LWA)[r] for f, _, r in tips])
        dJdq = np.concatenate(
            [pin.getFrameClassicalAcceleration(model, data, f, _LWA).vector[r]
             for f, _, r in tips]
        )  # fmt: skip
        r_e = np.concatenate([(data.oMf[f].translation - p)[r] for f, p, r in tips])
        MJp = _generalised_inverse(ctrl.inverse, J, M_inv)
        dr = J @ dq
        a_fb = G_v @ (dx_c - dr) + G_p @ (x_c - r_e) if ctrl.ipl else 0.0
        tau = data.nle + model.damping * dq + MJp @ (a_fb - dJdq)
        tau += MJp @ (M_d_inv @ (F_x @ r_e + F_dx @ dr + F + F_w @ w)) - J.T @ F
        if ctrl.redundant:
            a_0 = K_ns * pin.difference(model, q, q_posture) - D_ns * dq
            tau += M @ a_0 - MJp @ (J @ a_0)
        return tau

    return law
