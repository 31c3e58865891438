"""Scenarios for any robot (a name of ``maxwell_control.robots`` or a URDF path): a push,
a twist, a planar push.

The true robot is the robot's model with its true viscous friction (:func:`true_friction`):
for the curated robots an assumed value (:data:`TRUE_FRICTION`, N m s/rad: their URDFs
give none or almost none); for any other robot the URDF's ``<dynamics damping>`` per
joint, and where that is 0 the documented default ``DEFAULT_FRICTION_RATE * M_q[i, i](q0)``
(10 1/s times the joint's own inertia: a 0.1 s friction time constant), which the CLI
prints; never silently 0. The controller's model carries the scenario's errors
(:mod:`sim.physics.errors`); by default mass +20% on every link and a viscous friction
error of -50% of the true friction on every joint. Gravity acts on both (Pinocchio's
default, -9.81 m/s^2 along world z): the controller's h includes it, the plant's ABA
applies it. The plant is ``Plant(integrator="rk4")`` at one 1 ms sub-step per control
period (implicit friction where stiff, see :mod:`sim.physics.plant`) with the URDF's
joint limits as stops (revolute and prismatic joints; none on continuous joints).

Scenarios (the force acts at the end-effector frame, world axes, from ``t_start`` to
``t_end``; ``tool z`` is the end-effector frame's z axis at the start):

- ``push``: a force along tool z, projected on the task's position rows and renormalised
  (5 N for 0.5 s), or, on a two-row position task, the paper's 0.2 N on each task axis.
- ``twist`` (tasks with rotation rows): a torque about tool z (1 N m for 0.5 s).
- ``planar``: the paper's 0.2 N on each of two position task rows (the robot's if it has
  two, else ``x, z``) with the paper's planar model.

The push scaling rule: where the default push needs more than :data:`PUSH_EFFORT_SHARE`
(20%) of some joint's effort headroom (effort limit minus the gravity torque at q0) as
``|J(q0)^T F|``, the pulse is scaled down to exactly that share; the factor is recorded
(``push_scale``), never applied in silence.

Target models (diagonals; *assumptions* chosen for a well-damped reference that
settles in well under a second): translational M_d = 2 kg, K_d = 2000 N/m, C_d = 50 N s/m
(a 5 N, 0.5 s push leaves 0.05 m); rotational M_d = 0.05 kg m^2, K_d = 250 N m/rad,
C_d = 2.5 N m s/rad (a 1 N m, 0.5 s twist leaves 0.2 rad); the planar tasks use the
paper's 0.5 kg, 100 N/m, 2 N s/m. IPL gains: the paper's G_p = 10000 1/s^2, G_v = 1000
1/s.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController
from maxwell_control.robot_model import RobotModel, parse_task_rows
from maxwell_control.robots import (
    RobotSpec,
    build_robot_pin_model,
    default_q0,
    resolve_robot,
)
from sim.loop.runner import SimulationResult, simulate
from sim.physics.errors import ArmError, InjectedError, apply_model_errors
from sim.physics.friction import JointLimit
from sim.physics.plant import Plant
from sim.world.forces import WrenchPulse

ARM_SCENARIOS = ("push", "twist", "planar")
#: The default friction of a joint whose URDF gives none: this rate (1/s) times M_q[i, i](q0).
DEFAULT_FRICTION_RATE = 10.0
#: The push uses at most this share of each joint's effort headroom (see the module).
PUSH_EFFORT_SHARE = 0.2
CONTROLLERS = ("nominal", "ipl")

#: Assumed true viscous friction per robot, N m s/rad (URDFs give ~0).
TRUE_FRICTION = {"ur5": 2.0, "panda": 1.0, "double_pendulum": 0.05, "finger": 0.05}
LINEAR = (2.0, 2000.0, 50.0)  # M_d kg, K_d N/m, C_d N s/m
ANGULAR = (0.05, 250.0, 2.5)  # kg m^2, N m/rad, N m s/rad
PLANAR = (0.5, 100.0, 2.0)  # the paper's


@functools.lru_cache(maxsize=64)
def _spec(robot: str, check_physics: bool) -> RobotSpec:
    return resolve_robot(robot, check_physics=check_physics)


@dataclass(frozen=True)
class ArmScenario:
    """One run of a robot (name or URDF path) under a force pulse.

    Attributes:
        robot: Robot name (``maxwell_control.robots.robot_names()``) or a ``.urdf`` path.
        name: ``push``, ``twist`` or ``planar``.
        magnitude: Force (N) or torque (N m) of the pulse (None: the scenario's default,
            scaled by the push rule).
        t_start, t_end: Pulse, s. duration: simulated time, s.
        errors: Errors of the controller's model (None: mass +20%, friction -50%).
        true_friction: The true robot's viscous friction, N m s/rad, every joint (None:
            :func:`true_friction`).
        task_rows: Override the robot's default task (e.g. ``"position"``, ``("x", "z")``).
        ee_frame: Override the robot's end-effector frame.
        G_p, G_v: IPL gains (scalars), 1/s^2, 1/s.
        nullspace_frequency, nullspace_damping_ratio: null-space posture loop, rad/s and
            dimensionless (see :class:`~maxwell_control.PlasticDeformationController`).
        check_physics: Run the robot-file checks (False: the documented opt-out).
    """

    robot: str
    name: str = "push"
    magnitude: float | None = None
    t_start: float = 0.0
    t_end: float = 0.5
    duration: float = 3.0
    errors: tuple[InjectedError, ...] | None = None
    true_friction: float | None = None
    task_rows: str | tuple[str, ...] | None = None
    ee_frame: str | None = None
    G_p: float = 10000.0
    G_v: float = 1000.0
    nullspace_frequency: float = 10.0
    nullspace_damping_ratio: float = 1.0
    dt: float = 1e-3
    dt_sub: float = 1e-3
    check_physics: bool = True
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in ARM_SCENARIOS:
            raise ParameterError("scenario", self.name, f"must be one of {ARM_SCENARIOS}")
        object.__setattr__(self, "robot", str(self.robot))
        self.spec  # noqa: B018 -- raises for an unknown robot or a file that is not an arm
        self._pin_model()  # and runs the robot-file checks (unless check_physics=False)

    @property
    def spec(self) -> RobotSpec:
        return _spec(self.robot, self.check_physics)

    @property
    def key(self) -> str:
        return f"{self.spec.name}/{self.name}"

    def rows(self) -> str | tuple[str, ...]:
        """The task: the override, else planar's two position rows, else the robot's."""
        if self.task_rows is not None:
            return self.task_rows
        if self.name == "planar":
            rows = parse_task_rows(self.spec.task_rows)
            if len(rows) == 2 and np.all(rows < 3):
                return self.spec.task_rows
            return ("x", "z")
        return self.spec.task_rows

    def _pin_model(self) -> pin.Model:
        return _pin_model_cached(self.robot, self.check_physics)

    def q0(self) -> np.ndarray:
        """The spec's posture, or (an overridden task or frame on a non-curated robot) the
        posture rule of :func:`maxwell_control.robots.default_q0` for that task."""
        spec = self.spec
        custom = self.ee_frame is not None or self.rows() != spec.task_rows
        if not custom or spec.origin in ("curated", "project"):
            return np.array(spec.q0, dtype=float)
        model = self._pin_model()
        robot = RobotModel(model, self.ee_frame or spec.ee_frame, self.rows(), source=spec.name)
        return default_q0(model, robot.frame_id, robot.task_rows)

    def friction(self) -> np.ndarray:
        """The true viscous friction per joint velocity, N m s/rad (:func:`true_friction`)."""
        return self._friction_and_source()[0]

    def friction_source(self) -> str:
        return self._friction_and_source()[1]

    def _friction_and_source(self) -> tuple[np.ndarray, str]:
        if self.true_friction is not None:
            return np.full(self.spec.dof, float(self.true_friction)), "given"
        return true_friction(self.spec, self._pin_model(), self.q0())

    def model_errors(self) -> tuple[InjectedError, ...]:
        return self._model_errors(self.friction())

    def _model_errors(self, b: np.ndarray) -> tuple[InjectedError, ...]:
        """The errors: the given ones, else mass +20% and friction -50% of ``b`` (N m s/rad)."""
        if self.errors is not None:
            return tuple(self.errors)
        model = self._pin_model()
        names = list(model.names)[1:]
        fr = [
            ArmError("friction", -0.5 * float(b[model.joints[j].idx_v]), (names[j - 1],))
            for j in range(1, model.njoints)
        ]
        if len({e.value for e in fr}) == 1:  # one value: one error on every joint
            fr = [ArmError("friction", fr[0].value)]
        return (ArmError("mass", 0.2), *fr)

    def true_model(self) -> RobotModel:
        return self._true_model(self.friction())

    def _true_model(self, b: np.ndarray) -> RobotModel:
        """The true robot: the model with viscous friction ``b`` (N m s/rad per joint)."""
        model = pin.Model(self._pin_model())
        model.damping = b
        return RobotModel(
            model, self.ee_frame or self.spec.ee_frame, self.rows(), source=self.spec.name
        )

    def deformation(self, robot: RobotModel) -> MaxwellModel:
        rows = robot.task_rows
        planar = robot.task_dim <= 2 and not robot.has_rotation
        lin = PLANAR if planar else LINEAR
        diag = np.array([lin if r < 3 else ANGULAR for r in rows]).T
        return MaxwellModel(diag[0], diag[1], diag[2], dim=robot.task_dim)

    def default_wrench_world(self, robot: RobotModel) -> np.ndarray:
        """The pulse before the push scaling rule (see the module)."""
        R = robot.frame_placement_world(self.q0()).rotation
        w = np.zeros(6)
        rows = robot.task_rows
        planar = robot.task_dim <= 2 and not robot.has_rotation
        if self.name == "twist":
            if not robot.has_rotation:
                raise ParameterError("scenario", self.name, "needs a task with rotation rows")
            w[3:] = (1.0 if self.magnitude is None else self.magnitude) * R[:, 2]
        elif planar or self.name == "planar":
            pos = rows[rows < 3]
            w[pos] = 0.2 if self.magnitude is None else self.magnitude
        else:
            pos = rows[rows < 3]
            d = np.zeros(3)
            d[pos] = R[pos, 2]
            if np.linalg.norm(d) < 1e-6:
                d[pos[0]] = 1.0
            w[:3] = (5.0 if self.magnitude is None else self.magnitude) * d / np.linalg.norm(d)
        return w

    def push_scale(self, robot: RobotModel) -> float:
        """The factor of the push scaling rule (1 when the effort limits allow the push)."""
        if self.magnitude is not None:
            return 1.0
        q0 = self.q0()
        w = self.default_wrench_world(robot)
        J = pin.computeFrameJacobian(
            robot.model, robot.model.createData(), q0, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        need = np.abs(J.T @ w)
        g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
        headroom = np.maximum(robot.effort_limit - np.abs(g), 0.0)
        allowed = PUSH_EFFORT_SHARE * headroom
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(need > 0, allowed / need, np.inf)
        return float(min(1.0, ratio.min()))

    def wrench_world(self, robot: RobotModel) -> np.ndarray:
        """The pulse's wrench, world axes: the default, times :meth:`push_scale`."""
        return self.push_scale(robot) * self.default_wrench_world(robot)

    def build(self, controller: str) -> tuple[PlasticDeformationController, Plant, WrenchPulse]:
        b = self.friction()
        return self._build(controller, b, self._model_errors(b))

    def _build(
        self, controller: str, b: np.ndarray, errors: tuple[InjectedError, ...]
    ) -> tuple[PlasticDeformationController, Plant, WrenchPulse]:
        """:meth:`build` with the true friction ``b`` (N m s/rad) and the model's errors."""
        if controller not in CONTROLLERS:
            raise ParameterError("controller", controller, f"must be one of {CONTROLLERS}")
        true = self._true_model(b)
        believed = RobotModel(
            apply_model_errors(true.model, errors),
            true.ee_frame,
            true.task_rows.tolist(),
            source=f"{self.spec.name} (with errors)",
        )
        ctrl = PlasticDeformationController(
            believed,
            self.deformation(believed),
            dt=self.dt,
            ipl=controller == "ipl",
            G_p=self.G_p,
            G_v=self.G_v,
            nullspace_frequency=self.nullspace_frequency,
            nullspace_damping_ratio=self.nullspace_damping_ratio,
        )
        # the URDF's joint limits as stiff one-sided stops (sim.physics.friction.JointLimit)
        limits = JointLimit.from_model(true.model, self.q0()) if true.nq == true.nv else None
        plant = Plant(true, dt_sub=self.dt_sub, limits=limits, integrator="rk4")
        return ctrl, plant, WrenchPulse(self.wrench_world(true), self.t_start, self.t_end)

    def run(self, controller: str) -> SimulationResult:
        b, source = self._friction_and_source()
        errors = self._model_errors(b)
        ctrl, plant, force = self._build(controller, b, errors)
        meta = {
            "robot": self.spec.name,
            "urdf": str(self.spec.urdf()),
            "ee_frame": ctrl.robot.ee_frame,
            "scenario": self.name,
            "controller": controller,
            "task_rows": ctrl.robot.task_rows.tolist(),
            "M_d": np.diag(ctrl.deformation.M_d).tolist(),
            "K_d": np.diag(ctrl.deformation.K_d).tolist(),
            "C_d": np.diag(ctrl.deformation.C_d).tolist(),
            "G_p": self.G_p,
            "G_v": self.G_v,
            "errors": [e.label() for e in errors],
            "true_friction": b.tolist(),
            "true_friction_source": source,
            "push_scale": self.push_scale(plant.robot),
            "plant_scheme": None,
            "wrench_world": force.wrench_world.tolist(),
            "t_end_force": self.t_end,
        }
        meta.update(self.meta)
        result = simulate(ctrl, plant, force, self.duration, self.q0(), meta=meta)
        result.meta["plant_scheme"] = plant.scheme
        return result


