"""A held object that yields as one plastic body (maxwell_control.grasp), tracked fingertip
tasks (maxwell_control.hand), the stick-slip contacts (sim.world.grasp_contact) and the
grasp study (sim.studies.grasp).

References, none of them the code path under test: Pinocchio's frame acceleration under
ABA (the tracked fingertips' law); closed forms of the spring-anchor friction (stick
stiffness, break-away, hysteresis, no creep below break-away) and of the sensor-gain
bias; the object's rest C_o^-1 ∫w_hat dt recomputed from the logged sensor forces and the
push's impulse.
"""

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import MaxwellModel, ParameterError
from maxwell_control.grasp import (
    GripRegulator,
    ObjectHoldController,
    internal_basis,
    squeeze_shape,
)
from maxwell_control.hand import FingertipTask, MultiFingertipController, TrackedReference
from sim.physics.hand import HandParameters, load_hand
from sim.studies.grasp import (
    CASES,
    GRAVITY,
    OBJECT_MASS,
    OBJECT_MODEL,
    RECORD_KEYS,
    grasp_hand,
    grasp_record,
    push_profile,
    run_case,
    simulate_grasp,
    study_table,
)
from sim.world.grasp_contact import ContactParameters, GraspContacts

C_O = OBJECT_MODEL["C_d"][0]
ROOT = Path(__file__).resolve().parent.parent
PLANAR = dict(M_d=[0.5, 0.5], K_d=[100.0, 100.0], C_d=[2.0, 2.0])


# -- tracked fingertips in the one law -----------------------------------------------
@pytest.mark.parametrize("mixed", [False, True])
def test_tracked_fingertips_accelerate_as_their_references(mixed, rng):
    """ABA under the torque and the fingertip forces: a tracked tip's classical
    acceleration (Pinocchio's frame acceleration) is ddr_c + G_v (dr_c - dr_e) + G_p (r_c -
    r_e); a Maxwell tip beside it still moves as its model."""
    model, tips = load_hand()
    tasks = [FingertipTask(tips[0], None, ("x", "y"), 9000.0, 700.0)]
    tasks.append(FingertipTask(tips[1], MaxwellModel(**PLANAR) if mixed else None))
    c = MultiFingertipController(model, tasks)
    q0 = HandParameters().q_initial()
    c.reset(q0)
    data = model.createData()
    checked = 0
    while checked < 4:  # states outside the damping zone (there the law is damped)
        q = q0 + rng.normal(scale=0.3, size=6)
        dq = rng.normal(scale=0.5, size=6)
        forces = {t.frame: rng.normal(scale=0.3, size=2) for t in tasks}
        refs = {}
        for t in tasks:
            if t.tracked:
                r, dr, ddr = (rng.normal(scale=s, size=2) for s in (0.01, 0.1, 1.0))
                c.set_reference(t.frame, r, dr, ddr)
                refs[t.frame] = (r, dr, ddr)
        before = {t.frame: c.reference(t.frame) for t in tasks}
        tau = c.step(q, dq, forces)
        out = c.last_step
        if out.lambda2 > 0.0:
            continue
        checked += 1
        ext = tau - model.damping * dq
        for t in tasks:
            J6 = pin.computeFrameJacobian(
                model, data, q, model.getFrameId(t.frame), pin.LOCAL_WORLD_ALIGNED
            )
            ext = ext + J6[:2].T @ forces[t.frame]
        ddq = pin.aba(model, model.createData(), q, dq, ext)
        pin.forwardKinematics(model, data, q, dq, ddq)
        for i, t in enumerate(tasks):
            fid = model.getFrameId(t.frame)
            pin.updateFramePlacements(model, data)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            r_e, dr_e = out.r_e[i], out.dr_e[i]
            if t.tracked:
                r, dr, ddr = refs[t.frame]
                expect = ddr + t.G_v @ (dr - dr_e) + t.G_p @ (r - r_e)
                assert np.all(out.terms.fingertips[t.frame].ve == 0.0)
            else:
                d, ref, F = t.deformation, before[t.frame], forces[t.frame]
                expect = d.M_d_inv @ (
                    F + d.elastic_force(r_e, dr_e) + d.plastic_force(ref.internal)
                )
                expect = expect + t.G_v @ (ref.dx - dr_e) + t.G_p @ (ref.x - r_e)
            assert np.allclose(
                acc.linear[:2], expect, rtol=0, atol=1e-8 * max(1, np.abs(expect).max())
            )


