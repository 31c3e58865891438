"""Several fingertips through one law (maxwell_control.hand), the paper's hand
(sim.physics.hand) and two fingertips pushed at once (sim.studies.hand).

References, none of them the stacked law's code path: the single-frame controller
(PlasticDeformationController) on the same robot and frame; finite differences of forward
kinematics along the motion ABA gives; the single finger's forward kinematics shifted by
its placement; closed-form rest positions C_d^-1 ∫F dt and the kinematic scaling of a
link-length error.
"""

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import (
    MaxwellModel,
    ParameterError,
    PlasticDeformationController,
    RobotModel,
    load_robot,
    robot_spec,
)
from maxwell_control.hand import FingertipTask, MultiFingertipController
from maxwell_control.loop_stability import spectral_radius
from sim.loop.runner import simulate
from sim.physics.finger import Q_INITIAL, finger_model
from sim.physics.hand import (
    FINGER_SPACING,
    HAND_URDF_PATH,
    HandParameters,
    WristParameters,
    hand_urdf,
    load_hand,
)
from sim.physics.hands import HAND_NAMES, load_hand_by_name
from sim.physics.plant import Plant
from sim.studies.hand import (
    ERROR_CASES,
    G_P_HAND,
    STUDY_RUNS,
    WRIST_ERROR_CASES,
    hand_plant,
    simulate_hand,
    study_rows,
    study_table,
)
from sim.world.forces import ConstantForce

ROOT = Path(__file__).resolve().parent.parent
WRIST = HandParameters(wrist=WristParameters())
PLANAR = dict(M_d=[0.5, 0.5], K_d=[100.0, 100.0], C_d=[2.0, 2.0])
LINEAR, ANGULAR = (2.0, 2000.0, 50.0), (0.05, 250.0, 2.5)  # M_d, K_d, C_d


def maxwell_for(rows) -> MaxwellModel:
    from maxwell_control.robot_model import parse_task_rows

    idx = parse_task_rows(rows)
    if len(idx) == 2 and (idx < 3).all():
        return MaxwellModel(**PLANAR)
    diag = np.array([LINEAR if r < 3 else ANGULAR for r in idx]).T
    return MaxwellModel(*diag)


def hand_q0() -> np.ndarray:
    return HandParameters().q_initial()


def wrist_hand() -> tuple[pin.Model, list[str], np.ndarray]:
    """Two of the fingers on a palm that turns on a wrist (a revolute joint about z, 30 mm
    behind the finger bases): joints shared by both fingertips. (model, tips, q0)."""
    from sim.physics.finger import FingerParameters, finger_chain_elements

    lines = [
        '<?xml version="1.0"?>',
        '<robot name="wrist_hand">',
        '  <link name="base_link"/>',
        '  <joint name="wrist" type="revolute">',
        '    <parent link="base_link"/><child link="palm"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>',
        '    <limit lower="-3.14" upper="3.14" effort="2" velocity="20"/>',
        '    <dynamics damping="0.05" friction="0"/>',
        "  </joint>",
        '  <link name="palm"><inertial><origin xyz="0.02 0 0" rpy="0 0 0"/>',
        '    <mass value="0.1"/><inertia ixx="2e-5" ixy="0" ixz="0" iyy="2e-5" iyz="0"'
        ' izz="2e-5"/></inertial></link>',
    ]
    trans = []
    for k, z in enumerate((-0.015, 0.015), start=1):
        chain, tr = finger_chain_elements(FingerParameters(), f"f{k}_", "palm", (0.03, 0.0, z))
        lines += chain
        trans += tr
    model = pin.buildModelFromXML("\n".join([*lines, *trans, "</robot>"]))
    model.armature = np.array([2e-4, 1e-4, 4e-5, 1e-4, 4e-5])
    q0 = np.array([0.3, *Q_INITIAL, *Q_INITIAL])
    return model, ["f1_fingertip", "f2_fingertip"], q0


# -- (a) one fingertip is the single-frame controller ------------------------------
def _single_cases():
    hand, tips = load_hand()
    return [
        ("finger", load_robot("finger").model, "fingertip", ("x", "y"), Q_INITIAL),
        ("hand, one tip (redundant)", hand, tips[1], ("x", "y"), hand_q0()),
        ("ur5 position", load_robot("ur5").model, "tool0", "position", robot_spec("ur5").q0),
        ("ur5 pose", load_robot("ur5").model, "tool0", "pose", robot_spec("ur5").q0),
        (
            "panda pose (redundant)",
            load_robot("panda").model,
            "panda_hand_tcp",
            "pose",
            robot_spec("panda").q0,
        ),
        ("wrist hand, one tip", wrist_hand()[0], "f2_fingertip", ("x", "y"), wrist_hand()[2]),
    ]


def _hand_and_single(model, frame, rows, q0, ipl):
    """A one-fingertip hand and the single controller on the same frame, both reset at q0,
    with their deformation model."""
    d = maxwell_for(rows)
    hand = MultiFingertipController(model, [FingertipTask(frame, d, rows)], ipl=ipl)
    single = PlasticDeformationController(RobotModel(model, frame, rows), d, ipl=ipl)
    hand.reset(q0)
    single.reset(q0)
    return hand, single, d


@pytest.mark.parametrize("case", _single_cases(), ids=lambda c: c[0])
@pytest.mark.parametrize("ipl", [False, True])
def test_one_fingertip_is_the_single_frame_controller(case, ipl, rng):
    _, model, frame, rows, q0 = case
    q0 = np.asarray(q0, dtype=float)
    hand, single, d = _hand_and_single(model, frame, rows, q0, ipl)
    assert hand.loop_spectral_radius == pytest.approx(spectral_radius(single, q0), abs=1e-9)
    for _ in range(8):
        q = pin.integrate(model, q0, rng.normal(scale=0.2, size=model.nv))
        dq = rng.normal(scale=0.5, size=model.nv)
        F = rng.normal(scale=0.5, size=d.dim)
        tau_h = hand.step(q, dq, {frame: F})
        tau_s = single.step(q, dq, F)
        _assert_same_law(hand, single, frame, tau_h, tau_s)
    if single.redundant:
        assert np.abs(single.terms.ns).max() > 1e-6  # the null-space term was compared


