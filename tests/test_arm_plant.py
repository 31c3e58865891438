"""The arm plant (integrator="rk4"): accurate against a converged reference with gravity,
stable on stiff friction (implicit where stiff), and a diverging run names time and joint."""

import numpy as np
import pinocchio as pin
import pytest
from small_urdfs import chain_urdf, hand_arm_urdf

from benchmarks.arm_plant import DT, reference_rk4, torque_profile
from maxwell_control import ParameterError, RobotModel, SimulationDivergedError
from maxwell_control.robots import load_robot, robot_spec
from sim.physics.friction import JointLimit
from sim.physics.plant import Plant, friction_rate
from sim.studies.arms import ArmScenario


def _run(plant, q0, taus):
    plant.reset(q0)
    out = np.empty((len(taus), plant.model.nq))
    for i, tau in enumerate(taus):
        plant.step(tau, np.zeros(3), DT)
        out[i] = plant.q
    return out


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_rk4_plant_is_within_1e_5_rad_of_a_converged_reference_over_1_s(name):
    sc = ArmScenario(name)
    robot, q0 = sc.true_model(), sc.q0()
    assert np.all(robot.viscous_friction > 0)  # friction is part of what is checked
    taus = torque_profile(robot, q0, 1000)
    ref = reference_rk4(robot.model, robot.viscous_friction, q0, taus, h=1e-4)
    finer = reference_rk4(robot.model, robot.viscous_friction, q0, taus, h=5e-5)
    assert np.abs(finer - ref).max() < 1e-10  # the reference has converged
    new = _run(Plant(robot, dt_sub=1e-3, saturate=False, integrator="rk4"), q0, taus)
    old = _run(Plant(robot, dt_sub=5e-4, saturate=False), q0, taus)
    assert np.abs(ref - q0).max() > 0.05  # the arm moves
    assert np.abs(new - ref).max() <= 1e-5
    assert np.abs(old - ref).max() > 1e-4  # the explicit plant does not (the test can fail)


def _write(tmp_path, text, name="arm.urdf"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_stiff_friction_of_1e6_per_second_is_stable_and_decays(tmp_path):
    robot = load_robot(_write(tmp_path, hand_arm_urdf()))
    q0 = np.array([0.3, -0.4, 0.5, 0.2])
    rate = friction_rate(robot.model, q0, robot.viscous_friction)
    assert 3e5 <= rate <= 3e6
    plant = Plant(robot, dt_sub=1e-3, integrator="rk4", saturate=False)
    plant.reset(q0, np.array([5.0, -5.0, 5.0, -5.0]))
    assert plant.scheme == "rk4-stiff"
    speeds = []
    for _ in range(200):
        plant.step(np.zeros(4), np.zeros(3), DT)
        speeds.append(np.abs(plant.dq).max())
    assert np.all(np.isfinite(plant.q)) and max(speeds[100:]) < 0.2 * max(speeds[:1])
    # overdamped: B dq = -g(q) (inertia negligible at B/M = 1e6 1/s), a closed form
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), plant.q)
    quasi_static = -g / robot.viscous_friction
    assert np.abs(quasi_static).max() > 0.05
    assert np.allclose(plant.dq, quasi_static, rtol=0.02, atol=1e-3)
    # the explicit plant cannot integrate that friction: its reset says so (dt_sub lambda
    # >= 2), and forced past the check by stepping from a state set without reset, the
    # explicit scheme diverges, and says so too
    euler = Plant(robot, dt_sub=5e-4, saturate=False)
    with pytest.raises(ParameterError, match="integrator='rk4'") as refused:
        euler.reset(q0, np.array([5.0, -5.0, 5.0, -5.0]))
    assert refused.value.name == "integrator"
    euler.q, euler.dq = q0.copy(), np.array([5.0, -5.0, 5.0, -5.0])
    with pytest.raises(SimulationDivergedError) as info:
        for _ in range(200):
            euler.step(np.zeros(4), np.zeros(3), DT)
    assert info.value.joint in ("joint1", "joint2", "joint3", "joint4")
    assert 0 < info.value.t <= 0.2
    assert "diverged at t =" in str(info.value)


