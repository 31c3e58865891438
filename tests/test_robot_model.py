"""The controller's Pinocchio terms against finite differences and against each other."""

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import FrameNotFoundError, ModelError, ParameterError, RobotModel
from sim.physics.finger import FINGER_URDF_PATH, TIP_FRAME, FingerParameters, finger_urdf


def random_states(rng, n=10):
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2)


def test_jacobian_matches_finite_differences(finger, rng):
    eps = 1e-7
    for q, dq in random_states(rng):
        finger.update(q, dq)
        J = finger.J_task_world.copy()
        J_fd = np.column_stack(
            [
                (
                    finger.tip_position_world(q + eps * e)[:2]
                    - finger.tip_position_world(q - eps * e)[:2]
                )
                / (2 * eps)
                for e in np.eye(2)
            ]
        )
        assert np.allclose(J, J_fd, atol=1e-7)
        assert np.allclose(finger.dr_task_world, J @ dq)


def test_dJdq_matches_finite_differences(finger, rng):
    eps = 1e-6
    for q, dq in random_states(rng):
        finger.update(q, dq)
        dJdq = finger.dJdq_task_world.copy()
        finger.update(q + eps * dq, dq)
        Jp = finger.J_task_world.copy()
        finger.update(q - eps * dq, dq)
        Jm = finger.J_task_world.copy()
        assert np.allclose(dJdq, (Jp - Jm) @ dq / (2 * eps), atol=1e-6 * max(1, np.abs(dJdq).max()))


def test_mass_matrix_from_crba_agrees_with_rnea(finger, rng):
    model, data = finger.model, finger.model.createData()
    for q, dq in random_states(rng):
        finger.update(q, dq)
        M = finger.M_q
        assert np.allclose(M, M.T)
        g = pin.rnea(model, data, q, np.zeros(2), np.zeros(2))
        M_rnea = np.column_stack([pin.rnea(model, data, q, np.zeros(2), e) - g for e in np.eye(2)])
        assert np.allclose(M, M_rnea, atol=1e-12)
        assert np.all(np.diag(M) > model.armature)  # rotor inertia is in
        h_rnea = pin.rnea(model, data, q, dq, np.zeros(2)) + model.damping * dq
        assert np.allclose(finger.h, h_rnea, atol=1e-12)


def test_armature_is_read_from_the_transmissions(finger):
    p = FingerParameters()
    assert np.allclose(
        finger.model.armature, [50**2 * p.links[0].rotor_inertia, 50**2 * p.links[1].rotor_inertia]
    )
    assert np.allclose(finger.viscous_friction, [0.05, 0.05])
    assert np.allclose(finger.effort_limit, [0.9, 0.21])
    assert np.allclose(finger.model.velocityLimit, 200 * 2 * np.pi / 60)


def test_committed_urdf_is_the_generated_one():
    assert FINGER_URDF_PATH.read_text() == finger_urdf(), (
        "run sim.physics.finger.write_finger_urdf()"
    )


def test_link_geometry_matches_the_paper(finger):
    q = np.zeros(2)
    assert np.allclose(finger.tip_position_world(q), [0.125, 0.0, 0.0])
    assert np.allclose(finger.tip_position_world([0.0, np.pi / 2]), [0.065, 0.060, 0.0])


def test_unknown_frame_lists_the_frames():
    with pytest.raises(FrameNotFoundError) as info:
        RobotModel.from_urdf(finger_urdf(), "no_such_frame")
    assert TIP_FRAME in info.value.available
    assert "no_such_frame" in str(info.value)


def test_missing_and_malformed_urdf_raise_model_error(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        RobotModel.from_urdf(tmp_path / "missing.urdf", TIP_FRAME)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelError, match="malformed XML") as info:
        RobotModel.from_urdf(bad, TIP_FRAME)
    assert str(bad) in str(info.value)