def _assert_same_law(hand, single, frame, tau_h, tau_s) -> None:
    """The hand's step and the single controller's agree: torque, every term, the
    reference and the predicted rest (to round-off, scaled to the torque)."""
    scale = max(1.0, np.abs(tau_s).max())
    assert np.allclose(tau_h, tau_s, rtol=0, atol=1e-12 * scale)
    total, ts = hand.terms.total, single.terms
    for k in ("nc", "ve", "in_", "pl", "ns"):
        assert np.allclose(getattr(total, k), getattr(ts, k), rtol=0, atol=1e-12 * scale), k
    assert np.allclose(hand.reference(frame).x, single.reference.x, rtol=0, atol=1e-15)
    assert np.allclose(hand.predicted_rest_world(frame), single.predicted_rest_world())


# -- (a') the same inside the damping zone of the generalised inverse ---------------
def _stretched(rng, lo: float, hi: float) -> float:
    """A joint angle near its stretched zero (rad), on either side: |angle| in [lo, hi)."""
    return float(rng.choice([-1.0, 1.0]) * rng.uniform(lo, hi))


def _damping_zone_cases():
    """(id, model, frame, rows, q0, sample): sample(rng) draws a pose inside the damping
    zone (sigma_min of the task Jacobian below 0.01 m/rad): a planar finger near its
    stretched pose (q2 in 0.05-0.2 rad), finger_edu's knee near straight (a 3-D square
    position task), the UR5's pose task near its wrist singularity (wrist_2 near 0) and
    near its elbow singularity (elbow near straight)."""
    hand, tips = load_hand()
    edu = load_hand_by_name("finger_edu")
    q_ur5 = np.asarray(robot_spec("ur5").q0, dtype=float)

    def finger_q(rng):
        return np.array([rng.uniform(-np.pi, np.pi), _stretched(rng, 0.05, 0.2)])

    def near(q0, joint, lo, hi, scale=0.3):
        def sample(rng):
            q = q0 + rng.normal(scale=scale, size=len(q0))
            q[joint] = _stretched(rng, lo, hi)
            return q

        return sample

    return [
        ("finger", load_robot("finger").model, "fingertip", ("x", "y"), Q_INITIAL, finger_q),
        (
            "hand, one stretched tip (redundant)",
            hand, tips[1], ("x", "y"), hand_q0(), near(hand_q0(), 3, 0.05, 0.2),
        ),
        (
            "finger_edu position, knee near straight",
            edu.model, edu.tips[0], "position", edu.q0, near(edu.q0, 2, 0.02, 0.1),
        ),
        (
            "ur5 pose, wrist near singular",
            load_robot("ur5").model, "tool0", "pose", q_ur5, near(q_ur5, 4, 0.003, 0.02),
        ),
        (
            "ur5 pose, elbow near straight",
            load_robot("ur5").model, "tool0", "pose", q_ur5, near(q_ur5, 2, 0.002, 0.01),
        ),
    ]  # fmt: skip


