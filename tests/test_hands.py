"""Hands by name (sim.physics.hands): loading, the documented overrides, the robot-file
checks, the sampled-loop check, and a push in the plant on every hand.

References, none of them the code under test: the documented tables of urdf/README.md
(parsed); Pinocchio's own merge of the unmodified Allegro file; the Maxwell model's
response integrated here by the matrix exponential of its ODE
``M x'' = F + K C^-1 w - K C^-1 M x' - K x, w' = F``.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from maxwell_control import ModelWarning, ParameterError, RobotModel
from sim.physics.hands import (
    HAND_NAMES,
    allegro_urdf,
    allegro_urdf_path,
    finger_edu_urdf,
    load_hand_by_name,
)
from sim.physics.plant import friction_rate
from sim.studies.hand import simulate_hand
from sim.studies.hands import push_run, study_table
from sim.world.forces import ConstantForce

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def hands():
    return {n: load_hand_by_name(n) for n in HAND_NAMES}


def test_unknown_name_names_the_parameter_and_lists_the_hands():
    with pytest.raises(ParameterError) as exc:
        load_hand_by_name("shadow")
    assert exc.value.name == "name" and exc.value.value == "shadow"
    for n in HAND_NAMES:
        assert n in str(exc.value)
    with pytest.raises(ParameterError):
        load_hand_by_name(3)


EXPECTED = {  # name: (nv, fingertips, task rows per tip)
    "paper": (6, 3, 2),
    "paper_wrist": (7, 3, 2),
    "allegro": (16, 4, 3),
    "finger_edu": (3, 1, 3),
}


@pytest.mark.parametrize("name", HAND_NAMES)
def test_each_hand_is_complete_and_starts_away_from_limits_and_singularities(name, hands):
    h = hands[name]
    nv, ntips, m = EXPECTED[name]
    assert h.name == name and h.model.nv == nv and len(h.tips) == ntips and h.task_dim == m
    assert isinstance(h.robot, RobotModel)
    # the plant's robot and the controller's model are the same hand
    d1, d2 = h.model.createData(), h.robot.model.createData()
    M1, M2 = pin.crba(h.model, d1, h.q0), pin.crba(h.robot.model, d2, h.q0)
    np.testing.assert_allclose(M1, M2, rtol=0, atol=1e-15)
    assert np.all(h.model.armature > 0)  # every joint has a reflected rotor inertia
    # q0: inside the limits with a margin of at least 10% of each range
    lo, hi = h.model.lowerPositionLimit, h.model.upperPositionLimit
    margin = np.minimum(h.q0 - lo, hi - h.q0) / (hi - lo)
    assert margin.min() >= 0.1, margin
    # the stacked task Jacobian is well conditioned: position rows over the reach
    data = h.model.createData()
    pin.computeJointJacobians(h.model, data, h.q0)
    pin.updateFramePlacements(h.model, data)
    rows = ["xyz".index(r) for r in h.task_rows]
    blocks = []
    for t in h.tips:
        fid = h.model.getFrameId(t)
        assert h.model.frames[fid].name == t
        J = pin.getFrameJacobian(h.model, data, fid, pin.LOCAL_WORLD_ALIGNED)[rows]
        blocks.append(J)
        # each fingertip alone is far from its singularity (relative to its largest)
        sv = np.linalg.svd(J, compute_uv=False)
        assert sv[-1] / sv[0] > 0.05, (t, sv)
    assert np.linalg.svd(np.vstack(blocks), compute_uv=False).min() > 0.01  # m/rad
    # gravity at q0 leaves headroom: at most a third of each effort limit
    g = pin.computeGeneralizedGravity(h.model, h.model.createData(), h.q0)
    assert np.all(np.abs(g) <= h.model.effortLimit / 3.0)


def _readme_table(title: str) -> dict[str, str]:
    """{quantity: override} of the table under the README heading starting with title."""
    text = (ROOT / "urdf" / "README.md").read_text()
    section = text.split(f"## {title}", 1)[1].split("\n## ", 1)[0].split("\n# ", 1)[0]
    out = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0] not in ("quantity", "---"):
            out[cells[0]] = cells[2]
    return out


def test_allegro_overrides_are_the_documented_ones(hands):
    table = _readme_table("Allegro right hand")
    m = hands["allegro"].model
    assert np.all(m.effortLimit == float(table["effort limit (N m)"]))
    assert np.all(m.friction == float(table["Coulomb friction `<dynamics friction>` (N m)"]))
    assert np.all(m.damping == float(table["viscous friction `<dynamics damping>` (N m s/rad)"]))
    assert np.all(m.armature == float(table["armature (kg m^2)"]))
    # the damping rule: 10% of the effort limit at the file's velocity limit
    assert np.allclose(m.damping * m.velocityLimit, 0.1 * m.effortLimit, rtol=1e-12)
    # the documented gravity torque at the initial posture (COMs as the file gives them)
    g = pin.computeGeneralizedGravity(m, m.createData(), hands["allegro"].q0)
    assert np.abs(g).max() == pytest.approx(0.035, abs=5e-4)
    # the original file's placeholders are what the docs say they replace
    orig = pin.buildModelFromUrdf(str(allegro_urdf_path()))
    assert np.all(orig.effortLimit == 15.0)
    assert orig.friction.min() == 5.0 and orig.friction.max() == 12.0
    assert orig.damping.min() == 3.0 and orig.damping.max() == 10.0


def test_finger_edu_overrides_are_the_documented_ones(hands):
    table = _readme_table("finger_edu")
    m = hands["finger_edu"].model
    assert np.all(m.effortLimit == float(table["effort limit (N m)"]))
    assert np.allclose(m.armature, float(table["armature (kg m^2)"]), rtol=1e-12)
    assert np.allclose(m.armature, 9.0**2 * 4.5e-6, rtol=1e-12)


def test_allegro_merge_is_pinocchios_and_passes_the_robot_file_checks():
    """The unmodified file warns (its distal links are not rigid bodies); the overridden
    one loads with no warning at all; the merged bodies are the ones Pinocchio builds from
    the unmodified file, and each satisfies the triangle inequality."""
    with pytest.warns(ModelWarning, match="triangle inequality"):
        RobotModel.from_urdf(allegro_urdf_path(), "link_3.0_tip", "position")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = RobotModel.from_urdf(allegro_urdf(), "link_3.0_tip", "position").model
        RobotModel.from_urdf(finger_edu_urdf(), "finger_tip_link", "position")
    orig = pin.buildModelFromUrdf(str(allegro_urdf_path()))
    assert list(orig.names) == list(new.names)
    for j in range(1, orig.njoints):
        np.testing.assert_allclose(
            new.inertias[j].matrix(), orig.inertias[j].matrix(), rtol=0, atol=1e-14
        )
        ev = np.linalg.eigvalsh(new.inertias[j].inertia)
        assert ev[0] > 0 and ev[0] + ev[1] >= ev[2], (new.names[j], ev)
    # the tip frames are where they were
    d0, d1 = orig.createData(), new.createData()
    q = 0.5 * (orig.lowerPositionLimit + orig.upperPositionLimit)
    pin.framesForwardKinematics(orig, d0, q)
    pin.framesForwardKinematics(new, d1, q)
    for t in ("link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"):
        np.testing.assert_allclose(
            d1.oMf[new.getFrameId(t)].translation, d0.oMf[orig.getFrameId(t)].translation,
            atol=1e-15,
        )  # fmt: skip


def test_allegro_armature_keeps_the_friction_slow(hands):
    """The documented time constants of the fastest friction mode (ms)."""
    h = hands["allegro"]
    rate = friction_rate(h.model, h.q0, h.model.damping)
    assert 1e3 / rate == pytest.approx(4.6, abs=0.05)
    bare = pin.Model(h.model)
    bare.armature = np.zeros(bare.nv)
    assert 1e3 / friction_rate(bare, h.q0, bare.damping) == pytest.approx(0.58, abs=0.01)
    for model in (h.model, bare):  # the same from a dense eigenvalue computation
        M = pin.crba(model, model.createData(), h.q0)
        M = np.triu(M) + np.triu(M, 1).T
        fastest = np.max(np.linalg.eigvals(np.linalg.solve(M, np.diag(model.damping))).real)
        assert 1.0 / fastest == pytest.approx(1.0 / friction_rate(model, h.q0, model.damping))


@pytest.mark.parametrize("name", HAND_NAMES)
@pytest.mark.parametrize("ipl", [True, False])
def test_reset_passes_the_sampled_loop_check_with_the_default_gains(name, ipl, hands):
    h = hands[name]
    c = h.controller(ipl=ipl)
    assert np.isnan(c.loop_spectral_radius)
    c.reset(h.q0)
    assert 0.9 < c.loop_spectral_radius < 1.0 - c.stability_margin
    # and the check can fail: far too high gains are rejected at reset
    if ipl:
        bad = h.controller(G_p=4e6, G_v=1e3)
        with pytest.raises(ParameterError, match="unstable"):
            bad.reset(h.q0)


def maxwell_response(t: np.ndarray, F: float, t_end: float, M: float, K: float, C: float):
    """x(t_k) of one axis of the Maxwell model under F on [0, t_end), zero-order hold."""
    A = np.array([[0.0, 1.0, 0.0], [-K / M, -K / C, K / (C * M)], [0.0, 0.0, 0.0]])
    B = np.array([0.0, 1.0 / M, 1.0])
    dt = t[1] - t[0]
    Ad = scipy.linalg.expm(np.block([[A, B[:, None]], [np.zeros((1, 4))]]) * dt)
    s, out = np.zeros(3), np.empty(len(t))
    for k, tk in enumerate(t):
        out[k] = s[0]
        s = Ad[:3, :3] @ s + Ad[:3, 3] * (F if tk < t_end else 0.0)
    return out


#: Bounds of the push test, mm: (pushed tip's largest |x - x_Maxwell|, its largest motion
#: off the push line, the unpushed tips' largest motion). Measured on this machine, the
#: exact model: at most 0.0014, 0.0006 and 6e-5 mm over the four hands (the sampled law's
#: and the trapezoidal plant's discretisation; the wrist couples the fingers); with +20%
#: mass in the controller's model: 0.14, 0.10, 0.14 mm (its gravity compensation is 20%
#: off on Allegro and finger_edu, which the IPL holds). Each bound is about twice that.
PUSH_BOUNDS_MM = {None: (0.003, 0.0015, 1e-4), "mass": (0.3, 0.2, 0.3)}


@pytest.fixture(scope="module")
def push_runs():
    """sim.studies.hands' runs: {(name, error): (row, logs)}."""
    return {(n, e): push_run(n, e) for n in HAND_NAMES for e in (None, "mass")}


