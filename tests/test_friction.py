"""Stick-slip friction of the true plant (Moreau-Jean impulses) and the joint stops."""

import numpy as np
import pytest

from maxwell_control import ParameterError
from sim.physics.finger import Q_INITIAL, finger_model
from sim.physics.friction import FINGER_STATIC, JointFriction, JointLimit, finger_friction
from sim.physics.plant import Plant


def plant(**kw):
    p = Plant(finger_model(), friction=finger_friction(), **kw)
    p.reset(Q_INITIAL)
    return p


def run(p, tau, seconds, dt=1e-3):
    qs = []
    for _ in range(int(round(seconds / dt))):
        p.step(np.asarray(tau, dtype=float), np.zeros(3), dt)
        qs.append(p.dq.copy())
    return np.array(qs)


def test_a_joint_below_static_friction_stays_at_rest():
    p = plant()
    tau = 0.95 * np.array(FINGER_STATIC)
    run(p, tau, 1.0)
    creep = np.abs(p.q - Q_INITIAL) / 1.0  # mean speed over 1 s, rad/s
    assert np.all(creep < 1e-6), creep
    assert np.all(np.abs(p.tau_dry + tau) < 1e-9)  # friction holds exactly what is applied


def test_a_joint_above_static_friction_breaks_away():
    p = plant()
    run(p, [0.0, 1.05 * FINGER_STATIC[1]], 0.3)
    assert abs(p.q[1] - Q_INITIAL[1]) > 1e-3
    p = plant()
    run(p, [1.05 * FINGER_STATIC[0], 0.0], 0.3)
    assert abs(p.q[0] - Q_INITIAL[0]) > 1e-3


def test_a_sliding_joint_stops_without_chattering():
    p = plant()
    p.reset(Q_INITIAL, [0.0, 2.0])
    dq = run(p, [0.0, 0.0], 0.5)
    signs = np.sign(dq[:, 1][np.abs(dq[:, 1]) > 1e-12])
    assert np.count_nonzero(np.diff(signs)) == 0  # it never reverses
    assert np.all(np.abs(dq[-200:]) < 1e-12)  # and then it is at rest, exactly


def test_a_slipping_joint_held_between_coulomb_and_static_friction_sticks_and_stays():
    f = finger_friction()
    p = plant()
    p.reset(Q_INITIAL, [0.0, 0.5])  # joint 2 slides
    tau = [0.0, 0.5 * (f.coulomb[1] + f.static[1])]  # pushes on, below breakaway
    dq = run(p, tau, 0.5)
    assert np.all(np.abs(dq[-100:, 1]) < 1e-12)  # it decelerated and stuck
    q_stuck = p.q.copy()
    run(p, tau, 1.0)
    assert np.all(np.abs(p.q - q_stuck) < 1e-6)  # and stays stuck for 1 s (creep < 1e-6 rad/s)
    assert abs(p.tau_dry[1] + tau[1]) < 1e-9  # static friction holds it exactly


def test_a_slow_torque_ramp_breaks_the_joint_away_at_its_static_friction():
    p = plant()
    rate, dt = 0.05, 1e-3  # N m/s on joint 2, so F_s is reached after 0.42 s
    tau_at_start = None
    for k in range(1000):
        tau = rate * k * dt
        p.step(np.array([0.0, tau]), np.zeros(3), dt)
        if abs(p.dq[1]) > 1e-9:
            tau_at_start = tau
            break
    assert tau_at_start is not None
    assert tau_at_start == pytest.approx(FINGER_STATIC[1], abs=2 * rate * dt)
    assert p.friction.unconverged_solves == 0


def test_slip_phase_converges_at_first_order_in_the_substep():
    ends = []
    for h in (5e-4, 2.5e-4, 1.25e-4, 6.25e-5):
        p = Plant(finger_model(), dt_sub=h, friction=finger_friction())
        p.reset(Q_INITIAL)
        run(p, [1.5 * FINGER_STATIC[0], 1.5 * FINGER_STATIC[1]], 0.2)
        ends.append(p.q.copy())
    e = [np.abs(ends[i] - ends[-1]).max() for i in range(3)]
    assert e[0] > e[1] > e[2] > 0.0
    assert 1.4 < e[0] / e[1] < 3.0  # first order: halving h about halves the error


def test_stribeck_curve():
    f = finger_friction()
    slow = f.steady_torque(np.array([1e-9, 1e-9]))
    fast = f.steady_torque(np.array([10.0, 10.0]))
    assert np.allclose(slow, -np.array(FINGER_STATIC), rtol=1e-6)
    assert np.allclose(fast, -(f.coulomb + 10.0 * f.viscous), rtol=1e-6)
    assert np.all(f.dry_level(np.array([0.05, 0.05])) < f.static)


def test_viscous_only_friction_gives_the_section4_plant():
    a = Plant(finger_model())
    b = Plant(finger_model(), friction=JointFriction.viscous_only([0.05, 0.05]))
    for p in (a, b):
        p.reset(Q_INITIAL, [0.3, -0.2])
        for _ in range(50):
            p.step(np.array([0.01, 0.005]), np.array([0.1, 0.0, 0.0]), 1e-3)
    assert np.array_equal(a.q, b.q)


def test_joint_stop_is_one_sided_and_stiff():
    lim = JointLimit([-np.inf, 1.0], [np.inf, np.inf], stiffness=200.0, damping=0.0)
    assert np.allclose(lim.torque(np.array([0.0, 1.1]), np.zeros(2)), 0.0)
    assert np.allclose(lim.torque(np.array([0.0, 0.99]), np.zeros(2)), [0.0, 2.0])
    damped = JointLimit([-np.inf, 1.0], [np.inf, np.inf], stiffness=200.0, damping=0.08)
    assert np.allclose(damped.torque(np.array([0.0, 0.99]), np.array([0.0, 1e3])), 0.0)  # no pull
    p = Plant(finger_model(), limits=JointLimit([-np.inf, 1.2], [np.inf, np.inf]))
    p.reset(Q_INITIAL)
    for _ in range(500):
        p.step(np.array([0.0, -0.21]), np.zeros(3), 1e-3)  # full torque into the stop
    assert 1.2 - 0.21 / 200.0 - 1e-3 < p.q[1] < 1.2
    assert p.tau_limit_peak[1] > 0.2


def test_bad_friction_parameters():
    with pytest.raises(ParameterError, match="static"):
        JointFriction([0.05, 0.05], [0.1, 0.1], [0.05, 0.05], [0.05, 0.05])
    with pytest.raises(ParameterError, match="stribeck_velocity"):
        JointFriction([0.05, 0.05], [0.0, 0.0], [0.0, 0.0], [0.0, 1.0])
    with pytest.raises(ParameterError, match="coulomb"):
        JointFriction([0.05, 0.05], [0.1], [0.2, 0.2], [0.05, 0.05])
    with pytest.raises(ParameterError, match="friction"):
        Plant(finger_model(), friction=JointFriction.viscous_only([0.05]))
    with pytest.raises(ParameterError, match="lower"):
        JointLimit([1.0, 0.0], [0.0, 1.0])
