"""Plastic deformation control (Maxwell model) with an inner position loop, on Pinocchio.

This package is what runs on a robot: deformation models, the robot-model wrapper and
the controllers. It depends on pinocchio and numpy only. The simulator lives in ``sim``.
"""

from .controller import PlasticDeformationController, TorqueTerms
from .deformation import (
    DeformationModel,
    MaxwellModel,
    ReferenceState,
    VoigtModel,
    ZenerModel,
    rk4_step,
)
from .exceptions import (
    FrameNotFoundError,
    MaxwellControlError,
    ModelError,
    NumericalError,
    ParameterError,
)
from .robot_model import RobotModel, armature_from_transmissions

__all__ = [
    "DeformationModel",
    "FrameNotFoundError",
    "MaxwellControlError",
    "MaxwellModel",
    "ModelError",
    "NumericalError",
    "ParameterError",
    "PlasticDeformationController",
    "ReferenceState",
    "RobotModel",
    "TorqueTerms",
    "VoigtModel",
    "ZenerModel",
    "armature_from_transmissions",
    "rk4_step",
]

__version__ = "0.1.0"
