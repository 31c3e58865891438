"""The control law: its four terms, the IPL, inputs."""

import numpy as np
import pytest

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController, VoigtModel
from sim.physics.finger import FingerParameters, finger_model

PAPER = dict(M_d=[0.5, 0.5], K_d=[100.0, 100.0], C_d=[2.0, 2.0])


def make(ipl=True, model=None):
    return PlasticDeformationController(finger_model(), model or MaxwellModel(**PAPER), ipl=ipl)


def test_terms_sum_to_the_torque_and_match_eq9(q_initial, rng):
    c = make(ipl=False)
    c.reset(q_initial)
    q = q_initial + rng.normal(scale=0.05, size=2)
    dq = rng.normal(size=2)
    F = np.array([0.2, -0.1])
    for _ in range(5):  # build up some ∫F dt
        c.step(q, dq, F)
    w = c.reference.internal
    tau = c.step(q, dq, F)
    t = c.terms
    assert np.allclose(tau, t.nc + t.ve + t.in_ + t.pl)
    # eq. 9 written out by hand
    r = c.robot
    Jinv = np.linalg.inv(r.J_task_world)
    E = r.M_q @ Jinv @ np.linalg.inv(np.diag(PAPER["M_d"]))
    K, C, M = np.diag(PAPER["K_d"]), np.diag(PAPER["C_d"]), np.diag(PAPER["M_d"])
    r_e = r.tip_position_world(q)[:2] - c.r_0_world[:2]
    dr_e = r.J_task_world @ dq
    assert np.allclose(t.nc, r.h - r.M_q @ Jinv @ r.dJdq_task_world)
    assert np.allclose(t.ve, -E @ (K @ np.linalg.inv(C) @ M @ dr_e + K @ r_e))
    assert np.allclose(t.in_, (E - r.J_task_world.T) @ F)
    assert np.allclose(t.pl, E @ K @ np.linalg.inv(C) @ w)


def test_ipl_adds_feedback_only_in_tau_nc(q_initial, rng):
    q = q_initial + rng.normal(scale=0.05, size=2)
    dq = rng.normal(size=2)
    F = np.array([0.2, 0.2])
    nominal, ipl = make(False), make(True)
    nominal.reset(q_initial)
    ipl.reset(q_initial)
    tn, ti = nominal.step(q, dq, F).copy(), ipl.step(q, dq, F).copy()
    assert np.allclose(nominal.terms.ve, ipl.terms.ve)
    assert np.allclose(nominal.terms.pl, ipl.terms.pl)
    r = ipl.robot
    a_fb = 1000 * (0 - r.dr_task_world) + 10000 * (0 - ipl.r_e_world)
    assert np.allclose(ti - tn, r.M_q @ np.linalg.solve(r.J_task_world, a_fb))
    assert not np.allclose(ti, tn)


def test_reference_is_independent_of_the_robot(q_initial):
    """r_c is integrated from the measured force only (eq. 10)."""
    a, b = make(True), make(False)
    a.reset(q_initial)
    b.reset(q_initial)
    for k in range(300):
        F = np.array([0.2, 0.2])
        a.step(q_initial + 0.01 * k, np.ones(2), F)
        b.step(q_initial, np.zeros(2), F)
    assert np.allclose(a.r_c_world, b.r_c_world)
    assert np.allclose(a.predicted_rest_world(), [0.03, 0.03])


def test_voigt_model_gives_impedance_control(q_initial):
    c = make(False, VoigtModel(**PAPER))
    c.reset(q_initial)
    c.step(q_initial, np.zeros(2), np.zeros(2))
    assert np.allclose(c.terms.pl, 0.0)


def test_step_before_reset_and_bad_inputs_raise(q_initial):
    c = make()
    with pytest.raises(ParameterError, match="reset"):
        c.step(q_initial, np.zeros(2), np.zeros(2))
    c.reset(q_initial)
    with pytest.raises(ParameterError, match="force_world"):
        c.step(q_initial, np.zeros(2), [np.nan, 0.0])
    with pytest.raises(ParameterError, match="dq"):
        c.step(q_initial, [np.inf, 0.0], np.zeros(2))
    with pytest.raises(ParameterError, match="q"):
        c.step([0.0, 0.0, 0.0], np.zeros(2), np.zeros(2))
    before = c.reference
    with pytest.raises(ParameterError):
        c.step(q_initial, np.zeros(2), [0.0, np.nan])
    assert np.array_equal(c.reference.x, before.x)


def test_bad_gains_and_dimensions_are_rejected():
    with pytest.raises(ParameterError, match="G_p"):
        PlasticDeformationController(finger_model(), MaxwellModel(**PAPER), G_p=[-1.0, 1.0])
    with pytest.raises(ParameterError, match="dt"):
        PlasticDeformationController(finger_model(), MaxwellModel(**PAPER), dt=0.0)
    with pytest.raises(ParameterError, match="deformation"):
        PlasticDeformationController(finger_model(), MaxwellModel(1.0, 1.0, 1.0, dim=3))


