"""The library for any URDF arm: task spaces, the redundant law, loaders, error injection."""

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import (
    FrameNotFoundError,
    MaxwellModel,
    ModelError,
    ParameterError,
    PlasticDeformationController,
)
from maxwell_control.robots import (
    example_robot_data_dir,
    inspect_urdf,
    load_robot,
    package_dirs,
    resolve_package_uri,
    robot_names,
    robot_spec,
)
from sim.physics.errors import ArmError, apply_model_errors, parse_error

LIN, ROT = (2.0, 2000.0, 50.0), (0.05, 250.0, 2.5)


def pose_model():
    d = np.array([LIN] * 3 + [ROT] * 3).T
    return MaxwellModel(d[0], d[1], d[2], dim=6)


def position_model():
    return MaxwellModel(*[[v] * 3 for v in LIN], dim=3)


def random_state(robot, rng, scale=0.1):
    q0 = np.array(robot_spec(robot.model.name).q0)
    return q0 + rng.normal(scale=scale, size=robot.nv), rng.normal(size=robot.nv)


# -- robots by name ---------------------------------------------------------------------
def test_every_named_robot_loads_with_its_default_frame_and_task():
    expected = {"finger": (2, 2), "double_pendulum": (2, 2), "ur5": (6, 3), "panda": (7, 6)}
    assert set(expected) <= set(robot_names())
    for name, (nv, m) in expected.items():
        r = load_robot(name)
        assert (r.nv, r.task_dim) == (nv, m)
        assert r.ee_frame == robot_spec(name).ee_frame
        q0 = np.array(robot_spec(name).q0)
        lo, hi = r.position_limits
        assert np.all(q0 >= lo) and np.all(q0 <= hi)
        r.update(q0, np.zeros(nv))
        assert np.linalg.svd(r.J_task_world, compute_uv=False).min() > 0.02  # not singular
        assert np.all(r.effort_limit > 0.0)


def test_panda_finger_joints_are_locked():
    r = load_robot("panda")
    assert r.nq == 7 and not r.model.existJointName("panda_finger_joint1")


def test_example_robot_data_is_found_from_its_distribution():
    root = example_robot_data_dir()
    assert root.name == "robots" and (root / "ur_description").is_dir()
    uri = "package://example-robot-data/robots/ur_description/meshes/ur5/visual/base.dae"
    assert resolve_package_uri(uri).is_file()
    assert resolve_package_uri(uri, package_dirs()) == resolve_package_uri(uri)
    assert resolve_package_uri("package://ur_description/meshes/ur5/visual/base.dae").is_file()


def test_inspect_urdf_lists_frames_and_checks_meshes(tmp_path):
    rep = inspect_urdf(robot_spec("panda").urdf())
    assert rep.valid and rep.missing_meshes == [] and len(rep.meshes) > 10
    assert "panda_hand_tcp" in rep.frames and "panda_joint7" in rep.actuated_joints
    bad = tmp_path / "arm.urdf"
    bad.write_text(
        '<robot name="arm"><link name="base"/><link name="l1"><visual><geometry>'
        '<mesh filename="package://nowhere/l1.stl"/></geometry></visual>'
        '<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" '
        'iyz="0"/></inertial></link><joint name="j1" type="revolute"><parent link="base"/>'
        '<child link="l1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
        'velocity="1"/></joint></robot>'
    )
    rep = inspect_urdf(bad)
    assert rep.missing_meshes == ["package://nowhere/l1.stl"]
    with pytest.raises(ModelError, match="missing meshes"):
        rep.raise_if_unusable()
    (tmp_path / "broken.urdf").write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelError, match="malformed XML"):
        inspect_urdf(tmp_path / "broken.urdf")


def test_unknown_robot_and_frame_errors():
    with pytest.raises(ParameterError, match="ur5"):
        load_robot("ur6")
    with pytest.raises(FrameNotFoundError) as info:
        load_robot("ur5", ee_frame="flange")
    assert "tool0" in info.value.available