def test_a_tracked_reference_moves_on_with_its_acceleration_held():
    model, tips = load_hand()
    c = MultiFingertipController(model, [FingertipTask(tips[0], None)])
    q0 = HandParameters().q_initial()
    c.reset(q0)
    assert isinstance(c.reference(tips[0]), TrackedReference)
    r, dr, ddr = np.array([0.01, -0.02]), np.array([0.3, 0.1]), np.array([-2.0, 5.0])
    c.set_reference(tips[0], r, dr, ddr)
    c.step(q0, np.zeros(6), {tips[0]: [0.1, 0.2]})
    ref = c.reference(tips[0])
    h = 1e-3
    assert np.allclose(ref.x, r + h * dr + 0.5 * h * h * ddr, rtol=0, atol=1e-15)
    assert np.allclose(ref.dx, dr + h * ddr, rtol=0, atol=1e-15)
    assert np.allclose(ref.impulse, [1e-4, 2e-4], rtol=0, atol=1e-16)


def test_tracked_task_errors():
    model, tips = load_hand()
    with pytest.raises(ParameterError) as e:
        MultiFingertipController(model, [FingertipTask(tips[0], None)], ipl=False)
    assert e.value.name == "ipl"
    with pytest.raises(ParameterError) as e:
        MultiFingertipController(model, [FingertipTask(tips[0], None, G_v=2500.0)])
    assert e.value.name == "G_v"
    c = MultiFingertipController(
        model, [FingertipTask(tips[0], None), FingertipTask(tips[1], MaxwellModel(**PLANAR))]
    )
    c.reset(HandParameters().q_initial())
    with pytest.raises(ParameterError, match="deformation model"):
        c.set_reference(tips[1], [0.0, 0.0])
    with pytest.raises(ParameterError, match="tracked"):
        c.predicted_rest_world(tips[0])
    with pytest.raises(ParameterError) as e:
        c.set_reference(tips[0], [0.0, 0.0, 0.0])
    assert e.value.name == "r_c"
    with pytest.raises(ParameterError):
        c.set_reference(tips[0], [0.0, np.nan])


# -- the stick-slip contact: closed forms --------------------------------------------
def _contact(**kw):
    p = ContactParameters(**{"k_n": 1e4, "c_n": 0.0, "k_t": 2e4, "c_t": 0.0, "mu": 0.5, **kw})
    return p, GraspContacts(1, p, 0.02, 0.02, (0.0, 0.0, 0.0))


def test_stick_stiffness_breakaway_and_hysteresis():
    """A tip pressed 0.1 mm in (f_n = k_n delta = 1 N) and moved tangentially by s: the
    force is -k_t s while k_t |s| <= mu f_n (stick), then mu f_n (slip); moving back by b
    after slipping, mu f_n - k_t b (it sticks at once: a hysteresis of width 2 mu f_n / k_t)."""
    p, w = _contact()
    delta = 1e-4
    fn = p.k_n * delta
    assert p.breakaway_force(fn) == pytest.approx(0.5)
    x0 = -(0.02 - delta)
    path = np.concatenate([np.linspace(0, 40e-6, 41), np.linspace(40e-6, 20e-6, 21)[1:]])
    forces = []
    for s in path:
        cf = w.evaluate(np.array([[x0, s, 0.0]]), np.zeros((1, 3)))
        w.commit(cf)
        forces.append(cf)
    ft = np.array([f.tangential_n[0] for f in forces])
    fns = np.array([f.normal_n[0] for f in forces])
    assert np.allclose(fns, fn, rtol=1e-3)
    s_break = p.mu * fn / p.k_t  # 25 um
    up = path[:41]
    expect = np.where(up <= s_break, p.k_t * up, p.mu * fns[:41])
    assert np.allclose(ft[:41], expect, rtol=0, atol=2e-6)
    assert all(f.on_tips_world[0, 1] < 0 for f in forces[1:41])  # against the motion
    assert not any(f.slipping[0] for f in forces[: int(s_break / 1e-6)])
    assert all(f.slipping[0] for f in forces[int(s_break / 1e-6) + 1 : 41])
    back = 40e-6 - path[41:]
    assert np.allclose(ft[41:], p.mu * fns[40] - p.k_t * back, rtol=0, atol=1e-4)
    assert not any(f.slipping[0] for f in forces[41:])
    assert p.stick_stretch(0.2) == pytest.approx(1e-5)


