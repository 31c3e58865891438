"""One set of robot-file checks: errors name file, element, value and the opt-out; the
triangle inequality warns; links that never move are not checked."""

import warnings
from dataclasses import replace

import pytest

from maxwell_control import ModelError, ModelWarning, RobotModel
from maxwell_control.model_checks import OPT_OUT
from maxwell_control.robots import load_robot, register_robot, spec_from_urdf
from sim.physics.finger import TIP_FRAME, finger_urdf

LINK2_INERTIA = (
    '<inertia ixx="7.35e-07" ixy="0" ixz="0" iyy="9.3675e-06" iyz="0" izz="9.3675e-06"/>'
)
AXIS = '<axis xyz="0 0 1"/>'
DAMPING = '<dynamics damping="0.05" friction="0"/>'


def _write(tmp_path, text):
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("old", "new", "element", "value"),
    [
        (AXIS, '<axis xyz="0 0 0"/>', "joint 'joint1'", "0 0 0"),
        (AXIS, '<axis xyz="0 zero 1"/>', "joint 'joint1'", "zero"),
        (DAMPING, '<dynamics damping="-0.05" friction="0"/>', "joint 'joint1'", -0.05),
        (DAMPING, '<dynamics damping="slow" friction="0"/>', "joint 'joint1'", "slow"),
        ("<rotorInertia>4e-08", "<rotorInertia>-4e-08", "transmission of joint 'joint1'", -4e-08),
        ('<mass value="0.03"/>', '<mass value="-0.6"/>', "link 'link2'", -0.6),
    ],
    ids=["zero-axis", "text-axis", "negative-damping", "text-damping", "negative-rotor",
         "negative-mass"],
)  # fmt: skip
def test_bad_values_are_model_errors_naming_file_element_value_and_opt_out(
    tmp_path, old, new, element, value
):
    text = finger_urdf()
    assert old in text
    path = _write(tmp_path, text.replace(old, new, 1))
    with pytest.raises(ModelError) as info:
        RobotModel.from_urdf(path, TIP_FRAME)
    err = info.value
    assert err.source == str(path) and err.element == element and err.value == value
    assert OPT_OUT in str(err) and "check_physics=False" in str(err)


def test_non_numeric_rotor_inertia_names_the_file(tmp_path):
    path = _write(tmp_path, finger_urdf().replace("<rotorInertia>4e-08", "<rotorInertia>heavy"))
    with pytest.raises(ModelError) as info:
        RobotModel.from_urdf(path, TIP_FRAME)
    assert info.value.source == str(path) and "rotorInertia 'heavy'" in str(info.value)


def test_the_opt_out_loads_a_file_the_checks_reject(tmp_path):
    path = _write(tmp_path, finger_urdf().replace(DAMPING, DAMPING.replace("0.05", "-0.05"), 1))
    with pytest.raises(ModelError):
        RobotModel.from_urdf(path, TIP_FRAME)
    robot = RobotModel.from_urdf(path, TIP_FRAME, check_physics=False)
    assert robot.viscous_friction[0] == pytest.approx(-0.05)


def test_triangle_inequality_is_a_warning_and_the_file_loads(tmp_path):
    bad = LINK2_INERTIA.replace('izz="9.3675e-06"', 'izz="2e-05"')
    path = _write(tmp_path, finger_urdf().replace(LINK2_INERTIA, bad))
    with pytest.warns(ModelWarning, match="link 'link2': inertia violates the triangle"):
        robot = RobotModel.from_urdf(path, TIP_FRAME)
    assert robot.nv == 2