# -- task spaces and sizes --------------------------------------------------------------
def test_task_presets_and_sizes_name_the_parameter_and_shape():
    ur5 = load_robot("ur5")
    assert ur5.task_rows.tolist() == [0, 1, 2]
    with pytest.raises(ParameterError, match=r"\(3, 3\)"):
        PlasticDeformationController(ur5, MaxwellModel(1.0, 1.0, 1.0, dim=2))
    with pytest.raises(ParameterError, match="G_p") as info:
        PlasticDeformationController(ur5, position_model(), G_p=np.eye(2))
    assert "(3, 3)" in str(info.value)
    with pytest.raises(ParameterError, match="M_d"):
        MaxwellModel([1.0, 1.0], 1.0, 1.0, dim=3)
    with pytest.raises(ParameterError, match="task_rows"):
        load_robot("finger", task_rows="pose")  # 6 rows, 2 joints
    with pytest.raises(ParameterError, match="nullspace_frequency"):
        PlasticDeformationController(ur5, position_model(), nullspace_frequency=-1.0)


def test_rotation_rows_jacobian_and_dJdq_match_finite_differences(rng):
    r = load_robot("panda")
    data = r.model.createData()
    eps = 1e-6
    for _ in range(3):
        q, dq = random_state(r, rng)
        r.update(q, dq)
        J, dJdq = r.J_task_world.copy(), r.dJdq_task_world.copy()
        M0 = r.frame_placement_world(q)
        qp = pin.integrate(r.model, q, eps * dq)
        qm = pin.integrate(r.model, q, -eps * dq)
        Mp, Mm = r.frame_placement_world(qp), r.frame_placement_world(qm)
        # twist rows from finite differences of position and of log3 (world frame)
        v = np.concatenate(
            [
                (Mp.translation - Mm.translation) / (2 * eps),
                (pin.log3(Mp.rotation @ M0.rotation.T) - pin.log3(Mm.rotation @ M0.rotation.T))
                / (2 * eps),
            ]
        )
        assert np.allclose(J @ dq, v, atol=1e-6)
        Jp = pin.computeFrameJacobian(r.model, data, qp, r.frame_id, pin.LOCAL_WORLD_ALIGNED)
        Jm = pin.computeFrameJacobian(r.model, data, qm, r.frame_id, pin.LOCAL_WORLD_ALIGNED)
        assert np.allclose(dJdq, (Jp - Jm) @ dq / (2 * eps), atol=1e-5)


# -- the control law for redundant robots ---------------------------------------------
def reference_pin_model(name):
    """``name``'s robot file built here by Pinocchio, not by the library: the URDF, its
    locked joints held at the spec's positions (m or rad)."""
    spec = robot_spec(name)
    full = pin.buildModelFromUrdf(str(spec.urdf()))
    if not spec.locked_joints:
        return full
    ids = [full.getJointId(j) for j in spec.locked_joints]
    q_ref = pin.neutral(full)
    for jid, value in zip(ids, spec.locked_positions, strict=True):
        q_ref[full.joints[jid].idx_q] = value
    return pin.buildReducedModel(full, ids, q_ref)


def log_jacobian_world(model, data, fid, q, R_0):
    """``A(q) = d phi / d omega`` for ``phi = log3(R R_0^T)`` under a world-axes rate omega:
    Pinocchio's ``Jlog3`` (a right-perturbation Jacobian) times ``(R R_0^T)^T``."""
    pin.framesForwardKinematics(model, data, q)
    R_rel = data.oMf[fid].rotation @ R_0.T
    return pin.Jlog3(R_rel) @ R_rel.T


