"""Scenarios for any named robot (``maxwell_control.robots``): a push, a twist.

The true robot is the robot's model with an assumed viscous friction (``true_friction``,
N m s/rad: the URDFs give none or almost none); the controller's model carries the
scenario's errors (``sim.physics.arm_errors``). Gravity acts on both (Pinocchio's default,
-9.81 m/s^2 along world z): the controller's h includes it, the plant's ABA applies it.

Scenarios (the force acts at the end-effector frame, world axes, from ``t_start`` to
``t_end``; ``tool z`` is the end-effector frame's z axis at the start):

- ``push``: a force along tool z (UR5, Panda: 5 N for 0.5 s) or, on the planar robots,
  the paper's 0.2 N on each task axis for 0.5 s.
- ``twist`` (pose tasks only): a torque about tool z (Panda: 1 N m for 0.5 s).

Target models (diagonals; *assumptions* chosen for a well-damped reference that
settles in well under a second): translational M_d = 2 kg, K_d = 2000 N/m, C_d = 50 N s/m
(a 5 N, 0.5 s push leaves 0.05 m); rotational M_d = 0.05 kg m^2, K_d = 250 N m/rad,
C_d = 2.5 N m s/rad (a 1 N m, 0.5 s twist leaves 0.2 rad); the planar robots use the
paper's 0.5 kg, 100 N/m, 2 N s/m. IPL gains: the paper's G_p = 10000 1/s^2, G_v = 1000
1/s. Default errors: mass +20% on every link and a viscous friction error of -50% of
the true friction.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController
from maxwell_control.robot_model import RobotModel
from maxwell_control.robots import build_robot_pin_model, robot_spec
from sim.loop.runner import SimulationResult, simulate
from sim.physics.errors import ArmError, apply_model_errors
from sim.physics.friction import JointLimit
from sim.physics.plant import Plant
from sim.world.forces import ForceProfile

ARM_SCENARIOS = ("push", "twist")
CONTROLLERS = ("nominal", "ipl")

#: Assumed true viscous friction per robot, N m s/rad (URDFs give ~0).
TRUE_FRICTION = {"ur5": 2.0, "panda": 1.0, "double_pendulum": 0.05, "finger": 0.05}
LINEAR = (2.0, 2000.0, 50.0)  # M_d kg, K_d N/m, C_d N s/m
ANGULAR = (0.05, 250.0, 2.5)  # kg m^2, N m/rad, N m s/rad
PLANAR = (0.5, 100.0, 2.0)  # the paper's


class WrenchPulse(ForceProfile):
    """A constant wrench ``[force N; torque N m]`` (world axes) on [t_start, t_end)."""

    def __init__(self, wrench_world, t_start: float = 0.0, t_end: float = 0.5) -> None:
        w = np.asarray(wrench_world, dtype=float).reshape(-1)
        if w.shape != (6,) or not np.all(np.isfinite(w)):
            raise ParameterError("wrench_world", wrench_world, "must be 6 finite numbers")
        if not (np.isfinite(t_start) and np.isfinite(t_end) and t_end > t_start):
            raise ParameterError("t_end", t_end, f"must be finite and > t_start={t_start}")
        self.wrench_world, self.t_start, self.t_end = w, float(t_start), float(t_end)
        self.end_time = self.t_end
        self._zero = np.zeros(6)

    def __call__(self, t: float) -> np.ndarray:
        return self.wrench_world if self.t_start <= t < self.t_end else self._zero


@dataclass(frozen=True)
class ArmScenario:
    """One run of a named robot under a force pulse.

    Attributes:
        robot: Robot name (``maxwell_control.robots.robot_names()``).
        name: ``push`` or ``twist``.
        magnitude: Force (N) or torque (N m) of the pulse.
        t_start, t_end: Pulse, s. duration: simulated time, s.
        errors: Errors of the controller's model.
        true_friction: The true robot's viscous friction, N m s/rad (None: the URDF's).
        task_rows: Override the robot's default task.
        G_p, G_v: IPL gains (scalars), 1/s^2, 1/s.
        nullspace_damping, nullspace_stiffness: null-space term, N m s/rad, N m/rad.
    """

    robot: str
    name: str = "push"
    magnitude: float | None = None
    t_start: float = 0.0
    t_end: float = 0.5
    duration: float = 3.0
    errors: tuple[ArmError, ...] | None = None
    true_friction: float | None = None
    task_rows: str | tuple[str, ...] | None = None
    G_p: float = 10000.0
    G_v: float = 1000.0
    nullspace_damping: float = 5.0
    nullspace_stiffness: float = 20.0
    dt: float = 1e-3
    dt_sub: float = 5e-4
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in ARM_SCENARIOS:
            raise ParameterError("scenario", self.name, f"must be one of {ARM_SCENARIOS}")
        robot_spec(self.robot)  # raises for an unknown robot

    @property
    def key(self) -> str:
        return f"{self.robot}/{self.name}"

    def friction(self) -> float:
        f = TRUE_FRICTION.get(self.robot, 0.0)
        return f if self.true_friction is None else float(self.true_friction)

    def model_errors(self) -> tuple[ArmError, ...]:
        if self.errors is not None:
            return tuple(self.errors)
        return (ArmError("mass", 0.2), ArmError("friction", -0.5 * self.friction()))

    def true_model(self) -> RobotModel:
        spec = robot_spec(self.robot)
        model = build_robot_pin_model(spec)
        model.damping = np.full(model.nv, self.friction())
        rows = spec.task_rows if self.task_rows is None else self.task_rows
        return RobotModel(model, spec.ee_frame, rows, source=spec.name)

    def q0(self) -> np.ndarray:
        return np.array(robot_spec(self.robot).q0, dtype=float)

    def deformation(self, robot: RobotModel) -> MaxwellModel:
        rows = robot.task_rows
        planar = robot.task_dim <= 2 and not robot.has_rotation
        lin = PLANAR if planar else LINEAR
        diag = np.array([lin if r < 3 else ANGULAR for r in rows]).T
        return MaxwellModel(diag[0], diag[1], diag[2], dim=robot.task_dim)

    def wrench_world(self, robot: RobotModel) -> np.ndarray:
        """The pulse's wrench, world axes: tool z at q0, or per-axis on planar robots."""
        R = robot.frame_placement_world(self.q0()).rotation
        w = np.zeros(6)
        planar = robot.task_dim <= 2 and not robot.has_rotation
        if self.name == "twist":
            if not robot.has_rotation:
                raise ParameterError("scenario", self.name, "needs a task with rotation rows")
            w[3:] = (1.0 if self.magnitude is None else self.magnitude) * R[:, 2]
        elif planar:
            w[robot.task_rows] = 0.2 if self.magnitude is None else self.magnitude
        else:
            w[:3] = (5.0 if self.magnitude is None else self.magnitude) * R[:, 2]
        return w

    def build(self, controller: str) -> tuple[PlasticDeformationController, Plant, WrenchPulse]:
        if controller not in CONTROLLERS:
            raise ParameterError("controller", controller, f"must be one of {CONTROLLERS}")
        true = self.true_model()
        believed = RobotModel(
            apply_model_errors(true.model, self.model_errors()),
            true.ee_frame,
            true.task_rows.tolist(),
            source=f"{self.robot} (with errors)",
        )
        ctrl = PlasticDeformationController(
            believed,
            self.deformation(believed),
            dt=self.dt,
            ipl=controller == "ipl",
            G_p=self.G_p,
            G_v=self.G_v,
            nullspace_damping=self.nullspace_damping,
            nullspace_stiffness=self.nullspace_stiffness,
        )
        # the URDF's joint limits as stiff one-sided stops (sim.physics.friction.JointLimit)
        plant = Plant(true, dt_sub=self.dt_sub, limits=JointLimit.from_model(true.model, self.q0()))
        return ctrl, plant, WrenchPulse(self.wrench_world(true), self.t_start, self.t_end)

    def run(self, controller: str) -> SimulationResult:
        ctrl, plant, force = self.build(controller)
        meta = {
            "robot": self.robot,
            "scenario": self.name,
            "controller": controller,
            "task_rows": ctrl.robot.task_rows.tolist(),
            "M_d": np.diag(ctrl.deformation.M_d).tolist(),
            "K_d": np.diag(ctrl.deformation.K_d).tolist(),
            "C_d": np.diag(ctrl.deformation.C_d).tolist(),
            "G_p": self.G_p,
            "G_v": self.G_v,
            "errors": [e.label() for e in self.model_errors()],
            "true_friction": self.friction(),
            "wrench_world": force.wrench_world.tolist(),
            "t_end_force": self.t_end,
        }
        meta.update(self.meta)
        return simulate(ctrl, plant, force, self.duration, self.q0(), meta=meta)