def test_no_creep_below_breakaway_and_sliding_above():
    """The object pressed on a fixed tip by (P_n, P_t): below break-away (P_t < mu P_n)
    after it is pressed on, it comes to rest at the closed-form stretch (P_n / k_n,
    P_t / k_t) and does not drift
    (a velocity-regularised friction would creep at P_t / c); above, it slides on."""
    for P_t, sticks in ((0.3, True), (0.7, False)):
        p, w = _contact(c_n=2.0, c_t=2.0)
        w = GraspContacts(1, p, 0.02, 0.02, (0.0, 0.0, 0.0))
        tip = np.array([[-0.02, 0.0, 0.0]])
        h = 1e-4
        ys = []
        for k in range(25000):  # pressed onto the tip (at -x), then sheared (a 0.5 s ramp)
            push = np.array([-1.0, P_t * min(1.0, max(0.0, k / 5000 - 1.0)), 0.0])
            cf = w.evaluate(tip, np.zeros((1, 3)))
            w.advance(h, cf, push)
            ys.append(w.p[1])
        ys = np.array(ys)
        if sticks:
            assert w.p[0] == pytest.approx(-1.0 / p.k_n, rel=1e-2)
            assert ys[-1] == pytest.approx(P_t / p.k_t, rel=1e-2)
            assert abs(ys[-1] - ys[-5000]) < 1e-12  # no creep over the last 0.5 s
            assert not w.evaluate(tip, np.zeros((1, 3))).slipping[0]
        else:
            assert ys[-1] > 0.1  # slides: (P_t - mu P_n) / m_o = 10 m/s^2 for 2 s


def test_the_normal_contact_pushes_never_pulls():
    p, w = _contact(c_n=50.0)
    cf = w.evaluate(np.array([[-0.021, 0.0, 0.0]]), np.zeros((1, 3)))
    assert np.all(cf.on_tips_world == 0.0)
    cf = w.evaluate(np.array([[-0.01999, 0.0, 0.0]]), np.array([[-1.0, 0.0, 0.0]]))
    assert cf.normal_n[0] == 0.0  # separating fast: the damper would pull, it does not


# -- the object-level controller -----------------------------------------------------
def test_internal_basis_and_squeeze_shape():
    for n, d in ((2, 2), (3, 2), (4, 3)):
        V = internal_basis(n, d)
        assert V.shape == (n * d, d * (n - 1))
        assert np.allclose(np.tile(np.eye(d), (1, n)) @ V, 0.0, atol=1e-12)
        assert np.allclose(V.T @ V, np.eye(d * (n - 1)), atol=1e-12)
    assert np.allclose(squeeze_shape(np.array([[1.0, 0.0], [-1.0, 0.0]])), [1.0, 1.0])
    three = -np.array([[np.cos(a), np.sin(a)] for a in (0.3, 0.3 + 2.0944, 0.3 + 4.1888)])
    assert np.allclose(squeeze_shape(three), [1.0, 1.0, 1.0], atol=1e-4)
    # 1:2 shape: nu_1 + nu_2 + 2 nu_3 = 0 for these
    shape = squeeze_shape(np.array([[0.6, 0.8], [0.6, -0.8], [-0.6, 0.0]]) / [[1], [1], [0.6]])
    assert np.allclose(shape, [1.0, 1.0, 1.2])
    with pytest.raises(ParameterError, match="independent"):
        squeeze_shape(np.array([[1.0, 0.0], [0.0, 1.0]]))
    with pytest.raises(ParameterError, match="every contact"):
        squeeze_shape(np.array([[1.0, 0.0], [1.0, 0.0]]))


