"""The control law against independent references, on every task kind.

References used here, none of them the controller's code path: finite differences of the
task coordinates along the motion ABA gives, the damped inverse's formula written out,
the exact matrix-exponential solution of the Maxwell model's eq. 5-6, closed-form rest
positions (C_d^-1 ∫F dt), and Pinocchio's own ``difference`` for continuous joints.
"""

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm

from maxwell_control import (
    MaxwellModel,
    NumericalError,
    ParameterError,
    PlasticDeformationController,
    RobotModel,
    VoigtModel,
    load_robot,
    robot_spec,
)
from maxwell_control.joint_space import JointSpacePlasticController
from maxwell_control.loop_stability import spectral_radius
from maxwell_control.reference_limits import LimitedPlasticController, ReferenceWall
from maxwell_control.robots import robot_names
from sim.loop.runner import simulate
from sim.physics.plant import Plant
from sim.studies.arms import ANGULAR, LINEAR
from sim.world.forces import ForceProfile

PLANAR = dict(M_d=[0.5, 0.5], K_d=[100.0, 100.0], C_d=[2.0, 2.0])


def model_for(robot: RobotModel) -> MaxwellModel:
    if robot.task_dim == 2 and not robot.has_rotation:
        return MaxwellModel(**PLANAR)
    diag = np.array([LINEAR if r < 3 else ANGULAR for r in robot.task_rows]).T
    return MaxwellModel(*diag)


CASES = [("finger", None), ("ur5", "position"), ("ur5", "pose"), ("panda", "pose")]


def make(name, task, **kw):
    robot = load_robot(name) if task is None else load_robot(name, task_rows=task)
    return PlasticDeformationController(robot, model_for(robot), **kw)