def true_task_displacement(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Task-row displacement of the true end effector from its pose at q[0], (N, m)."""
    data = robot.model.createData()
    fid = robot.frame_id
    pin.framesForwardKinematics(robot.model, data, q[0])
    M0 = pin.SE3(data.oMf[fid])
    out = np.empty((len(q), robot.task_dim))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(robot.model, data, qk)
        oMf = data.oMf[fid]
        out[k] = robot.task_displacement_world(oMf.translation, oMf.rotation, M0)
    return out


def nullspace_drift(robot: RobotModel, q: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """``||(I - J^+ J)(q - q0)||`` per step, rad: the joint motion the task does not see."""
    data = robot.model.createData()
    out = np.empty(len(q))
    for k, qk in enumerate(q):
        J = pin.computeFrameJacobian(robot.model, data, qk, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        J = J[robot.task_rows]
        dq = pin.difference(robot.model, q0, qk)
        out[k] = np.linalg.norm(dq - np.linalg.pinv(J) @ (J @ dq))
    return out


def arm_metrics(scenario: ArmScenario, result: SimulationResult, settle: float = 1.0) -> dict:
    """Numbers a test or a table needs (SI units; *_mm in mm, *_mrad in mrad).

    - ``final_error_mm`` / ``final_error_mrad``: true end-effector displacement at the end
      against ``C_d^-1 ∫F dt`` (position rows; rotation rows).
    - ``stay_error_mm`` / ``stay_error_mrad``: the largest such error from
      ``t_end + settle`` to the end (it stays).
    - ``max_dev_mm``: the paper's measure, the model endpoint against r_c (position rows).
    - ``limit_violation``: any joint outside its URDF limits; ``limit_margin_rad``.
    - ``nullspace_drift_max_rad``, ``joint_speed_end_max``: self-motion (redundant only).
    """
    true = scenario.true_model()
    C = np.diag(result.meta["C_d"])
    dt = result.meta["dt"]
    impulse_end = result.impulse_world[-1] + result.force_world[-1] * dt
    predicted = np.linalg.solve(C, impulse_end)
    disp = true_task_displacement(true, result.q)
    pos = true.task_rows < 3
    err = disp - predicted
    t_settle = scenario.t_end + settle
    after = result.t >= min(t_settle, result.t[-1])
    dev = result.r_e_model_world - result.r_c_world
    lo, hi = true.position_limits
    margin = np.minimum(result.q - lo, hi - result.q).min()
    rec: dict[str, Any] = {
        "robot": scenario.robot,
        "scenario": scenario.name,
        "controller": result.meta["controller"],
        "errors": result.meta["errors"],
        "predicted_final": predicted.tolist(),
        "final_true": disp[-1].tolist(),
        "final_error_mm": float(1e3 * np.linalg.norm(err[-1, pos])),
        "stay_error_mm": float(1e3 * np.linalg.norm(err[after][:, pos], axis=1).max()),
        "max_dev_mm": float(1e3 * np.linalg.norm(dev[:, pos], axis=1).max()),
        "max_dev_true_mm": float(
            1e3 * np.linalg.norm((disp - result.r_c_world)[:, pos], axis=1).max()
        ),
        "limit_violation": bool(margin < 0.0),
        "limit_margin_rad": float(margin),
        "saturated_fraction": result.saturated_fraction,
        "duration_s": float(result.t[-1] + dt),
    }
    if true.has_rotation:
        rot = ~pos
        rec["final_error_mrad"] = float(1e3 * np.linalg.norm(err[-1, rot]))
        rec["stay_error_mrad"] = float(1e3 * np.linalg.norm(err[after][:, rot], axis=1).max())
    if true.nv > true.task_dim:
        stride = max(1, len(result.q) // 500)
        drift = nullspace_drift(true, result.q[::stride], result.q[0])
        last = result.t >= result.t[-1] - 1.0
        rec["nullspace_drift_max_rad"] = float(drift.max())
        rec["nullspace_drift_end_rad"] = float(drift[-1])
        rec["joint_speed_end_max"] = float(np.abs(result.dq[last]).max())
    return rec


def arm_figure(scenario: ArmScenario, results: dict[str, SimulationResult]):
    """Tool displacement against time (position mm; rotation deg), desired dashed."""
    import matplotlib.pyplot as plt

    from sim.view.plots import RC, STYLE

    true = scenario.true_model()
    rows = true.task_rows
    names = ["x", "y", "z", "rx", "ry", "rz"]
    with plt.rc_context(RC):
        groups = [("position", rows < 3, 1e3, "mm"), ("rotation", rows >= 3, np.degrees(1), "deg")]
        groups = [g for g in groups if np.any(g[1])]
        fig, axes = plt.subplots(1, len(groups), figsize=(5.2 * len(groups), 3.8), squeeze=False)
        ref = results.get("ipl") or next(iter(results.values()))
        for ax, (label, sel, scale, unit) in zip(axes[0], groups, strict=True):
            idx = np.flatnonzero(sel)
            for k, i in enumerate(idx):
                ax.plot(ref.t, scale * ref.r_c_world[:, i], **{**STYLE["desired"],
                        "label": "desired" if k == 0 else None})  # fmt: skip
                for c in ("nominal", "ipl"):
                    if c in results:
                        d = true_task_displacement(true, results[c].q)
                        ax.plot(results[c].t, scale * d[:, i], **{**STYLE[c],
                                "label": STYLE[c]["label"] if k == 0 else None})  # fmt: skip
                ax.annotate(names[rows[i]], (ref.t[-1], scale * ref.r_c_world[-1, i]))
            ax.set_xlabel("time [s]")
            ax.set_ylabel(f"true tool {label} from start [{unit}]")
            ax.set_title(f"{scenario.robot} {scenario.name}: {label}")
            ax.legend(loc="best")
        fig.tight_layout()
    return fig


def run_arm(
    scenario: ArmScenario, controllers: tuple[str, ...], out: Path | None = None
) -> list[dict]:
    """Run, write ``{robot}_{scenario}_{controller}.npz``, ``metrics.json`` and a figure."""
    results = {c: scenario.run(c) for c in controllers}
    records = [arm_metrics(scenario, r) for r in results.values()]
    if out is not None:
        from sim.view.plots import save

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        stem = f"{scenario.robot}_{scenario.name}"
        for c, r in results.items():
            r.save(out / f"{stem}_{c}.npz")
        (out / "metrics.json").write_text(json.dumps(records, indent=2))
        save(arm_figure(scenario, results), out / f"{stem}.png")
    return records


def format_arm_table(records: list[dict]) -> str:
    head = ("robot", "scenario", "controller", "max_dev_mm", "final_error_mm", "stay_error_mm")
    lines = [" | ".join(head), " | ".join("---" for _ in head)]
    for r in records:
        cells = [str(r[h]) if isinstance(r[h], str) else f"{r[h]:.3f}" for h in head]
        lines.append(" | ".join(cells))
    return "\n".join(lines)


def with_errors(scenario: ArmScenario, errors: list[ArmError]) -> ArmScenario:
    return replace(scenario, errors=tuple(errors))
