"""Section 4 with the exact model: nominal control realizes the Maxwell model (eq. 9).

The desired path is the deformation model's exact solution (a matrix exponential) under
the same force samples, held over each 1 ms period: an independent reference. What is
left is the sampling error of a torque held over the period, about 0.4% of the travel
for the paper's softest model. A dropped ``dJ dq`` (0.72 mm on Fig. 5) or a flipped
``E F`` (3.7 mm) shows far beyond it (measured by planting them).
"""

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from sim.paper.section4 import get_scenario


def exact_path(model, forces: np.ndarray, dt: float) -> np.ndarray:
    """The model's displacement at each t_k (before sample k acts), exact ZOH solution."""
    n3, n = model.A.shape[0], model.B.shape[1]
    aug = np.zeros((n3 + n, n3 + n))
    aug[:n3, :n3], aug[:n3, n3:] = model.A, model.B
    E = expm(aug * dt)
    phi, gamma = E[:n3, :n3], E[:n3, n3:]
    s, out = np.zeros(n3), []
    for f in forces:
        out.append(s[:n].copy())
        s = phi @ s + gamma @ f
    return np.array(out)


@pytest.mark.parametrize(
    ("key", "bound_mm"),
    [("fig5/friction", 0.25), ("fig7/cd4", 0.01), ("fig9/circular", 0.3)],
)
def test_nominal_control_on_the_exact_model_follows_the_maxwell_model(key, bound_mm):
    scenario = replace(get_scenario(key), errors=())  # the controller's model is the plant
    result = scenario.run("nominal")
    ctrl, _ = scenario.build("nominal")
    desired = exact_path(ctrl.deformation, result.force_world, result.meta["dt"])
    assert np.abs(desired).max() > 0.02  # it moved: 25-50 mm
    deviation_mm = 1e3 * np.abs(result.r_e_true_world - desired).max()
    assert deviation_mm < bound_mm
