"""The old import path of the arms' error injection; the one injector is
:mod:`sim.physics.errors` (finger and any arm). Kept so that existing imports
(``notebooks/03_your_own_arm.ipynb``) work; new code imports :mod:`sim.physics.errors`."""

from sim.physics.errors import (
    MODEL_KINDS as ARM_KINDS,
)
from sim.physics.errors import (
    MODEL_RELATIVE_KINDS as ARM_RELATIVE_KINDS,
)
from sim.physics.errors import (
    ArmError,
    apply_model_errors,
    parse_error,
)

__all__ = ["ARM_KINDS", "ARM_RELATIVE_KINDS", "ArmError", "apply_model_errors", "parse_error"]