def test_light_wrist_arm_with_urdf_damping_runs_on_the_rk4_plant():
    # xarm7: URDF damping 2-10 N m s/rad on wrists of 1e-4 kg m^2 (rate ~1e4 1/s)
    robot = load_robot("xarm7")
    q0 = np.array(robot_spec("xarm7").q0)
    plant = Plant(robot, dt_sub=1e-3, integrator="rk4")
    plant.reset(q0)
    assert plant.scheme == "rk4-stiff"
    for _ in range(500):
        plant.step(np.zeros(robot.nv), np.zeros(3), DT)
    assert np.all(np.isfinite(plant.q)) and np.abs(plant.dq).max() < 50.0
    with pytest.raises(ParameterError, match="explicit viscous friction"):
        Plant(robot, dt_sub=5e-4).reset(q0)  # the 'euler' plant would diverge


def test_rk4_plant_runs_continuous_and_prismatic_joints(tmp_path):
    cases = (
        (("continuous", "continuous", "revolute"), "position"),
        (("revolute", "prismatic", "revolute"), ("x", "z")),  # axes y, x, y: the x-z plane
    )
    for types, rows in cases:
        robot = RobotModel.from_urdf(_write(tmp_path, chain_urdf("c", types)), "link3", rows)
        plant = Plant(robot, dt_sub=1e-3, integrator="rk4")
        q0 = robot.neutral()
        plant.reset(q0, np.array([0.5, 0.1, -0.5]))
        for _ in range(300):
            plant.step(np.zeros(3), np.array([0.0, 0.0, 1.0]), DT)
        assert np.all(np.isfinite(plant.q)) and robot.nq == len(plant.q)
        if types[0] == "continuous":
            assert robot.nq == 5 and np.allclose(np.hypot(plant.q[0], plant.q[1]), 1.0)


def test_rk4_plant_stops_at_the_joint_limits():
    robot = load_robot("ur5")
    q0 = np.array(robot_spec("ur5").q0)
    lim = JointLimit.from_model(robot.model, q0)
    lim = JointLimit(q0 - 0.05, q0 + 0.05, lim.stiffness, lim.damping)
    plant = Plant(robot, dt_sub=1e-3, integrator="rk4", limits=lim)
    plant.reset(q0)
    for _ in range(1000):
        plant.step(np.zeros(robot.nv), np.zeros(3), DT)  # no gravity compensation: it falls
    assert np.all(plant.q > q0 - 0.15) and np.all(plant.q < q0 + 0.15)
    free = Plant(robot, dt_sub=1e-3, integrator="rk4")
    free.reset(q0)
    for _ in range(1000):
        free.step(np.zeros(robot.nv), np.zeros(3), DT)
    assert np.abs(free.q - q0).max() > 0.3


def test_the_reference_agrees_with_a_second_engine_mujoco():
    """MuJoCo (its own URDF import, RK4) integrates the same UR5, friction and torques."""
    import re

    import mujoco

    sc = ArmScenario("ur5")
    robot, q0 = sc.true_model(), sc.q0()
    text = sc.spec.urdf().read_text()
    text = re.sub(r"<(visual|collision)>.*?</\1>", "", text, flags=re.S)
    text = re.sub(r"<dynamics[^>]*/>", "", text)
    damping = float(robot.viscous_friction[0])
    assert np.all(robot.viscous_friction == damping)
    text = re.sub(
        r'(<joint name="[^"]+" type="revolute">)', rf'\1<dynamics damping="{damping}"/>', text
    )
    compiler = (
        '<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="false" '
        'inertiafromgeom="false" angle="radian"/></mujoco>'
    )
    text = re.sub(r"(<robot[^>]*>)", r"\1" + compiler, text, count=1)
    m = mujoco.MjModel.from_xml_string(text)
    m.opt.timestep = 1e-4
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    idx = [names.index(n) for n in list(robot.model.names)[1:]]
    d.qpos[idx] = q0
    taus = torque_profile(robot, q0, 1000)
    out = np.empty((len(taus), robot.nq))
    for i, tau in enumerate(taus):
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[idx] = tau
        for _ in range(10):
            mujoco.mj_step(m, d)
        out[i] = d.qpos[idx]
    ref = reference_rk4(robot.model, robot.viscous_friction, q0, taus, h=1e-4)
    assert np.abs(ref - q0).max() > 0.05
    assert np.abs(out - ref).max() < 1e-10