@functools.lru_cache(maxsize=64)
def _pin_model_cached(robot: str, check_physics: bool) -> pin.Model:
    return build_robot_pin_model(_spec(robot, check_physics), check_physics)


def true_friction(spec: RobotSpec, model: pin.Model, q0: np.ndarray) -> tuple[np.ndarray, str]:
    """The true viscous friction per joint, N m s/rad, and where it comes from.

    Curated robots: :data:`TRUE_FRICTION`. Otherwise the URDF's damping; a joint with 0
    gets ``DEFAULT_FRICTION_RATE * M_q[i, i](q0)`` (the source then says so).
    """
    if spec.name in TRUE_FRICTION and spec.origin in ("curated", "project"):
        return np.full(model.nv, TRUE_FRICTION[spec.name]), "assumed (TRUE_FRICTION)"
    b = model.damping.copy()
    zero = b <= 0.0
    if not zero.any():
        return b, "URDF damping"
    M = pin.crba(model, model.createData(), q0)
    b[zero] = DEFAULT_FRICTION_RATE * np.diag(M)[zero]
    src = "default 10 1/s x M_q[i,i] at q0" + (
        " (URDF damping elsewhere)" if not zero.all() else ""
    )
    return b, src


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
        "robot": result.meta["robot"],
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
        "finite": bool(np.all(np.isfinite(result.q))),
        "push_scale": result.meta.get("push_scale", 1.0),
        "true_friction_source": result.meta.get("true_friction_source", ""),
        "plant_scheme": result.meta.get("plant_scheme", ""),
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
            ax.set_title(f"{scenario.spec.name} {scenario.name}: {label}")
            ax.legend(loc="best")
        fig.tight_layout()
    return fig


