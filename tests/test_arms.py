"""Other arms in the simulator: UR5 (3-D), Panda (6-D), the double pendulum (planar).

Each run is a push (or twist) of 0.5 s under a 20% mass error and a viscous friction
error of -50% of the true friction (sim.studies.arms). The long IPL runs (10 s) are shared by
several tests through module-scoped fixtures.
"""

import numpy as np
import pytest

from sim.studies.arms import ArmScenario, arm_metrics

MM = 1.0  # the bound of the issue: within 1 mm of C_d^-1 ∫F dt


def _run(robot, name="push", controller="ipl", duration=3.0, **kw):
    s = ArmScenario(robot, name, duration=duration, **kw)
    r = s.run(controller)
    return s, r, arm_metrics(s, r)


@pytest.fixture(scope="module")
def ur5_ipl():
    return _run("ur5", duration=10.0)


@pytest.fixture(scope="module")
def ur5_nominal():
    return _run("ur5", controller="nominal")


@pytest.fixture(scope="module")
def panda_ipl():
    return _run("panda", duration=10.0)


@pytest.fixture(scope="module")
def panda_nominal():
    return _run("panda", controller="nominal")


@pytest.mark.parametrize("fixture", ["ur5_ipl", "panda_ipl"])
def test_ipl_push_ends_at_the_maxwell_rest_and_stays(fixture, request):
    s, r, m = request.getfixturevalue(fixture)
    assert s.model_errors()[0].kind == "mass" and s.model_errors()[0].value == 0.2
    assert s.model_errors()[1].kind == "friction" and s.model_errors()[1].value < 0.0
    # 5 N for 0.5 s along tool z, C_d = 50 N s/m: 0.05 m along tool z
    predicted = np.array(m["predicted_final"])[:3]
    assert np.linalg.norm(predicted) == pytest.approx(0.05, rel=1e-9)
    assert m["final_error_mm"] < MM
    assert m["stay_error_mm"] < MM  # from 1.5 s to 10 s
    assert not m["limit_violation"]
    assert m["saturated_fraction"] == 0.0


@pytest.mark.parametrize(
    ("ipl", "nominal"), [("ur5_ipl", "ur5_nominal"), ("panda_ipl", "panda_nominal")]
)
def test_nominal_deviates_more_than_ipl(ipl, nominal, request):
    _, _, mi = request.getfixturevalue(ipl)
    _, _, mn = request.getfixturevalue(nominal)
    assert mn["max_dev_mm"] > 3.0 * mi["max_dev_mm"]
    assert mn["final_error_mm"] > 3.0 * mi["final_error_mm"]
    assert not mn["limit_violation"]


@pytest.mark.parametrize("fixture", ["ur5_ipl", "panda_ipl"])
def test_nullspace_drift_is_bounded_over_10_s(fixture, request):
    s, r, m = request.getfixturevalue(fixture)
    assert r.t[-1] >= 9.99
    assert m["nullspace_drift_max_rad"] < 0.05
    assert m["joint_speed_end_max"] < 1e-4  # the self-motion has stopped
    q_last_second = r.q[r.t >= r.t[-1] - 1.0]
    assert np.abs(q_last_second - q_last_second[-1]).max() < 1e-4


def test_without_the_nullspace_term_the_ur5_drifts_further(ur5_ipl):
    _, _, with_term = ur5_ipl
    _, _, without = _run("ur5", duration=10.0, nullspace_frequency=0.0)
    assert without["nullspace_drift_max_rad"] > 5.0 * with_term["nullspace_drift_max_rad"]


def test_panda_twist_leaves_a_plastic_rotation_that_stays():
    s, r, m = _run("panda", "twist")
    rot = np.array(m["predicted_final"])[3:]
    # 1 N m for 0.5 s about tool z, C_d,rot = 2.5 N m s/rad: 0.2 rad
    assert np.linalg.norm(rot) == pytest.approx(0.2, rel=1e-9)
    assert np.linalg.norm(np.array(m["final_true"])[3:]) == pytest.approx(0.2, abs=2e-3)
    assert m["final_error_mrad"] < 2.0
    assert m["stay_error_mrad"] < 2.0
    assert m["final_error_mm"] < MM  # the tool does not move while it turns
    assert not m["limit_violation"]


def test_double_pendulum_behaves_like_the_finger():
    """Planar, in gravity: IPL ends at C_d^-1 ∫F dt = (0.05, 0.05) m; nominal does not."""
    _, _, mi = _run("double_pendulum")
    _, _, mn = _run("double_pendulum", controller="nominal")
    assert np.allclose(mi["predicted_final"], [0.05, 0.05])
    assert mi["final_error_mm"] < MM and mi["stay_error_mm"] < MM
    assert mn["final_error_mm"] > 3.0 * mi["final_error_mm"]
    assert mn["max_dev_mm"] > 3.0 * mi["max_dev_mm"]


def test_the_arm_plant_stops_at_the_urdf_joint_limits():
    """The simulator applies the URDF's position limits as stiff stops.

    See :class:`sim.physics.friction.JointLimit`.
    """
    scenario = ArmScenario("ur5", "push")
    _, plant, _ = scenario.build("ipl")
    model = plant.model
    q = np.array(scenario.q0())
    j = 1
    q[j] = model.upperPositionLimit[j] - 0.01
    plant.reset(q)
    tau = np.zeros(model.nv)
    tau[j] = 20.0  # drives joint j into its upper limit
    for _ in range(1000):
        plant.step(tau, np.zeros(3), 1e-3)
    overshoot = plant.q[j] - model.upperPositionLimit[j]
    # it reached the stop and the stop holds it (static deflection (20 N m + gravity) / k)
    assert 0.0 < overshoot < 0.05
    assert abs(plant.dq[j]) < 0.01 and np.isfinite(plant.q).all()
    free = ArmScenario("ur5", "push").build("ipl")[1]
    free.limits = None  # the same push without the stop runs far past the limit
    free.reset(q)
    for _ in range(1000):
        free.step(tau, np.zeros(3), 1e-3)
    assert free.q[j] - model.upperPositionLimit[j] > 0.5
