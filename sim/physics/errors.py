"""Error injection: the controller's model derived from the true robot's parameters.

The true robot keeps the nominal :class:`~sim.physics.finger.FingerParameters`; the controller
gets a copy with named errors applied. Fractions are relative (paper: +0.2 = +20%);
friction offsets are absolute, N m s/rad (paper: -0.01). A length error changes the
model's kinematics (joint placement and tip frame) and, with it, the inertia and the
COM position that scale with the length, never the true robot.

Kinds:
- ``mass``: link mass x (1 + e); the inertia follows (same shape, denser).
- ``com``: centre-of-mass position x (1 + e) along the link.
- ``length``: link length x (1 + e); COM stays at the same fraction of the length.
- ``radius``: link radius x (1 + e); the inertia follows.
- ``friction``: viscous friction + e (absolute, N m s/rad).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from maxwell_control import ParameterError
from sim.physics.finger import FingerParameters

RELATIVE_KINDS = ("mass", "com", "length", "radius")
KINDS = (*RELATIVE_KINDS, "friction")
_FIELD = {
    "mass": "mass",
    "com": "com_fraction",
    "length": "length",
    "radius": "radius",
    "friction": "viscous_friction",
}


@dataclass(frozen=True)
class InjectedError:
    """One named error of the controller's model.

    Attributes:
        kind: One of ``mass``, ``com``, ``length``, ``radius`` (relative) or
            ``friction`` (absolute, N m s/rad).
        value: Relative fraction (0.2 = +20%) or absolute offset for friction.
        links: 0-based link indices it applies to; None = all links.
    """

    kind: str
    value: float
    links: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParameterError("kind", self.kind, f"must be one of {KINDS}")
        if not np.isfinite(self.value):
            raise ParameterError("value", self.value, "must be finite")
        if self.kind in RELATIVE_KINDS and self.value <= -1.0:
            raise ParameterError("value", self.value, "a relative error must be > -1")
        if self.links is not None:
            object.__setattr__(self, "links", tuple(int(i) for i in self.links))

    def label(self) -> str:
        return f"{self.kind}{self.value:+g}"


def apply_errors(params: FingerParameters, errors: Iterable[InjectedError]) -> FingerParameters:
    """The parameters the controller believes in: ``params`` with ``errors`` applied."""
    links = list(params.links)
    for err in errors:
        indices = range(len(links)) if err.links is None else err.links
        for i in indices:
            if not 0 <= i < len(links):
                raise ParameterError("links", err.links, f"link index {i} out of range")
            field = _FIELD[err.kind]
            old = getattr(links[i], field)
            new = old + err.value if err.kind == "friction" else old * (1.0 + err.value)
            if err.kind == "friction" and new < 0.0:
                raise ParameterError(
                    "value", err.value, f"friction of link {i} would be negative ({new:g})"
                )
            links[i] = replace(links[i], **{field: new})
    return replace(params, links=tuple(links))


def random_errors(
    rng: np.random.Generator,
    kinds: Sequence[str] = RELATIVE_KINDS,
    max_fraction: float = 0.2,
    n_links: int = 2,
) -> list[InjectedError]:
    """Independent uniform errors in [-max_fraction, max_fraction] per kind and link.

    ``rng`` must be an explicit, seeded generator (``np.random.default_rng(seed)``).
    Friction draws are absolute, scaled by the same bound times 0.05 N m s/rad.
    """
    if not isinstance(rng, np.random.Generator):
        raise ParameterError("rng", rng, "must be a numpy.random.Generator")
    out = []
    for kind in kinds:
        if kind not in KINDS:
            raise ParameterError("kinds", kinds, f"unknown kind {kind!r}")
        for i in range(n_links):
            v = rng.uniform(-max_fraction, max_fraction)
            if kind == "friction":
                v *= 0.05
            out.append(InjectedError(kind, float(v), (i,)))
    return out
