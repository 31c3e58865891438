"""The ball (sim.world.ball) against closed forms and conservation laws, and the catching
study's claims (sim.studies.catching), measured afresh; docs/hand.md's tables are its output."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.interpolate import CubicSpline

from maxwell_control import ParameterError
from sim.physics.finger import FingerParameters
from sim.physics.friction import JointFriction
from sim.physics.hand import HandParameters, hand_robot_model
from sim.physics.plant import Plant
from sim.studies import catching as C
from sim.world.ball import (
    Ball,
    BallHandWorld,
    SphereContact,
    wall_restitution,
    wall_restitution_clipped,
)

DOCS = Path(__file__).resolve().parents[1] / "docs" / "hand.md"


# -- the ball ---------------------------------------------------------------------------------
def test_free_flight_matches_the_closed_form():
    g = np.array([0.3, -0.2, -9.81])
    p0, v0 = np.array([0.1, -0.2, 0.3]), np.array([1.5, -0.5, 2.0])
    errors = []
    for h in (1e-3, 5e-4):
        ball = Ball(0.03, 0.02, p0, v0, gravity=g)
        n = int(round(0.4 / h))
        for _ in range(n):
            ball.advance(h, np.zeros(3))
        t = n * h
        exact = p0 + v0 * t + 0.5 * g * t * t
        assert np.allclose(ball.v, v0 + g * t, atol=1e-12)
        errors.append(np.linalg.norm(ball.p - exact))
        # semi-implicit Euler's own offset: h g t / 2, no more
        assert errors[-1] <= 0.5 * np.linalg.norm(g) * h * t * (1 + 1e-6)
        jump = Ball(0.03, 0.02, p0, v0, gravity=g)
        jump.free_flight(n, h)
        assert np.allclose(jump.p, ball.p, atol=1e-12) and np.allclose(jump.v, ball.v)
    assert errors[1] == pytest.approx(errors[0] / 2, rel=1e-6)  # first order, to the form


def _bounce_off_fixed_sphere(mass, contact, speed=2.0, h=2e-6):
    """A ball thrown head-on at a fixed fingertip sphere: (e, peak force N)."""
    R = 0.02
    centre = np.zeros((1, 3))
    ball = Ball(mass, R, (R + contact.tip_radius + 1e-4, 0.0, 0.0), (-speed, 0.0, 0.0))
    peak, t = 0.0, 0.0
    while t < 0.2:
        F = ball.contact_forces(centre, np.zeros((1, 3)), contact)[0]
        peak = max(peak, float(np.linalg.norm(F)))
        ball.advance(h, F)
        t += h
        if ball.v[0] > 0 and ball.p[0] > R + contact.tip_radius:
            break
    return ball.v[0] / speed, peak


@pytest.mark.parametrize("mass", [0.02, 0.05])
@pytest.mark.parametrize("damping", [0.3, 1.0, 4.0])
def test_restitution_against_a_held_tip_is_the_closed_form(mass, damping):
    linear = SphereContact(2000.0, damping, 0.007, tension=True)
    clipped = SphereContact(2000.0, damping, 0.007)
    zeta = linear.damping_ratio(mass)
    e_lin, peak = _bounce_off_fixed_sphere(mass, linear)
    e_clip, _ = _bounce_off_fixed_sphere(mass, clipped)
    assert e_lin == pytest.approx(wall_restitution(zeta), rel=2e-3)
    assert e_clip == pytest.approx(wall_restitution_clipped(zeta), rel=2e-3)
    assert e_clip > e_lin  # leaving before delta = 0 skips the pull that slows the ball
    # undamped limit of the peak: v sqrt(k m), less with damping
    assert peak < 2.0 * math.sqrt(2000.0 * mass) * 1.0001


def test_restitution_closed_forms_at_their_limits():
    assert wall_restitution(0.0) == 1.0 and wall_restitution_clipped(0.0) == pytest.approx(1.0)
    assert wall_restitution(0.5) == pytest.approx(math.exp(-0.5 * math.pi / math.sqrt(0.75)))
    with pytest.raises(ParameterError, match="zeta"):
        wall_restitution(1.0)


def test_bad_inputs_are_named():
    with pytest.raises(ParameterError, match="stiffness"):
        SphereContact(stiffness=0.0)
    with pytest.raises(ParameterError, match="tension"):
        SphereContact(tension=1)
    with pytest.raises(ParameterError, match="radius"):
        Ball(0.02, -0.01, (0, 0), (0, 0))
    with pytest.raises(ParameterError, match="position"):
        Ball(0.02, 0.01, (0, 0, 0, 0), (0, 0))
    plant = Plant(hand_robot_model(), dt_sub=1e-4, saturate=False, integrator="trapezoidal")
    ball = Ball(0.02, 0.02, (1, 0), (0, 0))
    with pytest.raises(ParameterError, match="tip_frames"):
        BallHandWorld(plant, ball, ["no_such_tip"], SphereContact())
    with pytest.raises(ParameterError, match="plant"):
        BallHandWorld(Plant(hand_robot_model()), ball, ["finger1_fingertip"], SphereContact())
    with pytest.raises(ParameterError, match="hand"):
        C.catch_run(0.02, 1.0, "ipl", hand="allegro")
    with pytest.raises(ParameterError, match="closure"):
        C.catch_run(0.02, 1.0, "ipl", closure=True)
    with pytest.raises(ParameterError, match="controller"):
        C.catch_controller("zener", 0.02)


def _world(params, sub_step, friction_free=False, contact=C.CONTACT, mass=0.05, speed=2.0):
    robot = hand_robot_model(params)
    nv = robot.model.nv
    friction = JointFriction(np.zeros(nv), np.zeros(nv), np.zeros(nv), np.ones(nv))
    plant = Plant(
        robot,
        dt_sub=sub_step,
        saturate=False,
        integrator="trapezoidal",
        friction=friction if friction_free else None,
    )
    plant.reset(params.q_initial())
    tips = params.tip_frames()
    probe = BallHandWorld(plant, Ball(mass, 0.02, (1, 1, 1), (0, 0, 0)), tips, contact)
    c, _ = probe.tips_world()
    start = c[1] + np.array([0.02 + contact.tip_radius + 0.002, 0.0, 0.0])
    ball = Ball(mass, 0.02, start, (-speed, 0.0, 0.0))
    return plant, ball, BallHandWorld(plant, ball, tips, contact), tips


def test_a_ball_on_a_held_fingertip_of_the_lockstep_world_is_the_closed_form():
    # rotor inertia 1 kg m^2 on every joint: the tip's apparent mass is ~1e6 kg (held)
    finger = FingerParameters().with_link(0, rotor_inertia=1.0).with_link(1, rotor_inertia=1.0)
    params = HandParameters(finger=finger)
    contact = SphereContact(2000.0, 1.0, 0.007, tension=True)
    plant, ball, world, _ = _world(params, 1e-5, contact=contact)
    for _ in range(40):
        world.step(np.zeros(plant.model.nv), 1e-3)
    e = ball.v[0] / 2.0
    assert e == pytest.approx(wall_restitution(contact.damping_ratio(0.05)), rel=3e-3)


def test_angular_momentum_about_joint_1_is_conserved_with_a_free_finger():
    """No torque, no friction: ball + finger 2 keep their angular momentum about finger 2's
    joint-1 axis (z through the origin), since each contact force acts along the line of
    the two centres; the elastic contact (c = 0) keeps their kinetic energy too."""
    params = HandParameters()
    contact = SphereContact(2000.0, 0.0, 0.007, tension=True)
    plant, ball, world, _ = _world(params, 2e-5, friction_free=True, contact=contact)
    model = plant.model
    data = model.createData()
    j1 = model.joints[model.getJointId("finger2_joint1")].idx_v

    def momentum_energy():
        M = pin.crba(model, data, plant.q)
        M = np.triu(M) + np.triu(M, 1).T
        L = (M @ plant.dq)[j1] + ball.mass * np.cross(ball.p, ball.v)[2]
        T = 0.5 * plant.dq @ M @ plant.dq + 0.5 * ball.mass * ball.v @ ball.v
        return L, T

    L0, T0 = momentum_energy()
    touched = False
    for _ in range(30):
        touched |= bool(world.step(np.zeros(model.nv), 1e-3).in_contact.any())
    L1, T1 = momentum_energy()
    assert touched and abs(ball.v[0]) < 1.9  # an impact happened and moved the finger
    assert L1 == pytest.approx(L0, rel=2e-3)
    assert T1 == pytest.approx(T0, rel=5e-3)
    assert 0.5 * plant.dq @ pin.crba(model, data, plant.q) @ plant.dq > 0.1 * T0


def test_skipping_free_flight_changes_nothing():
    a = C.catch_run(0.05, 3.0, "ipl", 0.04, skip_free_flight=True)
    b = C.catch_run(0.05, 3.0, "ipl", 0.04, skip_free_flight=False)
    for key in ("p", "v", "tip", "force_tip"):
        assert np.allclose(a["log"][key], b["log"][key], rtol=0, atol=1e-12)


@pytest.mark.parametrize("mass,speed", [(0.05, 3.0), (0.02, 2.0)])
def test_halving_the_sub_step_moves_the_run_little(mass, speed):
    runs = [C.catch_run(mass, speed, "ipl", 0.05, sub_step=h) for h in (5e-5, 2.5e-5)]
    a, b = runs
    assert a["peak_force_n"] == pytest.approx(b["peak_force_n"], rel=5e-3)
    assert np.linalg.norm(a["log"]["v"][-1] - b["log"]["v"][-1]) < 3e-3 * speed
    assert np.linalg.norm(a["log"]["tip"][-1] - b["log"]["tip"][-1]) < 1e-4


def replay_ball(t, tip_world, p0, v0, mass, h):
    """The ball alone, integrated here from (p0 m, v0 m/s) at the sub-step h (s) against
    one fingertip sphere moving along ``tip_world`` (its centre at the logged times t, m;
    a cubic spline between them, its derivative the sphere's velocity): the contact law
    of sim.world.ball written out (k = 2000 N/m, c = 1 N s/m, R = 20 mm, r = 7 mm, the
    force never pulls; gravity off, g = 0, as the study has it) and semi-implicit Euler,
    ``v <- v + h (F / m + g)``, ``p <- p + h v``, the force at the sub-step's start.
    Returns (∫F dt + m g T over the run N s (3,), v at the end m/s (3,))."""
    k, c, R, r, g = 2000.0, 1.0, 0.020, 0.007, np.zeros(3)
    n = int(round(t[-1] / h))
    path = CubicSpline(t, tip_world)
    ts = np.arange(n) * h
    centre, velocity = path(ts), path.derivative()(ts)
    p, v = np.array(p0, dtype=float), np.array(v0, dtype=float)
    impulse = np.zeros(3)
    for s in range(n):
        d = p - centre[s]
        dist = np.linalg.norm(d)
        F = np.zeros(3)
        if R + r - dist > 0.0:
            normal = d / dist
            f = k * (R + r - dist) - c * normal @ (v - velocity[s])
            F = normal * max(f, 0.0)
        impulse += h * (F + mass * g)
        v = v + h * (F / mass + g)
        p = p + h * v
    return impulse, v


def test_impulse_balance_ball_sensor_and_maxwell_rest():
    """The ball's momentum change over a catch (the simulator's ball) against the impulse
    recomputed here by :func:`replay_ball`: the contact law and the integration rule
    written out in the test, driven only by the logged path of the target fingertip (its
    position per control period, the hand's state) and the ball's start. Independent of
    the simulator's force and impulse sums (the ball's, the sensor's): a wrong contact
    force, sign, mass or sub-step rule in the simulator, or a second fingertip touching,
    would make them differ. Agreement measured on this machine: 5.5e-7 N s of 0.105 N s
    (the spline between the 1 ms samples); the bound 5e-6 N s. Then, by the simulator's
    own sums, the sensor's impulse is the ball's momentum change, and the Maxwell model
    turned it into the rest C_d^-1 ∫F dt."""
    mass = 0.05
    assert (C.CONTACT.stiffness, C.CONTACT.damping, C.CONTACT.tip_radius) == (2000.0, 1.0, 0.007)
    assert C.BALL_RADIUS == 0.020 and not C.CONTACT.tension  # the law replay_ball writes out
    r = C.catch_run(mass, 2.0, "ipl", 0.1)
    log = r["log"]
    dv = log["v"][-1] - log["v"][0]
    impulse, _ = replay_ball(log["t"], log["tip"], log["p"][0], log["v"][0], mass, C.SUB_STEP)
    # the ball's momentum change is the impulse the contact law gives on the logged path ...
    assert np.allclose(mass * dv, impulse, rtol=0, atol=5e-6)
    # ... minus the impulse the sensor reported on the fingertip ...
    sensed = log["force_tip"].sum(axis=0) * C.DT
    assert np.allclose(mass * dv, -sensed, atol=1e-12)
    # ... which the Maxwell model turned into the rest C_d^-1 ∫F dt (the last period's
    # sample not yet seen: the contact is long over)
    assert r["tip_rest_x_mm"] == pytest.approx(1e3 * sensed[0] / C.C_D, abs=1e-9)
    assert abs(mass * dv[0]) > 0.1  # a real impact: more than 0.1 N s


# -- the study --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rows():
    return C.study_rows()


def _by(rows, mass, speed, controller, M_d=None):
    M_d = mass if M_d is None else M_d
    (row,) = [
        r
        for r in rows
        if (r["mass_kg"], r["speed_mps"], r["controller"], r["M_d_kg"])
        == (mass, speed, controller, M_d)
    ]
    return row


def test_docs_table_is_the_studys_output(rows):
    text = DOCS.read_text()
    assert C.study_table(rows) in text


def test_maxwell_rebounds_less_than_voigt_and_stays_where_pushed(rows):
    for m in C.MASSES:
        for v in C.SPEEDS:
            voigt, nominal, ipl = (_by(rows, m, v, c) for c in C.CONTROLLERS)
            assert nominal["rebound_mps"] < voigt["rebound_mps"]
            assert ipl["rebound_mps"] <= voigt["rebound_mps"] + 1e-3
            # the Voigt tip springs back; the Maxwell tips stay at C_d^-1 ∫F dt
            assert abs(voigt["tip_end_x_mm"]) < 0.1
            for r in (nominal, ipl):
                assert r["tip_end_x_mm"] < -10.0
                assert r["tip_end_x_mm"] == pytest.approx(r["tip_rest_x_mm"], abs=0.2)
            # no catch without a closure: the ball leaves the hand every time
            assert all(r["left_hand"] for r in (voigt, nominal, ipl))
            # every impact lasts 6 to 15 control periods, one contact
            for r in (voigt, nominal, ipl):
                assert 6e-3 < r["contact_time_s"] < 15e-3 and r["contacts"] == 1


def test_rebound_grows_with_speed_for_the_light_ball(rows):
    for c in C.CONTROLLERS:
        ratios = [_by(rows, 0.02, v, c)["rebound_ratio"] for v in C.SPEEDS]
        assert ratios == sorted(ratios) and ratios[-1] > 2 * ratios[0]


def test_the_m_d_rule_returns_far_less_than_the_papers_m_d(rows):
    for m, v in C.PAPER_MD_CASES:
        for c in C.CONTROLLERS:
            rule, paper = _by(rows, m, v, c), _by(rows, m, v, c, C.PAPER_MD)
            assert paper["rebound_ratio"] > 0.5 > 2 * rule["rebound_ratio"]


def test_the_target_tips_apparent_mass_along_x_is_83_g():
    model = hand_robot_model().model
    data = model.createData()
    q = HandParameters().q_initial()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    fid = model.getFrameId(HandParameters().tip_frames()[C.TARGET])
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:2]
    Lambda = np.linalg.inv(J @ np.linalg.solve(M, J.T))
    assert Lambda[0, 0] == pytest.approx(0.083, abs=5e-4)


def test_impacts_exceed_what_the_torque_limits_hold(rows):
    hold = C.holdable_force()
    # the x force the limits hold at the initial posture: joint 1's 0.9 N m over 65 mm
    assert hold == pytest.approx(0.9 / 0.065, rel=1e-6)
    assert max(r["peak_force_n"] for r in rows) > 1.5 * hold
    assert all(r["saturated_fraction"] > 0 for r in rows if r["M_d_kg"] == r["mass_kg"])


def test_closure_catches_the_slow_throws_only():
    """A subset of the stretch's table, computed afresh, as docs/hand.md has it."""
    text = DOCS.read_text()
    runs = [
        (0.02, 1.0, "ipl", True),
        (0.05, 1.0, "ipl", False),
        (0.05, 1.0, "ipl", True),
        (0.02, 2.0, "ipl", True),
    ]
    got = [
        C._strip(C.catch_run(m, v, c, C.CLOSURE_DURATION, hand="catching", closure=cl))
        for m, v, c, cl in runs
    ]
    caught = [r["caught"] for r in got]
    assert caught == [True, False, True, False]
    assert got[2]["rebound_mps"] < C.CAUGHT_SPEED and got[2]["ball_gap_end_mm"] < 1e3 * C.NEAR_GAP
    assert got[3]["left_hand"]
    table = C.closure_table(got).splitlines()[2:]
    for line in table:
        assert line in text


def test_reproduce_records_are_flat_and_declared():
    records = C.reproduce_records()
    assert len(records) == len(C.REPRODUCE_CASES) * len(C.CONTROLLERS)
    kinds = {"number": (int, float), "boolean": (bool,), "string": (str,)}
    for rec in records:
        assert rec["scenario"] == "catch"
        assert rec["controller"] in C.CONTROLLERS
        assert re.fullmatch(r"\d+g_\dmps", rec["case"])
        metrics = {k: v for k, v in rec.items() if k not in ("scenario", "case", "controller")}
        assert set(metrics) == set(C.RECORD_KEYS)
        for key, value in metrics.items():
            json_type, unit, meaning = C.RECORD_KEYS[key]
            assert isinstance(value, kinds[json_type]) and meaning
            suffix = {"N": "_n", "m/s": "_mps", "mm": "_mm", "s": "_s", "kg": "_kg"}.get(unit)
            assert suffix is None or key.endswith(suffix)
            if json_type == "number":
                assert math.isfinite(value)
        json.dumps(rec)
    voigt, nominal = records[0], records[1]
    assert nominal["rebound_speed_mps"] < voigt["rebound_speed_mps"]


# -- the real catch: closure at contact, then the object-level hold ----------------------------
@pytest.fixture(scope="module")
def caught():
    return C.catch_hold_run(0.02, 1.0, "ipl")


def _switch(run):
    return int(round(run["switch_s"] / C.DT))


def test_the_switch_to_the_hold_follows_its_rule(caught):
    log, k = caught["log"], _switch(caught)
    assert caught["held"] and caught["trigger_s"] < caught["release_s"] < caught["switch_s"]
    phase = log["phase"]
    assert (phase[: int(round(caught["trigger_s"] / C.DT))] == 0).all()
    assert (phase[:k] < 2).all() and (phase[k:] == 2).all()
    # the window that ends at the switch: every sensed force above the threshold and steady
    win = np.linalg.norm(log["force"][k - C.HOLD_SAMPLES + 1 : k + 1], axis=2)
    assert (win > C.HOLD_CONTACT_FORCE).all()
    assert (np.ptp(win, axis=0) < C.HOLD_FORCE_SPREAD * win.mean(axis=0)).all()
    # the fingertips slow then (finite differences of the logged tip positions)
    tip_v = np.diff(log["tips"][k - C.HOLD_SAMPLES : k + 1], axis=0) / C.DT
    assert np.linalg.norm(tip_v, axis=2).max() < 1.2 * C.HOLD_TIP_SPEED
    # the true ball, not the sensors: at rest in the cage, touching all three tips
    assert caught["ball_speed_at_switch_mps"] < 0.02
    gaps = np.linalg.norm(log["p"][k] - log["tips"][k], axis=1) - C.BALL_RADIUS
    assert (gaps < C.CONTACT.tip_radius).all()
    # the normals the hold took from the sensed forces are the geometric ones
    assert caught["normal_error_deg"] < 1.0


def test_the_held_ball_yields_as_one_maxwell_body(caught):
    """After the catch a 0.2 N push for 0.3 s moves the ball to C_o^-1 ∫w_hat dt, recomputed
    here from the logged sensor readings and, independently of the sensors, from the push
    and the ball's momentum; it stays there, and no contact ever opens."""
    log, k = caught["log"], _switch(caught)
    C_o = np.array(C.HOLD_OBJECT["C_d"])
    readings = np.vstack((log["force"][k + 1 :], log["force_last"][None]))
    target = readings.sum(axis=(0, 1)) * C.DT / C_o  # no tare in this run
    d = np.array([caught["end_x_mm"], caught["end_y_mm"]]) / 1e3  # from the switch
    assert np.linalg.norm(d - target) < 0.5e-3
    push = np.array([caught["push_x_n"], caught["push_y_n"]])
    dv = log["v"][-1] - log["v"][k]
    pushed = (push * C.PUSH_TIME - 0.02 * dv) / C_o
    assert np.linalg.norm(d - pushed) < 0.5e-3
    assert np.linalg.norm(pushed - push * C.PUSH_TIME / C_o) < 0.1e-3  # the momentum is small
    assert np.linalg.norm(push) * C.PUSH_TIME / C_o[0] == pytest.approx(0.015)
    # the controller's own prediction agrees with the recomputation
    rest = np.array([caught["controller_rest_x_mm"], caught["controller_rest_y_mm"]]) / 1e3
    assert np.linalg.norm(rest - target) < 0.05e-3
    # it stays: the last 0.3 s within 0.05 mm (the claim: 0.5 mm)
    tail = log["t"] >= log["t"][-1] - 0.3
    assert np.linalg.norm(log["p"][tail] - log["p"][-1], axis=1).max() < 0.05e-3
    # the grip never opens: every contact touched in every period of the hold, and the
    # contact forces end at the regulator's grip (0.5 N on the closers, 1.2 x on the target)
    held = log["phase"] == 2
    assert log["touch"][held].all()
    fn = np.linalg.norm(log["force"][held][1:], axis=2)
    assert fn.min() > 0.1
    assert fn[-1] == pytest.approx(C.HOLD_GRIP.grip_n * np.array([1.2, 1, 1]), abs=0.03)


def test_a_frictionless_cage_holds_by_normal_forces_only(caught):
    """The three sensed contact normals positively span the plane (every angular gap below
    180 deg), so the squeeze shape is positive; two of them would not."""
    from maxwell_control.grasp import squeeze_shape

    log, k = caught["log"], _switch(caught)
    F = log["force"][k]
    nu = -F / np.linalg.norm(F, axis=1)[:, None]
    ang = np.sort(np.arctan2(nu[:, 1], nu[:, 0]))
    gaps = np.diff(np.concatenate((ang, [ang[0] + 2 * np.pi])))
    assert gaps.max() < np.pi
    g = squeeze_shape(nu)
    assert np.all(g > 0) and g[0] == pytest.approx(1.2, abs=0.05)  # 2 cos(53.13 deg)
    with pytest.raises(ParameterError, match="normals"):
        squeeze_shape(nu[1:])  # the two closers alone have no squeeze


def test_catch_hold_rows_are_in_the_docs(caught):
    """A subset of the catch-then-hold table, computed afresh, as docs/hand.md has it."""
    text = DOCS.read_text()
    fast = C.catch_hold_run(0.02, 3.0, "ipl")
    heavy = C.catch_hold_run(0.05, 3.0, "ipl")
    assert fast["held"] and not heavy["held"]
    assert fast["grip_min_n"] > 0.1 and fast["all_touching"]
    assert fast["end_error_mm"] < 0.5 and fast["hold_motion_mm"] < 0.5
    assert fast["pushed_by_mm"] == pytest.approx(15.0, abs=0.5)
    runs = (caught, fast, heavy)
    rows = [{k: v for k, v in r.items() if k != "log"} for r in runs]
    for line in C.catch_hold_table(rows).splitlines()[2:]:
        assert line in text


def test_without_the_hold_the_caged_ball_does_not_yield(caught):
    """The counterfactual: the same throw and push, the closure's tracked cage kept after
    the switch. The sensors read the same impulse, but the ball stays put: the 15 mm of
    the held runs are the object model's yield, not the cage's compliance."""
    stiff = C.catch_hold_run(0.02, 1.0, "ipl", hold=False)
    assert stiff["switch_s"] == caught["switch_s"] and stiff["all_touching"]
    assert stiff["target_x_mm"] == pytest.approx(caught["target_x_mm"], abs=0.1)
    assert stiff["pushed_by_mm"] < 0.5 < 14.5 < caught["pushed_by_mm"]
    assert stiff["end_error_mm"] > 14.0


def test_bad_throws_and_closures_are_parameter_errors_named():
    for kwargs, name in (
        (dict(push_world=(-0.2, 0.0, 0.0)), "push_world"),
        (dict(push_world="ab"), "push_world"),
        (dict(push_world=(np.nan, 0.0)), "push_world"),
        (dict(close_time=0.0), "close_time"),
        (dict(close_time=-1.0), "close_time"),
        (dict(overlap=0.05), "overlap"),
        (dict(tare=True, hold=False), "tare"),
    ):
        with pytest.raises(ParameterError) as e:
            C.catch_hold_run(0.02, 1.0, "ipl", **kwargs)
        assert e.value.name == name, (kwargs, e.value.name)
    for speed in (0.0, -1.0):
        with pytest.raises(ParameterError) as e:
            C.catch_run(0.02, speed, "ipl")
        assert e.value.name == "speed"
