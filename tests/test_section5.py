"""The paper's Section 5 in simulation and its future work: every "Show" of issue 3.

Each scenario runs once per module (sim.paper.section5.run_scenario); the assertions are on its
metric records, the same numbers `maxwell-sim reproduce` writes to metrics.json. Where a
claim depends on a setting the paper does not give (joint 2's stop in experiment 1, how far
the person pushes, the IPL gains), the test says which setting it uses, and a second test
asserts what the other setting gives and why (docs/section5.md).
"""

import json

import numpy as np
import pytest

from sim.cli import main
from sim.paper.section5 import PUSH, run_scenario

_cache = {}


def results(name):
    """run_scenario(name), once per module: (runs, records)."""
    if name not in _cache:
        _cache[name] = run_scenario(name)
    return _cache[name]


def records(name, scenario=None):
    """The records of run_scenario(name) whose scenario is ``scenario`` (default: name)."""
    want = name if scenario is None else scenario
    return {r["controller"]: r for r in results(name)[1] if r["scenario"] == want}


# -- experiment 1 (Figs. 11, 12) ----------------------------------------------------------
def test_fig12_nominal_moves_less_than_20_percent_of_the_desired_travel():
    r = records("fig12")
    assert r["nominal"]["travel_fraction"] < 0.2
    assert r["ipl"]["travel_fraction"] > 0.8  # IPL moves it


def test_fig12_ipl_path_deviates_because_the_joints_break_away_at_different_times():
    ipl = records("fig12")["ipl"]
    start1, start2 = ipl["joint_start_s"]
    assert start2 - start1 > 0.1  # joint 2 starts > 0.1 s after joint 1
    assert ipl["max_dev_mm"] > 2.0 and ipl["path_dev_mm"] > 2.0


def test_fig12_dry_friction_delays_joint_2_and_adds_to_the_viscous_lag_not_the_static_peak():
    r = records("fig12")
    full, none, coulomb = r["ipl_no_stop"], r["ipl_no_dry_friction"], r["ipl_no_static_peak"]
    assert none["case"] == "virtual_force_no_dry_friction"
    s1, s2 = none["joint_start_s"]
    assert abs(s2 - s1) < 0.01  # without dry friction both joints start at once
    for x in (full, coulomb):  # with it joint 2 starts > 0.1 s after joint 1
        assert x["joint_start_s"][1] - x["joint_start_s"][0] > 0.1
    # dry friction adds to the deviation of the viscous model error (0.02 vs 0.05) ...
    assert full["max_dev_mm"] > 1.3 * none["max_dev_mm"] and none["max_dev_mm"] > 1.0
    # ... through its Coulomb level: the static peak above it changes it by < 5%
    assert coulomb["max_dev_mm"] == pytest.approx(full["max_dev_mm"], rel=0.05)


def test_fig12_joint_space_alone_at_the_papers_gains_reduces_the_deviation_a_little():
    r = records("fig12")
    same = r["joint_paper_gains"]  # joint space, (4000, 520) on both joints
    assert same["path_dev_mm"] < r["ipl"]["path_dev_mm"]
    assert same["max_dev_mm"] < r["ipl"]["max_dev_mm"]
    assert same["max_dev_before_limit_mm"] > 0.5 * r["ipl"]["max_dev_before_limit_mm"]  # only


def test_fig12_joint_space_ipl_with_per_joint_gains_halves_the_deviation_until_the_stop():
    r = records("fig12")
    joint, ipl = r["joint"], r["ipl"]
    assert joint["travel_fraction"] > 0.9
    assert joint["max_dev_before_limit_mm"] <= 0.5 * ipl["max_dev_before_limit_mm"]
    # ... and so does the task-space IPL at the same gain level: the gains do it
    assert r["ipl_stiff"]["max_dev_before_limit_mm"] <= 0.5 * ipl["max_dev_before_limit_mm"]


