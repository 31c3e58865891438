"""The paper's Section 5 in simulation and its future work: every "Show" of issue 3.

Each scenario runs once per module (sim.section5.run_scenario); the assertions are on its
metric records, the same numbers `maxwell-sim reproduce` writes to metrics.json. Where a
claim does not hold with the documented physical values (docs/section5.md), the test
states the claim and is marked xfail(strict=True): it fails the suite if the claim ever
starts to hold unnoticed, and is never counted as a pass.
"""

import json

import numpy as np
import pytest

from sim.cli import main
from sim.section5 import run_scenario

_cache = {}


def records(name):
    if name not in _cache:
        _cache[name] = {r["controller"]: r for r in run_scenario(name)[1]}
    return _cache[name]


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


@pytest.mark.xfail(
    strict=True,
    reason="measured: joint 2's stop keeps every controller >= 3.99 mm from the desired end "
    "(geometry), more than half of the task IPL's 6.57 mm; per-joint gains: 5.66 mm "
    "over the whole run, 1.96 mm until the stop (docs/section5.md)",
)
def test_fig12_joint_space_ipl_halves_the_maximum_deviation_over_the_whole_run():
    r = records("fig12")
    assert r["joint"]["max_dev_mm"] <= 0.5 * r["ipl"]["max_dev_mm"]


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


@pytest.mark.xfail(
    strict=True,
    reason="measured: nominal breaks away once and runs off (no velocity reversal while "
    "pushed); the vibration of the paper's Fig. 14a is not reproduced (docs/section5.md)",
)
def test_fig14_nominal_shows_stick_slip_vibration():
    assert records("fig14")["nominal"]["velocity_reversals"] >= 2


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
    assert d["final_q2_deg"] < 0.0  # it came back through the stretch: the other elbow branch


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


def test_joint_limit_wall_with_the_deadband_gains_agrees_within_1mm_with_stiction():
    w = records("joint_limit")["ipl_wall_stiff"]
    assert w["peak_limit_torque_nm"] == 0.0
    assert w["ref_robot_gap_release_mm"] < 1.0 and w["ref_robot_gap_end_mm"] < 1.0


@pytest.mark.xfail(
    strict=True,
    reason="measured: with stiction the robot stops ~4 mm short of the walled reference, "
    "the task IPL's stiction deadband at G_p = 4000 (as in fig12), not windup",
)
def test_joint_limit_wall_reference_and_robot_agree_within_1mm_with_stiction():
    assert records("joint_limit")["ipl_wall"]["ref_robot_gap_release_mm"] < 1.0


# -- Voigt / Maxwell / Zener --------------------------------------------------------------
def test_voigt_returns_and_presses_maxwell_stays_and_relaxes_zener_in_between():
    r = records("voigt_vs_maxwell")
    v, m, z = r["voigt"], r["maxwell"], r["zener"]
    assert v["final_distance_m"] < 2e-3  # back at r_0 (within the stiction deadband)
    assert abs(v["reaction_force_end_n"] - v["K_d_x_hold_n"]) < 0.15 * v["K_d_x_hold_n"]
    assert m["reaction_force_end_n"] < 0.02 and m["final_distance_m"] > 0.01
    assert 0.0 < z["reaction_force_end_n"] < v["reaction_force_end_n"]
    assert z["reaction_force_end_n"] > m["reaction_force_end_n"]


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
    from sim.section5_sensitivity import sensitivity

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
    from sim.friction import finger_friction

    f = finger_friction(0.05)
    assert np.allclose(f.static, [0.045, 0.0105]) and np.allclose(f.coulomb, 0.7 * f.static)
    assert np.allclose(finger_friction().static, [0.09, 0.021])
    with pytest.raises(ValueError, match="static_fraction"):
        finger_friction(1.5)


def test_human_push_rejects_an_unknown_setting():
    from sim.section5 import human_push

    assert human_push(stiffness=800.0).stiffness == 800.0
    with pytest.raises(ValueError, match="changes"):
        human_push(stifness=800.0)
