"""Plastic deformation control (Maxwell model) with an inner position loop, on Pinocchio.

This package is what runs on a robot: deformation models, the robot-model wrapper and
the controllers, and robots by name (``load_robot``). It depends on pinocchio (with its
Eigen bindings, eigenpy), numpy and example-robot-data (robots by name);
``inspect_urdf`` also uses yourdfpy, which comes with the simulator (``sim``) in the
``sim`` extra: ``pip install "maxwell-control[sim]"``.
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
    MissingDependencyError,
    ModelError,
    ModelWarning,
    NumericalError,
    ParameterError,
    SimulationDivergedError,
)
from .fast_planar import PlanarTwoJointController
from .robot_model import TASK_PRESETS, RobotModel, armature_from_transmissions, lock_joints
from .robots import (
    RobotSpec,
    UrdfReport,
    example_robot_data_dir,
    inspect_urdf,
    list_robots,
    load_robot,
    package_dirs,
    register_robot,
    resolve_package_uri,
    robot_names,
    robot_spec,
    spec_from_urdf,
)
from .sensor_frame import WrenchSensor, sensor_force_to_world

__all__ = [
    "TASK_PRESETS",
    "DeformationModel",
    "FrameNotFoundError",
    "MaxwellControlError",
    "MaxwellModel",
    "MissingDependencyError",
    "ModelError",
    "ModelWarning",
    "SimulationDivergedError",
    "NumericalError",
    "ParameterError",
    "PlanarTwoJointController",
    "PlasticDeformationController",
    "ReferenceState",
    "RobotModel",
    "RobotSpec",
    "UrdfReport",
    "TorqueTerms",
    "VoigtModel",
    "WrenchSensor",
    "ZenerModel",
    "armature_from_transmissions",
    "example_robot_data_dir",
    "inspect_urdf",
    "list_robots",
    "load_robot",
    "lock_joints",
    "package_dirs",
    "register_robot",
    "resolve_package_uri",
    "rk4_step",
    "sensor_force_to_world",
    "robot_names",
    "robot_spec",
    "spec_from_urdf",
]

__version__ = "0.1.0"