def test_fig12_joint_2s_stop_puts_the_desired_end_out_of_reach():
    r = records("fig12")
    floor = r["ipl"]["stop_floor_mm"]
    assert floor > 0.5 * r["ipl"]["max_dev_mm"]  # halving over the whole run is impossible
    for kind in ("ipl", "ipl_stiff", "joint", "joint_paper_gains"):
        assert r[kind]["limit_contact_s"] is not None, kind  # every IPL reaches the stop
        assert r[kind]["end_dev_mm"] >= floor - 0.01, kind  # and none gets below the floor


def test_fig12_without_the_stop_joint_space_ipl_halves_the_deviation_over_the_whole_run():
    r = records("fig12")
    joint, ipl = r["joint_no_stop"], r["ipl_no_stop"]
    assert joint["case"] == ipl["case"] == "virtual_force_no_stop"
    assert joint["limit_contact_s"] is None and ipl["limit_contact_s"] is None
    assert joint["travel_fraction"] > 0.95 and ipl["travel_fraction"] > 0.9
    assert joint["max_dev_mm"] <= 0.5 * ipl["max_dev_mm"]  # the whole run, end included
    assert joint["path_dev_mm"] <= 0.5 * ipl["path_dev_mm"]
    # until the stop the runs with and without it are the same
    assert ipl["max_dev_mm"] == pytest.approx(r["ipl"]["max_dev_before_limit_mm"], rel=0.02)


# -- experiment 2 (Figs. 13-16) -----------------------------------------------------------
def test_fig14_ipl_moves_smoothly_with_at_most_half_the_peak_force_until_the_limit():
    r = records("fig14")
    assert r["ipl"]["velocity_reversals"] == 0
    assert r["ipl"]["peak_force_n"] <= 0.5 * r["nominal"]["peak_force_n"]


def test_fig14_ipl_reaches_joint_2s_stop_after_about_25_mm_of_x_travel():
    ipl = records("fig14")["ipl"]
    assert ipl["limit_contact_s"] is not None
    assert 0.02 <= ipl["x_travel_at_limit_m"] <= 0.035
    assert ipl["ref_robot_gap_release_mm"] > 5.0  # the reference runs on: windup (Fig. 16)


def test_fig14_runs_stay_within_the_sensor_range_and_the_friction_solver_converges():
    for kind, rec in {**records("fig14"), **records("joint_limit")}.items():
        assert rec["sensor_clipped_steps"] == 0, kind
        assert rec["friction_unconverged_solves"] == (None if "viscous" in kind else 0), kind


def test_fig16_joint_2_reaches_its_stop_then_y_leaves_the_desired_path():
    f16 = records("fig14", "fig16")["ipl"]
    assert f16["q2_at_limit_deg"] == pytest.approx(f16["q2_limit_deg"], abs=0.5)
    assert f16["min_q2_deg"] > f16["q2_limit_deg"] - 0.5  # the stop holds
    assert f16["y_dev_release_mm"] > 2.0 * f16["y_dev_before_limit_mm"]
    assert f16["ref_robot_gap_release_mm"] > 5.0  # windup


def test_fig14_nominal_without_the_stop_passes_the_stretched_singularity():
    r = records("fig14")
    assert r["nominal_nostop"]["min_sigma_m_per_rad"] < 1e-3
    assert r["nominal"]["min_sigma_m_per_rad"] > 0.02  # with the stop it cannot stretch


def test_fig14_nominal_as_the_paper_ran_it_vibrates_past_the_stretched_configuration():
    r = records("fig14")
    paper, damped = r["nominal_paper"], r["nominal_nostop"]  # no stop; plain vs damped J^+
    assert paper["stretched_s"] is not None and paper["velocity_reversals_run"] >= 20
    assert paper["saturated_fraction"] > 0.05
    assert damped["stretched_s"] is not None and damped["velocity_reversals_run"] <= 2


