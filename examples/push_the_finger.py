"""Push the paper's finger and watch it yield: Voigt springs back, Maxwell stays.

The true finger (sim.physics) is pushed with 0.2 N along x and y for 0.5 s; the
controller (maxwell_control) runs on a model with the paper's friction error, with the
inner position loop. Run: ``python examples/push_the_finger.py`` (any directory).
"""

import numpy as np

from maxwell_control import MaxwellModel, PlasticDeformationController, VoigtModel
from sim.loop.runner import simulate
from sim.physics.errors import InjectedError, apply_errors
from sim.physics.finger import Q_INITIAL, FingerParameters, finger_model
from sim.physics.plant import Plant
from sim.world.forces import ConstantForce

true_finger = FingerParameters()
controller_finger = apply_errors(true_finger, [InjectedError("friction", -0.01)])  # N m s/rad
push = ConstantForce([0.2, 0.2], 0.0, 0.5)  # N, world x and y, from 0 to 0.5 s

for name, deformation in (
    ("Voigt (impedance)", VoigtModel([0.5, 0.5], [100, 100], [2, 2])),
    ("Maxwell (plastic)", MaxwellModel([0.5, 0.5], [100, 100], [2, 2])),
):
    ctrl = PlasticDeformationController(
        finger_model(controller_finger), deformation, dt=1e-3, ipl=True, G_p=1e4, G_v=1e3
    )
    plant = Plant(finger_model(true_finger), dt_sub=1e-3, integrator="trapezoidal")
    result = simulate(ctrl, plant, push, 4.0, np.array(Q_INITIAL))
    peak = 1e3 * np.abs(result.r_e_true_world).max()
    end = 1e3 * result.r_e_true_world[-1]
    print(f"{name:18s} peak {peak:5.1f} mm, after 4 s at ({end[0]:5.1f}, {end[1]:5.1f}) mm")
