"""The benchmark script runs and writes what it prints (a smoke run; no speed asserted)."""

import json

from benchmarks.run import main, stats_us, time_calls


def test_stats_are_in_microseconds_and_ordered():
    st = stats_us(time_calls(sum, ((1, 2, 3),), n=500, warmup=10))
    assert st["n"] == 500
    assert 0.0 < st["min_us"] <= st["median_us"] <= st["p99_us"]


def test_quick_run_writes_every_group_it_prints(tmp_path, capsys):
    path = tmp_path / "b" / "bench.json"
    groups = ["control", "rk4", "plant", "closed_loop", "sweep"]
    assert main(["--quick", "--only", *groups, "--json", str(path)]) == 0
    out = capsys.readouterr().out
    data = json.loads(path.read_text())
    assert out.startswith("machine: ") and data["machine"]["cores"] >= 1
    assert data["machine"]["pinocchio"] in out and data["machine"]["numpy"] in out
    for key in (
        "control_finger_nominal",
        "control_finger_ipl",
        "rk4_textbook",
        "plant_substep_force",
        "plant_substep_trap_force",
        "plant_substep_trap_noforce",
    ):
        assert data[key]["median_us"] > 0 and data[key]["p99_us"] >= data[key]["median_us"]
    for key in ("control_ur5_3d", "control_panda_6d"):  # measured, or the reason it is not
        assert ("median_us" in data[key]) or ("not available yet" in out and data[key]["reason"])
    assert data["closed_loop_fig5_ipl"]["median_ms_per_sim_s"] > 0
    sw = data["sweep"]
    assert len(sw["wall_s_1_worker"]) == len(sw["wall_s_2_workers"]) == 1
    assert sw["speedup_median"] > 0 and "speedup 2 vs 1" in out
    assert "reproduce" not in data  # not asked for


def test_the_lean_laws_give_the_controllers_torque():
    """benchmarks.lean measures the law alone; it must be the same law: at seeded states
    (forces on every row; the Panda's pose task with its reference set to random states,
    the Allegro's four fingertips with theirs at rest after the reset; both redundant) its
    torque equals the controller's step to round-off (``atol = 1e-12 max(1, max|tau|)``)."""
    import numpy as np

    from benchmarks.hand import allegro_case
    from benchmarks.lean import lean_hand_law, lean_single_law
    from benchmarks.run import panda_case
    from maxwell_control.deformation import ReferenceState

    rng = np.random.default_rng(7)
    ctrl, q0, _, _ = panda_case()
    ctrl.reset(q0)
    law = lean_single_law(ctrl, q0)
    for _ in range(6):
        q, dq, F = q0 + rng.normal(scale=0.1, size=7), rng.normal(size=7), rng.normal(size=6)
        ref = ReferenceState(*(rng.normal(scale=s, size=6) for s in (0.01, 0.1, 0.1, 0.1)))
        ctrl.reset(q0)
        ctrl.set_reference(ref)
        tau = ctrl.step(q, dq, F)
        lean = law(q, dq, F, ref.x, ref.dx, ref.internal, np.zeros(3))
        assert np.abs(tau - lean).max() <= 1e-12 * max(1.0, np.abs(tau).max())
        assert np.abs(ctrl.terms.ns).max() > 0.0 and np.abs(ctrl.terms.pl).max() > 0.0
    hand, c, _, _, _ = allegro_case()
    law = lean_hand_law(c, hand.q0)
    for _ in range(4):
        q = hand.q0 + rng.normal(scale=0.05, size=hand.model.nq)
        dq = rng.normal(scale=0.3, size=hand.model.nv)
        forces = {f: rng.normal(scale=0.1, size=3) for f in c.frames}
        c.reset(hand.q0)
        tau = c.step(q, dq, forces)
        F, z = np.concatenate([forces[f] for f in c.frames]), np.zeros(c.task_dim)
        assert np.abs(tau - law(q, dq, F, z, z, z)).max() <= 1e-12 * max(1.0, np.abs(tau).max())