def test_fig14_pushed_on_to_full_stretch_the_papers_nominal_vibrates_there_bang_bang():
    """Pushed on to full stretch (PUSH_FOLLOW, no stop): who vibrates, and why.

    Reaching the stretch while pushed is the push's doing (the IPL gets there too); the
    vibration is the plain inverse's at the stretch: a bang-bang command. The tip's
    velocity reversals are a chaotic count (2-337 over pushes of 60-70 mm), so only their
    least is asserted.
    """
    r = records("fig14")
    paper, damped, ipl = r["nominal_paper_follow"], r["nominal_follow"], r["ipl_follow"]
    assert paper["push_travel_m"] - PUSH["gap"] > 0.0626  # the pad ends past the stretch
    for x in (paper, damped, ipl):
        assert x["stretched_while_pushed"]
    # before the stretch: stuck until a large force, one sudden breakaway, contact lost
    assert paper["breakaway_force_n"] > 2.0 * ipl["breakaway_force_n"]
    assert paper["stick_slip_cycles_push"] == 1 <= paper["contact_losses_push_before_stretch"]
    assert paper["velocity_reversals_push_before_stretch"] <= 2
    # at the stretch, still pushed: the plain inverse's command jumps between the limits
    assert paper["torque_jumps_push"] >= 100 and paper["saturated_fraction_push"] > 0.2
    assert paper["velocity_reversals_push"] >= 2
    for x in (damped, ipl):  # the damped inverse does not
        assert x["torque_jumps_push"] == 0 and x["velocity_reversals_push"] <= 5


def test_fig14_nominal_with_the_stop_breaks_away_once_and_runs_off():
    """Why the stop's nominal run does not vibrate: one slip carries it past the finger."""
    n = records("fig14")["nominal"]
    assert n["velocity_reversals_push"] == 0 and n["contact_losses_push"] == 1
    assert n["stick_slip_cycles_push"] == 1 and n["breakaway_force_n"] > 2.0
    assert n["max_x_travel_m"] > PUSH["travel"]  # further than the pad ever goes
    assert n["stretched_s"] is None


# -- singularities ------------------------------------------------------------------------
def test_singularity_damped_pseudo_inverse_keeps_the_command_bounded_and_recovers():
    r = records("singularity")
    d, p = r["damped"], r["plain"]
    assert d["min_sigma_m_per_rad"] < 1e-4 and d["finite"]  # it really is stretched
    assert max(d["max_abs_tau_cmd_nm"]) < 1.0
    assert max(p["max_abs_tau_cmd_nm"]) > 1000.0 * max(d["max_abs_tau_cmd_nm"])
    assert d["saturated_fraction"] < 0.1 < p["saturated_fraction"]
    assert d["max_dev_after_mm"] < 3.0  # back on the reference after the push
    assert np.linalg.norm(np.subtract(d["final_true_m"], d["desired_final_m"])) < 1e-3
    assert d["max_joint_speed_recovery_rad_s"] < 20.9  # below the 200 rpm limit
    # smooth where the plain inverse is bang-bang: no applied-torque jumps, few reversals
    assert d["torque_jumps"] == 0 and p["torque_jumps"] > 100
    assert d["velocity_reversals"] <= 20 and 10 * d["velocity_reversals"] < p["velocity_reversals"]
    assert d["max_tip_speed_mps"] < 0.5 * p["max_tip_speed_mps"]
    assert d["final_q2_deg"] < 0.0  # it came back through the stretch: the other elbow branch


def test_singularity_behind_the_safety_guard_full_stretch_within_the_limits_and_smooth():
    from sim.paper.section5 import GUARD_RATE, LIMITS_NM

    g = records("singularity")["damped_guarded"]
    assert g["min_sigma_m_per_rad"] < 1e-4 and g["max_reach_m"] > 0.1249  # fully stretched
    assert g["finite"]
    assert np.all(np.less_equal(g["max_abs_tau_cmd_nm"], LIMITS_NM + 1e-12))  # emitted
    assert np.all(np.less_equal(g["max_torque_step_nm"], GUARD_RATE * 1e-3 + 1e-12))
    assert g["limited_fraction"] < 0.05  # the leash keeps the command mostly unclipped
    assert g["velocity_reversals"] <= 10
    # the reference and the tip agree at the end (no windup) and the elbow keeps its branch
    assert np.linalg.norm(np.subtract(g["final_true_m"], g["desired_final_m"])) < 1e-3
    assert g["final_q2_deg"] > 0.0