def task_coordinate(robot, q, placement_0, phi_near):
    """r(q) from forward kinematics and log3, unwrapped near phi_near: the reference."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    oMf = data.oMf[robot.frame_id]
    six = np.zeros(6)
    six[:3] = oMf.translation - placement_0.translation
    phi = pin.log3(oMf.rotation @ placement_0.rotation.T)
    th = np.linalg.norm(phi)
    if th > 0:  # the whole-turn representative nearest phi_near
        axis = phi / th
        cands = [axis * (th + 2 * np.pi * k) for k in range(-2, 3)]
        phi = min(cands, key=lambda c: np.linalg.norm(c - phi_near))
    six[3:] = phi
    return six[robot.task_rows]


# -- the law gives the model's acceleration (eq. 4 -> eq. 9/12) ----------------------
@pytest.mark.parametrize(
    ("name", "task"), CASES + [(n, None) for n in robot_names() if (n, None) not in CASES]
)  # the four worked cases and every robot the project ships, with its own task
@pytest.mark.parametrize("ipl", [False, True])
def test_the_endpoint_accelerates_as_the_deformation_model(name, task, ipl, rng):
    """ABA under the torque and the force: the task coordinates' second derivative, by
    finite differences of forward kinematics along the motion, equals
    ``M_d^-1 (F + f_ve + f_pl) + a_fb`` at random states (and far from the start pose)."""
    c = make(name, task, ipl=ipl)
    robot = c.robot
    q0 = np.array(robot_spec(name).q0)
    for trial in range(3):
        c.reset(q0)
        scale = 0.05 if trial == 0 else 0.4  # near and far from the start pose
        q = pin.integrate(robot.model, q0, rng.normal(scale=scale, size=robot.nv))
        dq = rng.normal(scale=0.5, size=robot.nv)
        F = rng.normal(scale=0.5, size=robot.task_dim)
        for _ in range(3):  # a reference that has moved
            c.step(q, dq, F)
        ref = c.reference
        tau = c.step(q, dq, F)
        d = c.deformation
        r_e, dr_e = c.r_e_world, c.dr_e_world
        a_d = d.M_d_inv @ (F + d.elastic_force(r_e, dr_e) + d.plastic_force(ref.internal))
        if ipl:
            a_d = a_d + c.G_v @ (ref.dx - dr_e) + c.G_p @ (ref.x - r_e)
        J6 = pin.computeFrameJacobian(
            robot.model, robot.model.createData(), q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        ext = tau - robot.model.damping * dq + J6[robot.task_rows].T @ F
        ddq = pin.aba(robot.model, robot.model.createData(), q, dq, ext)
        phi = c.last_step.phi

        def along(h, q, dq, ddq, phi):  # r at -h, 0, +h along the motion (q, dq, ddq)
            return [
                task_coordinate(
                    robot,
                    pin.integrate(robot.model, q, s * h * dq + 0.5 * (s * h) ** 2 * ddq),
                    c.placement_0,
                    phi,
                )
                for s in (-1, 0, 1)
            ]

        h, hv = 2e-5, 5e-6  # the second difference a step above round-off; the first
        r = along(h, q, dq, ddq, phi)  # difference's h^2 truncation below 1e-6
        acc = (r[2] - 2 * r[1] + r[0]) / h**2
        rv = along(hv, q, dq, ddq, phi)
        vel = (rv[2] - rv[0]) / (2 * hv)
        assert np.allclose(r[1], r_e, rtol=0, atol=1e-12)
        assert np.allclose(vel, dr_e, rtol=0, atol=1e-6 * max(1.0, np.abs(dr_e).max()))
        assert np.allclose(acc, a_d, rtol=0, atol=1e-4 * max(1.0, np.abs(a_d).max()))


# -- one generalised inverse ----------------------------------------------------------
@pytest.mark.parametrize(("name", "task", "q"), [
    ("finger", None, [0.0, 0.2]),
    ("finger", None, [0.0, 0.1]),
    ("ur5", "pose", [0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]),
    ("ur5", "position", [0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]),  # redundant
    ("panda", "pose", [0.0, 0.0, 0.0, -0.08, 0.0, 3.0, 0.78]),  # redundant, inside its limits
])  # fmt: skip
def test_the_damped_inverse_is_the_formula_inside_the_damping_zone(name, task, q, rng):
    """``M J^+ = J^T (J M^-1 J^T + lambda^2 s I)^-1``, ``s = u^T M^-1 u`` (u: the right
    singular vector of sigma_min), ``lambda^2 = (1 - (sigma/thr)^2) lambda_max^2``: the
    torque written from it."""
    thr, lam = 0.05, 0.01
    c = make(name, task, singular_threshold=thr, damping_max=lam, ipl=False)
    robot = c.robot
    q = np.array(q) + 0.01
    c.reset(q)
    dq = rng.normal(scale=0.3, size=robot.nv)
    F = rng.normal(scale=0.3, size=robot.task_dim)
    tau = c.step(q, dq, F)
    state = robot.update(q, dq)
    task_c = robot.task_coordinates(state, c.placement_0)
    J, M = task_c.J, state.M_q
    _, sv, Vt = np.linalg.svd(J)
    sigma, u = sv[-1], Vt[len(sv) - 1]
    assert sigma < thr  # inside the damping zone
    lam2 = (1 - (sigma / thr) ** 2) * lam**2
    A = J @ np.linalg.solve(M, J.T)
    s = u @ np.linalg.solve(M, u)
    # along u, J M^-1 J^T has sigma^2 s where J J^T has sigma^2 (u^T M^-1 u, scaled)
    assert s > 0.0
    MJp = J.T @ np.linalg.inv(A + lam2 * s * np.eye(len(J)))
    d = c.deformation
    E = MJp @ d.M_d_inv
    r_e, dr_e = task_c.r, J @ dq
    expect = (
        state.h - MJp @ task_c.dJdq + E @ d.elastic_force(r_e, dr_e) + E @ F - task_c.J_wrench.T @ F
    )
    if robot.nv > robot.task_dim:
        a_0 = c.nullspace_stiffness * pin.difference(robot.model, q, q) - c.nullspace_damping * dq
        expect += M @ a_0 - MJp @ (J @ a_0)
    assert c.last_step.lambda2 == pytest.approx(lam2, rel=1e-12)
    assert np.allclose(tau, expect, rtol=0, atol=1e-9 * max(1.0, np.abs(expect).max()))
    # and the undamped inverse gives another torque there
    plain = make(name, task, singular_threshold=0.0, ipl=False)
    plain.reset(q)
    assert not np.allclose(plain.step(q, dq, F), tau, rtol=1e-3)


# -- rotations ------------------------------------------------------------------------
class _Twists(ForceProfile):
    """A torque (N m) about each world axis of ``axes`` in turn, ``T`` seconds each."""

    def __init__(self, axes, torque, T):
        self.axes, self.torque, self.T = np.asarray(axes, float), float(torque), float(T)
        self.end_time = T * len(self.axes)

    def __call__(self, t):
        w = np.zeros(6)
        k = int(t // self.T)
        if k < len(self.axes):
            w[3:] = self.torque * self.axes[k]
        return w


def _pose_run(name, ipl, profile, duration, q0=None):
    robot = load_robot(name, task_rows="pose")
    c = PlasticDeformationController(robot, model_for(robot), ipl=ipl)
    q0 = np.array(robot_spec(name).q0) if q0 is None else q0
    r = simulate(c, Plant(load_robot(name, task_rows="pose")), profile, duration, q0)
    return r, c


def test_panda_rotation_follows_the_reference_and_ends_at_Cinv_impulse():
    """Exact model, 3 N m about world x for 0.5 s then about y for 0.5 s (0.85 rad)."""
    dev = {}
    for ipl in (False, True):
        r, c = _pose_run("panda", ipl, _Twists(np.eye(3)[:2], 3.0, 0.5), 2.0)
        rot = r.r_e_model_world[:, 3:]
        dev[ipl] = np.abs(rot - r.r_c_world[:, 3:]).max()
        expect = np.array([1.5, 1.5, 0.0]) / ANGULAR[2]  # C_d,rot^-1 ∫tau dt, rad
        assert np.allclose(c.predicted_rest_world()[3:], expect, rtol=0, atol=1e-12)
        assert np.allclose(rot[-1], expect, rtol=0, atol=1e-6)
        # and the true frame has turned so: R R_0^T = exp(expect)
        R_true = load_robot("panda").frame_placement_world(r.q[-1]).rotation
        R_0 = load_robot("panda").frame_placement_world(r.q[0]).rotation
        assert np.linalg.norm(pin.log3(R_true @ R_0.T @ pin.exp3(expect).T)) < 1e-5
    assert dev[True] <= 1e-3 and dev[True] <= dev[False]


def test_a_twist_past_pi_ends_at_Cinv_impulse_without_a_jump():
    """UR5, 10 N m for 1 s about the tool axis, C_d,rot = 2.5: 4 rad, through pi."""
    robot = load_robot("ur5", task_rows="pose")
    q0 = np.array(robot_spec("ur5").q0)
    axis = robot.frame_placement_world(q0).rotation[:, 2]
    r, c = _pose_run("ur5", True, _Twists([axis], 10.0, 1.0), 3.0, q0)
    phi = r.r_e_model_world[:, 3:]
    assert np.allclose(phi[-1], 4.0 * axis, rtol=0, atol=1e-5)
    assert np.abs(np.diff(phi, axis=0)).max() < 0.01  # continuous through pi
    assert r.q[-1, 5] - q0[5] == pytest.approx(4.0, abs=1e-5)  # the wrist turned 4 rad


# -- the step's terms are the step's --------------------------------------------------
@pytest.mark.parametrize(("name", "task"), CASES)
def test_terms_belong_to_their_step_and_a_rejected_sample_changes_nothing(name, task, rng):
    c = make(name, task)
    robot = c.robot
    q0 = np.array(robot_spec(name).q0)
    c.reset(q0)
    q, dq = q0 + rng.normal(scale=0.05, size=robot.nv), rng.normal(size=robot.nv)
    F = rng.normal(size=robot.task_dim)
    q_in, dq_in, F_in = q.copy(), dq.copy(), F.copy()
    tau = c.step(q_in, dq_in, F_in)
    terms, ref, r_e = c.terms, c.reference, c.r_e_world
    # the caller's arrays are not kept, the robot model's next update changes nothing
    q_in += 1.0
    dq_in += 1.0
    F_in += 1.0
    robot.update(q0 + 0.3, np.ones(robot.nv))
    assert np.array_equal(c.terms.total, tau)
    assert np.array_equal(c.r_e_world, r_e)
    for bad in ([np.nan] * robot.task_dim, [1 + 1j] * robot.task_dim, [1.0]):
        with pytest.raises(ParameterError, match="force_world"):
            c.step(q, dq, bad)
        assert c.terms is terms
        assert np.array_equal(c.reference.x, ref.x) and np.array_equal(c.r_e_world, r_e)
    # after the rejections the next step is the one a controller that never saw them takes
    twin = make(name, task)
    twin.reset(q0)
    twin.step(q, dq, F)
    assert np.array_equal(c.step(q, dq, F), twin.step(q, dq, F))


def test_huge_integers_and_complex_input_are_parameter_errors():
    c = make("finger", None)
    c.reset(robot_spec("finger").q0)
    with pytest.raises(ParameterError, match="dq"):
        c.step([0.0, 0.1], [10**400, 0], [0.0, 0.0])
    with pytest.raises(ParameterError, match="q"):
        c.step(np.array([0.0, 0.1 + 1e-9j]), [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ParameterError, match="G_p"):
        make("finger", None, G_p=1 + 2j)
    assert np.all(np.isfinite(c.step([0, 1], [0, 0], [1, 0])))  # ints are floats


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(M_d=5e-324, K_d=1.0, C_d=1.0), "M_d"),
        (dict(M_d=1.0, K_d=1e200, C_d=1e-200), "M_d, K_d, C_d"),
        (dict(M_d=[1.0, 1.0], K_d=[1.0, 1.0, 1.0], C_d=1.0), "K_d"),
    ],
)
def test_extreme_models_are_parameter_errors(kwargs, name):
    with pytest.raises(ParameterError) as info:
        MaxwellModel(**kwargs)
    assert info.value.name == name


def test_the_model_dimension_comes_from_its_arguments():
    assert MaxwellModel([2.0] * 3, [2000.0] * 3, [50.0] * 3).dim == 3
    assert VoigtModel(np.eye(6), 1.0, [1.0] * 6).dim == 6
    assert MaxwellModel(1.0, 1.0, 1.0).dim == 2  # all scalars: the planar default


# -- the Maxwell model's transient, non-commuting matrices ----------------------------
def test_maxwell_transient_with_non_commuting_matrices_matches_eq_5_6():
    """eq. 5-6 as a network: ``M ddx = F - K (x - p)``, ``C dp = K (x - p)``, solved
    exactly by a matrix exponential; M, K, C chosen so that no two commute."""
    M = np.array([[0.6, 0.15], [0.15, 0.4]])
    K = np.array([[120.0, -30.0], [-30.0, 80.0]])
    C = np.array([[2.0, 0.7], [0.7, 3.0]])
    for a, b in ((M, K), (K, C), (M, C)):
        assert np.abs(a @ b - b @ a).max() > 0.1
    Mi, Ci = np.linalg.inv(M), np.linalg.inv(C)
    Z, I2 = np.zeros((2, 2)), np.eye(2)
    A = np.block([[Z, I2, Z], [-Mi @ K, Z, Mi @ K], [Ci @ K, Z, -Ci @ K]])
    B = np.vstack([Z, Mi, Z])
    dt = 1e-3
    aug = np.zeros((8, 8))
    aug[:6, :6], aug[:6, 6:] = A, B
    E = expm(aug * dt)
    model = MaxwellModel(M, K, C)
    state, s = model.initial_state(), np.zeros(6)
    worst = 0.0
    for k in range(2000):
        F = np.array([0.3, -0.2]) if k < 500 else np.zeros(2)
        state = model.step(state, F, dt)
        s = E[:6, :6] @ s + E[:6, 6:] @ F
        worst = max(worst, np.abs(state.x - s[:2]).max(), np.abs(state.dx - s[2:4]).max())
    assert worst < 1e-8
    assert np.abs(s[:2]).max() > 0.01  # it moved
    # the damper position the model implies, p = C^-1 (∫F dt - M dx), is the exact one
    assert np.allclose(Ci @ (state.internal - M @ state.dx), s[4:], rtol=0, atol=1e-8)
    assert np.allclose(state.internal, [0.15, -0.1], rtol=0, atol=1e-12)


# -- joint-space IPL and reference walls on pose tasks --------------------------------
def test_joint_space_ipl_and_reference_walls_work_on_a_pose_task():
    robot = load_robot("panda", task_rows="pose")
    q0 = np.array(robot_spec("panda").q0)
    profile = _Twists(np.eye(3)[2:], 1.0, 0.5)
    lo, hi = robot.position_limits
    for c in (
        JointSpacePlasticController(robot, model_for(robot), G_p_joint=400.0, G_v_joint=40.0),
        LimitedPlasticController(robot, model_for(robot), ReferenceWall(lo, hi)),
    ):
        r = simulate(c, Plant(load_robot("panda", task_rows="pose")), profile, 1.5, q0)
        expect = np.array([0.0, 0.0, 0.5 / ANGULAR[2]])
        assert np.allclose(c.predicted_rest_world()[3:], expect, rtol=0, atol=1e-12)
        assert np.allclose(r.r_e_model_world[-1, 3:], expect, rtol=0, atol=2e-3)
        assert np.allclose(r.r_c_world[-1], r.r_e_model_world[-1], rtol=0, atol=2e-3)


# -- continuous joints ----------------------------------------------------------------
def _continuous_arm_urdf() -> str:
    links = "".join(
        f'<link name="l{i}"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>'
        f'<inertia ixx="1e-3" iyy="2e-3" izz="2e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        for i in range(1, 4)
    )
    joints = "".join(
        f'<joint name="j{i}" type="continuous"><parent link="{"base" if i == 1 else f"l{i - 1}"}"/>'
        f'<child link="l{i}"/><origin xyz="{0 if i == 1 else 0.2} 0 0"/><axis xyz="0 0 1"/>'
        "</joint>"
        for i in range(1, 4)
    )
    tip = '<link name="tip"/><joint name="tj" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>'  # noqa: E501
    return f'<robot name="carm"><link name="base"/>{links}{joints}{tip}</robot>'


def test_a_redundant_task_on_continuous_joints_holds_its_posture_across_the_wrap():
    robot = RobotModel.from_urdf(_continuous_arm_urdf(), "tip", task_rows=("x", "y"))
    assert (robot.nq, robot.nv) == (6, 3)
    c = PlasticDeformationController(robot, MaxwellModel(**PLANAR))
    angles = np.array([0.3, np.pi - 0.01, 0.4])
    q_p = np.concatenate([[np.cos(a), np.sin(a)] for a in angles])
    c.reset(q_p)
    q = q_p.copy()
    q[2:4] = [np.cos(-np.pi + 0.01), np.sin(-np.pi + 0.01)]  # joint 2 across the wrap
    dq = np.zeros(3)
    tau = c.step(q, dq, np.zeros(2))
    assert np.all(np.isfinite(tau))
    e = pin.difference(robot.model, q, q_p)
    assert abs(e[1]) == pytest.approx(0.02, abs=1e-9)  # not 2 pi - 0.02
    state = robot.update(q, dq)
    task = robot.task_coordinates(state, c.placement_0)
    J, M = task.J, state.M_q
    a_0 = c.nullspace_stiffness * e
    MJp = J.T @ np.linalg.inv(J @ np.linalg.solve(M, J.T))
    assert np.allclose(c.terms.ns, M @ a_0 - MJp @ (J @ a_0), rtol=0, atol=1e-10)


# -- the sampled loop's stability -----------------------------------------------------
def test_the_defaults_are_stable_on_every_robot_the_project_ships():
    for name in robot_names():
        robot = load_robot(name)
        c = PlasticDeformationController(robot, model_for(robot))
        q0 = np.array(robot_spec(name).q0)
        c.reset(q0)  # raises when unstable
        assert spectral_radius(c, q0) <= 1.0 - c.stability_margin, name


def test_an_unstable_nullspace_gain_is_named_with_a_stable_value():
    robot = load_robot("ur5")
    q0 = np.array(robot_spec("ur5").q0)
    c = PlasticDeformationController(robot, model_for(robot), nullspace_frequency=1500.0)
    with pytest.raises(ParameterError, match="nullspace_frequency") as info:
        c.reset(q0)
    suggested = float(info.value.reason.split("nullspace_frequency = [")[1].split(",")[0])
    ok = PlasticDeformationController(robot, model_for(robot), nullspace_frequency=suggested)
    ok.reset(q0)
    assert spectral_radius(ok, q0) < 1.0


def _light_wrist_urdf(damping: float) -> str:
    return f"""<robot name="lw"><link name="base"/>
    <link name="a"><inertial><origin xyz="0 0 0.1"/><mass value="1.0"/>
      <inertia ixx="1e-2" iyy="1e-2" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>
    <link name="b"><inertial><origin xyz="0 0 0.01"/><mass value="0.01"/>
      <inertia ixx="4e-6" iyy="4e-6" izz="4e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
    <link name="tip"/>
    <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/>
      <limit lower="-3" upper="3" effort="10" velocity="5"/><dynamics damping="0.0"/></joint>
    <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
      <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
      <limit lower="-3" upper="3" effort="10" velocity="5"/>
      <dynamics damping="{damping}"/></joint>
    <joint name="t" type="fixed"><parent link="b"/><child link="tip"/>
      <origin xyz="0 0 0.02"/></joint></robot>"""


def test_inertia_scaled_nullspace_gains_suit_a_gram_scale_wrist():
    """A 10 g link of 4e-6 kg m^2 with damping 0.1 N m s/rad, redundant for a 1-row task:
    the null-space gains are accelerations, so the defaults are stable on it; the same
    loop at 100 times the frequency is not, and the check says so."""
    robot = RobotModel.from_urdf(_light_wrist_urdf(0.1), "tip", task_rows=("x",))
    q0 = np.array([0.3, 0.5])
    c = PlasticDeformationController(robot, MaxwellModel(0.5, 100.0, 2.0, dim=1))
    c.reset(q0)
    assert spectral_radius(c, q0) < 1.0
    fast = PlasticDeformationController(
        robot, MaxwellModel(0.5, 100.0, 2.0, dim=1), nullspace_frequency=1500.0
    )
    with pytest.raises(ParameterError, match="nullspace_frequency"):
        fast.reset(q0)


def test_singular_without_damping_is_a_numerical_error():
    c = make("finger", None, singular_threshold=0.0)
    with pytest.raises(NumericalError, match="singular"):
        c.pseudo_inverse(np.array([[0.0, 0.0], [0.1, 0.05]]))


# -- the rotation coordinate against finite differences ----------------------------------
@pytest.mark.parametrize("theta", [5e-4, 0.3, 1.5, 3.0, 3.5, 5.0])
def test_the_rotation_vector_rate_and_its_jacobian_rate_match_finite_differences(theta, rng):
    from maxwell_control.rotation import (
        left_jacobian_inverse,
        left_jacobian_inverse_rate,
        unwrapped_rotation_vector,
    )

    phi = rng.normal(size=3)
    phi *= theta / np.linalg.norm(phi)
    omega, dphi = rng.normal(size=3), rng.normal(size=3)
    R = pin.exp3(phi)
    assert np.allclose(unwrapped_rotation_vector(R, phi), phi, rtol=0, atol=1e-12)  # past pi too
    h = 1e-6
    plus = unwrapped_rotation_vector(pin.exp3(omega * h) @ R, phi)  # R(t) = exp(omega t) R
    minus = unwrapped_rotation_vector(pin.exp3(-omega * h) @ R, phi)
    rate = (plus - minus) / (2 * h)
    assert np.allclose(left_jacobian_inverse(phi) @ omega, rate, rtol=0, atol=1e-7)
    A_rate = (left_jacobian_inverse(phi + h * dphi) - left_jacobian_inverse(phi - h * dphi)) / (
        2 * h
    )
    assert np.allclose(left_jacobian_inverse_rate(phi, dphi), A_rate, rtol=0, atol=1e-8)


def test_a_step_record_is_read_only_and_shares_nothing_with_the_controller(rng):
    c = make("finger", None)
    q0 = np.array(robot_spec("finger").q0)
    c.reset(q0)
    c.step(q0, np.zeros(2), np.array([0.2, 0.1]))
    out = c.last_step
    with pytest.raises(ValueError):
        out.next_reference.x[:] = 7.0
    with pytest.raises(ValueError):
        c.terms.nc[:] = 0.0
    ref = c.reference
    ref.x[:] = 7.0  # a copy
    assert not np.any(c.reference.x == 7.0)


def test_a_reset_that_fails_the_loop_check_leaves_the_controller_not_reset():
    c = make("ur5", "position", nullspace_frequency=1500.0)
    with pytest.raises(ParameterError, match="nullspace_frequency"):
        c.reset(robot_spec("ur5").q0)
    with pytest.raises(ParameterError, match="reset"):
        c.step(robot_spec("ur5").q0, np.zeros(6), np.zeros(3))