@pytest.mark.parametrize(("name", "model"), [("ur5", position_model), ("panda", pose_model)])
def test_redundant_law_gives_the_task_acceleration_and_no_nullspace_leak(name, model, rng):
    """With the model exact, ABA under tau and F gives the task acceleration a_d, and
    tau_NS makes no task acceleration (J M^-1 tau_NS = 0).

    The reference is built here, apart from the library's robot model: the robot file's
    own Pinocchio model and Data give the frame Jacobian, the frame's classical
    acceleration after ABA and M_q; a rotation row's coordinate is ``log3(R R_0^T)``, its
    rate ``A omega`` with ``A`` from Pinocchio's ``Jlog3``, its acceleration
    ``A alpha + (dA/dt) omega`` with ``dA/dt`` by central differences along dq."""
    robot = load_robot(name)
    c = PlasticDeformationController(robot, model(), ipl=True)
    q, dq = random_state(robot, rng)
    q_start = q + 0.01
    c.reset(q_start)
    F = rng.normal(size=robot.task_dim)
    for _ in range(3):
        c.step(q, dq, F)
    s = c.reference
    tau = c.step(q, dq, F)
    t = c.terms
    assert np.allclose(tau, t.nc + t.ve + t.in_ + t.pl + t.ns)
    assert np.linalg.norm(t.ns) > 1e-6

    ref = reference_pin_model(name)
    assert list(ref.names) == list(robot.model.names)
    data = ref.createData()
    fid = ref.getFrameId(robot_spec(name).ee_frame)
    rows = robot.task_rows
    rot = rows >= 3
    pin.framesForwardKinematics(ref, data, q_start)
    oMf_0 = pin.SE3(data.oMf[fid])
    assert np.allclose(c.placement_0.homogeneous, oMf_0.homogeneous, rtol=0, atol=1e-12)
    J6 = pin.computeFrameJacobian(ref, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    oMf = pin.SE3(data.oMf[fid])
    six = np.concatenate(
        [oMf.translation - oMf_0.translation, pin.log3(oMf.rotation @ oMf_0.rotation.T)]
    )
    assert np.linalg.norm(six[3:]) < 1.0  # log3 is the unwrapped rotation vector here
    A = log_jacobian_world(ref, data, fid, q, oMf_0.rotation)
    h = 1e-5
    dA = (
        log_jacobian_world(ref, data, fid, pin.integrate(ref, q, h * dq), oMf_0.rotation)
        - log_jacobian_world(ref, data, fid, pin.integrate(ref, q, -h * dq), oMf_0.rotation)
    ) / (2 * h)
    J = J6[rows].copy()
    J[rot] = (A @ J6[3:])[rows[rot] - 3]
    r_e, dr_e = six[rows], J @ dq
    assert np.allclose(c.r_e_world, r_e, rtol=0, atol=1e-12)
    assert np.allclose(c.dr_e_world, dr_e, rtol=0, atol=1e-12)

    d = model()
    a_d = (
        c.G_v @ (s.dx - dr_e)
        + c.G_p @ (s.x - r_e)
        + d.M_d_inv @ (F + d.elastic_force(r_e, dr_e) + d.plastic_force(s.internal))
    )
    ext = tau - ref.damping * dq + J6[rows].T @ F  # aba ignores model.damping
    ddq = pin.aba(ref, data, q, dq, ext)
    pin.forwardKinematics(ref, data, q, dq, ddq)
    acc6 = pin.getFrameClassicalAcceleration(ref, data, fid, pin.LOCAL_WORLD_ALIGNED)
    omega = J6[3:] @ dq
    acc = np.concatenate([acc6.linear, A @ acc6.angular + dA @ omega])[rows]
    assert np.allclose(acc, a_d, rtol=1e-8, atol=1e-8)
    M = pin.crba(ref, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    Minv = np.linalg.inv(M)
    assert np.allclose(J @ Minv @ t.ns, 0.0, atol=1e-9 * max(1.0, np.abs(t.ns).max()))


def test_nullspace_term_is_damping_and_posture(rng):
    robot = load_robot("ur5")
    c = PlasticDeformationController(
        robot, position_model(), nullspace_frequency=3.0, nullspace_damping_ratio=0.7
    )
    q, dq = random_state(robot, rng)
    q_p = q + 0.05
    c.reset(q_p)
    c.step(q, dq, np.zeros(3))
    J, M = robot.J_task_world, robot.M_q
    Minv = np.linalg.inv(M)
    Lam = np.linalg.inv(J @ Minv @ J.T)
    NT = np.eye(6) - J.T @ Lam @ J @ Minv
    a_0 = -2.0 * 0.7 * 3.0 * dq + 3.0**2 * (q_p - q)  # an acceleration, 1/s^2 and 1/s
    assert np.allclose(c.terms.ns, NT @ M @ a_0, atol=1e-10)


def test_non_finite_array_input_raises_and_keeps_the_state(rng):
    robot = load_robot("panda")
    c = PlasticDeformationController(robot, pose_model())
    q, dq = random_state(robot, rng)
    c.reset(q)
    c.step(q, dq, np.ones(6))
    before = c.reference
    for bad_q, bad_dq, bad_F in (
        (np.full(7, np.nan), dq, np.ones(6)),
        (q, np.where(np.arange(7) == 3, np.inf, dq), np.ones(6)),
        (q, dq, np.array([0, 0, np.nan, 0, 0, 0.0])),
    ):
        with pytest.raises(ParameterError):
            c.step(bad_q, bad_dq, bad_F)
        after = c.reference
        assert np.array_equal(after.x, before.x) and np.array_equal(after.impulse, before.impulse)
    assert np.all(np.isfinite(c.step(q, dq, np.ones(6))))


def test_damping_switches_on_near_a_singularity_of_a_redundant_arm():
    robot = load_robot("ur5")
    c = PlasticDeformationController(robot, position_model(), singular_threshold=0.05)
    q = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])  # arm straight up: singular
    c.reset(q)
    tau = c.step(q, np.zeros(6), np.array([1.0, 0.0, 0.0]))
    assert c.sigma_min < 0.05
    assert np.all(np.isfinite(tau))
    q_ok = np.array(robot_spec("ur5").q0)
    c.reset(q_ok)
    c.step(q_ok, np.zeros(6), np.zeros(3))
    assert c.sigma_min > 0.05


