"""Error injection and force profiles."""

import numpy as np
import pytest

from maxwell_control import ParameterError
from sim.physics.errors import InjectedError, apply_errors, random_errors
from sim.physics.finger import Q_INITIAL, FingerParameters, finger_model
from sim.world.forces import CallableForce, ConstantForce, ForceSequence, RotatingForce


def test_length_error_changes_the_model_kinematics_not_the_true_robot():
    true = FingerParameters()
    model = apply_errors(true, [InjectedError("length", 0.2)])
    assert np.allclose([lk.length for lk in model.links], [0.078, 0.072])
    assert np.allclose([lk.length for lk in true.links], [0.065, 0.060])
    assert np.allclose(finger_model(model).tip_position_world(np.zeros(2))[0], 0.15)
    assert np.allclose(finger_model(true).tip_position_world(np.zeros(2))[0], 0.125)


def test_mass_error_scales_the_inertia_consistently():
    true = FingerParameters()
    model = apply_errors(true, [InjectedError("mass", 0.2, links=(1,))])
    assert model.links[0] == true.links[0]
    assert np.isclose(model.links[1].mass, 1.2 * true.links[1].mass)
    assert np.allclose(model.links[1].inertia_about_com, 1.2 * true.links[1].inertia_about_com)
    m_true = finger_model(true).model.inertias[2]
    m_err = finger_model(model).model.inertias[2]
    assert np.allclose(m_err.inertia, 1.2 * m_true.inertia)


def test_radius_and_com_errors():
    true = FingerParameters()
    r = apply_errors(true, [InjectedError("radius", 0.2)])
    I0, I1 = true.links[0].inertia_about_com, r.links[0].inertia_about_com
    assert np.isclose(I1[0, 0], 1.44 * I0[0, 0])  # m r^2 / 2
    assert I1[1, 1] > I0[1, 1]
    c = apply_errors(true, [InjectedError("com", 0.2)])
    assert np.allclose(c.links[1].com, 1.2 * true.links[1].com)
    assert np.allclose(finger_model(c).model.inertias[2].lever, [0.036, 0, 0])


def test_friction_offset_and_bad_errors():
    model = apply_errors(FingerParameters(), [InjectedError("friction", -0.01)])
    assert np.allclose(finger_model(model).viscous_friction, [0.04, 0.04])
    with pytest.raises(ParameterError, match="kind"):
        InjectedError("stiffness", 0.2)
    with pytest.raises(ParameterError, match="value"):
        apply_errors(FingerParameters(), [InjectedError("friction", -0.1)])
    with pytest.raises(ParameterError, match="links"):
        apply_errors(FingerParameters(), [InjectedError("mass", 0.1, links=(5,))])


def test_random_errors_are_seeded():
    a = random_errors(np.random.default_rng(3))
    b = random_errors(np.random.default_rng(3))
    c = random_errors(np.random.default_rng(4))
    assert a == b and a != c
    assert all(abs(e.value) <= 0.2 for e in a)
    with pytest.raises(ParameterError, match="rng"):
        random_errors(3)


def test_force_profiles():
    f = ConstantForce([0.2, 0.2], 0.0, 0.5)
    assert np.allclose(f(0.25), [0.2, 0.2, 0]) and np.allclose(f(0.5), 0)
    seq = ForceSequence([((0, 0.2), 0.5), ((0.2, 0), 0.5)])
    assert np.allclose(seq(0.1), [0, 0.2, 0]) and np.allclose(seq(0.7), [0.2, 0, 0])
    assert np.allclose(seq(1.0), 0) and seq.end_time == 1.0
    rot = RotatingForce(0.2, omega=2 * np.pi, t_end=0.5)
    ts = np.linspace(0, 0.49, 50)
    assert np.allclose([np.linalg.norm(rot(t)) for t in ts], 0.2)
    assert np.allclose(rot(0.25), [0, 0.2, 0], atol=1e-12)
    cf = CallableForce(lambda t: [t, 0.0], end_time=1.0)
    assert np.allclose(cf(0.3), [0.3, 0, 0])
    with pytest.raises(ParameterError, match="t_end"):
        ConstantForce([0.2, 0.2], 1.0, 0.5)
    with pytest.raises(ParameterError, match="force_world"):
        ConstantForce([0.2], 0.0, 0.5)


def test_q_initial_has_the_distal_link_along_x():
    assert np.isclose(Q_INITIAL.sum(), 0.0)