def fd_task_jacobian(model, frame_id, rows, q, placement_0, phi_near, h=1e-6):
    """The task Jacobian by central differences of :func:`fk_task_coordinate` (m/rad):
    the reference sigma_min is taken from, none of the controller's code."""
    cols = []
    for j in range(model.nv):
        e = np.zeros(model.nv)
        e[j] = h
        plus = fk_task_coordinate(model, frame_id, rows, pin.integrate(model, q, e),
                                  placement_0, phi_near)  # fmt: skip
        minus = fk_task_coordinate(model, frame_id, rows, pin.integrate(model, q, -e),
                                   placement_0, phi_near)  # fmt: skip
        cols.append((plus - minus) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("case", _damping_zone_cases(), ids=lambda c: c[0])
@pytest.mark.parametrize("ipl", [False, True])
def test_one_fingertip_is_the_single_frame_controller_in_the_damping_zone(case, ipl, rng):
    """As above at seeded random states where sigma_min of the task Jacobian is below
    ``singular_threshold`` (0.01 m/rad), so the generalised inverse adds lambda^2 s I:
    torque and every term agree to round-off, ``rtol=0, atol=1e-12 * max(1, max|tau|)``
    (N m). That each sample is in the zone is checked against a Jacobian of the test's
    own (central differences of forward kinematics): its sigma_min < 0.9 * threshold, and
    both controllers report damping of at least 10% of damping_max^2."""
    _, model, frame, rows, q0, sample = case
    q0 = np.asarray(q0, dtype=float)
    hand, single, d = _hand_and_single(model, frame, rows, q0, ipl)
    threshold, lam_max = single.singular_threshold, single.damping_max
    assert hand.inverse == single.inverse and threshold == 0.01
    fid = model.getFrameId(frame)
    for _ in range(8):
        q = sample(rng)
        dq = rng.normal(scale=0.5, size=model.nv)
        F = rng.normal(scale=0.5, size=d.dim)
        tau_h = hand.step(q, dq, {frame: F})
        tau_s = single.step(q, dq, F)
        out_h, out_s = hand.last_step, single.last_step
        # inside the damping zone, by a Jacobian the controllers did not compute
        J_fd = fd_task_jacobian(model, fid, single.robot.task_rows, q, single.placement_0,
                                out_s.phi)  # fmt: skip
        assert np.allclose(J_fd, out_h.J, rtol=0, atol=1e-7)
        sigma_fd = np.linalg.svd(J_fd, compute_uv=False)[-1]
        assert sigma_fd < 0.9 * threshold, sigma_fd
        assert out_h.sigma_min == pytest.approx(sigma_fd, abs=1e-7)
        assert out_s.sigma_min == pytest.approx(sigma_fd, abs=1e-7)
        assert out_h.lambda2 >= 0.1 * lam_max**2 and out_s.lambda2 >= 0.1 * lam_max**2
        # the same law: torque, every term, the references
        _assert_same_law(hand, single, frame, tau_h, tau_s)
    if single.redundant:
        assert np.abs(single.terms.ns).max() > 1e-6  # the null-space term was compared


# -- (b) every fingertip accelerates as its own model -------------------------------
def fk_task_coordinate(model, frame_id, rows, q, placement_0, phi_near):
    """r(q) from forward kinematics and log3 (unwrapped near phi_near): the reference."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    oMf = data.oMf[frame_id]
    six = np.zeros(6)
    six[:3] = oMf.translation - placement_0.translation
    phi = pin.log3(oMf.rotation @ placement_0.rotation.T)
    th = np.linalg.norm(phi)
    if th > 0:
        axis = phi / th
        phi = min(
            (axis * (th + 2 * np.pi * k) for k in range(-2, 3)),
            key=lambda c: np.linalg.norm(c - phi_near),
        )
    six[3:] = phi
    return six[rows]


def _by_name(name: str):
    """(make, rows) of a hand by name: its model, fingertips and start, each tip's rows."""
    hand = load_hand_by_name(name)
    return (lambda: (hand.model, list(hand.tips), hand.q0)), [hand.task_rows] * len(hand.tips)


HAND_TASKS = {
    "three tips (x, y)": (load_hand, [("x", "y"), ("x", "y"), ("x", "y")]),
    "two tips, one with rz (redundant)": (load_hand, [("x", "y"), ("y", "rz")]),
    "a wrist shared by two tips (redundant)": (wrist_hand, [("x", "y"), ("x", "y")]),
    "the generated wrist hand, three tips (redundant)": (
        lambda: (*load_hand(WRIST), WRIST.q_initial()),
        [("x", "y"), ("x", "y"), ("x", "y")],
    ),
    **{f"{name} by name": _by_name(name) for name in HAND_NAMES},  # with its own rows
}


@pytest.mark.parametrize("layout", list(HAND_TASKS))
@pytest.mark.parametrize("ipl", [False, True])
def test_every_fingertip_accelerates_as_its_deformation_model(layout, ipl, rng):
    """ABA under the torque and every fingertip's force: each fingertip's task
    coordinates, twice differentiated by finite differences of forward kinematics along
    the motion, equal ``M_d,i^-1 (F_i + f_ve,i + f_pl,i) + a_fb,i`` (at states outside the
    damping zone of the generalised inverse, near and far from the start pose)."""
    make, layout_rows = HAND_TASKS[layout]
    model, tips, *start = make()
    tasks = [
        FingertipTask(tip, maxwell_for(rows), rows, G_p=4000.0 * (i + 1), G_v=300.0 * (i + 1))
        for i, (tip, rows) in enumerate(zip(tips, layout_rows, strict=False))
    ]
    c = MultiFingertipController(model, tasks, ipl=ipl)
    q0 = start[0] if start else hand_q0()
    nv = model.nv
    checked = 0
    for trial in range(20):
        if checked == 3:
            break
        c.reset(q0)
        q = pin.integrate(model, q0, rng.normal(scale=0.05 if trial == 0 else 0.4, size=nv))
        dq = rng.normal(scale=0.5, size=nv)
        forces = {t.frame: rng.normal(scale=0.3, size=t.dim) for t in tasks}
        for _ in range(3):  # references that have moved
            c.step(q, dq, forces)
        refs = {t.frame: c.reference(t.frame) for t in tasks}
        tau = c.step(q, dq, forces)
        out = c.last_step
        if out.lambda2 > 0.0:  # one damping for the stacked J: see docs/hand.md
            continue
        checked += 1
        data = model.createData()
        ext = tau - model.damping * dq
        for t in tasks:
            J6 = pin.computeFrameJacobian(
                model, data, q, model.getFrameId(t.frame), pin.LOCAL_WORLD_ALIGNED
            )
            ext = ext + J6[t.rows].T @ forces[t.frame]
        ddq = pin.aba(model, model.createData(), q, dq, ext)
        h = 2e-5
        for i, t in enumerate(tasks):
            d, ref, F = t.deformation, refs[t.frame], forces[t.frame]
            r_e, dr_e = out.r_e[i], out.dr_e[i]
            a_d = d.M_d_inv @ (F + d.elastic_force(r_e, dr_e) + d.plastic_force(ref.internal))
            if ipl:
                a_d = a_d + t.G_v @ (ref.dx - dr_e) + t.G_p @ (ref.x - r_e)
            fid = model.getFrameId(t.frame)
            r = [
                fk_task_coordinate(
                    model,
                    fid,
                    t.rows,
                    pin.integrate(model, q, s * h * dq + 0.5 * (s * h) ** 2 * ddq),
                    c.placement_0(t.frame),
                    out.phi[i],
                )
                for s in (-1, 0, 1)
            ]
            acc = (r[2] - 2 * r[1] + r[0]) / h**2
            assert np.allclose(r[1], r_e, rtol=0, atol=1e-12)
            assert np.allclose((r[2] - r[0]) / (2 * h), dr_e, rtol=0, atol=1e-6)
            assert np.allclose(acc, a_d, rtol=0, atol=1e-4 * max(1.0, np.abs(a_d).max())), t.frame
    assert checked == 3


# -- (c) a fixed palm decouples the fingers -----------------------------------------
def test_fixed_palm_decouples_the_fingers(rng):
    """J and M_q are block-diagonal per finger; a force on one fingertip changes no torque
    on another finger's joints; each fingertip's terms act on its own finger only."""
    model, tips = load_hand()
    tasks = [FingertipTask(t, maxwell_for(("x", "y"))) for t in tips]
    a = MultiFingertipController(model, tasks)
    b = MultiFingertipController(model, tasks)
    q0 = hand_q0()
    a.reset(q0)
    b.reset(q0)
    own = {tip: slice(2 * k, 2 * k + 2) for k, tip in enumerate(tips)}
    for _ in range(20):
        q = q0 + rng.normal(scale=0.3, size=6)
        dq = rng.normal(scale=0.5, size=6)
        F = rng.normal(scale=0.5, size=2)
        tau_a = a.step(q, dq, {tips[0]: F})
        tau_b = b.step(q, dq, {})
        mask = np.ones((6, 6), dtype=bool)
        for k in range(3):
            mask[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = False
        assert np.all(a.last_step.M_q[mask] == 0.0)
        assert np.all(a.last_step.J[mask] == 0.0)
        assert np.abs(tau_a[:2] - tau_b[:2]).max() > 1e-6  # the push acts on finger 1
        assert np.all(tau_a[2:] == tau_b[2:])
        terms = a.terms
        for tip, tt in terms.fingertips.items():
            off = np.ones(6, dtype=bool)
            off[own[tip]] = False
            for k in ("nc", "ve", "in_", "pl"):
                assert np.all(getattr(tt, k)[off] == 0.0), (tip, k)
        assert np.allclose(terms.total.total, tau_a, rtol=0, atol=1e-15)


# -- the API's errors ----------------------------------------------------------------
def test_unknown_frame_missing_frames_and_bad_tasks():
    model, tips = load_hand()
    d = maxwell_for(("x", "y"))
    c = MultiFingertipController(model, [FingertipTask(t, d) for t in tips])
    c.reset(hand_q0())
    with pytest.raises(ParameterError, match="no_such_tip") as e:
        c.step(hand_q0(), np.zeros(6), {"no_such_tip": [0.1, 0.0]})
    assert e.value.name == "forces_world"
    with pytest.raises(ParameterError) as e:
        c.step(hand_q0(), np.zeros(6), {tips[0]: [0.1, 0.0, 0.0]})
    assert tips[0] in e.value.name
    with pytest.raises(ParameterError, match="frame"):
        c.predicted_rest_world("nope")
    twin = MultiFingertipController(model, [FingertipTask(t, d) for t in tips])
    twin.reset(hand_q0())
    dq = np.full(6, 0.3)
    explicit = twin.step(hand_q0(), dq, {tips[0]: [0.1, 0.0], tips[1]: [0, 0], tips[2]: [0, 0]})
    assert np.array_equal(c.step(hand_q0(), dq, {tips[0]: [0.1, 0.0]}), explicit)
    with pytest.raises(ParameterError, match="more than once"):
        MultiFingertipController(model, [FingertipTask(tips[0], d), FingertipTask(tips[0], d)])
    six = [FingertipTask(t, maxwell_for("position"), "position") for t in tips]
    with pytest.raises(ParameterError, match="9 task rows"):
        MultiFingertipController(model, six)
    with pytest.raises(ParameterError, match="dimension"):
        FingertipTask(tips[0], d, "position")
    with pytest.raises(ParameterError, match="reset"):
        MultiFingertipController(model, [FingertipTask(tips[0], d)]).step(
            hand_q0(), np.zeros(6), {}
        )


# -- the paper's hand ----------------------------------------------------------------
def test_committed_hand_urdf_is_the_generated_one():
    assert HAND_URDF_PATH.read_text() == hand_urdf(), "run sim.physics.hand.write_hand_urdf()"


def test_hand_is_three_single_fingers_side_by_side(rng):
    """Every fingertip is the single finger's tip shifted by its placement (FK of the
    finger model), and every finger's 2x2 block of M_q is the single finger's M_q."""
    model, tips = load_hand()
    assert (model.nq, model.nv) == (6, 6)
    RobotModel.from_urdf(HAND_URDF_PATH, tips[0], ("x", "y"))  # passes the robot-file checks
    finger = finger_model()
    data = model.createData()
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, size=6)
        pin.framesForwardKinematics(model, data, q)
        M = pin.crba(model, data, q)
        for k, tip in enumerate(tips):
            z = (k - 1) * FINGER_SPACING
            qk = q[2 * k : 2 * k + 2]
            expect = finger.tip_position_world(qk) + [0.0, 0.0, z]
            assert np.allclose(data.oMf[model.getFrameId(tip)].translation, expect, atol=1e-12)
            fs = finger.update(qk, np.zeros(2))
            assert np.allclose(np.triu(M)[2 * k : 2 * k + 2, 2 * k : 2 * k + 2], np.triu(fs.M_q))
    assert np.allclose(model.armature, np.tile(finger.model.armature, 3))
    assert np.allclose(model.damping, np.tile(finger.model.damping, 3))


def test_the_urdf_readme_states_the_hand_assumptions():
    text = (ROOT / "urdf" / "README.md").read_text()
    assert "hand.urdf" in text and "write_hand_urdf" in text
    assert f"{1e3 * FINGER_SPACING:.0f} mm" in text


@pytest.mark.parametrize("ipl", [False, True])
def test_the_sampled_loop_on_the_hand_is_stable(ipl):
    """The spectral radius of one period of the linearised loop, at the study's gains,
    below 1 (checked at reset) and not far from the single finger's."""
    model, tips = load_hand()
    d = maxwell_for(("x", "y"))
    hand = MultiFingertipController(
        model, [FingertipTask(t, d, G_p=G_P_HAND, G_v=1000.0) for t in tips], ipl=ipl
    )
    hand.reset(hand_q0())
    single = PlasticDeformationController(finger_model(), d, ipl=ipl, G_p=G_P_HAND, G_v=1000.0)
    single.reset(Q_INITIAL)
    assert hand.loop_spectral_radius < 1.0
    # block-diagonal: the hand's loop is three copies of the finger's
    assert hand.loop_spectral_radius == pytest.approx(spectral_radius(single, Q_INITIAL), abs=1e-6)


# -- two fingertips pushed at once ----------------------------------------------------
def test_the_hand_loop_is_the_single_frame_loop_for_one_pushed_tip():
    """One fingertip task pushed: simulate_hand (the force as J^T F in the torque, the
    clip in the runner) follows the project's single-frame runner (sim.loop.runner.simulate,
    the plant applying the force on its own frame and clipping) to round-off."""
    model, tips = load_hand()
    d = maxwell_for(("x", "y"))
    push = ConstantForce([0.0, 0.2], 0.0, 0.5)
    q0 = hand_q0()
    multi = MultiFingertipController(model, [FingertipTask(tips[1], d)])
    ours = simulate_hand(multi, hand_plant(), {tips[1]: push}, 1.0, q0)
    robot = RobotModel.from_urdf(HAND_URDF_PATH, tips[1], ("x", "y"))
    single = PlasticDeformationController(RobotModel(model, tips[1], ("x", "y")), d)
    plant = Plant(robot, dt_sub=1e-3, integrator="trapezoidal")
    ref = simulate(single, plant, push, 1.0, q0)
    assert np.abs(ref.r_tip_true_world[-1] - ref.r_tip_true_world[0]).max() > 0.01  # it moved
    assert np.allclose(ours.q, ref.q, rtol=0, atol=1e-10)
    assert np.allclose(ours.r_tip_true_world[tips[1]], ref.r_tip_true_world, rtol=0, atol=1e-12)
    assert np.allclose(ours.tau, ref.tau, rtol=0, atol=1e-9)


def test_the_hand_loop_rejects_a_saturating_plant_and_unknown_pushes():
    model, tips = load_hand()
    c = MultiFingertipController(model, [FingertipTask(tips[0], maxwell_for(("x", "y")))])
    push = ConstantForce([0.2, 0.0], 0.0, 0.5)
    with pytest.raises(ParameterError, match="saturate"):
        simulate_hand(
            c, Plant(RobotModel(model, tips[0], ("x", "y"))), {tips[0]: push}, 0.01, hand_q0()
        )
    with pytest.raises(ParameterError) as e:
        simulate_hand(c, hand_plant(), {tips[2]: push}, 0.01, hand_q0())
    assert e.value.name == "pushes" and tips[2] in str(e.value)


@pytest.fixture(scope="module")
def study():
    return study_rows()


def _row(study, case, controller, G_p=G_P_HAND, wrist=False):
    return next(
        r
        for r, (c, k, g, w) in zip(study, STUDY_RUNS, strict=True)
        if (c, k, g, w) == (case, controller, G_p, wrist)
    )


@pytest.mark.parametrize("case", list(ERROR_CASES))
def test_with_ipl_each_pushed_tip_ends_at_its_rest_and_the_unpushed_tip_stays(study, case):
    """Finger 1: -0.2 N x over [0, 0.5) s, finger 2: 0.2 N y over [0.3, 0.8) s, 3 s in all:
    each pushed tip ends within 0.5 mm of C_d^-1 ∫F dt = 50 mm along its push (for the
    link-length error the controller measures that; the true tip, moved by the true links,
    ends at 50 mm / 1.2), the unpushed tip moves <= 0.1 mm."""
    row = _row(study, case, "ipl")
    tips = HandParameters().tip_frames()
    for tip, target in ((tips[0], [-50.0, 0.0]), (tips[1], [0.0, 50.0])):
        r = row[tip]
        assert np.allclose(r["target_mm"], target, atol=1e-9)
        if case == "length":
            assert r["end_error_model_mm"] <= 0.5
            assert np.linalg.norm(np.array(r["end_mm"]) - np.array(target) / 1.2) <= 0.5
        else:
            assert r["end_error_mm"] <= 0.5, (tip, r)
    assert row[tips[2]]["max_motion_mm"] <= 0.1
    assert row["finger2_before_push_mm"] <= 0.1
    assert row["saturated_fraction"] == 0.0


@pytest.mark.parametrize("case", list(WRIST_ERROR_CASES))
@pytest.mark.parametrize("G_p", [G_P_HAND, 25000.0])
def test_on_a_wrist_the_tips_are_coupled_and_ipl_still_meets_the_bounds(study, case, G_p):
    """The wrist hand (a joint every fingertip shares): each pushed tip ends within 0.5 mm
    of its rest, the unpushed tip and finger 2 before its push move <= 0.1 mm, though they
    do move (the coupling is real, unlike on the fixed palm)."""
    row = _row(study, case, "ipl", G_p, wrist=True)
    tips = WRIST.tip_frames()
    for tip in tips[:2]:
        assert row[tip]["end_error_mm"] <= 0.5, (tip, row[tip])
    assert 0.0 < row[tips[2]]["max_motion_mm"] <= 0.1
    assert 0.0 < row["finger2_before_push_mm"] <= 0.1
    assert row["saturated_fraction"] == 0.0


def test_on_a_wrist_a_higher_g_p_holds_the_unpushed_tip_closer(study):
    """The wrist couples the fingers: under the friction error nominal control lets the
    unpushed tip move more than 0.1 mm; IPL holds it within that, closer at G_p = 2.5e4."""
    tip3 = WRIST.tip_frames()[2]
    assert _row(study, "friction", "nominal", wrist=True)[tip3]["max_motion_mm"] > 0.1
    for case in WRIST_ERROR_CASES:
        low = _row(study, case, "ipl", G_P_HAND, wrist=True)
        high = _row(study, case, "ipl", 25000.0, wrist=True)
        assert high[tip3]["max_motion_mm"] < low[tip3]["max_motion_mm"], case


def test_nominal_control_misses_the_rest_under_the_friction_error(study):
    """Without the IPL the -0.01 N m s/rad friction error leaves both pushed tips more than
    0.5 mm off their rest at 3 s, where the IPL ends within 0.01 mm."""
    tips = HandParameters().tip_frames()
    nominal, ipl = _row(study, "friction", "nominal"), _row(study, "friction", "ipl")
    for tip in tips[:2]:
        assert nominal[tip]["end_error_mm"] > 0.5
        assert ipl[tip]["end_error_mm"] < 0.01


def test_docs_hand_table_is_the_study_output(study):
    text = (ROOT / "docs" / "hand.md").read_text()
    table = study_table(study)
    assert table in text, "refresh docs/hand.md with: python -m sim.studies.hand"
    assert re.search(r"python -m sim\.studies\.hand", text)


def test_a_reset_that_fails_the_loop_check_leaves_the_hand_not_reset():
    """As the single controller: an unstable sampled loop raises at reset and step refuses
    to run until a reset passes; inside the damping zone the loop is not checked."""
    model, tips = load_hand()
    q0 = HandParameters().q_initial()
    unstable = [FingertipTask(t, MaxwellModel(**PLANAR), ("x", "y"), G_p=4e6) for t in tips]
    hand = MultiFingertipController(model, unstable)
    with pytest.raises(ParameterError, match="unstable"):
        hand.reset(q0)
    with pytest.raises(ParameterError) as e:
        hand.step(q0, np.zeros(model.nv), {})
    assert e.value.name == "reset"
    stretched = q0.copy()
    stretched[1::2] = 0.0  # every finger straight: inside the damping zone
    hand.reset(stretched)
    assert np.isnan(hand.loop_spectral_radius)
    assert np.all(np.isfinite(hand.step(stretched, np.zeros(model.nv), {})))


def test_the_hand_loop_takes_typed_frame_names_and_rotation_rows():
    """simulate_hand resolves ``NAME:TYPE`` frames as the controller does, and a fingertip
    with a rotation row reads the pushed force's moment about its origin (zero): the
    pushed tip (rows x, rz) ends at C_d^-1 ∫F dt along x (0.2 N for 0.5 s, C_d = 2 N s/m:
    50 mm; the ideal model, 1.5 s), the other tip (a typed name) stays."""
    model, tips = load_hand()
    typed = tips[1] + ":BODY"
    tasks = [FingertipTask(tips[0], maxwell_for(("x", "rz")), ("x", "rz")),
             FingertipTask(typed, maxwell_for(("x", "y")))]  # fmt: skip
    c = MultiFingertipController(model, tasks)
    push = ConstantForce([0.2, 0.0, 0.0], 0.0, 0.5)
    run = simulate_hand(c, hand_plant(), {tips[0]: push}, 1.5, hand_q0())
    C_x = tasks[0].deformation.C_d[0, 0]
    moved = run.r_tip_true_world[tips[0]][-1] - run.r_tip_true_world[tips[0]][0]
    assert moved[0] == pytest.approx(0.2 * 0.5 / C_x, abs=0.5e-3)
    still = run.r_tip_true_world[typed][-1] - run.r_tip_true_world[typed][0]
    assert np.abs(still).max() < 1e-4
    assert c.reference(tips[0]).impulse.tolist() == pytest.approx([0.1, 0.0], abs=1e-12)


def test_one_task_per_frame_and_clear_errors_for_a_task_not_in_a_list():
    """Two names of one frame (``NAME`` and ``NAME:BODY``) are one fingertip twice: a
    ParameterError on ``tasks`` naming both; a single task instead of a list is named too;
    the object hold names a repeated frame in its own ``frames``."""
    from maxwell_control.grasp import ObjectHoldController

    model, tips = load_hand()
    d = maxwell_for(("x", "y"))
    with pytest.raises(ParameterError, match="name the same frame") as e:
        MultiFingertipController(
            model, [FingertipTask(tips[0], d), FingertipTask(tips[0] + ":BODY", d)]
        )
    assert e.value.name == "tasks" and tips[0] + ":BODY" in str(e.value)
    with pytest.raises(ParameterError, match=r"\[task\]") as e:
        MultiFingertipController(model, FingertipTask(tips[0], d))
    assert e.value.name == "tasks"
    normals = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]
    with pytest.raises(ParameterError, match="more than once") as e:
        ObjectHoldController(model, [tips[0], tips[1], tips[0]], normals, MaxwellModel(**PLANAR))
    assert e.value.name == "frames"