def test_bad_task_rows():
    with pytest.raises(ParameterError, match="task_rows"):
        RobotModel.from_urdf(finger_urdf(), TIP_FRAME, ("x", "x"))
    with pytest.raises(ParameterError, match="task_rows"):
        RobotModel.from_urdf(finger_urdf(), TIP_FRAME, ("w",))


def _erd_file(name):
    from maxwell_control.robots import robot_spec

    return robot_spec(name).urdf()


def _no_model_warning(load):
    import warnings

    from maxwell_control import ModelWarning

    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)
        return load()


def test_default_task_rows_warn_on_an_arm_and_not_on_the_finger():
    from maxwell_control import ModelWarning

    with pytest.warns(ModelWarning, match=r"task_rows not given.*nv=7") as rec:
        arm = RobotModel.from_urdf(_erd_file("xarm7"), "link_eef")
    assert "xarm7.urdf" in str(rec[0].message) and arm.task_rows.tolist() == [0, 1]
    chosen = _no_model_warning(lambda: RobotModel.from_urdf(_erd_file("xarm7"), "link_eef", "pose"))
    assert chosen.task_dim == 6
    finger = _no_model_warning(lambda: RobotModel.from_urdf(finger_urdf(), TIP_FRAME))
    assert finger.task_rows.tolist() == [0, 1]  # the finger's usage is unchanged


def test_the_constructor_warns_as_from_urdf_does_and_points_at_the_caller():
    """``RobotModel(model, frame)`` without task rows on an arm (nv = 7) warns as
    ``from_urdf`` does; the warning's location is the line that called (this file, that
    line), not the library nor the caller's caller; on the finger (nv = 2) it stays
    silent."""
    import inspect

    from maxwell_control import ModelWarning

    arm = RobotModel.from_urdf(_erd_file("xarm7"), "link_eef", "pose")
    with pytest.warns(ModelWarning, match=r"task_rows not given.*nv=7") as rec:
        line = inspect.currentframe().f_lineno + 1
        robot = RobotModel(arm.model, "link_eef")
    assert robot.task_rows.tolist() == [0, 1]
    assert [(w.filename, w.lineno) for w in rec] == [(__file__, line)]
    with pytest.warns(ModelWarning, match=r"task_rows not given.*nv=7") as rec:
        line = inspect.currentframe().f_lineno + 1
        robot = RobotModel.from_urdf(_erd_file("xarm7"), "link_eef")
    assert [(w.filename, w.lineno) for w in rec] == [(__file__, line)]
    finger = RobotModel.from_urdf(finger_urdf(), TIP_FRAME)
    silent = _no_model_warning(lambda: RobotModel(finger.model, TIP_FRAME))
    assert silent.task_rows.tolist() == [0, 1]


