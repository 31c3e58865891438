"""Deformation models: the target behaviour of the endpoint.

Each model is a linear mechanical network of a virtual mass ``M``, spring ``K`` and
damper ``C`` (all (n, n) symmetric positive definite matrices, SI units: kg, N/m, N s/m)
driven by the measured external force ``F`` (N, world axes). The endpoint displacement
``x`` (m) is measured from the deformation equilibrium point ``r_0`` in world axes.
On the rotation rows of a pose task the same entries are rotational: ``x`` in rad (the
rotation vector of :mod:`maxwell_control.rotation`), ``F`` a torque in N m, ``M`` in
kg m^2, ``K`` in N m/rad and ``C`` in N m s/rad.

Every model is written as

    M ddx = F + f_ve(x, dx) + f_pl(w),        dw = g(x, dx, w, F),

where ``w`` is the model's internal state (n,) and the split of the right-hand side gives
the paper's torque terms: ``tau_VE = E f_ve``, ``tau_PL = E f_pl``, ``tau_IN = (E - J^T) F``
with ``E = M_q J^+ M_d^-1`` (eq. 9).

- :class:`VoigtModel` (impedance control): spring parallel to damper,
  ``M ddx + C dx + K x = F``; ``w`` is the impulse ``∫F dt``, which does not act.
- :class:`MaxwellModel` (plastic deformation control, eq. 5-8): spring in series with the
  damper, ``M ddx + K C^-1 M dx + K x = F + K C^-1 ∫F dt`` (eq. 7); ``w = ∫F dt``.
  Its rest position once the force is gone is ``C^-1 ∫F dt`` from any state.
- :class:`ZenerModel` (standard linear solid): a Maxwell arm (``K``, ``C``) parallel to an
  equilibrium spring ``K_e``; ``w = p`` is the Maxwell damper's displacement.

The reference state ``(x, dx, w)`` is advanced by the classical fourth-order Runge-Kutta
method with the force held constant over the step (zero-order hold, as a sampled sensor
gives it). For these linear models RK4 under a held input is the linear map
``s+ = Phi s + Gamma F`` with ``Phi = sum_{k=0..4} (hA)^k / k!`` and
``Gamma = h sum_{k=0..3} (hA)^k / (k+1)! B``, which :meth:`DeformationModel.transition`
caches per step size; :func:`rk4_step` is the textbook form and gives the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .exceptions import ParameterError
from .validation import as_matrix, as_positive_scalar, freeze_arrays


@dataclass
class ReferenceState:
    """State of a deformation model, all in world axes (rotation rows: rad, rad/s, N m s).

    Attributes:
        x: Displacement from the equilibrium point r_0, m (rad on rotation rows), (n,).
        dx: Velocity, m/s (rad/s), shape (n,).
        internal: The model's internal state ``w`` (see the model), shape (n,).
        impulse: ``∫F dt`` since the last reset, N s (N m s), shape (n,).
    """

    x: np.ndarray
    dx: np.ndarray
    internal: np.ndarray
    impulse: np.ndarray

    def copy(self) -> ReferenceState:
        return ReferenceState(
            self.x.copy(), self.dx.copy(), self.internal.copy(), self.impulse.copy()
        )


def rk4_step(
    derivative: Callable[[np.ndarray, np.ndarray], np.ndarray],
    state: np.ndarray,
    force: np.ndarray,
    dt: float,
) -> np.ndarray:
    """One classical RK4 step of ``ds/dt = derivative(s, force)`` with ``force`` held."""
    k1 = derivative(state, force)
    k2 = derivative(state + 0.5 * dt * k1, force)
    k3 = derivative(state + 0.5 * dt * k2, force)
    k4 = derivative(state + dt * k3, force)
    return state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def infer_dim(dim, **arrays) -> int:
    """The task dimension from ``dim`` or from the lengths of the matrix arguments."""
    lengths = {}
    for name, value in arrays.items():
        try:
            shape = np.shape(value)
        except (TypeError, ValueError) as exc:
            raise ParameterError(name, value, "must be a scalar, a vector or a matrix") from exc
        if len(shape) >= 1:
            lengths[name] = shape[0]
    if dim is not None:
        if isinstance(dim, bool) or not isinstance(dim, int | np.integer) or dim < 1:
            raise ParameterError("dim", dim, "must be a positive integer")
        return int(dim)
    if not lengths:
        return 2
    first_name, n = next(iter(lengths.items()))
    for name, size in lengths.items():
        if size != n:
            raise ParameterError(
                name,
                arrays[name],
                f"a diagonal must have {n} entries (as {first_name}), got {size}",
            )
    return int(n)


def _inverse(name: str, mat: np.ndarray) -> np.ndarray:
    """The inverse of an SPD matrix, or a ParameterError when it is not representable."""
    try:
        inv = np.linalg.inv(mat)
    except np.linalg.LinAlgError as exc:
        raise ParameterError(name, mat.tolist(), "is numerically singular") from exc
    if not np.all(np.isfinite(inv)):
        raise ParameterError(name, mat.tolist(), "is too small to invert in floating point")
    return inv


class DeformationModel:
    """Common interface of the linear deformation models.

    Args:
        M_d: Virtual mass, kg: scalar, diagonal (n,) or SPD (n, n).
        K_d: Virtual stiffness, N/m: same forms.
        C_d: Virtual damping, N s/m: same forms.
        dim: Task dimension n; by default the length of the vector or matrix
            arguments (2 when all three are scalars).

    Raises:
        ParameterError: a matrix is not symmetric positive definite or has the wrong size.

    The matrices are read-only (so are the inverses and maps derived from them): for
    other values build a new model (and give it to the controller, whose checks then run).
    """

    name = "deformation"

    def __init__(self, M_d, K_d, C_d, dim: int | None = None) -> None:
        self.dim = infer_dim(dim, M_d=M_d, K_d=K_d, C_d=C_d)
        self.M_d = as_matrix("M_d", M_d, self.dim, spd=True)
        self.K_d = as_matrix("K_d", K_d, self.dim, spd=True)
        self.C_d = as_matrix("C_d", C_d, self.dim, spd=True)
        self.M_d_inv = _inverse("M_d", self.M_d)
        self.C_d_inv = _inverse("C_d", self.C_d)
        self._transition_cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._step_maps: dict[float, np.ndarray] = {}  # dt: the map of step(), from transition(dt)
        with np.errstate(all="ignore"):  # an overflow is reported just below
            self._build()
        if not (np.all(np.isfinite(self._A)) and np.all(np.isfinite(self._B))):
            raise ParameterError(
                "M_d, K_d, C_d", repr(self), "the model's state matrix overflows a float"
            )
        # a model is a value: every matrix read-only, since what is derived from them (the
        # inverses, the state matrices, the cached RK4 maps) would not follow an edit
        freeze_arrays(vars(self))

    def __setstate__(self, state: dict) -> None:
        """Unpickled or deep-copied, arrays come back writable: read-only again
        (the matrices and the cached maps)."""
        vars(self).update(state)
        freeze_arrays(state)

    # -- to be provided by each model -------------------------------------------------
    def _build(self) -> None:
        """Set ``self._A`` (3n, 3n) and ``self._B`` (3n, n) of ds = A s + B F."""
        raise NotImplementedError

    def elastic_force(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """f_ve(x, dx), N: the part of M ddx that depends on the endpoint state."""
        raise NotImplementedError

    def plastic_force(self, internal: np.ndarray) -> np.ndarray:
        """f_pl(w), N: the part of M ddx that depends on the internal state."""
        raise NotImplementedError

    def rest_position(self, state: ReferenceState) -> np.ndarray:
        """Where the endpoint comes to rest once the force is gone, m (world axes)."""
        raise NotImplementedError

    # -- shared ---------------------------------------------------------------------
    def initial_state(self) -> ReferenceState:
        """The state at the equilibrium point: everything zero."""
        z = np.zeros(self.dim)
        return ReferenceState(z.copy(), z.copy(), z.copy(), z.copy())

    def force_maps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(F_x, F_dx, F_w)``, each (n, n): the model's forces as matrices,
        ``f_ve(x, dx) = F_x x + F_dx dx`` (N/m, N s/m) and ``f_pl(w) = F_w w``, read from
        :meth:`elastic_force` and :meth:`plastic_force` at the unit vectors (every model
        is linear). New arrays."""
        eye, zero = np.eye(self.dim), np.zeros(self.dim)
        F_x = np.column_stack([self.elastic_force(e, zero) for e in eye])
        F_dx = np.column_stack([self.elastic_force(zero, e) for e in eye])
        F_w = np.column_stack([self.plastic_force(e) for e in eye])
        return F_x, F_dx, F_w

    def acceleration(
        self, x: np.ndarray, dx: np.ndarray, internal: np.ndarray, force: np.ndarray
    ) -> np.ndarray:
        """Target acceleration ddx (m/s^2) at state (x, dx, w) under force F (eq. 8)."""
        return self.M_d_inv @ (force + self.elastic_force(x, dx) + self.plastic_force(internal))

    def derivative(self, s: np.ndarray, force: np.ndarray) -> np.ndarray:
        """ds/dt for the stacked state s = [x, dx, w] (3n,) under force F (N)."""
        return self._A @ s + self._B @ force

    @property
    def A(self) -> np.ndarray:
        """State matrix of ds = A s + B F, s = [x, dx, w]."""
        return self._A.copy()

    @property
    def B(self) -> np.ndarray:
        """Input matrix of ds = A s + B F."""
        return self._B.copy()

    def transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Gamma) such that one RK4 step of size dt is s+ = Phi s + Gamma F."""
        cached = self._transition_cache.get(dt) if type(dt) is float else None
        if cached is None:
            dt = as_positive_scalar("dt", dt)
            cached = self._transition_cache.get(dt)
        if cached is None:
            n3 = 3 * self.dim
            hA = dt * self._A
            eye = np.eye(n3)
            with np.errstate(all="ignore"):  # an overflow is reported just below
                hA2 = hA @ hA
                hA3 = hA2 @ hA
                phi = eye + hA + hA2 / 2.0 + hA3 / 6.0 + hA3 @ hA / 24.0
                gamma = dt * (eye + hA / 2.0 + hA2 / 6.0 + hA3 / 24.0) @ self._B
            if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(gamma))):
                raise ParameterError("dt", dt, f"the RK4 map of {self!r} overflows a float")
            phi.setflags(write=False)
            gamma.setflags(write=False)
            cached = (phi, gamma)
            self._transition_cache[dt] = cached
        return cached

    def step(self, state: ReferenceState, force, dt: float) -> ReferenceState:
        """Advance the reference by one RK4 step of dt seconds under a held force F (N)."""
        if type(force) is not np.ndarray or force.dtype != np.float64:
            force = np.asarray(force, dtype=float)
        if force.shape != (self.dim,):
            raise ParameterError("force", force, f"must have shape ({self.dim},)")
        s = self.step_map(dt) @ np.concatenate(
            (state.x, state.dx, state.internal, state.impulse, force)
        )
        n = self.dim
        return ReferenceState(s[:n], s[n : 2 * n], s[2 * n : 3 * n], s[3 * n :])

    def step_map(self, dt: float) -> np.ndarray:
        """The map of one :meth:`step` of dt seconds, (4n, 5n), read-only and cached:
        ``[x+; dx+; w+; I+] = [[Phi, 0, Gamma], [0, I, dt I]] [x; dx; w; I; F]``.

        ``I`` is the impulse ``∫F dt``; under the held force it advances by ``dt F`` exactly
        (what RK4 gives for ``dI/dt = F``).
        """
        cached = self._step_maps.get(dt) if type(dt) is float else None
        if cached is None:
            dt = as_positive_scalar("dt", dt)
            cached = self._step_maps.get(dt)
        if cached is None:
            cached = self._build_step_map(dt)
            self._step_maps[dt] = cached
        return cached

    def _build_step_map(self, dt: float) -> np.ndarray:
        phi, gamma = self.transition(dt)
        n = self.dim
        eye = np.eye(n)
        top = np.hstack((phi, np.zeros((3 * n, n)), gamma))
        bottom = np.hstack((np.zeros((n, 3 * n)), eye, dt * eye))
        out = np.vstack((top, bottom))
        out.setflags(write=False)
        return out

    def _stack(self, rows: list[list[np.ndarray]]) -> np.ndarray:
        return np.block(rows)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(M_d={self.M_d.tolist()}, K_d={self.K_d.tolist()}, "
            f"C_d={self.C_d.tolist()})"
        )


class VoigtModel(DeformationModel):
    """Impedance control: ``M ddx + C dx + K x = F``; rest position 0 (springs back).

    The internal state is the impulse ``∫F dt``, kept for logging; it does not act.
    """

    name = "voigt"

    def _build(self) -> None:
        n = self.dim
        Z, eye = np.zeros((n, n)), np.eye(n)
        Mi = self.M_d_inv
        self._A = self._stack([[Z, eye, Z], [-Mi @ self.K_d, -Mi @ self.C_d, Z], [Z, Z, Z]])
        self._B = np.vstack([Z, Mi, eye])

    def elastic_force(self, x, dx):
        return -(self.C_d @ dx + self.K_d @ x)

    def plastic_force(self, internal):
        return np.zeros(self.dim)

    def rest_position(self, state: ReferenceState) -> np.ndarray:
        return np.zeros(self.dim)


class MaxwellModel(DeformationModel):
    """Plastic deformation: spring K and damper C in series (eq. 5-7).

    ``M ddx + K C^-1 M dx + K x = F + K C^-1 ∫F dt``; internal state ``w = ∫F dt``.
    The damper position is ``p = C^-1 (∫F dt - M dx)``; since ``M dx + C p = ∫F dt``
    is conserved once the force is gone, the rest position is ``C^-1 ∫F dt`` (the paper's
    ``r_e(inf)``), independent of M and K.
    """

    name = "maxwell"

    def _build(self) -> None:
        n = self.dim
        Z, eye = np.zeros((n, n)), np.eye(n)
        Mi = self.M_d_inv
        self._KCinv = self.K_d @ self.C_d_inv
        self._KCinvM = self._KCinv @ self.M_d
        self._A = self._stack(
            [[Z, eye, Z], [-Mi @ self.K_d, -Mi @ self._KCinvM, Mi @ self._KCinv], [Z, Z, Z]]
        )
        self._B = np.vstack([Z, Mi, eye])

    def elastic_force(self, x, dx):
        return -(self._KCinvM @ dx + self.K_d @ x)

    def plastic_force(self, internal):
        return self._KCinv @ internal

    def rest_position(self, state: ReferenceState) -> np.ndarray:
        return self.C_d_inv @ state.internal


class ZenerModel(DeformationModel):
    """Standard linear solid: a Maxwell arm (K_d, C_d) parallel to a spring K_e.

    ``M ddx = F - K_e x - K_d (x - p)``, ``C_d dp = K_d (x - p)``; internal state ``w = p``.
    While a force acts, the Maxwell arm yields (against a held obstacle the reaction force
    relaxes from ``(K_d + K_e) x`` to ``K_e x``); once it is gone the spring K_e pulls the
    endpoint back to 0, with (for scalars and small M) the relaxation time
    ``C_d (K_d + K_e) / (K_d K_e)``. Rest position: 0.

    Args:
        K_e: Equilibrium (parallel) spring, N/m, SPD in the same forms as K_d.
    """

    name = "zener"

    def __init__(self, M_d, K_d, C_d, K_e, dim: int | None = None) -> None:
        dim = infer_dim(dim, M_d=M_d, K_d=K_d, C_d=C_d, K_e=K_e)
        self.K_e = as_matrix("K_e", K_e, dim, spd=True)
        super().__init__(M_d, K_d, C_d, dim)

    def _build(self) -> None:
        n = self.dim
        Z, eye = np.zeros((n, n)), np.eye(n)
        Mi = self.M_d_inv
        CiK = self.C_d_inv @ self.K_d
        self._A = self._stack(
            [[Z, eye, Z], [-Mi @ (self.K_d + self.K_e), Z, Mi @ self.K_d], [CiK, Z, -CiK]]
        )
        self._B = np.vstack([Z, Mi, Z])

    def elastic_force(self, x, dx):
        return -(self.K_d + self.K_e) @ x

    def plastic_force(self, internal):
        return self.K_d @ internal

    def rest_position(self, state: ReferenceState) -> np.ndarray:
        return np.zeros(self.dim)

    def relaxation_time(self) -> np.ndarray:
        """Per-axis return time constant C (K + K_e) / (K K_e), s, for diagonal matrices."""
        k, ke, c = np.diag(self.K_d), np.diag(self.K_e), np.diag(self.C_d)
        return c * (k + ke) / (k * ke)

    def __repr__(self) -> str:
        return super().__repr__()[:-1] + f", K_e={self.K_e.tolist()})"