def _hold(n=2, grip=None, weight=None):
    params, normals = grasp_hand(n, 5e-5)
    model, tips = load_hand(params)
    c = ObjectHoldController(
        model, tips, normals, MaxwellModel(**OBJECT_MODEL), grip, object_weight_world=weight
    )
    return c, params.q_initial(), tips, normals


def test_the_object_model_integrates_the_summed_forces_less_weight_and_tare():
    """Held forces F_i: after n steps C_o^-1 ∫w_hat dt = n dt (sum F_i - w_g - tare) / C_o."""
    weight = np.array([0.0, -0.05])
    c, q0, tips, normals = _hold(weight=weight)
    grip = {f: -0.5 * nu for f, nu in zip(tips, normals, strict=True)}
    forces = {tips[0]: grip[tips[0]] + [0.02, 0.01], tips[1]: grip[tips[1]] + [0.01, -0.03]}
    c.reset(q0)
    for _ in range(10):
        c.step(q0, np.zeros(4), forces)
    w = np.array([0.03, -0.02]) - weight
    assert np.allclose(c.wrench_estimate_world, w, rtol=0, atol=1e-15)
    assert np.allclose(c.predicted_object_rest_world(), 10 * 1e-3 * w / C_O, rtol=1e-12)
    c.reset(q0, forces, tare=True)
    c.step(q0, np.zeros(4), forces)
    assert np.allclose(c.wrench_estimate_world, 0.0, atol=1e-15)
    with pytest.raises(ParameterError, match="tare"):
        c.reset(q0, None, tare=True)
    with pytest.raises(ParameterError) as e:
        c.step(q0, np.zeros(4), {"nope": [0.0, 0.0]})
    assert e.value.name == "forces_world"


def test_grip_target_closed_form():
    """Two opposed tips (nu = +-x), a load L = sum F_i: each tip carries L / 2; the grip
    keeps both at least grip_floor deep and |L_y| / 2 within mu_hat / safety of it."""
    g = GripRegulator(grip_n=0.5, grip_floor_n=0.25, grip_max_n=1.5, mu_estimate=0.4, safety=1.5)
    c, q0, tips, normals = _hold(grip=g)
    for L in ([0.0, 0.0], [0.6, 0.0], [0.0, 0.5], [0.2, 0.3], [0.0, 3.0]):
        L = np.array(L)
        F = -0.5 * normals + L / 2
        state = c.grip_target(F)
        need = max(0.25, 1.5 * abs(L[1]) / 2 / 0.4) + abs(L[0]) / 2
        assert state.grip_target_n == pytest.approx(min(max(0.5, need), 1.5), abs=1e-12)
        assert state.grip_required_n == pytest.approx(need, abs=1e-12)
        assert state.saturated == (need > 1.5)  # [0, 3]: 5.6 N needed, 1.5 N held
        assert np.allclose(state.normal_forces_n, 0.5 - normals @ (L / 2))
    assert GripRegulator().max_contact_stiffness(1e-3) == pytest.approx(2e5)


def test_object_controller_errors():
    params, normals = grasp_hand(2, 5e-5)
    model, tips = load_hand(params)
    m = MaxwellModel(**OBJECT_MODEL)
    with pytest.raises(ParameterError) as e:
        ObjectHoldController(model, tips[:1], normals[:1], m)
    assert e.value.name == "frames"
    with pytest.raises(ParameterError) as e:
        ObjectHoldController(model, tips, normals[:1], m)
    assert e.value.name == "normals_world"
    with pytest.raises(ParameterError) as e:
        ObjectHoldController(model, tips, normals, MaxwellModel(1.0, 1.0, 1.0, dim=3))
    assert e.value.name == "object_model"
    with pytest.raises(ParameterError) as e:
        ObjectHoldController(model, tips, normals, m, task_rows=("x", "rz"))
    assert e.value.name == "task_rows"
    with pytest.raises(ParameterError):
        ObjectHoldController(model, tips, normals, m).step(params.q_initial(), np.zeros(4), {})
    with pytest.raises(ParameterError) as e:
        GripRegulator(grip_floor_n=0.6)
    assert e.value.name == "grip_floor_n"


