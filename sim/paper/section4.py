"""The paper's Section 4 simulations as named scenarios.

Every scenario uses the paper's numbers (``../shared/paper-notes.md``): F = 0.2 N,
M_d = diag(0.5, 0.5) kg, K_d = (100, 100) N/m, C_d = (2, 2) N s/m unless the figure
changes them, G_p = 10000 1/s^2, G_v = 1000 1/s, 1 kHz control, the true viscous
friction 0.05 N m s/rad and the controller's 0.04 (error -0.01). Choices the paper
leaves open are marked *assumption*:

- Fig. 9's force turns at 2 pi rad/s, so over its 0.5 s it sweeps half a circle from +x
  through +y to -x (*assumption*: the paper does not give the rate).
- Fig. 10's cases carry one error each: the friction error alone (the Fig. 5 case), or
  +20% on mass, COM position, link length or link radius of both links alone
  (*assumption*: the paper's wording "similar to the viscous friction coefficient error"
  is read as "in place of").
- Durations (8 s; 10 s and 8 s for Fig. 7) let the slowest pole settle: the IPL runs end
  within 0.01 mm of C_d^-1 ∫F dt; nominal control, slowed by its friction error, within 0.3 mm.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController
from maxwell_control.fast_planar import PlanarTwoJointController
from sim.loop.runner import SimulationResult, simulate
from sim.physics.errors import InjectedError, apply_errors
from sim.physics.finger import Q_INITIAL, FingerParameters, finger_model
from sim.physics.plant import Plant
from sim.world.forces import ConstantForce, ForceProfile, ForceSequence, RotatingForce

CONTROLLERS = ("nominal", "ipl")
FRICTION_ERROR = InjectedError("friction", -0.01)
F_PAPER = 0.2  # N


@dataclass(frozen=True)
class Scenario:
    """One simulation case of the paper.

    Attributes:
        name: Figure id, ``"fig5"`` ... ``"fig10"``.
        case: Case within the figure (``"friction"``, ``"mdkd"``, ``"cd4"``, ...).
        title: Human-readable label.
        force: External force profile, N, world axes.
        M_d, K_d, C_d: Diagonals of the target model, kg, N/m, N s/m.
        errors: Errors of the controller's model against the true finger.
        duration: Simulated time, s.
        G_p, G_v: IPL gains (diagonals), 1/s^2 and 1/s.
        dt, dt_sub: Control period and plant sub-step, s.
        integrator: The plant's scheme (:data:`sim.physics.plant.INTEGRATORS`): one 1 ms
            trapezoidal sub-step per period by default (see :mod:`sim.physics.plant`; within
            0.05 mm of a 1/16 ms explicit reference for every case, tests/test_plant.py).
    """

    name: str
    case: str
    title: str
    force: ForceProfile
    M_d: tuple[float, float] = (0.5, 0.5)
    K_d: tuple[float, float] = (100.0, 100.0)
    C_d: tuple[float, float] = (2.0, 2.0)
    errors: tuple[InjectedError, ...] = (FRICTION_ERROR,)
    duration: float = 8.0
    G_p: tuple[float, float] = (10000.0, 10000.0)
    G_v: tuple[float, float] = (1000.0, 1000.0)
    q0: tuple[float, ...] = tuple(Q_INITIAL)
    dt: float = 1e-3
    dt_sub: float = 1e-3
    integrator: str = "trapezoidal"
    true_params: FingerParameters = field(default_factory=FingerParameters)

    @property
    def key(self) -> str:
        return f"{self.name}/{self.case}"

    def deformation(self) -> MaxwellModel:
        return MaxwellModel(self.M_d, self.K_d, self.C_d)

    def build(
        self, controller: str, dt_sub: float | None = None, integrator: str | None = None
    ) -> tuple[PlasticDeformationController, Plant]:
        """The controller (on the erroneous model) and the plant (the true finger).

        ``dt_sub`` (s) and ``integrator`` override the scenario's plant settings.
        """
        if controller not in CONTROLLERS:
            raise ParameterError("controller", controller, f"must be one of {CONTROLLERS}")
        model_params = apply_errors(self.true_params, self.errors)
        ctrl = PlanarTwoJointController(
            finger_model(model_params),
            self.deformation(),
            dt=self.dt,
            ipl=controller == "ipl",
            G_p=self.G_p,
            G_v=self.G_v,
        )
        plant = Plant(
            finger_model(self.true_params),
            dt_sub=dt_sub or self.dt_sub,
            integrator=integrator or self.integrator,
        )
        return ctrl, plant

    def run(
        self, controller: str, dt_sub: float | None = None, integrator: str | None = None
    ) -> SimulationResult:
        """Simulate with ``controller`` in ``("nominal", "ipl")`` (plant overrides as in build)."""
        ctrl, plant = self.build(controller, dt_sub, integrator)
        meta = {
            "scenario": self.name,
            "case": self.case,
            "controller": controller,
            "title": self.title,
            "M_d": list(self.M_d),
            "K_d": list(self.K_d),
            "C_d": list(self.C_d),
            "G_p": list(self.G_p),
            "G_v": list(self.G_v),
            "errors": [e.label() for e in self.errors],
        }
        return simulate(ctrl, plant, self.force, self.duration, np.array(self.q0), meta=meta)


def _both_axes() -> ConstantForce:
    return ConstantForce([F_PAPER, F_PAPER], 0.0, 0.5)


def section4_scenarios() -> list[Scenario]:
    """Every case of the paper's Section 4 (Figs. 5-10)."""
    out = [
        Scenario("fig5", "friction", "Friction error -0.01 (Figs. 5, 6)", _both_axes()),
        Scenario(
            "fig7", "mdkd", "M_d=2, K_d=1000, C_d=2", _both_axes(),
            M_d=(2.0, 2.0), K_d=(1000.0, 1000.0), C_d=(2.0, 2.0), duration=10.0,
        ),
        Scenario(
            "fig7", "cd4", "M_d=2, K_d=1000, C_d=4", _both_axes(),
            M_d=(2.0, 2.0), K_d=(1000.0, 1000.0), C_d=(4.0, 4.0), duration=8.0,
        ),
        Scenario(
            "fig8", "sequential", "0.2 N along Y, then along X",
            ForceSequence([((0.0, F_PAPER), 0.5), ((F_PAPER, 0.0), 0.5)]),
        ),
        Scenario("fig8", "simultaneous", "0.2 N along X and Y at once", _both_axes()),
        Scenario(
            "fig9", "circular", "0.2 N turning half a circle in 0.5 s",
            RotatingForce(F_PAPER, omega=2.0 * np.pi, phase=0.0, t_start=0.0, t_end=0.5),
        ),
        Scenario("fig10", "friction", "Err: friction -0.01", _both_axes()),
    ]  # fmt: skip
    for kind in ("mass", "com", "length", "radius"):
        out.append(
            Scenario(
                "fig10", kind, f"Err: {kind} +20%", _both_axes(),
                errors=(InjectedError(kind, 0.2),),
            )
        )  # fmt: skip
    return out


def get_scenario(key: str) -> Scenario:
    """A scenario by ``"name/case"`` (e.g. ``"fig7/cd4"``) or by name if it has one case."""
    scenarios = section4_scenarios()
    matches = [s for s in scenarios if s.key == key or (s.name == key and "/" not in key)]
    if len(matches) != 1:
        raise ParameterError(
            "scenario", key, f"must be one of {[s.key for s in scenarios]} or a unique name"
        )
    return matches[0]
