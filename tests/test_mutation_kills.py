"""Tests written to kill mutants that survived ``mutmut run`` (docs/mutation.md).

Each asserts against an independent reference: the model's ODE written out by hand, the
definition of a rotation vector's whole-turn representatives searched by brute force,
closed forms (the Zener relaxation time, the Bernoulli series of ``(x/2) cot(x/2)``),
finite differences, or a scan over fresh controllers through the public API.
"""

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm as scipy_expm

from maxwell_control import (
    MaxwellModel,
    NumericalError,
    ParameterError,
    PlasticDeformationController,
    VoigtModel,
    ZenerModel,
)
from maxwell_control.deformation import ReferenceState
from maxwell_control.inverse import DampedInverse
from maxwell_control.joint_space import JointSpacePlasticController
from maxwell_control.loop_stability import expm, sampled_loop_matrix, spectral_radius
from maxwell_control.reference_limits import LimitedPlasticController, WorkspaceWall
from maxwell_control.robots import load_robot, robot_spec
from maxwell_control.rotation import (
    left_jacobian_inverse,
    left_jacobian_inverse_rate,
    unwrapped_rotation_vector,
)
from sim.physics.finger import Q_INITIAL, finger_model

PAPER = dict(M_d=[0.5, 0.5], K_d=[100.0, 100.0], C_d=[2.0, 2.0])
LINEAR_MODEL = dict(M_d=[1.0], K_d=[300.0], C_d=[30.0])  # per position axis, kg N/m N s/m


def _spd(rng, n, scale):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + np.eye(n))


# -- deformation models: the state matrices against the ODEs written out -------------
def test_zener_derivative_is_the_ode_written_out(rng):
    """``M ddx = F - K_e x - K_d (x - p)``, ``C_d dp = K_d (x - p)`` (ZenerModel docstring),
    for random SPD (3, 3) matrices, against ``derivative``."""
    n = 3
    M, K, C, Ke = (_spd(rng, n, s) for s in (0.5, 100.0, 2.0, 10.0))
    model = ZenerModel(M, K, C, Ke)
    for _ in range(3):
        x, dx, p, F = (rng.normal(size=n) for _ in range(4))
        ddx = np.linalg.solve(M, F - Ke @ x - K @ (x - p))
        dp = np.linalg.solve(C, K @ (x - p))
        s = np.concatenate((x, dx, p))
        assert np.allclose(model.derivative(s, F), np.concatenate((dx, ddx, dp)), atol=1e-10)
        # the split M ddx = F + f_ve(x, dx) + f_pl(w) of the same ODE
        assert np.allclose(model.elastic_force(x, dx), -(K + Ke) @ x, atol=1e-10)
        assert np.allclose(model.plastic_force(p), K @ p, atol=1e-10)
        assert np.allclose(model.acceleration(x, dx, p, F), ddx, atol=1e-10)
        state = ReferenceState(x, dx, p, F)
        assert np.array_equal(model.rest_position(state), np.zeros(n))  # K_e pulls back to 0


@pytest.mark.parametrize("kind", ["maxwell", "voigt"])
def test_maxwell_and_voigt_acceleration_is_the_ode_written_out(kind, rng):
    """Maxwell eq. 7: ``M ddx = F - K C^-1 M dx - K x + K C^-1 w``; Voigt
    ``M ddx = F - C dx - K x`` (w does not act)."""
    n = 3
    M, K, C = (_spd(rng, n, s) for s in (0.5, 100.0, 2.0))
    x, dx, w, F = (rng.normal(size=n) for _ in range(4))
    Ci = np.linalg.inv(C)
    if kind == "maxwell":
        model = MaxwellModel(M, K, C)
        rhs = F - K @ Ci @ M @ dx - K @ x + K @ Ci @ w
    else:
        model = VoigtModel(M, K, C)
        rhs = F - C @ dx - K @ x
    ddx = np.linalg.solve(M, rhs)
    assert np.allclose(model.acceleration(x, dx, w, F), ddx, atol=1e-10)
    s = np.concatenate((x, dx, w))
    assert np.allclose(model.derivative(s, F), np.concatenate((dx, ddx, F)), atol=1e-10)


def test_zener_relaxation_time_is_the_slow_eigenvalue_for_a_small_mass():
    """With M -> 0 the Zener model is first order, ``dp/dt = -p / tau`` with
    ``tau = C (K + K_e) / (K K_e)``: the slowest eigenvalue of its state matrix is -1/tau
    (per axis, diagonal parameters of different sizes on each axis)."""
    K, C, Ke = np.array([100.0, 300.0, 50.0]), np.array([2.0, 5.0, 1.0]), np.array([10, 40, 7.0])
    model = ZenerModel(1e-6, K, C, Ke)
    tau = C * (K + Ke) / (K * Ke)
    assert np.allclose(model.relaxation_time(), tau, rtol=1e-12)
    eig = np.linalg.eigvals(model.A)
    slow = np.sort(-eig[np.abs(eig.imag) < 1.0].real)  # the fast modes oscillate at ~1e4 rad/s
    assert np.allclose(slow, np.sort(1.0 / tau), rtol=1e-3)