# -- the closed loop -----------------------------------------------------------------
@pytest.fixture(scope="module")
def held():
    """The four pushes (2 and 3 fingertips, along and across), 0.2 N for 0.5 s."""
    return {
        (n, d): simulate_grasp("object", n, push_profile(d), 1.4)
        for n in (2, 3)
        for d in ("along", "across")
    }


def test_the_loops_period_is_the_controllers():
    """At dt = 0.5 ms the object still ends at the push's impulse / C_o = 25 mm (the
    controllers ran at their 1 ms default while the loop stepped 0.5 ms: twice that); at
    2 ms the default G_v = 1000 1/s is refused by the controller (dt G_v = 2), not run at
    1 ms."""
    r = simulate_grasp("object", 2, push_profile("along"), 1.4, dt=5e-4)
    assert r.dt == 5e-4
    assert np.linalg.norm(r.displacement_world()[-1] - [0.025, 0.0]) <= 0.5e-3
    with pytest.raises(ParameterError) as e:
        simulate_grasp("object", 2, None, 0.01, dt=2e-3)
    assert e.value.name == "G_v"


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("direction", ["along", "across"])
def test_the_object_ends_at_c_o_inverse_integral_of_w_hat_and_stays(held, n, direction):
    """End position within 0.5 mm of C_o^-1 ∫w_hat dt from the logged sensor forces (and
    of the push's impulse / C_o = 25 mm along the push), still within 0.5 mm over the
    last 0.3 s; the grip within [0.3, 0.7] N during the push, 0.5 N +- 5 mN at the end."""
    r = held[(n, direction)]
    w = r.measured_world.sum(axis=1)  # ideal sensors, no tare
    target = w.sum(axis=0) * r.dt / C_O
    axis = 0 if direction == "along" else 1
    push = np.zeros(2)
    push[axis] = 0.025
    d = r.displacement_world()
    assert np.linalg.norm(d[-1] - target) <= 0.5e-3
    assert np.linalg.norm(target - push) <= 0.05e-3
    assert np.linalg.norm(d[-1] - push) <= 0.5e-3
    tail = r.t >= r.t[-1] - 0.3
    assert np.linalg.norm(d[tail] - d[-1], axis=1).max() <= 0.5e-3
    assert 0.3 <= r.normal_n.min() and r.normal_n.max() <= 0.7
    assert np.allclose(r.normal_n[-1], 0.5, atol=5e-3)
    assert not r.saturated.any()


#: The cases the tests below run at their own durations (the naive_offset runs, 3 s
#: each, are checked at short durations instead).
RUN = (
    "2f_along_k1e3",
    "2f_along_k1e5",
    "3f_across_k1e5",
    "2f_across_0.5N_cone",
    "2f_across_0.5N_no_cone",
    "2f_gain2pct_no_tare",
    "2f_gain2pct_tare",
    "2f_weight_none",
    "2f_weight_known",
    "2f_weight_tare",
    "2f_naive",
    "3f_naive",
)


@pytest.fixture(scope="module")
def records(held):
    out = {name: run_case(name) for name in RUN}
    for (n, d), r in held.items():
        name = f"{n}f_{d}"
        out[name] = grasp_record(name, CASES[name], r, push_profile(d))
    return out


def test_a_stiff_and_a_soft_contact_both_hold(records):
    for name, k in (("2f_along_k1e3", 1e3), ("2f_along_k1e5", 1e5), ("3f_across_k1e5", 1e5)):
        rec = records[name]
        assert rec["contact_stiffness_n_per_m"] == k
        end = rec["object_end_x_mm"] if "along" in name else rec["object_end_y_mm"]
        assert rec["end_error_mm"] <= 0.5 and abs(end - 25.0) <= 0.5
        assert rec["grip_min_n"] >= 0.3 and rec["grip_lost_s"] is None


