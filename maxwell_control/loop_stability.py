"""Is the sampled closed loop stable? One control period, linearised, on the controller's model.

A controller that is stable in continuous time can be unstable at 1 kHz: a torque held
over the period ``dt`` acts on a joint whose own dynamics (a light wrist, a large viscous
friction compensated by the model) are faster than ``dt``. The check linearises, at the
reset pose ``q_0`` with ``dq = 0``, zero force and the reference at rest,

    x = [dq_tangent, ddq]          (rad, rad/s; ``q = integrate(q_0, dq_tangent)``)
    tau_k = tau_eq + K x_k         (the controller, by central differences of its law)
    dx/dt = A_c x + B_c (tau - tau_eq)    (its own model: ABA derivatives and the viscous
                                            friction ``-M_q^-1 damping dq``)

holds the torque over one period (zero-order hold, ``[Phi, Gamma] = expm([[A_c, B_c],
[0, 0]] dt)``) and requires the spectral radius of ``Phi + Gamma K`` to be at most
``1 - margin``. The reference is not part of the loop (its own RK4 stability is
:func:`maxwell_control.model_checks.check_rk4_stability`). Directions the law leaves
uncontrolled are neutral, an eigenvalue at 1 (within 1e-5): self-motion left free
(``nullspace_frequency = 0`` on a redundant robot), or the singular direction when the
reset pose is singular. They are allowed; they do not grow. Inside the singularity
damping zone (sigma_min below the threshold at the reset pose) the loop is not checked:
there the damped direction is a near-neutral mode that the linearisation cannot tell
from a slow one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .exceptions import ParameterError
from .inverse import smallest_singular_value

if TYPE_CHECKING:
    from .controller import PlasticDeformationController

_EPS = 1e-6
#: eigenvalues this close to 1 are neutral modes (free self-motion, a singular direction);
#: an uncontrolled direction is a double eigenvalue at 1 (a Jordan block), which the
#: finite-difference linearisation splits by about the square root of its error
_NEUTRAL = 1e-5


def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a degree-18 Taylor polynomial."""
    norm = float(np.abs(A).sum(axis=1).max()) if A.size else 0.0
    s = max(0, int(np.ceil(np.log2(norm / 0.25))) if norm > 0.25 else 0)
    X = A / 2.0**s
    out = np.eye(A.shape[0])
    term = np.eye(A.shape[0])
    for k in range(1, 19):
        term = term @ X / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def sampled_loop_matrix(controller: PlasticDeformationController, q0: np.ndarray) -> np.ndarray:
    """``Phi + Gamma K`` (2 nv, 2 nv): one period of the linearised sampled loop at q0."""
    robot = controller.robot
    q0 = np.asarray(q0, dtype=float)
    reference = controller.deformation.initial_state()
    force = np.zeros(robot.task_dim)
    phi0 = np.zeros(3)

    def torque(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return controller.evaluate(q, dq, force, reference, phi0).tau

    return closed_loop_matrix(robot.model, q0, controller.dt, torque)


def closed_loop_matrix(
    model: pin.Model,
    q0: np.ndarray,
    dt: float,
    torque: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> np.ndarray:
    """``Phi + Gamma K`` (2 nv, 2 nv) of any torque law ``torque(q, dq)`` (rad, rad/s ->
    N m) on ``model`` (its ABA and its viscous friction ``model.damping``), linearised at
    q0 with ``dq = 0`` and the torque held over ``dt`` seconds (see the module docstring)."""
    nv = model.nv

    def tau_of(x: np.ndarray) -> np.ndarray:
        return torque(pin.integrate(model, q0, x[:nv]), x[nv:].copy())

    tau_eq = tau_of(np.zeros(2 * nv))
    K = np.zeros((nv, 2 * nv))
    for i in range(2 * nv):
        e = np.zeros(2 * nv)
        e[i] = _EPS
        K[:, i] = (tau_of(e) - tau_of(-e)) / (2.0 * _EPS)
    data = model.createData()
    pin.computeABADerivatives(model, data, q0, np.zeros(nv), tau_eq)
    Minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
    A = np.zeros((3 * nv, 3 * nv))  # [[A_c, B_c], [0, 0]]
    A[:nv, nv : 2 * nv] = np.eye(nv)
    A[nv : 2 * nv, :nv] = data.ddq_dq
    A[nv : 2 * nv, nv : 2 * nv] = data.ddq_dv - Minv * model.damping  # columns scaled
    A[nv : 2 * nv, 2 * nv :] = Minv
    ZOH = expm(A * dt)
    Phi, Gamma = ZOH[: 2 * nv, : 2 * nv], ZOH[: 2 * nv, 2 * nv :]
    return Phi + Gamma @ K


def radius_of(matrix: np.ndarray) -> float:
    """The largest eigenvalue modulus of a sampled-loop matrix, neutral modes (within
    1e-5 of 1) aside."""
    eig = np.linalg.eigvals(matrix)
    mod = np.abs(eig)[np.abs(eig - 1.0) > _NEUTRAL]  # uncontrolled directions: neutral
    return float(mod.max()) if mod.size else 0.0


def spectral_radius(controller: PlasticDeformationController, q0: np.ndarray) -> float:
    """The largest eigenvalue modulus of :func:`sampled_loop_matrix`, neutral modes aside."""
    return radius_of(sampled_loop_matrix(controller, q0))


def check_sampled_loop(controller: PlasticDeformationController, q0: np.ndarray) -> float:
    """The spectral radius (NaN: not checked, inside the damping zone), or a
    ParameterError naming a gain and a stable value.

    The suggestion scales one parameter at a time by powers of 1/2 until the loop is
    stable: the null-space frequency, then the IPL gains (G_v by the factor and G_p by its
    square, both named in the message), then the model's viscous friction
    (``robot.model.damping``, which the law compensates with a sampled ``damping * dq``).
    """
    bound = 1.0 - controller.stability_margin
    J = controller.robot.kinematic_task_coordinates(q0, controller.placement_0)[1]
    if smallest_singular_value(J) < controller.singular_threshold:
        return math.nan  # inside the damping zone: not checked (see the module)
    rho = spectral_radius(controller, q0)
    if rho <= bound:
        return rho
    for name, current, apply in _knobs(controller):
        try:
            for k in range(1, 13):
                factor = 0.5**k
                apply(factor)
                if spectral_radius(controller, q0) <= bound:
                    suggestion = f"{name} = {np.round(current * factor, 6).tolist()}"
                    if name == "G_v":  # G_p went down with the square of the factor
                        g_p = np.round(np.diag(controller.G_p), 6).tolist()
                        suggestion += f" with G_p = {g_p}"
                    raise ParameterError(
                        name,
                        current.tolist(),
                        f"the sampled loop at dt = {controller.dt} s is unstable (spectral "
                        f"radius {rho:.4g} > {bound:.6g}); {suggestion} makes it stable",
                    )
        finally:
            apply(1.0)
    if 1.0 - 1e-9 <= rho < 1.0 + 1e-3:  # on the unit circle: neither decays nor grows
        raise ParameterError(
            "deformation",
            controller.deformation,
            f"the sampled loop is not damped (spectral radius {rho:.6g}): the law leaves a "
            "mode of the endpoint undamped, e.g. nominal control of a Zener model, whose "
            "damper state is the reference's; use the IPL or a model with damping",
        )
    raise ParameterError(
        "dt",
        controller.dt,
        f"the sampled loop is unstable (spectral radius {rho:.4g} > {bound:.6g}) and no "
        "single gain fixes it: shorten the control period or revise the model",
    )


def _knobs(controller: PlasticDeformationController):
    """(name, current value, apply(factor)) for each parameter the suggestion may scale."""
    knobs = []
    if controller.redundant and np.any(controller.nullspace_stiffness > 0.0):
        k0, d0 = controller.nullspace_stiffness.copy(), controller.nullspace_damping.copy()

        def ns(factor: float) -> None:
            controller.nullspace_stiffness = k0 * factor**2
            controller.nullspace_damping = d0 * factor

        knobs.append(("nullspace_frequency", np.sqrt(k0), ns))
    if controller.ipl:
        gp0, gv0 = controller.G_p, controller.G_v

        def ipl(factor: float) -> None:
            controller.G_v = gv0 * factor
            controller.G_p = gp0 * factor**2

        knobs.append(("G_v", np.diag(gv0), ipl))
    damping = controller.robot.model.damping
    if np.any(damping > 0.0):
        b0 = damping.copy()

        def friction(factor: float) -> None:
            controller.robot.model.damping = b0 * factor

        knobs.append(("robot.model.damping", b0, friction))
    return knobs