def test_a_model_left_at_pinocchios_unset_limits_loads():
    """A model built by hand keeps Pinocchio's unset position limits (+-1.8e308): the
    check of the task rows samples poses kinematically, not from the limits, and loads
    it; a row it cannot move is still refused."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j1")
    j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.3, 0, 0])), "j2")
    for j in (j1, j2):
        model.appendBodyToJoint(j, pin.Inertia.FromCylinder(1.0, 0.02, 0.3), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", j2, 0, pin.SE3(np.eye(3), np.array([0.3, 0, 0])), pin.OP_FRAME))
    assert model.upperPositionLimit.max() > 1e300  # the premise
    robot = RobotModel(model, "tip", ("x", "y"))
    assert robot.task_dim == 2
    with pytest.raises(ParameterError, match=r"along \['z'\]"):
        RobotModel(model, "tip", ("x", "z"))


def test_gripper_joints_left_moving_warn_naming_them_and_how_to_lock():
    from maxwell_control import ModelWarning, load_robot

    path = _erd_file("z1")
    with pytest.warns(ModelWarning, match="jointGripper") as rec:
        loose = RobotModel.from_urdf(path, "gripperMover", "pose")
    text = str(rec[0].message)
    assert "locked_joints=['jointGripper']" in text and "locked_joints=()" in text
    assert loose.nq == 7
    locked = _no_model_warning(
        lambda: RobotModel.from_urdf(path, "gripperMover", "pose", locked_joints=["jointGripper"])
    )
    assert locked.nq == load_robot("z1").nq == 6
    kept = _no_model_warning(
        lambda: RobotModel.from_urdf(path, "gripperMover", "pose", locked_joints=())
    )
    assert kept.nq == 7  # () keeps them, knowingly


def _a_moving_task(path) -> RobotModel:
    """``RobotModel.from_urdf`` of the file with the frame of its last joint and the first
    of the rows x, y, z its joints move that frame along (the gripper warning is the point)."""
    frame = pin.buildModelFromUrdf(str(path)).names[-1] + ":JOINT"
    for row in ("x", "y", "z"):
        try:
            return RobotModel.from_urdf(path, frame, (row,), check_physics=False)
        except ParameterError as err:
            if "no joint moves" not in err.reason:
                raise
    raise AssertionError(f"{path}: no joint moves {frame} at all")


def test_the_gripper_warning_names_what_load_robot_locks_on_every_discovered_arm():
    import warnings

    from maxwell_control import ModelWarning
    from maxwell_control.robots import list_robots, robot_spec

    rows = [r for r in list_robots() if r["origin"] in ("curated", "example-robot-data")]
    with_grippers = 0
    for row in rows:
        spec = robot_spec(row["name"])
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always", ModelWarning)
            _a_moving_task(spec.urdf())
        named = [str(w.message) for w in rec if "gripper or finger joints" in str(w.message)]
        if spec.locked_joints:
            with_grippers += 1
            assert len(named) == 1 and str(list(spec.locked_joints)) in named[0], row["name"]
        else:
            assert not named, (row["name"], named)
    assert with_grippers >= 3  # panda, z1, ... : the rule is exercised


@pytest.mark.parametrize(
    ("armature", "words"),
    [
        ([-1.0] * 7, ("armature", ">= 0", "negative")),
        ([1e-3] * 6, ("armature", "7", "joint1")),
        ([float("nan")] * 7, ("armature", "finite")),
    ],
    ids=["negative", "short", "nan"],
)
def test_bad_armature_is_a_parameter_error_naming_it(armature, words):
    with pytest.raises(ParameterError) as info:
        RobotModel.from_urdf(_erd_file("xarm7"), "link_eef", "pose", armature=armature)
    assert info.value.name == "armature"
    assert not isinstance(info.value, ModelError)
    assert all(w in str(info.value) for w in words), str(info.value)
    good = RobotModel.from_urdf(_erd_file("xarm7"), "link_eef", "pose", armature=[1e-3] * 7)
    assert np.allclose(good.model.armature, 1e-3)


def test_a_task_row_no_joint_moves_is_refused_and_a_singular_reset_warns():
    """A planar two-joint arm that moves in the x-z plane (both axes along y) with the
    default rows x, y: no joint moves its tip along y, at any pose: a ParameterError on
    ``task_rows`` naming the row (it was a controller damped for ever along y, silently).
    Rows x, z work. A reset at the stretched pose (inside the singularity damping zone,
    where the sampled-loop check is skipped) warns, at the caller's line; at a bent pose
    reset is silent."""
    from small_urdfs import chain_urdf

    from maxwell_control import MaxwellModel, ModelWarning, PlasticDeformationController

    urdf = chain_urdf("xz_arm", ("revolute", "revolute"), axes=("0 1 0", "0 1 0"), tool="tip")
    with pytest.raises(ParameterError, match=r"along \['y'\]") as info:
        RobotModel.from_urdf(urdf, "tip", check_physics=False)
    assert info.value.name == "task_rows"
    robot = RobotModel.from_urdf(urdf, "tip", ("x", "z"), check_physics=False)
    c = PlasticDeformationController(robot, MaxwellModel([0.5] * 2, [100.0] * 2, [2.0] * 2))
    stretched = np.array([0.3, 0.0])
    with pytest.warns(ModelWarning, match=r"damping zone.*dependent") as rec:
        c.reset(stretched)
    assert [w.filename for w in rec] == [__file__]
    J = robot.kinematic_task_coordinates(stretched, robot.frame_placement_world(stretched))[1]
    assert np.linalg.svd(J, compute_uv=False)[-1] < 1e-12  # the premise, from kinematics
    _no_model_warning(lambda: c.reset(np.array([0.3, 0.8])))


def test_task_rows_that_are_not_a_sequence_are_named():
    """``task_rows=3`` was ``TypeError: 'int' object is not iterable``."""
    for bad in (3, 2.5):
        with pytest.raises(ParameterError) as info:
            RobotModel.from_urdf(finger_urdf(), TIP_FRAME, bad)
        assert info.value.name == "task_rows"


@pytest.mark.parametrize(
    ("limit", "words"),
    [
        ('<limit lower="-2.9" upper="2.9" velocity="3"/>', "has no effort"),
        ('<limit lower="-2.9" upper="2.9" effort="5"/>', "has no velocity"),
        ("", "revolute joint needs a <limit"),
        ('<limit lower="-2.9" upper="2.9" effort="5 N m" velocity="3"/>', "'5 N m'"),
        ('<limit lower="-2.9" upper="2.9" effort="10 " velocity="3"/>', "'10 '"),
        ('<limit lower="-2.9" upper="2.9" effort="5" velocity="1_0"/>', "'1_0'"),
    ],
    ids=["no-effort", "no-velocity", "no-limit", "effort-not-a-number", "blank", "underscore"],
)
def test_a_joint_limit_urdfdom_rejects_is_a_model_error_naming_the_joint(limit, words, capfd):
    """From Python as from the CLI: a ``<limit>`` urdfdom rejects is a ModelError naming the
    joint, raised before Pinocchio's parser prints its C++ ``Error:`` lines (fd 2)."""
    import re

    from small_urdfs import chain_urdf

    text = re.sub(r"<limit [^>]*/>", limit, chain_urdf(types=("revolute",) * 3))
    capfd.readouterr()
    with pytest.raises(ModelError, match=re.escape(words)) as err:
        RobotModel.from_urdf(text, "link3", "position")
    assert "joint1" in str(err.value)
    assert capfd.readouterr().err == ""