def test_singularity_workspace_wall_keeps_the_command_within_the_torque_limits():
    w = records("singularity")["damped_wall"]
    assert w["min_sigma_m_per_rad"] > 0.01  # never in the damped zone
    assert np.all(np.less_equal(w["max_abs_tau_cmd_nm"], [0.9, 0.21]))
    assert w["saturated_fraction"] == 0.0 and w["finite"]
    assert w["final_q2_deg"] > 0.0  # the elbow stays on its branch
    assert np.linalg.norm(np.subtract(w["final_true_m"], w["desired_final_m"])) < 1e-3


# -- joint limits in the reference --------------------------------------------------------
def test_joint_limit_wall_avoids_the_stop_impact_and_the_windup():
    walls = records("joint_limit")
    no_wall = records("fig14")["ipl"]
    assert no_wall["peak_limit_torque_nm"] > 0.1  # without the wall it hits the stop
    for case in ("ipl_wall", "ipl_wall_viscous"):
        assert walls[case]["peak_limit_torque_nm"] == 0.0, case
        assert walls[case]["ref_robot_gap_release_mm"] < 0.25 * no_wall["ref_robot_gap_release_mm"]
    assert walls["ipl_wall_viscous"]["ref_robot_gap_release_mm"] < 1.0
    assert walls["ipl_wall_viscous"]["ref_robot_gap_end_mm"] < 1.0


def test_joint_limit_wall_narrows_the_range_only_by_its_margin():
    from maxwell_control.reference_limits import DEFAULT_MARGIN

    w = records("joint_limit")
    lost = {k: w[k]["min_q2_deg"] - w[k]["q2_limit_deg"] for k in w}
    margin = np.degrees(DEFAULT_MARGIN)
    assert margin - 0.5 < lost["ipl_wall_viscous"] < margin + 0.5  # the robot reaches the wall
    # with stiction the robot stops short of the wall by its deadband, less at higher gains
    assert margin < lost["ipl_wall_stiff"] < lost["ipl_wall"]


def test_joint_limit_wall_with_the_deadband_gains_agrees_within_1mm_with_stiction():
    w = records("joint_limit")["ipl_wall_stiff"]
    assert w["peak_limit_torque_nm"] == 0.0
    assert w["ref_robot_gap_release_mm"] < 1.0 and w["ref_robot_gap_end_mm"] < 1.0


def test_joint_limit_wall_gap_at_the_papers_gains_is_the_stiction_deadband_not_windup():
    """At G_p = 4000 the walled run ends a few mm short; the gap scales as 1 / G_p."""
    from sim.paper.section5 import G_P, deadband_gains, stiff_task_gains

    w = records("joint_limit")
    paper, stiff = (
        w["ipl_wall"]["ref_robot_gap_release_mm"],
        w["ipl_wall_stiff"]["ref_robot_gap_release_mm"],
    )
    # each joint's deadband at the tip at the paper's gains: 1 mm x G_p,i(1 mm) / G_p
    deadband_mm = deadband_gains()[0] / G_P
    assert 0.5 * deadband_mm.min() < paper <= deadband_mm.max()
    ratio = stiff_task_gains()[0] / G_P  # 4.85
    assert paper / stiff == pytest.approx(ratio, rel=0.3)
    assert w["ipl_wall_viscous"]["ref_robot_gap_release_mm"] < 1.0  # without stiction: none


