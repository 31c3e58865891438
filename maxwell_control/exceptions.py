"""Exception tree of the project.

Every error raised on purpose by :mod:`maxwell_control` or :mod:`sim` derives from
:class:`MaxwellControlError`.  Errors about a bad argument also derive from
:class:`ValueError`, so ``except ValueError`` keeps working for callers that expect it.
Each error carries the data that caused it as attributes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


class MaxwellControlError(Exception):
    """Root of the project's exceptions."""


class ParameterError(MaxwellControlError, ValueError):
    """A parameter has the wrong shape, is not finite, or violates a constraint.

    Attributes:
        name: Name of the offending parameter, as the caller spelled it.
        value: The value that was rejected.
        reason: Why it was rejected.
    """

    def __init__(self, name: str, value: Any, reason: str) -> None:
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"{name}: {reason} (got {value!r})")


class ModelError(MaxwellControlError):
    """A robot description cannot be loaded or is not usable (file, XML, physics).

    Attributes:
        source: The file (or ``"<urdf string>"``, or the model's name).
        problem: What is wrong.
        element: The URDF element at fault (e.g. ``"link 'wrist'"``), when known.
        value: The rejected value, when there is one.
    """

    def __init__(
        self, source: str, problem: str, element: str | None = None, value: Any = None
    ) -> None:
        self.source = source
        self.problem = problem
        self.element = element
        self.value = value
        super().__init__(f"{source}: {problem}")


class FrameNotFoundError(ModelError, KeyError):
    """A frame name does not exist in the robot model, or names several frames.

    Attributes:
        frame: The name that was asked for.
        available: The frame names the model has (each once).
        candidates: When the name is ambiguous, one ``(name, type, parent joint)`` per
            frame of that name (type: Pinocchio's ``BODY``, ``JOINT``, ``FIXED_JOINT``,
            ``OP_FRAME`` or ``SENSOR``); empty when the name does not exist.
    """

    def __init__(
        self,
        frame: str,
        available: list[str],
        source: str = "robot model",
        candidates: list[tuple[str, str, str]] | None = None,
    ) -> None:
        self.frame = frame
        self.available = list(dict.fromkeys(available))
        self.candidates = list(candidates or ())
        if self.candidates:
            listed = "; ".join(
                f"{n!r} of type {t} on joint {j!r} (choose it with ee_frame={n + ':' + t!r})"
                for n, t, j in self.candidates
            )
            problem = f"{len(self.candidates)} frames are named {frame!r}: {listed}"
        else:
            problem = f"no frame named {frame!r}; frames: {self.available}"
        super().__init__(source, problem)

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return f"{self.source}: {self.problem}"


class MissingDependencyError(MaxwellControlError, ImportError):
    """A feature needs a package that is not installed; the message says how to install it.

    ``pip install maxwell-control`` installs what a robot needs (pinocchio, eigenpy, numpy,
    example-robot-data); the simulator's packages come with the ``sim`` extra. Also an
    :class:`ImportError`, whose ``name`` is the first missing distribution.

    Attributes:
        feature: What needs the packages (``"maxwell_control.inspect_urdf"``, ``"maxwell-sim"``).
        packages: The missing distributions, as pip names them.
        extra: The extra of ``maxwell-control`` that installs them.
        command: The command that installs them.
    """

    def __init__(self, feature: str, packages: Sequence[str], extra: str = "sim") -> None:
        self.feature = feature
        self.packages = tuple(packages)
        self.extra = extra
        self.command = f'pip install "maxwell-control[{extra}]"'
        super().__init__(
            f"{feature} needs the {extra!r} extra; not installed: {', '.join(self.packages)}; "
            f"install it with: {self.command}",
            name=self.packages[0] if self.packages else None,
        )


class ModelWarning(UserWarning):
    """A robot description is physically doubtful but simulable (e.g. an inertia that
    violates the triangle inequality)."""


class NumericalError(MaxwellControlError, ArithmeticError):
    """A computation produced a non-finite value from finite inputs, or cannot be done
    (an exactly singular Jacobian without damping); its result is never emitted."""


class SimulationDivergedError(NumericalError):
    """A simulation's state became non-finite or left every physical bound.

    Attributes:
        t: Simulated time of the step that diverged, s.
        joint: Name of the first joint whose position or velocity diverged.
        value: Its velocity (rad/s or m/s) or position at that step.
    """

    def __init__(self, t: float, joint: str, value: float, hint: str = "") -> None:
        self.t = float(t)
        self.joint = joint
        self.value = float(value)
        msg = f"the simulation diverged at t = {self.t:.6g} s: joint {joint!r} reached {value!r}"
        super().__init__(msg + (f"; {hint}" if hint else ""))