def run_arm(
    scenario: ArmScenario, controllers: tuple[str, ...], out: Path | None = None
) -> list[dict]:
    """Run, write ``{robot}_{scenario}_{controller}.npz``, ``metrics.json`` and a figure."""
    return _run_arm(scenario, controllers, out)[1]


def _run_arm(
    scenario: ArmScenario, controllers: tuple[str, ...], out: Path | None
) -> tuple[dict, list[dict]]:
    """:func:`run_arm` with the runs by controller."""
    results = {c: scenario.run(c) for c in controllers}
    records = [arm_metrics(scenario, r) for r in results.values()]
    if out is not None:
        from sim.view.plots import save

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        stem = _stem(scenario)
        for c, r in results.items():
            r.save(out / f"{stem}_{c}.npz")
        (out / "metrics.json").write_text(json.dumps(records, indent=2))
        save(arm_figure(scenario, results), out / f"{stem}.png")
    return results, records


def _stem(scenario: ArmScenario) -> str:
    return f"{scenario.spec.name.replace('/', '_')}_{scenario.name}"


def format_arm_table(records: list[dict]) -> str:
    head = ("robot", "scenario", "controller", "max_dev_mm", "final_error_mm", "stay_error_mm")
    lines = [" | ".join(head), " | ".join("---" for _ in head)]
    for r in records:
        cells = [str(r[h]) if isinstance(r[h], str) else f"{r[h]:.3f}" for h in head]
        lines.append(" | ".join(cells))
    return "\n".join(lines)


