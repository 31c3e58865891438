"""Controllers, the guard, the sensor, the plant and the ball world survive pickling.

An unpickled ``pin.Data`` of Pinocchio 4.1 lacks its Cholesky structure: the first
``pin.cholesky.decompose`` on it crashed the process (a segfault), so every object that
holds one leaves it out of the pickle and makes it anew. Each test runs an object for a
few steps, pickles it, and then runs the original and the copy on the same inputs: the
outputs must be equal bit for bit (the workspaces carry no state between steps).
"""

from __future__ import annotations

import pickle

import numpy as np

from maxwell_control import MaxwellModel, PlasticDeformationController
from maxwell_control.safety import GuardSettings, SafetyGuard
from maxwell_control.sensor_frame import WrenchSensor
from sim.physics.finger import Q_INITIAL, finger_model
from sim.physics.hand import HandParameters, hand_robot_model
from sim.physics.hands import load_hand_by_name
from sim.physics.plant import Plant
from sim.world.ball import Ball, BallHandWorld, SphereContact


def _copy(obj):
    return pickle.loads(pickle.dumps(obj))


def test_the_hand_controller_and_its_plant_step_alike_after_pickling():
    hand = load_hand_by_name("allegro")
    ctrl, plant = hand.controller(ipl=True), hand.plant()
    plant.reset(hand.q0)
    ctrl.reset(plant.q)
    rng = np.random.default_rng(3)
    pushes = [{t: rng.normal(scale=0.05, size=3) for t in hand.tips} for _ in range(30)]

    def run(c, p, forces):
        taus = []
        for f in forces:
            tau = c.step(p.q, p.dq, f)
            p.step(tau, np.zeros(3), 1e-3)
            taus.append(tau)
        return np.array(taus)

    run(ctrl, plant, pushes[:10])
    c2, p2 = _copy((ctrl, plant))
    a, b = run(ctrl, plant, pushes[10:]), run(c2, p2, pushes[10:])
    assert np.abs(a).max() > 1e-4  # it was pushed: the comparison is not vacuous
    assert np.array_equal(a, b)
    assert np.array_equal(plant.q, p2.q)


def test_the_guarded_finger_and_its_sensor_step_alike_after_pickling():
    ctrl = PlasticDeformationController(
        finger_model(), MaxwellModel(0.5, 100.0, 2.0), dt=1e-3, G_p=1e4, G_v=1e3
    )
    guard = SafetyGuard(ctrl, GuardSettings())
    sensor = WrenchSensor(ctrl.robot)
    q, dq = Q_INITIAL.copy(), np.array([0.3, -0.2])
    guard.reset(q)
    rng = np.random.default_rng(4)
    wrenches = rng.normal(scale=0.2, size=(40, 6))

    def run(g, s):
        out = []
        for w in wrenches[20:]:
            F = s.wrench_world(q, w)[g.robot.task_rows]
            out.append(np.concatenate((g.step(q, dq, F), F)))
        return np.array(out)

    for w in wrenches[:20]:
        guard.step(q, dq, sensor.wrench_world(q, w)[ctrl.robot.task_rows])
    g2, s2 = _copy((guard, sensor))
    a, b = run(guard, sensor), run(g2, s2)
    assert np.abs(a[:, :2]).max() > 1e-3
    assert np.array_equal(a, b)


def test_the_ball_world_steps_alike_after_pickling():
    params = HandParameters()
    plant = Plant(hand_robot_model(params), dt_sub=1e-4, saturate=False, integrator="trapezoidal")
    plant.reset(params.q_initial())
    tips, contact = params.tip_frames(), SphereContact()
    probe = BallHandWorld(plant, Ball(0.03, 0.02, (1, 1, 1), (0, 0, 0)), tips, contact)
    centres, _ = probe.tips_world()
    start = centres[1] + np.array([0.02 + contact.tip_radius + 0.001, 0.0, 0.0])
    world = BallHandWorld(plant, Ball(0.03, 0.02, start, (-1.0, 0.0, 0.0)), tips, contact)
    w2 = _copy(world)
    tau = np.zeros(plant.model.nv)
    for _ in range(5):  # the ball reaches the tip within the first period
        world.step(tau, 1e-3)
        w2.step(tau, 1e-3)
    assert np.array_equal(world.tips_world()[0], w2.tips_world()[0])
    assert np.array_equal(world.ball.p, w2.ball.p)
    assert np.abs(world.plant.dq).max() > 0.0  # the ball hit the hand
    assert np.array_equal(world.plant.q, w2.plant.q)


def test_what_is_read_only_stays_read_only_after_pickle_and_deepcopy():
    """numpy brings arrays back writable from a pickle or a deepcopy: the values (models,
    tasks, walls) and the controllers' records re-freeze theirs, so an edit that the law
    would not see (a stacked gain, a model matrix behind its cached maps) or that would
    reach the controller's state (the record's next reference) is still refused."""
    import copy

    from maxwell_control.reference_limits import LimitedPlasticController, ReferenceWall

    hand = load_hand_by_name("allegro")
    c = hand.controller()
    c.reset(hand.q0)
    c.step(hand.q0, np.zeros(hand.model.nv), {hand.tips[0]: [0.1, 0.0, 0.0]})
    robot = finger_model()
    wall = ReferenceWall([-2.0, 0.05], [2.0, 3.0])
    single = LimitedPlasticController(robot, MaxwellModel(0.5, 100.0, 2.0), wall=wall)
    single.reset(Q_INITIAL)
    single.step(Q_INITIAL, np.zeros(2), [0.1, 0.0])
    for twin in (_copy, copy.deepcopy):
        h2, s2 = twin(c), twin(single)
        arrays = {
            "hand G_p": h2.tasks[0].G_p,
            "hand model K_d": h2.tasks[0].deformation.K_d,
            "hand record tau": h2.last_step.tau,
            "hand record's next reference": h2.last_step.next_references[0].x,
            "hand term": h2.last_step.terms.fingertips[hand.tips[0]].nc,
            "single record's next reference": s2.last_step.next_reference.x,
            "single model's cached map": s2.deformation.step_map(s2.dt),
            "wall": s2.wall.lower,
        }
        writable = [name for name, a in arrays.items() if a.flags.writeable]
        assert not writable, (twin.__name__, writable)
        assert np.array_equal(
            h2.step(hand.q0, np.zeros(hand.model.nv), {}),
            c.step(hand.q0, np.zeros(hand.model.nv), {}),
        )
