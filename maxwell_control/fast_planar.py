"""The control law of :mod:`maxwell_control.controller` for a two-joint planar task, in scalars.

A speed path, not a second law: :class:`PlanarTwoJointController` gives what
:meth:`PlasticDeformationController.evaluate` gives (tested against it to round-off at
random states, inside the singularity damping zone, after rejected samples, for every
deformation model), for robots with two joints (``nq = nv = 2``) and two position task
rows (the paper's finger, a double pendulum). The readable law takes about 80 µs per
step, mostly numpy's per-call overhead on 2x2 arrays; here the same equations are
written out for 2x2 matrices after the same three Pinocchio calls. Read the law in
:mod:`maxwell_control.controller`; every line here is one of its lines in scalars:

    M_q J^+ = J^T Lambda,  Lambda = (J M_q^-1 J^T + lambda^2 s I)^-1,  s = u^T M_q^-1 u
    E = M_q J^+ M_d^-1
    tau_NC = h + M_q J^+ (a_fb - dJ dq),   a_fb = G_v (dr_c - dr_e) + G_p (r_c - r_e)
    tau_VE = E f_ve(r_e, dr_e),  tau_IN = E F - J^T F,  tau_PL = E f_pl(w)

It has no extension points (joint-space IPL and reference walls use the readable law),
and it does not keep a :class:`~maxwell_control.robot_model.RobotState` in the robot
model (``robot.state`` is not updated by its steps).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .controller import PlasticDeformationController, StepOutcome, TorqueTerms
from .deformation import DeformationModel, ReferenceState
from .exceptions import NumericalError, ParameterError
from .robot_model import RobotModel

_LWA = pin.LOCAL_WORLD_ALIGNED
_ZERO3 = np.zeros(3)


class PlanarTwoJointController(PlasticDeformationController):
    """:class:`PlasticDeformationController` for two joints and two position task rows.

    Same arguments and behaviour; ``evaluate`` is written in scalars (see the module).

    Raises:
        ParameterError: the robot is not two joints (nq = nv = 2) with two position task
            rows, or a subclass overrides an extension point (use the readable class).
    """

    def __init__(
        self,
        robot: RobotModel,
        deformation: DeformationModel,
        dt: float = 1e-3,
        ipl: bool = True,
        G_p=10000.0,
        G_v=1000.0,
        singular_threshold: float = 0.01,
        damping_max: float = 0.005,
        stability_margin: float = 1e-6,
    ) -> None:
        if not isinstance(robot, RobotModel):
            raise ParameterError("robot", type(robot).__name__, "must be a RobotModel")
        if not (robot.nq == robot.nv == 2 and robot.task_dim == 2 and not robot.has_rotation):
            raise ParameterError(
                "robot",
                robot,
                "needs nq = nv = 2 and two position task rows; use PlasticDeformationController",
            )
        cls = type(self)
        if (
            cls._extra_reference_force is not PlasticDeformationController._extra_reference_force
            or cls._joint_feedback_acceleration
            is not PlasticDeformationController._joint_feedback_acceleration
        ):
            raise ParameterError(
                "controller", cls.__name__, "extension points need the readable law"
            )
        super().__init__(
            robot, deformation, dt, ipl, G_p, G_v, singular_threshold, damping_max,
            stability_margin=stability_margin,
        )  # fmt: skip
        self._rows = tuple(int(r) for r in robot.task_rows)
        self._maps_of: tuple | None = None  # (model, its linear maps)
        self._gains_of: tuple | None = None  # (G_v, G_p, their rows)

    def evaluate(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        force_world: np.ndarray,
        reference: ReferenceState,
        phi_near: np.ndarray,
    ) -> StepOutcome:
        """:meth:`PlasticDeformationController.evaluate` in scalars (same arguments)."""
        robot, model = self.robot, self._deformation
        mdl, data, fid = robot.model, robot.data, robot.frame_id
        i0, i1 = self._rows
        v0, v1 = dq.tolist()
        f0, f1 = force_world.tolist()
        # -- the model at the state (RobotModel.update, task_coordinates)
        pin.computeAllTerms(mdl, data, q, dq)
        J6 = pin.getFrameJacobian(mdl, data, fid, _LWA).tolist()
        acc = pin.getFrameClassicalAcceleration(mdl, data, fid, _LWA).vector.tolist()
        p = pin.updateFramePlacement(mdl, data, fid).translation.tolist()  # as data.oMf[fid]
        p0 = self.placement_0.translation.tolist()  # r_0, m
        (a, b), (c, d) = J6[i0], J6[i1]
        dj0, dj1 = acc[i0], acc[i1]
        re0, re1 = p[i0] - p0[i0], p[i1] - p0[i1]
        (m00, m01), (_, m11) = data.M.tolist()
        n0, n1 = data.nle.tolist()
        b0, b1 = mdl.damping.tolist()
        h0, h1 = n0 + b0 * v0, n1 + b1 * v1
        # -- sigma_min of J and the damping (DampedInverse.lambda2)
        pp, ss = a * a + b * b, c * c + d * d  # the diagonal of J J^T
        det = a * d - b * c
        half = 0.5 * (pp + ss)
        disc = half * half - det * det
        lam_max = half + math.sqrt(disc if disc > 0.0 else 0.0)  # of J J^T
        lam_min = det * det / lam_max if lam_max > 0.0 else 0.0  # no cancellation
        sigma = abs(det) / math.sqrt(lam_max) if lam_max > 0.0 else 0.0
        lam2 = self.inverse.lambda2(sigma)
        # -- M_q^-1 (2x2) and A = J M^-1 J^T + lambda^2 s I
        dm = m00 * m11 - m01 * m01
        i00, i01, i11 = m11 / dm, -m01 / dm, m00 / dm
        scale = 0.0
        if lam2 > 0.0:
            # u: unit eigenvector of J^T J = [[a^2+c^2, ab+cd], [ab+cd, b^2+d^2]] for lam_min
            g00, g01, g11 = a * a + c * c, a * b + c * d, b * b + d * d
            ux, uy = g01, lam_min - g00
            if ux * ux + uy * uy < 1e-30 * (g00 * g00 + g11 * g11 + 1e-300):
                ux, uy = lam_min - g11, g01
            if ux * ux + uy * uy == 0.0:
                ux, uy = 1.0, 0.0  # J = 0: any direction
            nu = math.hypot(ux, uy)
            ux, uy = ux / nu, uy / nu
            scale = ux * (i00 * ux + i01 * uy) + uy * (i01 * ux + i11 * uy)
        elif sigma == 0.0:
            raise NumericalError(
                f"singular Jacobian {[[a, b], [c, d]]} and no damping (singular_threshold = 0)"
            )
        # X = M^-1 J^T (columns: M^-1 [a, b], M^-1 [c, d])
        x00, x10 = i00 * a + i01 * b, i01 * a + i11 * b
        x01, x11 = i00 * c + i01 * d, i01 * c + i11 * d
        damp = lam2 * scale
        A00 = a * x00 + b * x10 + damp
        A01 = a * x01 + b * x11
        A10 = c * x00 + d * x10
        A11 = c * x01 + d * x11 + damp
        dA = A00 * A11 - A01 * A10
        L00, L01, L10, L11 = A11 / dA, -A01 / dA, -A10 / dA, A00 / dA  # Lambda
        # M J^+ = J^T Lambda
        K00, K01 = a * L00 + c * L10, a * L01 + c * L11
        K10, K11 = b * L00 + d * L10, b * L01 + d * L11
        # -- the terms
        dre0, dre1 = a * v0 + b * v1, c * v0 + d * v1
        rc0, rc1 = reference.x.tolist()
        drc0, drc1 = reference.dx.tolist()
        w0, w1 = reference.internal.tolist()
        if self._ipl:
            (gv00, gv01), (gv10, gv11), (gp00, gp01), (gp10, gp11) = self._gain_lists()
            e0, e1, de0, de1 = rc0 - re0, rc1 - re1, drc0 - dre0, drc1 - dre1
            af0 = gv00 * de0 + gv01 * de1 + gp00 * e0 + gp01 * e1
            af1 = gv10 * de0 + gv11 * de1 + gp10 * e0 + gp11 * e1
        else:
            af0 = af1 = 0.0
        y0, y1 = af0 - dj0, af1 - dj1
        nc0, nc1 = h0 + K00 * y0 + K01 * y1, h1 + K10 * y0 + K11 * y1
        # f_ve, f_pl and M_d^-1: the model's linear maps (2x2 each), read at construction
        fx, fdx, fw, Mi = self._linear_maps()
        (fx00, fx01), (fx10, fx11) = fx
        (fdx00, fdx01), (fdx10, fdx11) = fdx
        (fw00, fw01), (fw10, fw11) = fw
        ve_f0 = fx00 * re0 + fx01 * re1 + fdx00 * dre0 + fdx01 * dre1
        ve_f1 = fx10 * re0 + fx11 * re1 + fdx10 * dre0 + fdx11 * dre1
        pl_f0 = fw00 * w0 + fw01 * w1
        pl_f1 = fw10 * w0 + fw11 * w1
        # E = K M_d^-1
        (mi00, mi01), (mi10, mi11) = Mi
        E00, E01 = K00 * mi00 + K01 * mi10, K00 * mi01 + K01 * mi11
        E10, E11 = K10 * mi00 + K11 * mi10, K10 * mi01 + K11 * mi11
        ve0, ve1 = E00 * ve_f0 + E01 * ve_f1, E10 * ve_f0 + E11 * ve_f1
        ef0, ef1 = E00 * f0 + E01 * f1, E10 * f0 + E11 * f1
        in0, in1 = ef0 - (a * f0 + c * f1), ef1 - (b * f0 + d * f1)
        pl0, pl1 = E00 * pl_f0 + E01 * pl_f1, E10 * pl_f0 + E11 * pl_f1
        t0 = nc0 + ve0 + in0 + pl0
        t1 = nc1 + ve1 + in1 + pl1
        if not (math.isfinite(t0) and math.isfinite(t1)):
            raise NumericalError(f"non-finite torque {[t0, t1]} at q={q}, dq={dq}, F={force_world}")
        terms = TorqueTerms(
            np.array([nc0, nc1]),
            np.array([ve0, ve1]),
            np.array([in0, in1]),
            np.array([pl0, pl1]),
            np.zeros(2),
        )
        tau = np.array([t0, t1])  # terms.total, summed in the same order
        next_ref = model.step(reference, force_world, self.dt)
        return StepOutcome(
            tau,
            terms,
            np.array([re0, re1]),
            np.array([dre0, dre1]),
            _ZERO3.copy(),
            sigma,
            lam2,
            next_ref,
        )

    def _gain_lists(self) -> tuple:
        """The rows of G_v and G_p (nested lists), rebuilt when a gain is set."""
        if (
            self._gains_of is None
            or self._gains_of[0] is not self._G_v
            or (self._gains_of[1] is not self._G_p)
        ):
            self._gains_of = (self._G_v, self._G_p, (*self._G_v.tolist(), *self._G_p.tolist()))
        return self._gains_of[2]

    def _linear_maps(self) -> tuple:
        """f_ve's x and dx maps, f_pl's map and M_d^-1 (2x2 each, nested lists) of the
        current deformation model (every model here is linear; rebuilt when it changes)."""
        model = self._deformation
        if self._maps_of is None or self._maps_of[0] is not model:
            fx, fdx, fw = model.force_maps()
            maps = (fx.tolist(), fdx.tolist(), fw.tolist(), model.M_d_inv.tolist())
            self._maps_of = (model, maps)
        return self._maps_of[1]