def parse_task(text: str | None) -> str | tuple[str, ...] | None:
    """``"position"``/``"pose"``/``"planar"`` or comma-separated rows (``"x,z"``)."""
    if text is None:
        return None
    if "," not in text:
        return text
    return tuple(t.strip() for t in text.split(",") if t.strip())


def run_from_cli(
    robot: str,
    scenario: str,
    controllers: tuple[str, ...],
    out: Path,
    frame: str | None = None,
    task: str | None = None,
    errors: list[str] | None = None,
    duration: float | None = None,
    html: bool = False,
    check_physics: bool = True,
    quiet: bool = False,
) -> int:
    """``maxwell-sim run --robot ...``: run, write metrics.json, a figure (and a page)."""
    from sim.physics.errors import parse_error

    sc = ArmScenario(
        robot,
        scenario,
        errors=None if errors is None else tuple(parse_error(e) for e in errors),
        duration=3.0 if duration is None else float(duration),
        task_rows=parse_task(task),
        ee_frame=frame,
        check_physics=check_physics,
    )
    if not quiet:
        b = ", ".join(f"{x:.4g}" for x in sc.friction())
        print(f"robot {sc.spec.name}: {sc.spec.urdf()}")
        print(f"true viscous friction [{b}] N m s/rad ({sc.friction_source()})")
    results, records = _run_arm(sc, controllers, out)
    if html:
        from sim.view.viewer import write_arm_html

        page = write_arm_html(sc, results, Path(out) / "html" / f"{_stem(sc)}.html")
        if not quiet:
            print(f"wrote {page}")
    if not quiet:
        print(format_arm_table(records))
    return 0


