"""Bad robot files, non-physical models, unstable deformation models, safe loading."""

import json

import numpy as np
import pytest

from maxwell_control import (
    FrameNotFoundError,
    MaxwellModel,
    ModelError,
    ParameterError,
    PlasticDeformationController,
    RobotModel,
    VoigtModel,
    ZenerModel,
)
from maxwell_control.model_checks import check_rk4_stability, rk4_spectral_radius
from sim.loop.runner import SimulationResult
from sim.paper.section4 import section4_scenarios
from sim.physics.finger import TIP_FRAME, finger_urdf

LINK2_MASS = '<mass value="0.03"/>'
LINK2_INERTIA = (
    '<inertia ixx="7.35e-07" ixy="0" ixz="0" iyy="9.3675e-06" iyz="0" izz="9.3675e-06"/>'
)


def write(tmp_path, text, name="robot.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_finger_passes_the_checks():
    assert LINK2_MASS in finger_urdf() and LINK2_INERTIA in finger_urdf()
    RobotModel.from_urdf(finger_urdf(), TIP_FRAME)


def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / "nowhere" / "arm.urdf"
    with pytest.raises(ModelError) as info:
        RobotModel.from_urdf(path, TIP_FRAME)
    assert info.value.source == str(path) and "not found" in info.value.problem


def test_malformed_xml_names_the_file_and_line(tmp_path):
    path = write(tmp_path, finger_urdf().replace("</robot>", ""))
    with pytest.raises(ModelError) as info:
        RobotModel.from_urdf(path, TIP_FRAME)
    assert info.value.source == str(path) and "malformed XML" in info.value.problem
    assert "line" in info.value.problem


@pytest.mark.parametrize(
    ("old", "new", "problem"),
    [
        (
            LINK2_MASS + "\n      " + LINK2_INERTIA,
            '<mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
            "joint 'joint2': moves link 'link2' and what it carries, which have zero mass",
        ),
        (LINK2_MASS, '<mass value="-0.03"/>', "link 'link2': mass -0.03 kg is negative"),
        (LINK2_MASS, '<mass value="nan"/>', "link 'link2': mass 'nan' is not finite"),
        (LINK2_MASS, '<mass value="abc"/>', "link 'link2': mass 'abc' is not a number"),
        (LINK2_MASS, "<mass/>", "link 'link2': mass is missing"),
        (
            LINK2_INERTIA,
            LINK2_INERTIA.replace('ixx="7.35e-07"', 'ixx="-7.35e-07"'),
            "link 'link2': inertia is not positive semi-definite",
        ),
        (
            LINK2_INERTIA,
            LINK2_INERTIA.replace('iyz="0"', 'iyz="inf"'),
            "link 'link2': inertia iyz 'inf' is not finite",
        ),
        (
            'lower="-3.141592654" upper="3.141592654" effort="0.21"',
            'lower="1" upper="-1" effort="0.21"',
            "joint 'joint2': lower limit 1.0 > upper limit -1.0",
        ),
        (
            'effort="0.21"',
            'effort="-0.21"',
            "joint 'joint2': effort limit -0.21 is negative",
        ),
    ],
    ids=[
        "zero-mass",
        "negative-mass",
        "nan-mass",
        "text-mass",
        "no-mass",
        "negative-inertia",
        "inf-inertia",
        "limits",
        "effort",
    ],
)
def test_non_physical_link_is_a_model_error_naming_file_and_problem(tmp_path, old, new, problem):
    text = finger_urdf()
    assert old in text
    path = write(tmp_path, text.replace(old, new))
    with pytest.raises(ModelError) as info:
        RobotModel.from_urdf(path, TIP_FRAME)
    assert info.value.source == str(path)
    assert problem in info.value.problem
    # Pinocchio alone builds every one of these without complaint (or with stderr noise)
    from maxwell_control.robot_model import build_model_from_xml

    if "is missing" not in problem and "effort" not in problem:
        build_model_from_xml(path.read_text())


def test_singular_joint_space_inertia_is_rejected(tmp_path):
    # link2's mass on joint2's axis with no rotational inertia and no rotor: M_q singular
    text = finger_urdf().replace(
        LINK2_INERTIA, LINK2_INERTIA.replace("e-07", "e-99").replace("e-06", "e-99")
    )
    start = text.index('<link name="link2">')
    origin = text.index("<origin", start)
    end = text.index("/>", origin)
    text = text[:origin] + '<origin xyz="0 0 0" rpy="0 0 0"' + text[end:]
    path = write(tmp_path, text)
    with pytest.raises(ModelError, match="singular"):
        RobotModel.from_urdf(path, TIP_FRAME, armature=[0.0, 0.0])
    RobotModel.from_urdf(path, TIP_FRAME)  # the rotor inertia alone makes it regular


def test_unknown_frame_names_the_file(tmp_path):
    path = write(tmp_path, finger_urdf())
    with pytest.raises(FrameNotFoundError) as info:
        RobotModel.from_urdf(path, "tool0")
    assert isinstance(info.value, ModelError) and isinstance(info.value, KeyError)
    assert info.value.source == str(path) and "'tool0'" in str(info.value)


def test_rk4_unstable_models_are_rejected_and_paper_sets_accepted(finger):
    for s in section4_scenarios():
        check_rk4_stability(s.deformation(), s.dt)
        PlasticDeformationController(finger, s.deformation(), dt=s.dt)
    # K_d / C_d = 5e4 1/s: dt |s| = 50, far outside RK4's region
    bad = MaxwellModel(0.5, 1e5, 2.0)
    assert rk4_spectral_radius(bad, 1e-3) > 1.0
    with pytest.raises(ParameterError) as info:
        PlasticDeformationController(finger, bad, dt=1e-3)
    assert info.value.name == "deformation" and "diverges" in info.value.reason
    # the same model is fine at a shorter period
    PlasticDeformationController(finger, bad, dt=1e-5)
    # it is a real divergence: the reference iterated by RK4 blows up
    phi, _ = bad.transition(1e-3)
    s = np.zeros(6)
    s[0] = 1e-3
    for _ in range(8):
        s = phi @ s
    assert np.abs(s).max() > 1e10
    for model in (VoigtModel(1e-3, 1e6, 1.0), ZenerModel(1e-3, 1e6, 1.0, 1e6)):
        with pytest.raises(ParameterError, match="diverges"):
            PlasticDeformationController(finger, model, dt=1e-3)


def test_saved_results_load_without_pickle(tmp_path, finger):
    from sim.paper.section4 import get_scenario

    scenario = get_scenario("fig5")
    ctrl, plant = scenario.build("ipl")
    from sim.loop.runner import simulate

    res = simulate(ctrl, plant, scenario.force, 0.05, np.array(scenario.q0), meta={"k": 1})
    path = res.save(tmp_path / "run.npz")
    back = SimulationResult.load(path)
    assert np.array_equal(back.q, res.q) and back.meta["k"] == 1
    # a file whose array is a pickle (which would run code on load) is refused
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (marker.write_text, ("ran",))

    arrays = {k: getattr(res, k) for k in ("t", "q", "dq")}
    arrays["tau"] = np.array([Evil()], dtype=object)
    evil = tmp_path / "evil.npz"
    np.savez(evil, meta_json=np.array(json.dumps({})), **arrays)
    assert b"pwned" in evil.read_bytes()  # the payload is in the file
    with pytest.raises((ValueError, ParameterError)):
        SimulationResult.load(evil)
    assert not marker.exists()