def test_period_and_ipl_are_read_only_and_the_record_s_terms_too():
    """``dt`` and ``ipl`` were plain attributes: ``ipl = False`` on a tracked hand turned its
    position loop off (the constructor refuses that) and ``dt = 0.5`` skipped every check.
    Now both are read-only, and so is the mapping of per-fingertip terms in a step's
    record (a caller who filtered it changed what the controller reports)."""
    model, tips = load_hand()
    c = MultiFingertipController(model, [FingertipTask(tips[0], maxwell_for(("x", "y")))])
    for name, value in (("ipl", False), ("dt", 0.5)):
        with pytest.raises(AttributeError):
            setattr(c, name, value)
    assert c.ipl is True and c.dt == 1e-3
    c.reset(hand_q0())
    tau = c.step(hand_q0(), np.zeros(model.nv), {tips[0]: [0.1, 0.0]})
    with pytest.raises(TypeError):
        c.terms.fingertips[tips[0]] = None
    with pytest.raises(TypeError):
        c.terms.fingertips.pop(tips[0])
    assert np.allclose(c.terms.total.total, tau, rtol=0, atol=1e-15)
    import copy
    import dataclasses
    import pickle

    for twin in (copy.deepcopy(c.terms), pickle.loads(pickle.dumps(c.terms))):  # still a record
        assert list(twin.fingertips) == [tips[0]]
        assert np.array_equal(twin.total.total, c.terms.total.total)
        with pytest.raises(TypeError):
            twin.fingertips.clear()
    as_dict = dataclasses.asdict(c.terms)
    assert np.array_equal(as_dict["fingertips"][tips[0]]["nc"], c.terms.fingertips[tips[0]].nc)