def test_the_documented_contact_stiffness_range_is_the_one_these_runs_hold(records):
    """No argument of the library sets the contact stiffness (the simulator's), so the
    grasp module documents it as unchecked, with the range of k_c held here: the smallest
    and largest k_c of the pushes above (2f/3f along/across, the k1e3, k1e5 cases), per
    number of fingertips, each of which holds the object."""
    import inspect

    import maxwell_control.grasp as grasp

    for cls in (grasp.ObjectHoldController, grasp.GripRegulator):
        assert not [p for p in inspect.signature(cls).parameters if "stiff" in p], cls
    doc = " ".join(grasp.__doc__.split())
    m = re.search(
        r"for k_c from (\S+) to (\S+) N/m with 2 fingertips and from (\S+) to (\S+) N/m "
        r"with 3\.",
        doc,
    )
    assert m, "the grasp module does not state the tested k_c range"
    pushes = [r for n, r in records.items() if re.fullmatch(r"\df_(along|across)(_k1e\d)?", n)]
    for n, (lo, hi) in zip((2, 3), (m.group(1, 2), m.group(3, 4)), strict=True):
        ks = [r["contact_stiffness_n_per_m"] for r in pushes if r["n_fingers"] == n]
        assert (min(ks), max(ks)) == (float(lo), float(hi)), n
    for r in pushes:
        assert r["end_error_mm"] <= 0.5 and r["grip_lost_s"] is None, r["case"]


def test_the_grip_follows_the_friction_cone(records):
    """0.5 N across two tips for 0.2 s: 0.25 N tangential per tip, exactly the cone of
    mu = 0.5 at the 0.5 N grip. With the adaptation (mu_hat = 0.4, safety 1.5) the grip
    rises to about 1.5 * 0.25 / 0.4 = 0.94 N and the object ends at C_o^-1 ∫w_hat dt;
    without it the grasp is lost."""
    on, off = records["2f_across_0.5N_cone"], records["2f_across_0.5N_no_cone"]
    assert 0.9 <= on["grip_target_max_n"] <= 1.5
    assert on["end_error_mm"] <= 0.5 and on["grip_lost_s"] is None
    assert abs(on["object_end_y_mm"] - 25.0) <= 0.5
    assert off["grip_target_max_n"] == 0.5 and off["grip_lost_s"] is not None


def test_a_sensor_gain_mismatch_creeps_unless_tared(records):
    """Sensor 1 reads 2% high: under the 0.5 N grip the sum reads eps g = 0.01 N, a creep
    of eps g / C_o = 2.5 mm/s; a tare at reset leaves the residual of the regulator's
    redistribution, g eps^2 / ((2 + eps) C_o) = 0.025 mm/s (closed forms)."""
    eps, g = 0.02, 0.5
    bare, tared = records["2f_gain2pct_no_tare"], records["2f_gain2pct_tare"]
    assert bare["creep_rate_mm_s"] == pytest.approx(1e3 * eps * g / C_O, rel=0.05)
    assert tared["creep_rate_mm_s"] == pytest.approx(1e3 * g * eps**2 / (2 + eps) / C_O, rel=0.2)


def test_the_weight_is_compensated_or_tared_or_it_creeps(records):
    """The hand's plane vertical: the 20 g object's weight, carried by the friction,
    reads as a load m_o g; not compensated, the object sinks at m_o g / C_o = 49 mm/s."""
    none = records["2f_weight_none"]
    assert none["creep_rate_mm_s"] == pytest.approx(1e3 * OBJECT_MASS * GRAVITY / C_O, rel=0.03)
    assert none["object_end_y_mm"] < -10.0
    for name in ("2f_weight_known", "2f_weight_tare"):
        rec = records[name]
        assert rec["creep_rate_mm_s"] <= 0.05 and abs(rec["object_end_y_mm"]) <= 0.05, name
        assert rec["slip_fraction"] == 0.0 and rec["grip_min_n"] >= 0.45


