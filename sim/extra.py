"""The ``sim`` extra: the packages the simulator needs beyond :mod:`maxwell_control`'s.

``pip install maxwell-control`` installs the control library alone (what a robot runs);
``pip install "maxwell-control[sim]"`` adds these. :func:`require_sim_extra` looks them up
without importing them, so that ``maxwell-sim`` can say what is missing in one line.
"""

from __future__ import annotations

import importlib.util

from maxwell_control import MissingDependencyError

#: The ``sim`` extra of pyproject.toml: distribution name -> the module it provides.
SIM_EXTRA: dict[str, str] = {
    "matplotlib": "matplotlib",
    "meshcat": "meshcat",
    "u-msgpack-python": "umsgpack",
    "tornado": "tornado",
    "yourdfpy": "yourdfpy",
}


def missing_sim_packages() -> list[str]:
    """The distributions of the ``sim`` extra whose module cannot be found."""
    return [dist for dist, module in SIM_EXTRA.items() if importlib.util.find_spec(module) is None]


def require_sim_extra(feature: str) -> None:
    """Raise :class:`~maxwell_control.MissingDependencyError` naming every missing package
    of the ``sim`` extra and the command that installs it; ``feature`` names what needs it."""
    missing = missing_sim_packages()
    if missing:
        raise MissingDependencyError(feature, missing, extra="sim")