# -- the population: every serial arm that load_robot knows ------------------------------
#: The population test's bounds (issue 13): saturation share, tool end error, mm.
POPULATION_SATURATION = 0.01
POPULATION_END_MM = 0.5
POPULATION_DURATION = 2.0


def population_names() -> list[str]:
    """Every discovered or curated serial arm, each URDF file once (a curated name stands
    for its file), the project's finger included."""
    from maxwell_control.robots import list_robots

    seen: dict[str, str] = {}
    order = {"project": 0, "curated": 1}
    for row in sorted(list_robots(), key=lambda r: (order.get(r["origin"], 2), r["name"])):
        if row["origin"] not in ("project", "curated", "example-robot-data"):
            continue  # registered by a user or a test: not part of the installed set
        seen.setdefault(row["urdf"], row["name"])
    return sorted(seen.values())


def population_record(
    name: str,
    duration: float = POPULATION_DURATION,
    controllers: tuple[str, ...] = ("ipl", "nominal"),
) -> dict:
    """One row of the population table: a ``duration`` s push with IPL and with nominal
    control under the default errors and gains; failures are recorded with their reason."""
    import time

    from maxwell_control import MaxwellControlError

    row: dict[str, Any] = {"name": name}
    try:
        sc = ArmScenario(name, "push", duration=duration)
        spec = sc.spec
        row.update(dof=spec.dof, frame=spec.ee_frame,
                   task=spec.task_rows if isinstance(spec.task_rows, str)
                   else ",".join(spec.task_rows))  # fmt: skip
        true = sc.true_model()
        row["push_scale"] = sc.push_scale(true)
        row["friction_source"] = sc.friction_source()
    except MaxwellControlError as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"
        return row
    for c in controllers:
        t0 = time.perf_counter()
        try:
            res = sc.run(c)
            m = arm_metrics(sc, res, settle=min(1.0, duration - sc.t_end))
        except (MaxwellControlError, FloatingPointError) as exc:
            row[f"{c}_error"] = f"{type(exc).__name__}: {str(exc)[:300]}"
            continue
        row[f"{c}_final_mm"] = m["final_error_mm"]
        row[f"{c}_saturated"] = m["saturated_fraction"]
        row[f"{c}_limit_violation"] = m["limit_violation"]
        row[f"{c}_finite"] = m["finite"]
        row[f"{c}_scheme"] = m["plant_scheme"]
        row[f"{c}_wall_s"] = time.perf_counter() - t0
    return row