# -- error injection ------------------------------------------------------------------
def test_arm_errors_change_what_they_name():
    model = load_robot("ur5").model
    total = sum(model.inertias[j].mass for j in range(1, model.njoints))
    heavy = apply_model_errors(model, [ArmError("mass", 0.2)])
    assert sum(heavy.inertias[j].mass for j in range(1, heavy.njoints)) == pytest.approx(
        1.2 * total
    )
    longer = apply_model_errors(model, [ArmError("length", 0.1)])
    q = np.zeros(6)
    d0, d1 = model.createData(), longer.createData()
    pin.framesForwardKinematics(model, d0, q)
    pin.framesForwardKinematics(longer, d1, q)
    fid = model.getFrameId("tool0")
    assert np.allclose(d1.oMf[fid].translation, 1.1 * d0.oMf[fid].translation)
    fr = apply_model_errors(model, [ArmError("friction", 0.5, ("elbow_joint",))])
    assert fr.damping.tolist() == [0, 0, 0.5, 0, 0, 0]
    com = apply_model_errors(model, [ArmError("com", 0.2)])
    assert np.allclose(com.inertias[2].lever, 1.2 * model.inertias[2].lever)
    inertia = apply_model_errors(model, [ArmError("inertia", -0.3)])
    assert np.allclose(inertia.inertias[2].inertia, 0.7 * model.inertias[2].inertia)
    assert inertia.inertias[2].mass == model.inertias[2].mass
    assert model.inertias[2].mass == pytest.approx(
        total - sum(model.inertias[j].mass for j in range(1, model.njoints) if j != 2)
    )  # the original is untouched
    with pytest.raises(ParameterError, match="negative"):
        apply_model_errors(model, [ArmError("friction", -0.1)])
    assert parse_error("mass=0.2") == ArmError("mass", 0.2)
    with pytest.raises(ParameterError, match="KIND=VALUE"):
        parse_error("mass")


def test_plant_applies_gravity():
    """The true arm falls under zero torque (ABA uses model.gravity)."""
    from sim.physics.plant import Plant

    robot = load_robot("ur5")
    plant = Plant(robot)
    q0 = np.array(robot_spec("ur5").q0)
    plant.reset(q0)
    z0 = plant.tip_position_world()[2]
    for _ in range(100):
        plant.step(np.zeros(6), np.zeros(3), 1e-3)
    assert plant.tip_position_world()[2] < z0 - 0.01


def test_cli_runs_a_named_robot(tmp_path):
    out = tmp_path / "dp"
    cmd = [
        sys.executable, "-m", "sim.cli", "run", "--robot", "double_pendulum",
        "--scenario", "push", "--controller", "ipl", "--error", "mass=0.2",
        "--duration", "2.0", "--out", str(out), "--quiet",
    ]  # fmt: skip
    subprocess.run(cmd, check=True, timeout=120)
    rec = json.loads((out / "metrics.json").read_text())
    assert rec[0]["robot"] == "double_pendulum" and rec[0]["errors"] == ["mass+0.2"]
    assert rec[0]["final_error_mm"] < 1.0
    assert (out / "double_pendulum_push.png").stat().st_size > 10_000
