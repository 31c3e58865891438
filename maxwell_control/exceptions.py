"""Exception tree of the project.

Every error raised on purpose by :mod:`maxwell_control` or :mod:`sim` derives from
:class:`MaxwellControlError`.  Errors about a bad argument also derive from
:class:`ValueError`, so ``except ValueError`` keeps working for callers that expect it.
Each error carries the data that caused it as attributes.
"""

from __future__ import annotations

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
    """A robot description cannot be loaded or is not usable (file, XML, physics)."""

    def __init__(self, source: str, problem: str) -> None:
        self.source = source
        self.problem = problem
        super().__init__(f"{source}: {problem}")


class FrameNotFoundError(ModelError, KeyError):
    """A frame name does not exist in the robot model.

    Attributes:
        frame: The name that was asked for.
        available: The frame names the model has.
    """

    def __init__(self, frame: str, available: list[str], source: str = "robot model") -> None:
        self.frame = frame
        self.available = list(available)
        super().__init__(source, f"no frame named {frame!r}; frames: {self.available}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return f"{self.source}: {self.problem}"


class NumericalError(MaxwellControlError, ArithmeticError):
    """A computation produced a non-finite value from finite inputs, or cannot be done
    (an exactly singular Jacobian without damping); its result is never emitted."""