@pytest.mark.parametrize(
    ("cls", "where"),
    [(ZenerModel, w) for w in ("M_d", "K_d", "C_d", "K_e")]
    + [(MaxwellModel, w) for w in ("M_d", "K_d", "C_d")],
)
def test_the_model_dimension_comes_from_any_argument(cls, where):
    """One (3,) diagonal among scalars makes a 3-dimensional model, whichever argument it is;
    each matrix is then the scalar times I_3 or that diagonal."""
    args = dict(M_d=0.5, K_d=100.0, C_d=3.0)
    if cls is ZenerModel:
        args["K_e"] = 10.0
    diag = np.array([1.0, 2.0, 3.0]) * args[where]
    args[where] = diag
    model = cls(**args)
    assert model.dim == 3
    for name in args:
        expect = np.diag(diag) if name == where else args[name] * np.eye(3)
        assert np.array_equal(getattr(model, name), expect), name


@pytest.mark.parametrize("name", ["M_d", "K_d", "C_d"])
def test_a_semi_definite_model_matrix_is_rejected(name):
    """A zero on the diagonal (a massless, springless or damperless axis) is not SPD."""
    args = dict(M_d=[0.5, 0.5], K_d=[100.0, 100.0], C_d=[2.0, 2.0])
    args[name] = [args[name][0], 0.0]
    with pytest.raises(ParameterError) as info:
        MaxwellModel(**args)
    assert info.value.name == name
    assert "positive definite" in info.value.reason


def test_zener_explicit_dimension_with_scalars():
    model = ZenerModel(0.5, 100.0, 3.0, 10.0, dim=3)
    assert model.dim == 3
    assert np.array_equal(model.C_d, 3.0 * np.eye(3))
    assert np.array_equal(model.K_e, 10.0 * np.eye(3))
    assert model.A.shape == (9, 9)


@pytest.mark.parametrize("K_e", [-1.0, 0.0, [10.0, -1.0], [10.0, 0.0]])
def test_zener_rejects_a_non_positive_definite_equilibrium_spring(K_e):
    with pytest.raises(ParameterError) as info:
        ZenerModel(**PAPER, K_e=K_e)
    assert info.value.name == "K_e"


def test_the_repr_names_the_model_and_its_matrices():
    """The repr names the class and each matrix with the values it was given."""
    models = {
        "ZenerModel": (ZenerModel(1.0, 2.0, 3.0, 4.0, dim=1), ("M_d", "K_d", "C_d", "K_e")),
        "MaxwellModel": (MaxwellModel(1.0, 2.0, 3.0, dim=1), ("M_d", "K_d", "C_d")),
    }
    for cls, (model, names) in models.items():
        text = repr(model)
        assert text.startswith(cls + "(") and text.endswith(")")
        assert text.count("(") == text.count(")") == 1
        for value, name in enumerate(names, start=1):
            assert f"{name}=[[{float(value)}]]" in text


def test_the_rk4_map_is_cached_per_step_size():
    model = MaxwellModel(**PAPER)
    first = model.transition(1e-3)
    assert model.transition(1e-3) is first
    assert model.transition(2e-3) is not first


@pytest.mark.parametrize(
    ("model", "dt"),
    [
        (VoigtModel(1.0, 1.0, 1.0, dim=1), 1e200),  # (h A)^2 overflows: Phi and Gamma
        # A of 5e7 1/s and B of 5e307 1/kg: Phi is finite, Gamma = h (I + hA/2 ...) B is not
        (VoigtModel(2e-308, 1e-300, 1e-300, dim=1), 1e-3),
    ],
)
def test_an_rk4_map_that_overflows_is_a_parameter_error_naming_dt(model, dt):
    with pytest.raises(ParameterError) as info:
        model.transition(dt)
    assert info.value.name == "dt"
    assert info.value.value == dt
    assert info.value.reason == f"the RK4 map of {model!r} overflows a float"


def test_a_bad_step_size_or_force_is_named():
    model = MaxwellModel(**PAPER)
    with pytest.raises(ParameterError) as info:
        model.transition(0.0)
    assert info.value.name == "dt"
    with pytest.raises(ParameterError) as info:
        model.step(model.initial_state(), [1.0, 2.0, 3.0], 1e-3)
    assert info.value.name == "force"
    assert np.array_equal(info.value.value, [1.0, 2.0, 3.0])
    assert info.value.reason == "must have shape (2,)"


# -- the controller: state after reset and step, extension points, null space --------
def _finger_controller(cls=PlasticDeformationController, **kw):
    return cls(finger_model(), MaxwellModel(**PAPER), **kw)