def test_one_joint_without_torque_among_driven_ones_is_refused_by_name():
    """``effort="0"`` on one joint of a chain whose others have limits: that joint could
    not be driven (the plant and the guard clip its torque to 0). A ModelError names it;
    0 on every joint (the files that give no limits) and a continuous joint with no
    ``<limit>`` (Pinocchio: unlimited) still load."""
    import re

    from small_urdfs import chain_urdf

    text = chain_urdf(types=("revolute",) * 3)
    one_zero = re.sub(r'(<joint name="joint2".*?effort=")[^"]*', r"\g<1>0", text, flags=re.S)
    assert one_zero != text
    with pytest.raises(ModelError, match=r"joints \['joint2'\].*effort limit 0") as err:
        RobotModel.from_urdf(one_zero, "link3", "position")
    assert err.value.value == {"joint2": 0.0}
    all_zero = re.sub(r'effort="[^"]*"', 'effort="0"', text)
    assert np.all(RobotModel.from_urdf(all_zero, "link3", "position").effort_limit == np.inf)
    continuous = chain_urdf(types=("revolute", "continuous", "revolute"))
    free = re.sub(
        r'(<joint name="joint2" type="continuous">.*?)<limit [^>]*/>', r"\1", continuous, flags=re.S
    )
    assert "limit" not in free.split('name="joint2"')[1].split("</joint>")[0]
    assert RobotModel.from_urdf(free, "link3", "position").nv == 3


