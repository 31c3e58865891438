"""The closed loop's log and its .npz round trip."""

import numpy as np
import pytest

from maxwell_control import ParameterError
from sim.loop.runner import SimulationResult
from sim.paper.section4 import get_scenario


@pytest.fixture(scope="module")
def short_run():
    s = get_scenario("fig5/friction")
    ctrl, plant = s.build("ipl")
    from sim.loop.runner import simulate

    return simulate(ctrl, plant, s.force, 0.8, np.array(s.q0), meta={"case": "short"})


def test_log_shapes_and_contents(short_run):
    r = short_run
    n = 800
    assert r.t.shape == (n,) and np.isclose(r.t[1] - r.t[0], 1e-3)
    assert (
        r.q.shape == (n, 2) and r.r_c_world.shape == (n, 2) and r.r_tip_true_world.shape == (n, 3)
    )
    assert np.allclose(r.tau, r.tau_nc + r.tau_ve + r.tau_in + r.tau_pl)
    assert np.allclose(r.force_world[:500], 0.2) and np.allclose(r.force_world[500:], 0.0)
    assert np.allclose(r.impulse_world[-1], 0.1)
    assert np.allclose(r.r_c_world[0], 0.0) and np.all(r.r_c_world[-1] > 0.01)
    assert r.saturated_fraction == 0.0
    assert r.meta["case"] == "short" and r.meta["ipl"] is True


@pytest.mark.parametrize("controller", ["nominal", "ipl"])
def test_logged_terms_and_reference_are_those_of_each_step(controller):
    """The Section 4 loop forms the finger's terms after the loop and splits the reference
    state from one block: the log must hold, bitwise, what the controller gives step by
    step (a hand-written loop of the same data flow, reading the terms after each step)."""
    s = get_scenario("fig8/sequential")  # forces along y, then x: every term moves
    ctrl, plant = s.build(controller)
    from sim.loop.runner import simulate

    r = simulate(ctrl, plant, s.force, 1.2, np.array(s.q0))
    ctrl, plant = s.build(controller)
    plant.reset(np.array(s.q0))
    ctrl.reset(plant.q)
    for k in range(len(r.t)):
        f_world = s.force(k * 1e-3)
        assert np.array_equal(r.r_c_world[k], ctrl.r_c_world)
        assert np.array_equal(r.dr_c_world[k], ctrl.dr_c_world)
        assert np.array_equal(r.impulse_world[k], ctrl.reference.impulse)
        tau = ctrl.step(plant.q, plant.dq, f_world[:2])
        t = ctrl.terms
        for name, term in (("tau_nc", t.nc), ("tau_ve", t.ve), ("tau_in", t.in_), ("tau_pl", t.pl)):
            assert np.array_equal(getattr(r, name)[k], term), (k, name)
        assert np.array_equal(r.tau[k], tau)
        plant.step(tau, f_world, 1e-3)
    assert np.abs(r.tau_ve).max() > 0 and np.abs(r.tau_pl).max() > 0


def test_save_and_load_round_trip(short_run, tmp_path):
    path = short_run.save(tmp_path / "run.npz")
    loaded = SimulationResult.load(path)
    for name in ("t", "q", "tau_pl", "r_c_world", "saturated"):
        assert np.array_equal(getattr(loaded, name), getattr(short_run, name))
    assert loaded.meta == short_run.meta
    with np.load(path, allow_pickle=False) as z:  # no pickles inside
        assert "meta_json" in z.files


def test_loading_a_foreign_file_is_a_clear_error(tmp_path):
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ParameterError, match="not a simulation result"):
        SimulationResult.load(tmp_path / "other.npz")