# -- Voigt / Maxwell / Zener --------------------------------------------------------------
def test_voigt_presses_the_held_grip_with_K_d_x_maxwell_relaxes_to_zero_zener_to_K_e_x():
    r = records("voigt_vs_maxwell")
    v, m, z = r["voigt"], r["maxwell"], r["zener"]
    assert v["case"] == "grip_hold_release"
    # during the hold (second half): the grip holds every tip near its 20 mm
    for x in (v, m, z):
        assert 0.5 * x["grip_travel_m"] < x["x_hold_m"] <= 1.05 * x["grip_travel_m"]
    assert v["reaction_force_hold_n"] == pytest.approx(v["K_d_x_hold_n"], rel=0.05)
    assert abs(m["reaction_force_hold_n"]) < 0.02 * v["reaction_force_hold_n"]
    assert max(abs(f) for f in m["reaction_force_hold_range_n"]) < 0.1  # no force left
    assert abs(m["reaction_force_hold_start_n"]) > 2.0 * abs(m["reaction_force_hold_n"])
    assert z["reaction_force_hold_n"] == pytest.approx(z["K_e_x_hold_n"], rel=0.1)
    assert m["reaction_force_hold_n"] < z["reaction_force_hold_n"] < v["reaction_force_hold_n"]


def test_after_the_grip_lets_go_voigt_and_zener_return_maxwell_stays():
    r = records("voigt_vs_maxwell")
    v, m, z = r["voigt"], r["maxwell"], r["zener"]
    assert v["final_distance_m"] < 1e-3 and z["final_distance_m"] < 1e-3  # back at r_0
    assert m["final_distance_m"] == pytest.approx(m["x_hold_m"], abs=1e-3)  # stays
    assert all(x["limit_contact_s"] is None for x in (v, m, z))


def test_with_stiction_the_models_keep_their_order_and_the_ipl_hunts():
    r = records("voigt_vs_maxwell")
    v, m, z = (r[f"{k}_stiction"] for k in ("voigt", "maxwell", "zener"))
    assert abs(m["reaction_force_hold_n"]) < 0.1 * v["reaction_force_hold_n"]
    assert m["reaction_force_hold_n"] < z["reaction_force_hold_n"] < v["reaction_force_hold_n"]
    lo, hi = m["reaction_force_hold_range_n"]
    assert hi - lo > 5.0 * (
        r["maxwell"]["reaction_force_hold_range_n"][1]
        - r["maxwell"]["reaction_force_hold_range_n"][0]
    )  # stick-slip hunting of the IPL under the grip
    assert v["final_distance_m"] < 3e-3 and m["final_distance_m"] > 0.015


# -- impact ---------------------------------------------------------------------------------
def test_impact_maxwell_ipl_keeps_the_displacement_the_peak_is_set_by_the_contact():
    r = records("impact")
    assert r["maxwell_ipl"]["tip_final_along_normal_m"] > 5e-3
    assert abs(r["voigt"]["tip_final_along_normal_m"]) < 1e-3
    paper = [r[k] for k in ("voigt", "maxwell_nominal", "maxwell_ipl")]  # M_d = 0.5 kg
    peaks = [x["peak_force_n"] for x in paper]
    assert max(peaks) - min(peaks) < 0.05 * max(peaks)  # over in 15 ms: same for all three
    assert all(x["rebound_speed_mps"] > 0.5 * x["body_speed_in_mps"] for x in paper)
    light = r["maxwell_ipl_light"]  # M_d = the body's 50 g
    assert light["rebound_speed_mps"] < 0.5 * r["maxwell_ipl"]["rebound_speed_mps"]
    assert light["peak_force_n"] < r["maxwell_ipl"]["peak_force_n"]
    assert light["tip_final_along_normal_m"] > 5e-3


def test_reproduce_writes_section5_records_and_figures(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path), "--only", "impact", "--quiet"]) == 0
    recs = json.loads((tmp_path / "metrics.json").read_text())
    assert {r["scenario"] for r in recs} == {"impact"}
    assert {"peak_force_n", "rebound_speed_mps"} <= recs[0].keys()
    assert (tmp_path / "impact.png").stat().st_size > 10_000