def test_a_stretched_finger_at_reset_leaves_the_other_fingertips_loop_checked():
    """One finger stretched at the reset pose puts the stacked task in the damping zone,
    where the hand's loop is not checked. The other fingertips' loop is still checked
    alone: an unstable gain there (G_p = 1e7 1/s^2 on finger 2, which fails the check
    with finger 1 bent) raises, naming finger 2; with stable gains reset warns, naming
    the stretched fingertip and the checked ones."""
    from maxwell_control import ModelWarning

    model, tips = load_hand()
    d = maxwell_for(("x", "y"))
    q = hand_q0()
    stretched = q.copy()
    stretched[1] = 0.0  # finger 1's second joint: the finger straight
    hot = [FingertipTask(tips[0], d), FingertipTask(tips[1], d, G_p=1e7)]
    with pytest.raises(ParameterError, match="unstable"):
        MultiFingertipController(model, hot).reset(q)  # the premise: unstable when bent
    c = MultiFingertipController(model, hot)
    with pytest.raises(ParameterError, match="outside the damping zone") as e:
        c.reset(stretched)
    assert e.value.name == "tasks" and e.value.value == [tips[1]]
    with pytest.raises(ParameterError, match="reset"):
        c.step(stretched, np.zeros(model.nv), {})  # left not reset
    ok = MultiFingertipController(model, [FingertipTask(tips[0], d), FingertipTask(tips[1], d)])
    with pytest.warns(
        ModelWarning, match=rf"fingertips \['{tips[0]}'\].*checked on \['{tips[1]}'\]"
    ):
        ok.reset(stretched)
    assert np.isnan(ok.loop_spectral_radius)