def test_a_link_that_never_moves_is_not_checked(tmp_path):
    # base_link is fixed to the world: a placeholder inertia there is harmless
    text = finger_urdf().replace(
        '<link name="base_link">',
        '<link name="base_link"><inertial><mass value="-1"/>'
        '<inertia ixx="-1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>',
        1,
    )
    path = _write(tmp_path, text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        RobotModel.from_urdf(path, TIP_FRAME)


def test_load_robot_and_specs_run_the_checks(tmp_path):
    path = _write(tmp_path, finger_urdf().replace('<mass value="0.03"/>', '<mass value="-0.6"/>'))
    with pytest.raises(ModelError, match="mass -0.6 kg is negative"):
        load_robot(path)
    with pytest.raises(ModelError, match="mass -0.6 kg is negative"):
        spec_from_urdf(path, name="negative_finger_test")
    spec = spec_from_urdf(path, name="negative_finger_test", check_physics=False)
    spec = replace(spec, check_physics=True)
    register_robot(spec, replace=True)
    with pytest.raises(ModelError, match="mass -0.6 kg is negative"):
        load_robot("negative_finger_test")
    assert load_robot("negative_finger_test", check_physics=False).nv == 2
    from sim.studies.arms import ArmScenario

    with pytest.raises(ModelError, match="mass -0.6 kg is negative"):
        ArmScenario(str(path))  # a scenario runs them when it is made, not deep in the plant
    with pytest.raises(ModelError, match="mass -0.6 kg is negative"):
        ArmScenario("negative_finger_test")
    assert ArmScenario("negative_finger_test", check_physics=False).true_model().nv == 2


def test_zero_mass_with_inertia_is_a_warning(tmp_path):
    path = _write(tmp_path, finger_urdf().replace('<mass value="0.06"/>', '<mass value="0"/>'))
    with pytest.warns(ModelWarning, match="link 'link1': zero mass with a non-zero inertia"):
        RobotModel.from_urdf(path, TIP_FRAME)


def test_example_robot_data_files_are_rejected_only_for_wrong_dynamics():
    import pinocchio as pin

    from maxwell_control.model_checks import check_urdf_physics
    from maxwell_control.robot_model import armature_from_transmissions
    from maxwell_control.robots import example_robot_data_dir

    rejected = {}
    for f in sorted(example_robot_data_dir().rglob("*.urdf")):
        try:
            model = pin.buildModelFromUrdf(str(f))
        except (RuntimeError, ValueError):
            continue  # ur3.urdf has no robot name: Pinocchio cannot build it
        text = f.read_text()
        model.armature = armature_from_transmissions(text, model, str(f))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ModelWarning)
            try:
                check_urdf_physics(text, model, str(f))
            except ModelError as exc:
                rejected[f.name] = exc.problem
    assert sorted(rejected) == ["icub.urdf", "romeo.urdf", "romeo_laas_small.urdf"], rejected
    assert "singular" in rejected["icub.urdf"]
    assert "zero mass" in rejected["romeo.urdf"]
    assert "not positive semi-definite" in rejected["romeo_laas_small.urdf"]


def test_a_wrong_spec_type_is_named_without_dumping_the_object():
    import pinocchio as pin

    from maxwell_control import ParameterError

    model = load_robot("finger").model
    with pytest.raises(ParameterError) as info:
        register_robot(model)
    text = str(info.value)
    assert info.value.name == "spec" and "Model" in text and "must be a RobotSpec" in text
    assert "Joint" not in text and len(text) < 200, text  # not pin.Model's many-line dump
    assert isinstance(model, pin.Model)


def test_skipped_files_are_listed_without_this_machines_folders():
    from pathlib import Path

    from maxwell_control.robots import SKIPPED, example_robot_data_dir, robot_names, skip_reason

    root = example_robot_data_dir()
    err = ModelError(str(root / "x" / "a.urdf"), f"The file {root}/x/a.urdf is not valid")
    assert skip_reason(err, root) == "The file x/a.urdf is not valid"
    robot_names()
    assert SKIPPED and not any(str(root) in why for why in SKIPPED.values())
    text = (Path(__file__).resolve().parent.parent / "docs" / "robots.md").read_text()
    for machine in (str(root), "site-packages", ".venv", "/work/"):
        assert machine not in text, machine  # regenerate: python -m sim.studies.arms
    listed = text.split("## Files of example-robot-data that are not in the table")[1]
    files = {ln.split("|")[1].strip() for ln in listed.splitlines() if ln.startswith("| ")}
    assert files - {"file", "---"} == set(SKIPPED)


def test_a_urdf_with_a_default_namespace_is_read_as_pinocchio_reads_it():
    """``<robot xmlns="...">`` (Drake writes such files): the root's local name is
    ``robot``; the pre-check takes it as Pinocchio does."""
    import pinocchio as pin

    from maxwell_control.robot_model import build_model_from_xml

    xml = """<robot xmlns="http://drake.mit.edu" name="r">
      <link name="base"/>
      <link name="arm"><inertial><mass value="1"/><origin xyz="0 0 0.1"/>
        <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"""
    assert pin.buildModelFromXML(xml).nq == 1
    assert build_model_from_xml(xml).nq == 1