# -- the assumed static friction ----------------------------------------------------------
def test_sensitivity_at_the_documented_friction_reproduces_the_scenario_records():
    from sim.studies.section5_sensitivity import sensitivity

    row = sensitivity(0.10)
    f12 = records("fig12")
    assert row["static_friction_nm"] == pytest.approx([0.09, 0.021])
    assert row["fig12_ipl_max_dev_before_limit_mm"] == pytest.approx(
        f12["ipl"]["max_dev_before_limit_mm"], rel=1e-9
    )
    assert row["fig12_joint_max_dev_before_limit_mm"] == pytest.approx(
        f12["joint"]["max_dev_before_limit_mm"], rel=1e-9
    )
    wall = records("joint_limit")["ipl_wall"]
    assert row["joint_limit_gap_release_mm"] == pytest.approx(
        wall["ref_robot_gap_release_mm"], rel=1e-9
    )


def test_finger_friction_scales_with_the_static_fraction():
    from sim.physics.friction import finger_friction

    f = finger_friction(0.05)
    assert np.allclose(f.static, [0.045, 0.0105]) and np.allclose(f.coulomb, 0.7 * f.static)
    assert np.allclose(finger_friction().static, [0.09, 0.021])
    with pytest.raises(ValueError, match="static_fraction"):
        finger_friction(1.5)


def test_human_push_rejects_an_unknown_setting():
    from sim.paper.section5 import human_push

    assert human_push(stiffness=800.0).stiffness == 800.0
    with pytest.raises(ValueError, match="changes"):
        human_push(stifness=800.0)


def test_follow_sensitivity_at_the_scenarios_push_reproduces_the_fig14_records():
    from sim.paper.section5 import PAD_STIFFNESS, PUSH_FOLLOW
    from sim.studies.section5_sensitivity import follow_sensitivity

    row = follow_sensitivity(PUSH_FOLLOW["travel"], PUSH_FOLLOW["t_push"], PAD_STIFFNESS)
    r = records("fig14")
    follow, ipl = r["nominal_paper_follow"], r["ipl"]
    assert row["paper_reversals_push"] == follow["velocity_reversals_push"]
    assert row["paper_contact_losses_push"] == follow["contact_losses_push"]
    assert row["paper_stretched_while_pushed"] == follow["stretched_while_pushed"]
    assert row["paper_peak_force_n"] == pytest.approx(follow["peak_force_push_n"], rel=1e-12)
    # the task IPL under the same longer push: smooth, and a fraction of the force, until
    # joint 2's stop (fig14's ipl record is for the shorter push)
    assert row["ipl_reversals_until_limit"] == ipl["velocity_reversals"] == 0
    assert row["ipl_peak_force_until_limit_n"] <= 0.5 * row["paper_peak_force_n"]


def test_stick_slip_cycles_counts_rests_of_at_least_five_steps_then_motion():
    from sim.paper.section5 import stick_slip_cycles

    dq = np.zeros((30, 2))
    dq[5:8, 0] = 0.1  # after 5 stuck steps: one
    dq[10:12, 1] = -0.1  # after 2 stuck steps: none
    dq[20:, 0] = 0.1  # after 8 stuck steps: one
    assert stick_slip_cycles(dq) == 2
    assert stick_slip_cycles(dq, min_stick_steps=2) == 3


def test_contact_losses_counts_drops_to_zero():
    from sim.paper.section5 import contact_losses

    assert contact_losses([0.0, 1.0, 2.0, 0.0, 0.0, 0.5, 0.0, 1.0]) == 2
    assert contact_losses([1.0, 1.0]) == 0