def test_a_fingertip_row_no_joint_moves_is_refused_by_name():
    """'position' on a planar finger of the paper's hand: no joint moves its tip along z,
    so the task would be damped along z for ever (and turn the hand's loop check off at
    every reset): a ParameterError on ``task_rows`` naming z."""
    model, tips = load_hand()
    with pytest.raises(ParameterError, match=r"along \['z'\]") as e:
        MultiFingertipController(
            model, [FingertipTask(tips[0], maxwell_for("position"), "position")]
        )
    assert e.value.name == "task_rows"


def _mixed_allegro_tasks(ipl: bool) -> list[FingertipTask]:
    """The Allegro's four fingertips with 2, 3, 1 and 3 rows (one of them a tracked tip
    with IPL), each its own model kind, matrices and gains: a block of one fingertip put
    at another's place in the stacked law would show."""
    from maxwell_control import VoigtModel, ZenerModel

    tips = load_hand_by_name("allegro").tips
    zener = ZenerModel(
        [0.5, 0.7, 0.3], [100.0, 60.0, 90.0], [2.0, 2.5, 1.0], K_e=[30.0, 50.0, 20.0]
    )
    voigt3 = VoigtModel([0.5, 0.7, 0.3], [100.0, 60.0, 90.0], [2.0, 2.5, 1.0])
    layout = [
        (("x", "y"), VoigtModel([0.4, 0.6], [80.0, 120.0], [3.0, 1.5])),
        (("x", "y", "z"), zener if ipl else voigt3),
        (("z",), None),
        (("y", "x", "z"), MaxwellModel([0.3, 0.9, 0.6], [150.0, 70.0, 110.0], [1.0, 4.0, 2.2])),
    ]
    tasks = [
        FingertipTask(t, d, rows, G_p=3000.0 * (i + 1), G_v=200.0 * (i + 1))
        for i, (t, (rows, d)) in enumerate(zip(tips, layout, strict=True))
    ]
    return tasks if ipl else [t for t in tasks if not t.tracked]