def test_torque_stays_finite_at_the_stretched_singularity():
    c = make()
    c.reset(np.array([0.0, 0.3]))
    tau = c.step(np.array([0.0, 0.0]), np.zeros(2), np.array([0.5, 0.0]))
    assert np.all(np.isfinite(tau))
    assert c.sigma_min < 1e-9
    c_far = make()
    c_far.reset(np.array([-np.pi / 2, np.pi / 2]))
    c_far.step(np.array([-np.pi / 2, np.pi / 2]), np.zeros(2), np.zeros(2))
    assert c_far.sigma_min > c_far.singular_threshold  # no damping on the paper's paths


def test_damping_acts_only_below_the_singular_threshold_and_grows_towards_the_singularity():
    thr, lam_max = 0.01, 0.005
    damped = PlasticDeformationController(
        finger_model(), MaxwellModel(**PAPER), singular_threshold=thr, damping_max=lam_max
    )
    plain = PlasticDeformationController(
        finger_model(), MaxwellModel(**PAPER), singular_threshold=0.0
    )
    F, dq = np.array([0.3, -0.1]), np.array([0.4, -0.7])
    # away from the singularity (sigma_min 0.039 m/rad at the paper's start): the plain inverse
    q = np.array([-np.pi / 2, np.pi / 2])
    for c in (damped, plain):
        c.reset(q)
    assert np.allclose(damped.step(q, dq, F), plain.step(q, dq, F), rtol=1e-13, atol=1e-15)
    assert damped.sigma_min > thr
    # inside the zone: J^T (J J^T + lam^2 I)^-1 with lam^2 = (1 - (sigma/thr)^2) lam_max^2
    lam2 = []
    for q2 in (0.4, 0.15, 0.08, 0.0):  # sigma_min about 0.044 sin(q2) m/rad
        q = np.array([0.0, q2])
        damped.reset(q)
        damped.step(q, dq, F)
        J = damped.robot.J_task_world
        sigma = np.linalg.svd(J, compute_uv=False).min()
        assert damped.sigma_min == pytest.approx(sigma, abs=1e-12)
        expect = (1.0 - (sigma / thr) ** 2) * lam_max**2 if sigma < thr else 0.0
        ref = J.T @ np.linalg.inv(J @ J.T + expect * np.eye(2))
        assert np.allclose(damped.pseudo_inverse(J), ref, rtol=1e-10, atol=1e-12)
        lam2.append(expect)
    assert lam2[0] == 0.0 < lam2[1] < lam2[2] < lam2[3] == pytest.approx(lam_max**2)


def test_an_exactly_singular_jacobian_without_damping_is_a_numerical_error():
    from maxwell_control.exceptions import NumericalError
    from maxwell_control.joint_space import JointReference

    plain = PlasticDeformationController(
        finger_model(), MaxwellModel(**PAPER), singular_threshold=0.0
    )
    with pytest.raises(NumericalError, match="singular"):
        plain.pseudo_inverse(np.array([[0.0, 0.0], [0.1, 0.05]]))
    with pytest.raises(ParameterError, match="max_step"):
        JointReference(plain, max_step=0.0)


def test_the_joint_reference_reports_how_far_the_reference_left_the_workspace():
    from maxwell_control.joint_space import JointReference

    c = make()
    q0 = np.array([-np.pi / 2, np.pi / 2])
    c.reset(q0)
    jr = JointReference(c, iterations=5)
    jr.reset(q0)
    jr.update(np.array([0.01, 0.01]), np.zeros(2))  # 14 mm away, inside the workspace
    jr.update(np.array([0.01, 0.01]), np.zeros(2))
    assert jr.residual_m < 1e-9
    far = np.array([1.0, 0.0])  # a metre out; the finger reaches 0.125 m
    for _ in range(50):
        jr.update(far, np.zeros(2))
    r0 = c.r_0_world[:2]
    assert jr.residual_m == pytest.approx(np.linalg.norm(r0 + far) - 0.125, abs=2e-3)


def test_controller_model_errors_change_the_torque(q_initial):
    a = PlasticDeformationController(finger_model(), MaxwellModel(**PAPER))
    p = FingerParameters()
    b = PlasticDeformationController(
        finger_model(p.with_link(1, mass=0.036)), MaxwellModel(**PAPER)
    )
    for c in (a, b):
        c.reset(q_initial)
    F = np.array([0.2, 0.2])
    assert not np.allclose(a.step(q_initial, np.ones(2), F), b.step(q_initial, np.ones(2), F))