def test_the_naive_per_fingertip_hand_loses_the_object(records):
    """One Maxwell model per fingertip yields to the grip itself: every contact of the
    0.5 N preload is open within 20 ms; pushed, the object ends far from where the
    object's model would put it."""
    for case in ("2f_naive", "3f_naive"):
        rec = records[case]
        assert rec["grip_lost_s"] is not None and rec["grip_lost_s"] < 0.02, rec
        assert rec["end_error_mm"] > 10.0


def test_the_naive_hand_fed_force_less_grip_loses_a_stiff_contact():
    """Each fingertip's model fed F_i - F_grip,i: at k_c = 1e5 N/m the squeeze mode
    throws the contacts open within 10 ms."""
    r = simulate_grasp(
        "naive_offset", 2, push_profile("along"), 0.05, ContactParameters(k_n=1e5, k_t=1e5)
    )
    lost = np.flatnonzero(r.normal_n.max(axis=1) <= 0.0)
    assert lost.size and r.t[lost[0]] < 0.01
    ok = simulate_grasp(
        "object", 2, push_profile("along"), 0.05, ContactParameters(k_n=1e5, k_t=1e5)
    )
    assert ok.normal_n.min() > 0.3  # the object-level hold on the same contact


def test_docs_hand_table_rows_are_these_runs(records):
    """Every run above is a row of the table in docs/hand.md (python -m sim.studies.grasp)."""
    text = (ROOT / "docs" / "hand.md").read_text()
    for rec in records.values():
        row = study_table([rec]).splitlines()[-1]
        assert row in text, f"refresh docs/hand.md (python -m sim.studies.grasp): {row}"


def test_records_carry_exactly_the_documented_keys():
    c = CASES["2f_naive"]
    r = simulate_grasp("naive", 2, None, 0.01)
    rec = grasp_record("2f_naive", c, r, None)
    assert set(rec) == set(RECORD_KEYS)
    suffix_unit = (("_mm_s", "mm/s"), ("_n_per_m", "N/m"), ("_mm", "mm"), ("_n", "N"), ("_s", "s"))
    for key, (kind, unit, meaning) in RECORD_KEYS.items():
        assert meaning
        expect = next((u for suf, u in suffix_unit if key.endswith(suf)), "")
        assert unit == expect, key
        if kind == "string":
            assert isinstance(rec[key], str)
        elif rec[key] is not None:
            assert isinstance(rec[key], int | float) and np.isfinite(rec[key]), key


def test_an_object_model_rk4_cannot_integrate_is_named_and_a_bad_step_changes_nothing():
    params, normals = grasp_hand(2, 5e-5)
    model, tips = load_hand(params)
    with pytest.raises(ParameterError) as e:  # RK4's radius at dt = 1 ms: about 2.5e6
        ObjectHoldController(model, tips, normals, MaxwellModel(1e-4, 1e5, 1.0, dim=2))
    assert e.value.name == "object_model"
    c = ObjectHoldController(model, tips, normals, MaxwellModel(**OBJECT_MODEL))
    q0 = params.q_initial()
    c.reset(q0)
    before = [c.hand.reference(t) for t in tips]
    with pytest.raises(ParameterError) as e:
        c.step(q0, np.full(model.nv, np.nan), {tips[0]: [0.1, 0.0]})
    assert e.value.name == "dq"
    after = [c.hand.reference(t) for t in tips]
    for a, b in zip(before, after, strict=True):
        assert np.array_equal(a.x, b.x) and np.array_equal(a.dx, b.dx)
        assert np.array_equal(a.ddx, b.ddx)


def test_bad_grip_settings_and_normals_are_named():
    for v in ("abc", None, [1.0, 2.0], 0.5, float("inf")):
        with pytest.raises(ParameterError) as e:
            GripRegulator(safety=v)
        assert e.value.name == "safety"
    params, normals = grasp_hand(2, 5e-5)
    model, tips = load_hand(params)
    with pytest.raises(ParameterError) as e:
        ObjectHoldController(model, tips, [["a", "b"], [1.0, 0.0]], MaxwellModel(**OBJECT_MODEL))
    assert e.value.name == "normals_world"