@pytest.mark.parametrize("ipl", [True, False])
def test_fingertips_of_unequal_rows_and_models_each_accelerate_as_their_own_law(ipl, rng):
    """Fingertips of 2, 3, 1 and 3 rows (Voigt, Zener, tracked, Maxwell; nominal: no tracked
    tip, a Voigt for the Zener) on the Allegro: under ABA of the commanded torque and the
    measured forces, each fingertip's classical acceleration (Pinocchio's frame
    acceleration, position rows) is its own law's, ``M_d^-1 (F + f_ve + f_pl) [+ a_fb]``
    from its model's methods, or ``ddr_c + a_fb`` for the tracked tip, at seeded states
    outside the damping zone."""
    hand = load_hand_by_name("allegro")
    model = hand.model
    tasks = _mixed_allegro_tasks(ipl)
    c = MultiFingertipController(model, tasks, ipl=ipl)
    c.reset(hand.q0)
    data = model.createData()
    checked, worst, scale = 0, 0.0, 0.0
    while checked < 4:
        q = hand.q0 + rng.normal(scale=0.2, size=model.nv)
        dq = rng.normal(scale=0.5, size=model.nv)
        forces = {t.frame: rng.normal(scale=0.3, size=t.dim) for t in tasks}
        tracked = {
            t.frame: [rng.normal(scale=s, size=t.dim) for s in (0.01, 0.1, 1.0)]
            for t in tasks
            if t.tracked
        }
        for frame, ref in tracked.items():
            c.set_reference(frame, *ref)
        c.step(q, dq, forces)  # the references have moved from rest
        before = {t.frame: c.reference(t.frame) for t in tasks}
        for frame, ref in tracked.items():
            c.set_reference(frame, *ref)
        tau = c.step(q, dq, forces)
        out = c.last_step
        if out.lambda2 > 0.0:
            continue
        checked += 1
        ext = tau - model.damping * dq
        for t in tasks:
            fid = model.getFrameId(t.frame)
            J6 = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            ext = ext + J6[t.rows].T @ forces[t.frame]
        ddq = pin.aba(model, model.createData(), q, dq, ext)
        pin.forwardKinematics(model, data, q, dq, ddq)
        pin.updateFramePlacements(model, data)
        for i, t in enumerate(tasks):
            fid = model.getFrameId(t.frame)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            r_e, dr_e, ref, F = out.r_e[i], out.dr_e[i], before[t.frame], forces[t.frame]
            x_c, dx_c = tracked[t.frame][:2] if t.tracked else (ref.x, ref.dx)
            a_fb = t.G_v @ (dx_c - dr_e) + t.G_p @ (x_c - r_e) if ipl else 0.0
            if t.tracked:
                expect = tracked[t.frame][2] + a_fb
            else:
                d = t.deformation
                f_model = F + d.elastic_force(r_e, dr_e) + d.plastic_force(ref.internal)
                expect = d.M_d_inv @ f_model + a_fb
            worst = max(worst, np.abs(acc.linear[t.rows] - expect).max())
            scale = max(scale, np.abs(expect).max())
    assert scale > 1.0  # the accelerations are not all small: the check is not vacuous
    assert worst < 1e-9 * scale


def test_task_gains_are_read_only_and_evaluate_checks_its_arguments():
    """The law stacks the tasks' gains once: an in-place edit of ``G_p`` would be ignored,
    so it is refused. ``evaluate`` (public) names a reference of the wrong kind or size, a
    sequence of the wrong length and a bad force."""
    hand = load_hand_by_name("allegro")
    tasks = _mixed_allegro_tasks(ipl=True)
    for t in tasks:
        for gain in (t.G_p, t.G_v):
            with pytest.raises(ValueError):
                gain[0, 0] = 1.0
    c = MultiFingertipController(hand.model, tasks)
    c.reset(hand.q0)
    q, dq = hand.q0, np.zeros(hand.model.nv)
    refs = [c.reference(f) for f in c.frames]
    forces = [np.zeros(t.dim) for t in tasks]
    phis = [np.zeros(3)] * 4
    places = [c.placement_0(f) for f in c.frames]
    tau = c.evaluate(q, dq, forces, refs, phis, places).tau
    assert np.array_equal(tau, c.step(q, dq, {}))
    swapped = [refs[0], refs[2], refs[1], refs[3]]  # a tracked reference for a model's
    with pytest.raises(ParameterError, match=r"references\[1\]"):
        c.evaluate(q, dq, forces, swapped, phis, places)
    short = [refs[0].copy(), refs[1], refs[2], refs[3]]
    short[0].x = np.zeros(3)  # 3 entries for a 2-row fingertip
    with pytest.raises(ParameterError, match=r"references\[0\]"):
        c.evaluate(q, dq, forces, short, phis, places)
    with pytest.raises(ParameterError, match="forces"):
        c.evaluate(q, dq, forces[:3], refs, phis, places)
    with pytest.raises(ParameterError, match=r"forces\[2\]"):
        c.evaluate(q, dq, [*forces[:2], [np.nan], forces[3]], refs, phis, places)