@pytest.mark.parametrize("name", HAND_NAMES)
@pytest.mark.parametrize("error", [None, "mass"])
def test_a_pushed_fingertip_moves_as_its_maxwell_model_in_the_plant(name, error, hands, push_runs):
    """0.1 N on the first fingertip along its most mobile direction over [0, 0.2) s, 0.8 s
    in the plant with IPL: it moves toward C_d^-1 ∫F dt = 10 mm along the push as the
    Maxwell model does, the other fingertips barely move, every torque is finite and
    within the effort limits."""
    h = hands[name]
    _, res = push_runs[(name, error)]
    # the push is what the study says: 0.1 N for 0.2 s along a unit direction the
    # fingertip's task Jacobian moves it most along
    F_log = res.force_world[h.tips[0]]
    F, t_end = 0.1, 0.2
    np.testing.assert_allclose(np.linalg.norm(F_log[res.t < t_end], axis=1), F, rtol=1e-12)
    assert not F_log[res.t >= t_end].any()
    direction = F_log[0] / F
    m, data = h.model, h.model.createData()
    J = pin.computeFrameJacobian(m, data, h.q0, m.getFrameId(h.tips[0]), pin.LOCAL_WORLD_ALIGNED)
    Jp = J[:3][["xyz".index(r) for r in h.task_rows]]
    gain = np.linalg.norm(Jp.T @ direction[["xyz".index(r) for r in h.task_rows]])
    assert gain == pytest.approx(np.linalg.svd(Jp, compute_uv=False)[0], rel=1e-9)
    target = res.impulse_world(h.tips[0]) / h.maxwell_per_axis[2]
    np.testing.assert_allclose(target, F * t_end / 2.0 * direction, atol=1e-12)
    d = res.displacement_world(h.tips[0])
    along = d @ direction
    ref = maxwell_response(res.t, F, t_end, *h.maxwell_per_axis)
    dev, off, others = PUSH_BOUNDS_MM[error]
    assert 1e3 * np.abs(along - ref).max() < dev
    assert 1e3 * np.linalg.norm(d - np.outer(along, direction), axis=1).max() < off
    # toward the rest: from 0 to about 95% of the way at the end (the model itself: 95.1%;
    # the bound on |tip - model| allows +-3%)
    assert 0.92 < along[-1] / np.linalg.norm(target) < 0.98 and along[0] == 0.0
    assert ref[-1] / np.linalg.norm(target) == pytest.approx(0.9514, abs=1e-4)
    for t in h.tips[1:]:
        assert 1e3 * np.linalg.norm(res.displacement_world(t), axis=1).max() < others
    assert np.all(np.isfinite(res.tau)) and not res.saturated.any()
    assert np.all(np.abs(res.tau) <= h.model.effortLimit)