def test_every_scenario_the_issue_names_writes_records_with_its_numbers():
    from sim.paper.section5 import SCENARIOS

    need = {
        "fig12": {"travel_fraction", "max_dev_mm", "path_dev_mm", "joint_start_s"},
        "fig14": {"velocity_reversals", "peak_force_n", "stretched_s", "contact_losses_push"},
        "fig16": {"limit_contact_s", "y_dev_release_mm", "ref_robot_gap_release_mm"},
        "singularity": {"max_abs_tau_cmd_nm", "finite", "torque_jumps"},
        "joint_limit": {"peak_limit_torque_nm", "ref_robot_gap_release_mm"},
        "voigt_vs_maxwell": {"reaction_force_end_n", "reaction_force_hold_n", "K_d_x_hold_n"},
        "impact": {"peak_force_n", "rebound_speed_mps", "tip_final_displacement_m"},
    }
    seen = {}
    for name in SCENARIOS:
        for rec in results(name)[1]:
            seen.setdefault(rec["scenario"], set()).update(rec)
            where = (rec["scenario"], rec["controller"])
            assert rec["sensor_clipped_steps"] in (0, None), where  # None: no sensor
            assert rec["friction_unconverged_solves"] in (0, None), where  # None: no stiction
            ik = rec["max_reference_ik_residual_m"]
            assert ik is None or ik < 1e-3, where  # the walled references stay reachable
    for scenario, fields in need.items():
        assert scenario in seen, scenario
        assert fields <= seen[scenario], (scenario, fields - seen[scenario])


def test_the_report_draws_every_section5_figure(tmp_path):
    from sim.paper.section5 import SCENARIOS
    from sim.paper.section5_report import write_figures

    paths = write_figures({name: results(name) for name in SCENARIOS}, tmp_path)
    names = {p.name for p in paths}
    assert names == {
        "fig12.png", "fig14.png", "fig15.png", "fig16.png", "fig14_nominal.png",
        "singularity.png", "joint_limit.png", "voigt_vs_maxwell.png", "impact.png",
    }  # fmt: skip
    for p in paths:
        assert p.stat().st_size > 20_000, p.name  # a drawn figure, not an empty canvas


def test_fig14_claims_hold_with_a_noisy_sensor_and_a_bias_drifts_the_maxwell_tip():
    from sim.studies.section5_sensitivity import sensor_sensitivity

    noisy = sensor_sensitivity(0.03, 0.0)  # seeded
    assert noisy["ipl_reversals"] == 0
    assert noisy["ipl_peak_force_n"] <= 0.5 * noisy["nominal_peak_force_n"]
    clean = records("fig14")["ipl"]["final_true_m"][0]
    biased = sensor_sensitivity(0.0, 0.05)  # a constant +0.05 N is integrated: it flows on
    assert biased["ipl_final_x_m"] > clean + 0.005


def test_the_per_joint_gains_stand_quantised_encoder_readings():
    """G_v dt = 1 on a velocity differenced from a 14-bit motor encoder (N = 50)."""
    from sim.paper.section5 import LIMITS_NM
    from sim.studies.section5_sensitivity import encoder_sensitivity

    ideal, coarse = encoder_sensitivity(None), encoder_sensitivity(1 << 14)
    assert ideal["joint_max_dev_before_limit_mm"] == pytest.approx(
        records("fig12")["joint"]["max_dev_before_limit_mm"], rel=1e-9
    )
    assert coarse["joint_max_dev_before_limit_mm"] == pytest.approx(
        ideal["joint_max_dev_before_limit_mm"], rel=0.05
    )
    assert np.all(np.less(coarse["joint_max_torque_step_nm"], 0.25 * LIMITS_NM))


def test_fig14_draws_desired_x_and_y_in_two_styles_and_fig16_only_the_joints():
    from sim.paper import section5_report

    runs = results("fig14")[0]
    fig = section5_report.fig14(runs)
    for ax in fig.axes:
        # the dash pattern as drawn (matplotlib has no public getter for it)
        dash = {ln.get_label(): ln._dash_pattern for ln in ax.get_lines()}
        assert dash["desired x"] != dash["desired y"] != dash["human pad surface"], dash
    section5_report.plt.close(fig)
    fig = section5_report.fig16(runs)
    (ax,) = fig.axes  # panel (a) would repeat Fig. 14 (b)
    assert "joint" in ax.get_ylabel()
    section5_report.plt.close(fig)