def test_rebinding_a_field_of_the_record_does_not_change_the_controller():
    """The controller's next references share the record's read-only arrays but are their
    own objects: a caller who rebinds ``last_step.next_references[i].x`` (arrays cannot
    be written in place) leaves the controller's reference as it was."""
    hand = load_hand_by_name("allegro")
    c = MultiFingertipController(hand.model, _mixed_allegro_tasks(ipl=True))
    c.reset(hand.q0)
    q, dq = hand.q0, np.zeros(hand.model.nv)
    c.step(q, dq, {c.frames[0]: [0.2, 0.1]})
    frame = c.frames[0]
    kept = c.reference(frame)
    record = c.last_step.next_references[0]
    with pytest.raises(ValueError):
        record.x[0] = 1.0
    record.x = np.array([0.03, 0.0])
    assert np.array_equal(c.reference(frame).x, kept.x)
    assert not np.array_equal(kept.x, record.x)
    single = PlasticDeformationController(finger_model(), MaxwellModel(0.5, 100.0, 2.0))
    single.reset(Q_INITIAL)
    single.step(Q_INITIAL, np.zeros(2), [0.2, 0.1])
    kept = single.reference
    single.last_step.next_reference.x = np.array([0.03, 0.0])
    assert np.array_equal(single.reference.x, kept.x)


def test_an_unstable_nominal_hand_is_not_told_to_lower_gains_it_does_not_use():
    """Nominal control (``ipl=False``) does not use G_p and G_v: the error of an unstable
    nominal loop (a Zener fingertip on the Allegro, spectral radius just above 1) names
    what it does use; with the IPL the same words would name the gains."""
    from maxwell_control import ZenerModel

    hand = load_hand_by_name("allegro")
    zener = ZenerModel(
        [0.5, 0.7, 0.3], [100.0, 60.0, 90.0], [2.0, 2.5, 1.0], K_e=[30.0, 50.0, 20.0]
    )
    c = MultiFingertipController(
        hand.model, [FingertipTask(hand.tips[1], zener, "position")], ipl=False
    )
    with pytest.raises(ParameterError, match="unstable") as err:
        c.reset(hand.q0)
    assert "G_p" not in str(err.value) and "nominal control has no position loop" in str(err.value)


def test_a_tracked_reference_moves_on_with_its_acceleration_held_between_settings():
    """Between two ``set_reference`` calls a tracked fingertip's reference moves on as the
    module says, in closed form over k steps of dt: ``x + k dt dx + (k dt)^2 ddx / 2``,
    ``dx + k dt ddx``, ``ddx``; its impulse grows by ``dt F`` per step."""
    hand = load_hand_by_name("allegro")
    tasks = _mixed_allegro_tasks(ipl=True)
    c = MultiFingertipController(hand.model, tasks)
    c.reset(hand.q0)
    tracked = next(t for t in tasks if t.tracked)
    x, dx, ddx = np.array([0.002]), np.array([-0.03]), np.array([0.5])
    c.set_reference(tracked.frame, x, dx, ddx)
    F = np.array([0.07])
    for _ in range(5):
        c.step(hand.q0, np.zeros(hand.model.nv), {tracked.frame: F})
    ref, t = c.reference(tracked.frame), 5 * c.dt
    assert np.allclose(ref.x, x + t * dx + 0.5 * t * t * ddx, rtol=0, atol=1e-15)
    assert np.allclose(ref.dx, dx + t * ddx, rtol=0, atol=1e-15)
    assert np.array_equal(ref.ddx, ddx)
    assert np.allclose(ref.impulse, t * F, rtol=0, atol=1e-15)


def test_a_rotation_row_is_unwrapped_near_the_rotation_vector_it_is_given():
    """``evaluate``'s ``phis_near``: given a start placement turned by pi - 1e-3 rad about
    z from where the fingertip is, the fingertip is turned by -(pi - 1e-3) from it, whose
    rotation vectors about z are -(pi - 1e-3) and pi + 1e-3; the rz row is the one near
    ``phis_near``."""
    model, tips, q = wrist_hand()
    tasks = [FingertipTask(tips[0], None, ("x", "y", "rz"), G_p=100.0, G_v=20.0)]
    c = MultiFingertipController(model, tasks)
    c.reset(q)
    now = c.placement_0(tips[0])
    turned = pin.SE3(now.rotation @ pin.rpy.rpyToMatrix(0.0, 0.0, np.pi - 1e-3), now.translation)
    refs, forces, places = [c.reference(tips[0])], [np.zeros(3)], [turned]
    for near, expect in ((3.0, np.pi + 1e-3), (-3.0, -(np.pi - 1e-3))):
        out = c.evaluate(q, np.zeros(model.nv), forces, refs, [np.array([0, 0, near])], places)
        assert out.r_e[0][2] == pytest.approx(expect, abs=1e-9)


def test_the_posture_loop_acts_with_stiffness_alone():
    """A redundant hand's null-space posture term with damping ratio 0 (stiffness only,
    D_ns = 0; its sampled loop is undamped, so ``reset`` refuses it and ``evaluate`` is
    used) is still computed: away from the posture it is the closed form
    ``M_q a_0 - M_q J^+ J a_0`` with ``a_0 = K_ns (q_p ⊖ q)``, not zero."""
    model, tips, q0 = wrist_hand()
    tasks = [FingertipTask(t, maxwell_for(("x", "y")), ("x", "y")) for t in tips]
    c = MultiFingertipController(model, tasks, nullspace_frequency=5.0, nullspace_damping_ratio=0.0)
    assert c.redundant
    with pytest.raises(ParameterError, match="unstable"):
        c.reset(q0)  # sets the posture q0 before the check refuses the loop
    q = pin.integrate(model, q0, np.full(model.nv, 0.02))
    places = [r.frame_placement_world(q0) for r in c.robots]
    refs = [c.reference(t) for t in tips]
    out = c.evaluate(q, np.zeros(model.nv), [np.zeros(2)] * 2, refs, [np.zeros(3)] * 2, places)
    ns = out.terms.shared.ns
    M, J = out.M_q, out.J
    a_0 = 25.0 * pin.difference(model, q, q0)
    MJp = J.T @ np.linalg.inv(J @ np.linalg.solve(M, J.T))  # M_q J^+, lambda = 0 here
    assert out.lambda2 == 0.0
    assert np.abs(ns).max() > 1e-6
    assert np.allclose(ns, M @ a_0 - MJp @ (J @ a_0), rtol=1e-9, atol=1e-12)