#: Every fingertip of every hand: (name, index of the fingertip).
EVERY_TIP = [(n, k) for n in HAND_NAMES for k in range(EXPECTED[n][1])]
#: The run of the every-fingertip test, s: the study's push (0.1 N over [0, 0.2) s) and
#: long enough that the Maxwell model itself ends within 1% of its rest (99.16%).
EVERY_TIP_S = 1.2


def most_mobile_direction(hand, tip: str) -> np.ndarray:
    """``tip``'s most mobile direction at q0 (unit, world axes, (3,)): the first left
    singular vector of the position rows of its task Jacobian."""
    m = hand.model
    J = pin.computeFrameJacobian(
        m, m.createData(), hand.q0, m.getFrameId(tip), pin.LOCAL_WORLD_ALIGNED
    )
    rows = ["xyz".index(r) for r in hand.task_rows]
    d = np.zeros(3)
    d[rows] = np.linalg.svd(J[:3][rows])[0][:, 0]
    return d


@pytest.mark.parametrize(("name", "k"), EVERY_TIP, ids=[f"{n}-tip{k}" for n, k in EVERY_TIP])
def test_each_fingertip_pushed_in_turn_moves_as_its_maxwell_model(name, k, hands):
    """Fingertip k alone pushed with 0.1 N along its most mobile direction over [0, 0.2) s,
    1.2 s in the plant (trapezoidal, one 1 ms sub-step per period, the exact model, IPL
    with the hand's default gains): along the push it follows the Maxwell model's
    closed-form response (matrix exponential) and ends near C_d^-1 ∫F dt = 10 mm (within
    the model's own 0.084 mm still to go, plus that bound); off the push line it barely
    moves; every other fingertip stays put; the controller predicts that rest.

    Bounds: those of the first-fingertip test (PUSH_BOUNDS_MM, exact model). Measured on
    this machine over all 11 fingertips, each along its own most mobile direction: at
    most 0.00134 mm from the model, 0.0006 mm off the line, 5.4e-5 mm for the unpushed
    tips (paper_wrist: the wrist couples the fingers; the fixed palms: < 1e-17 mm), the
    same maxima as over the first fingertips. Four 0.25 ms sub-steps per period change
    the largest deviation from the model by at most 0.00013 mm: one is accurate enough."""
    h = hands[name]
    tip = h.tips[k]
    F, t_end = 0.1, 0.2
    d = most_mobile_direction(h, tip)
    ctrl = h.controller()
    res = simulate_hand(ctrl, h.plant(), {tip: ConstantForce(F * d, 0.0, t_end)}, EVERY_TIP_S, h.q0)
    # the push is what the test meant: F along d on [0, t_end), on this tip only
    F_log = res.force_world[tip]
    np.testing.assert_allclose(
        F_log[res.t < t_end], np.outer(np.ones((res.t < t_end).sum()), F * d)
    )
    assert not F_log[res.t >= t_end].any()
    target = res.impulse_world(tip) / h.maxwell_per_axis[2]
    np.testing.assert_allclose(target, F * t_end / h.maxwell_per_axis[2] * d, atol=1e-12)
    rows = ["xyz".index(r) for r in h.task_rows]
    np.testing.assert_allclose(ctrl.predicted_rest_world(tip), target[rows], rtol=0, atol=1e-12)
    # along the push: the Maxwell model's response; off the line: barely any motion
    disp = res.displacement_world(tip)
    along = disp @ d
    ref = maxwell_response(res.t, F, t_end, *h.maxwell_per_axis)
    dev, off, others = PUSH_BOUNDS_MM[None]
    assert 1e3 * np.abs(along - ref).max() < dev
    assert 1e3 * np.linalg.norm(disp - np.outer(along, d), axis=1).max() < off
    # it ends near its rest: the model itself is within 1% of it at 1.2 s
    rest = np.linalg.norm(target)
    assert 0.99 < ref[-1] / rest < 1.0
    assert 1e3 * np.linalg.norm(disp[-1] - target) < 1e3 * (rest - ref[-1]) + dev
    # every other fingertip stays put
    for other in h.tips:
        if other != tip:
            assert 1e3 * np.linalg.norm(res.displacement_world(other), axis=1).max() < others
    assert np.all(np.isfinite(res.tau)) and not res.saturated.any()
    assert np.all(np.abs(res.tau) <= h.model.effortLimit)


def test_the_docs_table_is_the_studys_output(push_runs):
    text = (ROOT / "docs" / "hand.md").read_text()
    rows = [push_runs[(n, e)][0] for n in HAND_NAMES for e in (None, "mass")]
    assert study_table(rows) in text


def test_benchmark_script_runs_and_prints_its_numbers(capsys):
    from benchmarks.hand import main

    assert main(["--calls", "50", "--duration", "0.05"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"step, Allegro 4 tips .*median\s+[\d.]+ µs\s+p99\s+[\d.]+ µs", out)
    assert re.search(r"real-time factor\s+[\d.]+x", out)
    assert "load average" in out


def test_python_m_benchmarks_runs_the_hand_group(tmp_path, capsys):
    import json

    from benchmarks.run import main

    path = tmp_path / "bench.json"
    assert main(["--quick", "--only", "hand", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    st = data["hand_step_allegro_4x3"]
    assert st["n"] == 500 and 0 < st["median_us"] <= st["p99_us"]
    assert data["hand_closed_loop_allegro"]["rtf"] > 0
    assert "control_finger_ipl" not in data  # only the group asked for