def _mass_matrix(robot, q):
    """M_q by Pinocchio's CRBA (upper triangle mirrored)."""
    data = robot.model.createData()
    M = pin.crba(robot.model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def test_reset_and_step_errors_name_their_parameter():
    c = _finger_controller()
    with pytest.raises(ParameterError) as info:
        c.step(Q_INITIAL, np.zeros(2), np.zeros(2))
    assert info.value.name == "reset"
    assert info.value.reason == "call reset(q) before the first step"
    with pytest.raises(ParameterError) as info:
        c.reset([0.1, 0.2, 0.3])
    assert info.value.name == "q"


def test_a_new_controller_is_at_rest_before_its_first_reset():
    """Before reset: no pose, a zero reference of the task's size, zero torque and terms,
    no last step (sigma_min NaN)."""
    c = _finger_controller()
    assert c.placement_0 is None
    assert np.array_equal(c.r_0_world, np.zeros(3))
    for part in ("x", "dx", "internal", "impulse"):
        assert np.array_equal(getattr(c.reference, part), np.zeros(2)), part
    assert np.array_equal(c.tau, np.zeros(2))
    assert np.array_equal(c.terms.total, np.zeros(2))
    assert c.last_step is None and math.isnan(c.sigma_min)
    assert np.array_equal(c.predicted_rest_world(), np.zeros(2))


def test_reset_forgets_the_last_step_and_step_keeps_its_torque(rng):
    c = _finger_controller()
    c.reset(Q_INITIAL)
    q, dq, F = Q_INITIAL + 0.05, rng.normal(size=2), np.array([0.3, -0.2])
    tau = c.step(q, dq, F)
    assert np.array_equal(c.tau, tau)
    assert c.last_step is not None and np.isfinite(c.sigma_min)
    c.reset(Q_INITIAL)
    assert np.array_equal(c.tau, np.zeros(2))
    assert c.last_step is None
    assert np.array_equal(c.r_e_world, np.zeros(2))
    assert np.array_equal(c.dr_e_world, np.zeros(2))
    assert math.isnan(c.sigma_min)
    assert np.array_equal(c.terms.total, np.zeros(2))


def test_set_reference_copies_each_part_and_names_a_bad_one(rng):
    c = _finger_controller()
    c.reset(Q_INITIAL)
    parts = {k: rng.normal(size=2) for k in ("x", "dx", "internal", "impulse")}
    state = ReferenceState(**{k: v.copy() for k, v in parts.items()})
    c.set_reference(state)
    state.x += 1.0  # the controller keeps its own copy
    for k, v in parts.items():
        assert np.array_equal(getattr(c.reference, k), v), k
    assert np.array_equal(c.r_c_world, parts["x"])
    assert np.array_equal(c.dr_c_world, parts["dx"])
    # Maxwell: the rest position is C_d^-1 w of the state just set
    assert np.allclose(c.predicted_rest_world(), parts["internal"] / 2.0, rtol=1e-15)
    for k in parts:
        bad = dict(parts)
        bad[k] = np.array([1.0, np.nan]) if k != "dx" else np.zeros(3)
        with pytest.raises(ParameterError) as info:
            c.set_reference(ReferenceState(**bad))
        assert info.value.name == f"state.{k}"


def test_the_logged_impulse_is_the_sum_of_force_times_dt(rng):
    """``∫F dt`` over n steps of a held force sample: sum_k F_k dt."""
    c = _finger_controller()
    c.reset(Q_INITIAL)
    forces = rng.normal(size=(7, 2))
    for F in forces:
        c.step(Q_INITIAL, np.zeros(2), F)
    assert np.allclose(c.reference.impulse, forces.sum(axis=0) * c.dt, rtol=1e-12, atol=0)


def test_a_non_finite_torque_from_finite_inputs_is_a_numerical_error():
    """dq = 1e160 rad/s: the Coriolis terms ~ dq^2 overflow a float."""
    c = _finger_controller()
    c.reset(Q_INITIAL)
    with pytest.raises(NumericalError, match="non-finite torque"):
        c.step(Q_INITIAL, [1e160, 1e160], [0.0, 0.0])
    assert c.last_step is None


def test_a_workspace_wall_force_drives_the_reference_and_tau_in_but_not_the_impulse(rng):
    """With the reference outside the wall's reach, ``F_w = -(k over + c dr.u) u`` (written
    out): tau_IN grows by ``E F_w`` (``E = M_q J^-1 M_d^-1``), the reference is the model
    stepped under ``F + F_w``, the logged impulse is ``F dt``, the other terms are those of
    the controller without the wall."""
    k, c_w, margin = 2000.0, 40.0, 0.002
    q, dq, F = Q_INITIAL + np.array([0.02, -0.03]), rng.normal(size=2), np.array([0.2, 0.1])
    plain = _finger_controller()
    plain.reset(Q_INITIAL)
    r0 = plain.r_0_world[:2]
    center, reach = r0 - np.array([0.03, 0.01]), 0.025
    walled = LimitedPlasticController(
        finger_model(),
        MaxwellModel(**PAPER),
        None,
        workspace=WorkspaceWall(center, reach, margin, k, c_w),
    )
    walled.reset(Q_INITIAL)
    tau_plain, tau_walled = plain.step(q, dq, F), walled.step(q, dq, F)
    p = r0 - center  # the reference is at r_0 and at rest at the first step
    over = np.linalg.norm(p) - (reach - margin)
    F_w = -(k * over) * p / np.linalg.norm(p)
    J = plain.robot.J_task_world
    E = _mass_matrix(plain.robot, q) @ np.linalg.inv(J) @ np.linalg.inv(np.diag(PAPER["M_d"]))
    assert np.allclose(walled.terms.in_ - plain.terms.in_, E @ F_w, rtol=1e-9, atol=1e-9)
    for name in ("nc", "ve", "pl"):
        assert np.allclose(getattr(walled.terms, name), getattr(plain.terms, name), atol=1e-12)
    assert np.allclose(tau_walled - tau_plain, E @ F_w, rtol=1e-9, atol=1e-9)
    model = MaxwellModel(**PAPER)
    expect = model.step(model.initial_state(), F + F_w, walled.dt)
    assert np.allclose(walled.reference.x, expect.x, rtol=1e-12, atol=0)
    assert np.allclose(walled.reference.dx, expect.dx, rtol=1e-12, atol=0)
    assert np.allclose(walled.reference.internal, (F + F_w) * walled.dt, rtol=1e-12, atol=0)
    assert np.allclose(walled.reference.impulse, F * walled.dt, rtol=1e-12, atol=0)


def test_the_joint_space_ipl_adds_M_times_the_joint_feedback(rng):
    """At the first step the joint reference is the reset pose at rest, so the joint IPL
    adds ``M_q (G_v,j (0 - dq) + G_p,j (q_0 - q))`` to tau_NC of nominal control."""
    G_p, G_v = 400.0, 40.0
    q, dq = Q_INITIAL + np.array([0.02, -0.03]), rng.normal(size=2)
    F = np.array([0.1, -0.2])
    joint = _finger_controller(JointSpacePlasticController, G_p_joint=G_p, G_v_joint=G_v)
    nominal = _finger_controller(ipl=False)
    for c in (joint, nominal):
        c.reset(Q_INITIAL)
    tau_j, tau_n = joint.step(q, dq, F), nominal.step(q, dq, F)
    a_j = G_v * (0.0 - dq) + G_p * (Q_INITIAL - q)
    M = _mass_matrix(joint.robot, q)
    assert np.allclose(joint.terms.nc - nominal.terms.nc, M @ a_j, rtol=1e-9, atol=1e-9)
    assert np.allclose(tau_j - tau_n, M @ a_j, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("omega", "zeta"), [(0.5, 0.5), (1.0, 1.0), (10.0, 0.2)])
def test_small_nullspace_gains_still_act(omega, zeta, rng):
    """``tau_NS = M a_0 - J^T Lambda J a_0`` with ``Lambda = (J M^-1 J^T)^-1`` and
    ``a_0 = omega^2 (q_p - q) - 2 zeta omega dq``, for gains below 1 too (ur5, position)."""
    robot = load_robot("ur5")
    q0 = np.array(robot_spec("ur5").q0)
    diag = [LINEAR_MODEL[key] * 3 for key in ("M_d", "K_d", "C_d")]
    c = PlasticDeformationController(
        robot, MaxwellModel(*diag), nullspace_frequency=omega, nullspace_damping_ratio=zeta
    )
    c.reset(q0)
    q, dq = q0 + rng.normal(scale=0.05, size=6), rng.normal(size=6)
    c.step(q, dq, np.zeros(3))
    M = _mass_matrix(robot, q)
    J = robot.J_task_world
    a_0 = omega**2 * (q0 - q) - 2.0 * zeta * omega * dq
    Lam = np.linalg.inv(J @ np.linalg.solve(M, J.T))
    expect = M @ a_0 - J.T @ Lam @ J @ a_0
    assert np.abs(expect).max() > 1e-3  # not vacuous
    assert np.allclose(c.terms.ns, expect, rtol=1e-8, atol=1e-10)


# -- every bad argument is named, with its value and why ---------------------------
_FINGER_BAD = [
    # (keyword, value, fragment of the reason)
    ("dt", 0.0, "> 0"),
    ("dt", -1e-3, "> 0"),
    ("ipl", "yes", "True or False"),
    ("G_p", -1.0, "positive semi-definite"),
    ("G_p", [1.0, 2.0, 3.0], "2 entries"),
    ("G_v", -1.0, "positive semi-definite"),
    ("singular_threshold", -1.0, ">= 0, m/rad"),
    ("damping_max", 0.0, "> 0"),
    ("nullspace_frequency", -1.0, ">= 0, rad/s"),
    ("nullspace_damping_ratio", -1.0, ">= 0"),
    ("stability_margin", -0.1, ">= 0"),
    ("stability_margin", 1.0, "below 1"),
]


@pytest.mark.parametrize(("keyword", "value", "fragment"), _FINGER_BAD)
def test_each_bad_controller_argument_is_named(keyword, value, fragment):
    with pytest.raises(ParameterError) as info:
        _finger_controller(**{keyword: value})
    assert info.value.name == keyword
    assert info.value.value == value
    assert fragment in info.value.reason


@pytest.mark.parametrize(
    ("model", "fragment"),
    [
        ("maxwell", "must be a DeformationModel"),
        (MaxwellModel(1.0, 1.0, 1.0, dim=3), "dimension 3 does not match"),
        (MaxwellModel(1.0, 3000.0, 2.0, dim=2), "too fast for dt=0.001 s"),  # K/C dt = 1.5
    ],
)
def test_a_bad_deformation_model_is_named(model, fragment):
    with pytest.raises(ParameterError) as info:
        PlasticDeformationController(finger_model(), model)
    assert info.value.name == "deformation"
    assert info.value.value is model
    assert fragment in info.value.reason
    c = _finger_controller()
    with pytest.raises(ParameterError) as info:
        c.deformation = model  # the setter checks the same
    assert info.value.name == "deformation"
    with pytest.raises(ParameterError) as info:
        _finger_controller(G_v=1e6)  # dt (G_m + G_v) = 1e3: the velocity loop check
    assert info.value.name == "deformation"
    with pytest.raises(ParameterError) as info:
        c.G_v = 1e6  # the same through the setter
    assert info.value.name == "deformation"
    assert np.array_equal(c.G_v, 1000.0 * np.eye(2))  # a rejected gain is not kept


def test_nominal_control_does_not_check_an_unused_ipl_gain():
    """Without the IPL, G_v is not in the loop: a G_v too fast for the IPL is accepted, and
    switching the IPL on is then rejected (naming the model)."""
    c = _finger_controller(ipl=False, G_v=1e6)
    assert c.ipl is False
    with pytest.raises(ParameterError) as info:
        c.ipl = True
    assert info.value.name == "deformation"
    assert c.ipl is False


_RAGGED = [[1.0, 2.0], [3.0]]


@pytest.mark.parametrize(
    ("kwargs", "name", "value", "fragment"),
    [
        (dict(M_d=1e-310, K_d=1.0, C_d=1.0, dim=1), "M_d", [[1e-310]], "too small to invert"),
        (dict(M_d=1.0, K_d=1.0, C_d=1e-310, dim=1), "C_d", [[1e-310]], "too small to invert"),
        (dict(M_d=_RAGGED, K_d=1.0, C_d=1.0), "M_d", _RAGGED, "a scalar, a vector or a"),
        (dict(M_d=1.0, K_d=1.0, C_d=_RAGGED), "C_d", _RAGGED, "a scalar, a vector or a"),
        (dict(M_d=1.0, K_d=1.0, C_d=1.0, dim=2.5), "dim", 2.5, "positive integer"),
        (dict(M_d=1.0, K_d=1.0, C_d=1.0, dim=True), "dim", True, "positive integer"),
        (dict(M_d=1.0, K_d=1.0, C_d=1.0, dim=0), "dim", 0, "positive integer"),
        (dict(M_d=1.0, K_d=1.0, C_d=1.0, dim="2"), "dim", "2", "positive integer"),
        (
            dict(M_d=[1.0, 1.0], K_d=[1.0, 1.0, 1.0], C_d=1.0),
            "K_d",
            [1.0, 1.0, 1.0],
            "2 entries (as M_d), got 3",
        ),
    ],
)
def test_each_bad_model_argument_is_named(kwargs, name, value, fragment):
    with pytest.raises(ParameterError) as info:
        MaxwellModel(**kwargs)
    assert info.value.name == name
    assert info.value.value == value
    assert fragment in info.value.reason


def test_a_model_whose_state_matrix_overflows_is_named():
    with pytest.raises(ParameterError) as info:
        MaxwellModel(1e300, 1e300, 1e-300, dim=1)  # K C^-1 = 1e600
    assert info.value.name == "M_d, K_d, C_d"
    assert "MaxwellModel(M_d=[[1e+300]]" in info.value.value
    assert "state matrix overflows a float" in info.value.reason


def test_the_inverse_names_its_bad_parameters_and_stores_floats():
    for kw, name, fragment in (
        (dict(singular_threshold=-0.1), "singular_threshold", ">= 0, m/rad"),
        (dict(damping_max=0.0), "damping_max", "> 0"),
    ):
        with pytest.raises(ParameterError) as info:
            DampedInverse(**kw)
        assert info.value.name == name
        assert fragment in info.value.reason
    inv = DampedInverse(np.int64(1), np.array(2))
    assert type(inv.singular_threshold) is float and inv.singular_threshold == 1.0
    assert type(inv.damping_max) is float and inv.damping_max == 2.0


# -- the generalised inverse: its reported fields, its errors -------------------------
def test_the_inverse_reports_lambda_and_its_scale(rng):
    """``Lambda = (J W^-1 J^T + lambda^2 s I)^-1`` with ``s = u^T W^-1 u`` inside the damping
    zone (u: the eigenvector of J^T J of the smallest eigenvalue, by eigh), ``s = 1`` for
    W = I, ``s = 0`` outside the zone; and ``W J^+ = J^T Lambda``."""
    inv = DampedInverse(singular_threshold=0.05, damping_max=0.01)
    W = _spd(rng, 3, 1.0)
    J_near = np.array([[1.0, 0.2, 0.0], [0.5, 0.1 + 0.01, 0.0]])  # sigma_min ~ 0.008
    J_far = rng.normal(size=(2, 3))
    for J in (J_near, J_far):
        w, V = np.linalg.eigh(J.T @ J)
        sigma = math.sqrt(max(w[1], 0.0))  # the m-th largest of 3: the smallest of J's 2
        u = V[:, 1]
        lam2 = (1 - (sigma / 0.05) ** 2) * 0.01**2 if sigma < 0.05 else 0.0
        assert (lam2 > 0.0) == (J is J_near)  # one Jacobian inside the zone, one outside
        for weight, s_expect in ((W, u @ np.linalg.solve(W, u)), (None, 1.0)):
            out = inv.solve(J, weight)
            Wm = np.eye(3) if weight is None else weight
            s = s_expect if lam2 > 0.0 else 0.0
            assert out.scale == pytest.approx(s, rel=1e-10, abs=0)
            assert out.lambda2 == pytest.approx(lam2, rel=1e-10, abs=0)
            assert out.sigma_min == pytest.approx(sigma, rel=1e-8)
            Lam = np.linalg.inv(J @ np.linalg.solve(Wm, J.T) + lam2 * s * np.eye(2))
            assert np.allclose(out.Lambda, Lam, rtol=1e-9, atol=0)
            assert np.allclose(Wm @ out.J_pinv, J.T @ Lam, rtol=1e-9, atol=1e-12)


def test_the_inverse_names_a_tall_jacobian_and_a_bad_weight():
    with pytest.raises(ParameterError) as info:
        DampedInverse().solve(np.ones((3, 2)))
    assert info.value.name == "J"
    assert info.value.value == (3, 2)
    assert info.value.reason == "needs at least as many columns as rows"
    with pytest.raises(NumericalError, match="singular weight"):
        DampedInverse().solve(np.eye(2), np.zeros((2, 2)))


def test_the_controller_and_its_inverse_share_the_damping_defaults():
    c = _finger_controller()
    assert c.singular_threshold == DampedInverse().singular_threshold
    assert c.damping_max == DampedInverse().damping_max


def test_a_non_robot_is_named():
    with pytest.raises(ParameterError) as info:
        PlasticDeformationController("finger", MaxwellModel(**PAPER))
    assert info.value.name == "robot"
    assert info.value.value == "str"  # the type: a model's text would fill the message
    assert "must be a RobotModel" in info.value.reason


def test_per_joint_nullspace_gains():
    """Vectors (nv,) per joint: K_ns = omega^2, D_ns = 2 zeta omega elementwise; a zero
    frequency is allowed (that joint's self-motion left free)."""
    robot = load_robot("ur5")
    model = MaxwellModel(*[LINEAR_MODEL[key] * 3 for key in ("M_d", "K_d", "C_d")])
    omega = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    zeta = np.array([1.0, 0.5, 0.7, 0.0, 2.0, 1.0])
    c = PlasticDeformationController(
        robot, model, nullspace_frequency=omega, nullspace_damping_ratio=zeta
    )
    assert np.array_equal(c.nullspace_stiffness, omega**2)
    assert np.array_equal(c.nullspace_damping, 2.0 * zeta * omega)
    bad = {
        "negative": [1.0, -1.0, 1.0, 1.0, 1.0, 1.0],
        "short": [1.0] * 5,
        "long": [1.0] * 7,
    }
    for what, value in bad.items():
        with pytest.raises(ParameterError) as info:
            PlasticDeformationController(robot, model, nullspace_frequency=value)
        assert info.value.name == "nullspace_frequency", what
        assert info.value.value == value, what
        if what == "negative":
            assert info.value.reason == "must be >= 0, rad/s"
    with pytest.raises(ParameterError) as info:
        PlasticDeformationController(robot, model, nullspace_frequency=-2.0)
    assert info.value.name == "nullspace_frequency"
    assert info.value.reason.endswith("rad/s")


# -- the sampled-loop check: which gain it names and the value it suggests -----------
def _resets(**kw) -> bool:
    """Does a fresh finger controller with these arguments pass reset's check?"""
    robot = finger_model()
    damping = kw.pop("friction", None)
    if damping is not None:
        robot.model.damping = np.array(damping, dtype=float)
    c = PlasticDeformationController(robot, MaxwellModel(**PAPER), **kw)
    try:
        c.reset(Q_INITIAL)
    except ParameterError:
        return False
    return True


def test_an_unstable_ipl_names_G_v_with_the_largest_stable_halving():
    """G_p = 3e6 1/s^2 makes the finger's sampled IPL unstable. The suggestion is the first
    of G_v 2^-k (with G_p 4^-k) that passes reset, found here by a scan over fresh
    controllers; the failed reset leaves the gains as they were."""
    G_p, G_v = 3e6, 1000.0
    c = PlasticDeformationController(finger_model(), MaxwellModel(**PAPER), G_p=G_p, G_v=G_v)
    with pytest.raises(ParameterError) as info:
        c.reset(Q_INITIAL)
    assert info.value.name == "G_v"
    assert info.value.value == [G_v, G_v]
    k = next(k for k in range(1, 13) if _resets(G_p=G_p / 4.0**k, G_v=G_v / 2.0**k))
    expect, expect_p = G_v / 2.0**k, G_p / 4.0**k
    assert (
        f"G_v = [{expect}, {expect}] with G_p = [{expect_p}, {expect_p}] makes it stable"
        in info.value.reason
    )
    assert np.array_equal(c.G_v, G_v * np.eye(2))
    assert np.array_equal(c.G_p, G_p * np.eye(2))


def test_an_unstable_nullspace_loop_names_the_largest_stable_halving_of_its_frequency():
    """ur5 with omega_ns = 1500 rad/s: the suggestion is the first 1500 2^-k (damping ratio
    kept, so K_ns = omega^2 and D_ns = 2 zeta omega) that passes reset, by a scan over fresh
    controllers; the failed reset leaves the null-space gains as they were."""
    robot = load_robot("ur5")
    q0 = np.array(robot_spec("ur5").q0)
    model = MaxwellModel(*[LINEAR_MODEL[key] * 3 for key in ("M_d", "K_d", "C_d")])
    c = PlasticDeformationController(robot, model, nullspace_frequency=1500.0)
    with pytest.raises(ParameterError) as info:
        c.reset(q0)
    assert info.value.name == "nullspace_frequency"

    def stable(omega):
        try:
            PlasticDeformationController(robot, model, nullspace_frequency=omega).reset(q0)
        except ParameterError:
            return False
        return True

    k = next(k for k in range(1, 13) if stable(1500.0 / 2**k))
    expect = round(1500.0 / 2**k, 6)
    assert f"nullspace_frequency = [{expect}, " in info.value.reason
    assert np.array_equal(c.nullspace_stiffness, np.full(6, 1500.0**2))
    assert np.array_equal(c.nullspace_damping, np.full(6, 3000.0))


@pytest.mark.parametrize(("friction", "margin"), [(10.0, 1e-3), (0.8, 3e-3)])
def test_a_sluggish_friction_loop_names_the_model_damping_with_a_stable_halving(friction, margin):
    """Viscous friction on the finger's joints (N m s/rad), compensated by a sampled
    ``damping * dq``, leaves a mode near 1 (rho 0.9998 at 10, 0.9978 at 0.8 with nominal
    control). With a margin above that only the friction can be scaled (no IPL, no null
    space); the suggestion is the first ``friction 2^-k`` that passes reset, and the failed
    reset restores the damping."""
    robot = finger_model()
    robot.model.damping = np.array([friction, friction])
    c = PlasticDeformationController(
        robot, MaxwellModel(**PAPER), ipl=False, stability_margin=margin
    )
    with pytest.raises(ParameterError) as info:
        c.reset(Q_INITIAL)
    assert info.value.name == "robot.model.damping"
    k = next(
        k
        for k in range(1, 13)
        if _resets(ipl=False, stability_margin=margin, friction=[friction / 2**k] * 2)
    )
    expect = friction / 2**k
    assert f"robot.model.damping = [{expect}, {expect}] makes it stable" in info.value.reason
    assert np.array_equal(robot.model.damping, [friction, friction])


def test_a_margin_no_gain_reaches_names_dt_and_restores_every_gain():
    """A margin of 0.9 asks for a spectral radius <= 0.1, which lowering gains or friction
    (slower loops, eigenvalues nearer 1) never gives: the error names dt, and the gains and
    friction are those of before the reset."""
    robot = finger_model()
    robot.model.damping = np.array([0.05, 0.05])
    c = PlasticDeformationController(robot, MaxwellModel(**PAPER), stability_margin=0.9)
    with pytest.raises(ParameterError) as info:
        c.reset(Q_INITIAL)
    assert info.value.name == "dt"
    assert info.value.value == c.dt
    assert "no single gain fixes it: shorten the control period" in info.value.reason
    assert np.array_equal(c.G_v, 1000.0 * np.eye(2))
    assert np.array_equal(c.G_p, 10000.0 * np.eye(2))
    assert np.array_equal(robot.model.damping, [0.05, 0.05])


@pytest.mark.parametrize("norm", [0.0, 0.1, 0.25, 0.3, 1.0, 5.0, 50.0, 1000.0])
def test_expm_is_scipys_matrix_exponential(norm, rng):
    """The loop check's expm against SciPy's (Pade, Higham 2005) on random 5x5 matrices
    scaled to a given max row sum, the squaring regime included."""
    A = rng.normal(size=(5, 5))
    A *= norm / np.abs(A).sum(axis=1).max()
    ref = scipy_expm(A)
    assert np.allclose(expm(A), ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("c", [0.3, 3.0, 8.0, 30.0])
def test_expm_of_a_decaying_matrix_is_scipys(c):
    """``expm(-c (B B^T / 3 + I))``: a Taylor series of a matrix with eigenvalues below -2
    loses digits by cancellation; the scaling must bring the norm down to 0.25 first."""
    B = np.array([[1.0, 0.5, -0.2], [0.3, -1.0, 0.4], [0.0, 0.2, 0.7]])
    A = -c * (B @ B.T / 3.0 + np.eye(3))
    ref = scipy_expm(A)
    assert np.allclose(expm(A), ref, rtol=1e-11, atol=0)


def test_expm_of_an_empty_matrix_is_empty():
    assert expm(np.zeros((0, 0))).shape == (0, 0)


def test_a_loop_the_law_leaves_uncontrolled_is_neutral_and_passes():
    """Nominal control with a Voigt model of negligible K and C (1e-9) commands no feedback:
    every eigenvalue of the sampled loop is within 1e-5 of 1 (a neutral mode), so the
    radius with the neutral modes aside is that of nothing, 0, and reset accepts it."""
    c = PlasticDeformationController(finger_model(), VoigtModel(1.0, 1e-9, 1e-9, dim=2), ipl=False)
    c.reset(Q_INITIAL)
    eig = np.linalg.eigvals(sampled_loop_matrix(c, Q_INITIAL))
    assert np.all(np.abs(eig - 1.0) < 1e-5)
    assert spectral_radius(c, Q_INITIAL) == 0.0


# -- the rotation coordinate ----------------------------------------------------------
def _nearest_representative(phi, phi_near):
    """Brute force over the rotation vectors ``u (theta + 2 pi k)`` of exp([phi]x)."""
    theta = np.linalg.norm(phi)
    axis = phi / theta
    cands = [axis * (theta + 2.0 * np.pi * k) for k in range(-5, 6)]
    return min(cands, key=lambda c: np.linalg.norm(c - phi_near))


@pytest.mark.parametrize(
    ("phi", "phi_near"),
    [
        ([0.9, 0.0, 0.0], [-3.0, 0.0, 0.0]),  # small rotation, previous phi the other way
        ([0.0, 0.5, 0.0], [0.0, 5.5, 0.0]),
        ([0.3, -0.2, 0.1], [-2.0, 2.5, -1.0]),
        ([2.5, 1.0, -0.5], [-9.0, -3.0, 2.0]),
        ([0.2, 0.1, 0.0], [13.0, 6.2, 0.4]),
    ],
)
def test_the_unwrapped_vector_is_the_nearest_whole_turn_representative(phi, phi_near):
    phi, phi_near = np.array(phi), np.array(phi_near)
    got = unwrapped_rotation_vector(pin.exp3(phi), phi_near)
    assert np.allclose(got, _nearest_representative(phi, phi_near), atol=1e-9)
    assert np.allclose(pin.exp3(got), pin.exp3(phi), atol=1e-9)  # the same rotation


@pytest.mark.parametrize("t_near", [0.5, 3.0, 3.5, 5.0, 8.0, 10.0, 15.0])
def test_the_identity_unwraps_to_the_nearest_whole_turn_along_phi_near(t_near):
    """The rotation vectors of the identity are all vectors of length 2 pi k: the nearest
    to phi_near is ``2 pi round(|phi_near| / 2 pi)`` along phi_near."""
    axis = np.array([2.0, -1.0, 2.0]) / 3.0
    phi_near = t_near * axis
    got = unwrapped_rotation_vector(np.eye(3), phi_near)
    expect = 2.0 * np.pi * round(t_near / (2.0 * np.pi)) * axis
    assert np.allclose(got, expect, atol=1e-12)


_BERNOULLI = [1 / 6, 1 / 30, 1 / 42, 1 / 30, 5 / 66]  # |B_2|, |B_4|, ..., |B_10|


def _beta_series(theta):
    """beta = (1 - (t/2) cot(t/2)) / t^2 = sum_n |B_2n| t^(2n-2) / (2n)! and its derivative
    (the Bernoulli series of x cot x); five terms are exact in double precision for t <= 0.1."""
    beta = sum(b * theta ** (2 * n) / math.factorial(2 * n + 2) for n, b in enumerate(_BERNOULLI))
    dbeta = sum(
        b * 2 * n * theta ** (2 * n - 1) / math.factorial(2 * n + 2)
        for n, b in enumerate(_BERNOULLI)
        if n > 0
    )
    return beta, dbeta


_E111 = np.ones(3) / math.sqrt(3.0)


def _tolerance(theta):
    """Relative error of beta as read back from J_l^-1 (about 4e-15 / t), plus that of the
    law's closed form above 1e-3 rad (the cancellation in ``1 - (t/2) cot(t/2)``, about
    3e-15 / t^2); below 1e-3 rad the law's series is exact in double precision."""
    return 4e-15 / theta + (3e-15 / theta**2 if theta >= 1e-3 else 0.0)


@pytest.mark.parametrize("theta", [1e-4, 5e-4, 9.9e-4, 1.01e-3, 0.01, 0.1])
def test_left_jacobian_inverse_has_the_bernoulli_beta(theta):
    """``J_l^-1 = I - [phi]x / 2 + beta [phi]x^2``. An off-diagonal entry of
    ``J_l^-1 + [phi]x / 2`` is ``beta ([phi]x^2)_01``: beta to about 1e-13, compared with
    its Bernoulli series. And J_l^-1 J_l = I with the closed-form left Jacobian."""
    phi = theta * _E111
    Ji = left_jacobian_inverse(phi)
    S = pin.skew(phi)
    beta = (Ji[0, 1] + 0.5 * S[0, 1]) / (S @ S)[0, 1]
    assert beta == pytest.approx(_beta_series(theta)[0], rel=_tolerance(theta), abs=0)
    J_l = (
        np.eye(3)
        + (1 - math.cos(theta)) / theta**2 * S
        + (theta - math.sin(theta)) / theta**3 * (S @ S)
    )
    assert np.allclose(Ji @ J_l, np.eye(3), rtol=0, atol=1e-12)


def test_left_jacobian_inverse_at_zero_is_the_identity():
    assert np.array_equal(left_jacobian_inverse(np.zeros(3)), np.eye(3))
    assert np.array_equal(
        left_jacobian_inverse_rate(np.zeros(3), np.ones(3)), -0.5 * pin.skew(np.ones(3))
    )


@pytest.mark.parametrize("theta", [1e-4, 5e-4, 9.9e-4, 1.01e-3, 0.01, 0.1])
@pytest.mark.parametrize("c", [1.0, -2.5])
def test_left_jacobian_inverse_rate_along_phi_has_the_bernoulli_dbeta(theta, c):
    """Along ``dphi = c phi`` the diagonal of ``d/dt J_l^-1`` is
    ``(dbeta c theta + 2 c beta) ([phi]x^2)_ii`` (``d theta/dt = c theta``, ``[dphi]x = c
    [phi]x``, no ``[dphi]x / 2`` on the diagonal), with beta, dbeta from the series."""
    phi = theta * _E111
    dphi = c * phi
    rate = left_jacobian_inverse_rate(phi, dphi)
    S = pin.skew(phi)
    beta, dbeta = _beta_series(theta)
    expect = (dbeta * c * theta + 2.0 * c * beta) * np.diag(S @ S)
    assert np.allclose(np.diag(rate), expect, rtol=_tolerance(theta), atol=0)
    ref = -0.5 * c * S + (dbeta * c * theta) * (S @ S) + beta * 2.0 * c * (S @ S)
    assert np.allclose(rate, ref, rtol=1e-9, atol=0)


@pytest.mark.parametrize("theta", [2e-4, 8e-4, 0.05, 1.0, 2.5])
def test_left_jacobian_inverse_rate_is_a_finite_difference(theta, rng):
    """``d/dt J_l(phi)^-1`` along a random dphi against central differences in time."""
    axis = rng.normal(size=3)
    phi = theta * axis / np.linalg.norm(axis)
    dphi = rng.normal(size=3)
    h = 1e-5
    fd = (left_jacobian_inverse(phi + h * dphi) - left_jacobian_inverse(phi - h * dphi)) / (2 * h)
    assert np.allclose(left_jacobian_inverse_rate(phi, dphi), fd, rtol=0, atol=1e-9)