def test_the_limit_check_reads_the_robot_s_own_joints_as_urdfdom_does():
    """A ``<gazebo>`` block's SDF joint (limits under ``<axis>``) is not a URDF joint:
    urdfdom and the check ignore it. A default XML namespace does not hide a bad limit."""
    import re

    from small_urdfs import chain_urdf

    text = chain_urdf(types=("revolute",) * 3)
    sdf = '<gazebo><joint name="loop" type="revolute"><axis><limit/></axis></joint></gazebo>'
    nested = text.replace("</robot>", sdf + "</robot>")
    assert RobotModel.from_urdf(nested, "link3", "position").nv == 3
    bad = re.sub(r"<limit [^>]*/>", '<limit lower="-1" upper="1" velocity="3"/>', text)
    namespaced = bad.replace("<robot ", '<robot xmlns="http://example.org/urdf" ', 1)
    assert namespaced != bad
    with pytest.raises(ModelError, match="has no effort"):
        RobotModel.from_urdf(namespaced, "link3", "position")


def test_a_namespaced_urdf_is_read_and_checked_as_pinocchio_builds_it():
    """urdfdom ignores an XML namespace (``<robot xmlns="...">``): the checks, the
    armature from the transmissions and the effort rule read the file as it does. The
    finger with a namespace has the armature it has without; one joint at effort 0 is
    refused; a ``<gazebo>`` block's SDF joint (with parent and child) is not a URDF joint
    for the physics checks either. The robot state after pickling is read-only."""
    import pickle
    import re

    text = FINGER_URDF_PATH.read_text()
    namespaced = text.replace("<robot ", '<robot xmlns="http://example.org/urdf" ', 1)
    assert namespaced != text
    plain = RobotModel.from_urdf(text, TIP_FRAME)
    spaced = RobotModel.from_urdf(namespaced, TIP_FRAME)
    assert np.all(plain.model.armature > 0)
    assert np.array_equal(spaced.model.armature, plain.model.armature)
    zero = re.sub(r'(<joint name="joint2".*?effort=")[^"]*', r"\g<1>0", namespaced, flags=re.S)
    assert zero != namespaced
    with pytest.raises(ModelError, match="effort limit 0"):
        RobotModel.from_urdf(zero, TIP_FRAME)
    sdf = (
        '<gazebo><joint name="sdf_joint" type="revolute"><parent>link1</parent>'
        "<child>link2</child><axis><xyz>0 0 1</xyz></axis></joint></gazebo>"
    )
    assert RobotModel.from_urdf(text.replace("</robot>", sdf + "</robot>"), TIP_FRAME).nv == 2
    plain.update(np.array([0.3, 0.5]), np.zeros(2))
    twin = pickle.loads(pickle.dumps(plain))
    assert not twin.state.M_q.flags.writeable and not twin.state.J6_world.flags.writeable


def test_a_prefixed_element_is_not_a_urdf_element():
    """TinyXML (urdfdom's parser) names a prefixed element ``prefix:local``: a
    ``<g:transmission>`` adds no armature and a ``<g:joint>`` without a ``<limit>`` is not
    checked as a joint, as Pinocchio reads them."""
    text = FINGER_URDF_PATH.read_text()
    plain = RobotModel.from_urdf(text, TIP_FRAME)
    extra = (
        '<g:transmission xmlns:g="http://example.org/g" name="t9"><joint name="joint1"/>'
        "<actuator name='a9'><mechanicalReduction>10</mechanicalReduction>"
        "<rotorInertia>1</rotorInertia></actuator></g:transmission>"
        '<g:joint xmlns:g="http://example.org/g" name="other" type="revolute"/>'
    )
    prefixed = text.replace("</robot>", extra + "</robot>")
    model = RobotModel.from_urdf(prefixed, TIP_FRAME)
    assert np.array_equal(model.model.armature, plain.model.armature)
    assert model.nv == 2