def population_ok(row: dict) -> tuple[bool, str]:
    """Whether an IPL row meets the population bounds, and why not."""
    if "error" in row or "ipl_error" in row:
        return False, row.get("error") or row["ipl_error"]
    why = []
    if not row["ipl_finite"]:
        why.append("non-finite state")
    if row["ipl_saturated"] > POPULATION_SATURATION:
        why.append(f"saturated {100 * row['ipl_saturated']:.1f}% of steps")
    if row["ipl_limit_violation"]:
        why.append("joint-limit violation")
    if not row["ipl_final_mm"] <= POPULATION_END_MM:
        why.append(f"end error {row['ipl_final_mm']:.3g} mm")
    return not why, "; ".join(why)


def _worst(rows: list[dict], label: str) -> str:
    w = max(rows, key=lambda r: r["ipl_final_mm"], default=None)
    return f"{label}: none" if w is None else f"{label} {w['ipl_final_mm']:.3g} mm ({w['name']})"


def population_table(rows: list[dict], command: str = "") -> str:
    """docs/robots.md: one row per arm, and a summary line."""
    ok = [r for r in rows if population_ok(r)[0]]
    finite = [r for r in rows if "ipl_final_mm" in r and np.isfinite(r["ipl_final_mm"])]
    lines = [
        "# Every serial arm: a 2 s push with IPL",
        "",
        f"Generated on this machine by `{command or 'python -m sim.studies.arms'}` "
        "(do not edit by hand).",
        "",
        f"Each robot `load_robot` knows (the project's finger, the curated `ur5`, `panda`, "
        "`double_pendulum`, and every serial arm discovered in example-robot-data, each file "
        f"once) gets a {POPULATION_DURATION:g} s push (`sim.studies.arms`, scenario `push`: "
        "5 N along tool z, or 0.2 N per axis on planar tasks, for 0.5 s; scaled down where "
        "the effort limits are small: `push scale`) under the default errors (mass +20%, "
        "friction -50% of the true friction) and the default gains. Pass: saturation <= 1% "
        f"of steps, no joint-limit violation, a finite state, and the tool within "
        f"{POPULATION_END_MM} mm of C_d^-1 ∫F dt at the end (IPL).",
        "",
        f"**Summary: {len(rows)} arms; {len(ok)} pass (stable and within "
        f"{POPULATION_END_MM} mm); "
        + _worst(finite, "worst IPL end error")
        + "; "
        + _worst(ok, "worst among the passing")
        + ".**",  # fmt: skip
        "",
        "| name | DoF | frame | task | push scale | nominal end [mm] | IPL end [mm] "
        "| IPL saturated | plant | time [s] | pass | why not |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def num(r, k, fmt):
        return format(r[k], fmt) if k in r else "-"

    for r in rows:
        good, why = population_ok(r)
        why = why.replace("|", "/").replace("\n", " ")
        if len(why) > 160:
            why = why[:157] + "..."
        lines.append(
            f"| {r['name']} | {r.get('dof', '-')} | {r.get('frame', '-')} | {r.get('task', '-')} "
            f"| {num(r, 'push_scale', '.3g')} | {num(r, 'nominal_final_mm', '.3g')} "
            f"| {num(r, 'ipl_final_mm', '.3g')} | {num(r, 'ipl_saturated', '.1%')} "
            f"| {r.get('ipl_scheme', '-')} | {num(r, 'ipl_wall_s', '.1f')} "
            f"| {'yes' if good else 'no'} | {why} |"
        )
    lines += ["", *_USING, "", *_rules_section()]
    return "\n".join(lines) + "\n"


_USING = [
    "## Using an arm",
    "",
    "A 6-D pose task on the Panda (the wrench is [N; N m] in world axes); any other name",
    "from the table, or `RobotModel.from_urdf(path, frame, task_rows)`, works the same way:",
    "",
    "```python",
    "import numpy as np",
    "from maxwell_control import MaxwellModel, PlasticDeformationController",
    "from maxwell_control import load_robot, robot_spec",
    "",
    'panda = load_robot("panda")  # 7 joints (fingers locked), frame panda_hand_tcp, 6-D pose',
    "model = MaxwellModel(  # kg, N/m, N s/m (x, y, z); kg m^2, N m/rad, N m s/rad (rx, ry, rz)",
    "    M_d=[2.0] * 3 + [0.05] * 3, K_d=[2000.0] * 3 + [250.0] * 3, C_d=[50.0] * 3 + [2.5] * 3",
    ")",
    "ctrl = PlasticDeformationController(panda, model, ipl=True, nullspace_frequency=10.0)",
    'q = np.array(robot_spec("panda").q0)',
    "ctrl.reset(q)  # r_0, the null-space posture, and the sampled-loop stability check",
    "tau = ctrl.step(q, np.zeros(7), np.array([0, 0, 5.0, 0, 0, 1.0]))  # -> N m",
    'print("Panda torque, N m:", np.round(tau, 3))',
    "```",
    "",
    "The rotation rows are the world rotation vector φ, `exp([φ]×) = R R_0^T`, continuous",
    "through π; a redundant arm's null-space term is an acceleration scaled by the inertia",
    "(see [equations.md](equations.md)).",
]


def _rules_section() -> list[str]:
    """The rules the table follows, from the code's own constants."""
    from maxwell_control import robots
    from maxwell_control.model_checks import OPT_OUT
    from sim.physics.plant import RK4_STIFF_LIMIT

    robots.robot_names()  # discovery fills SKIPPED
    tiers = "; ".join("/".join(t) for t in robots.TOOL_FRAME_TIERS)
    out = [
        "## Rules (from `maxwell_control.robots` and `sim.studies.arms`)",
        "",
        "- **Discovery**: every `*.urdf` under example-robot-data's `robots` folder "
        "(found from the installed distribution's file list) that is a serial arm after "
        f"locking: each joint the child of the one before, 1-DoF, at least {robots.MIN_ARM_DOF}. "
        "Name: the file's stem (`package/stem` when two files share a stem); a file the "
        "curated robots already name is an alias (`ur5_robot` -> `ur5`).",
        f"- **Locked joints**: moving joints whose name matches `{robots.GRIPPER_PATTERN.pattern}` "
        "(case-insensitive) or that mimic another, unless fewer than "
        f"{robots.MIN_ARM_DOF} joints would remain; held at 0 clipped into their limits.",
        f"- **End-effector frame**: on the last joint, the first tier of name tokens that "
        f"matches ({tiers}), else the frame farthest from the joint; when that is at the "
        "joint's origin, a frame `tip` at twice the last body's centre of mass. "
        "`NAME:TYPE` picks one of several frames of the same name.",
        "- **Task**: 6+ joints `pose`, 3-5 `position`, 2 the two world axes the frame moves "
        "along most. **Posture q0**: of the limits' midpoint and "
        f"{robots.Q0_CANDIDATES - 1} seeded draws in the central half of each range, the "
        "one with gravity torque <= half the effort limit and the best-conditioned task "
        "Jacobian.",
        "- **True friction**: the curated robots' assumed values "
        f"({', '.join(f'{k} {v:g}' for k, v in TRUE_FRICTION.items())} N m s/rad); else "
        f"the URDF damping, and where that is 0, {DEFAULT_FRICTION_RATE:g} 1/s x M_q[i,i] at q0 "
        "(printed by `maxwell-sim run --robot`).",
        f"- **Push scaling**: the push uses at most {PUSH_EFFORT_SHARE:.0%} of each joint's "
        "effort headroom (limit minus gravity torque at q0) as |J^T F|; the factor is the "
        "`push scale` column.",
        f'- **Plant**: `Plant(integrator="rk4")`, one 1 ms step per control period; '
        f"where h lambda_max(M^-1 B) > {RK4_STIFF_LIMIT:g} the stiff scheme "
        "(implicit friction, `rk4-stiff`).",
        f"- **Robot-file checks** on the links that move; the opt-out: {OPT_OUT}.",
        "",
        "## Files of example-robot-data that are not in the table",
        "",
        "| file | why |",
        "| --- | --- |",
    ]
    for rel, why in sorted(robots.SKIPPED.items()):
        why = why.replace("|", "/")
        out.append(f"| {rel} | {why[:140] + ('...' if len(why) > 140 else '')} |")
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m sim.studies.arms [--out docs/robots.md] [--jobs N]``: the population
    table."""
    import argparse
    from concurrent.futures import ProcessPoolExecutor

    ap = argparse.ArgumentParser(prog="python -m sim.studies.arms")
    ap.add_argument("--out", type=Path, default=Path("docs/robots.md"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    names = population_names()
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = list(pool.map(population_record, names))
    cmd = "python -m sim.studies.arms"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(population_table(rows, cmd))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
