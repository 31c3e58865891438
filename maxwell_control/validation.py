"""Argument checks shared by the public constructors (never ``assert``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .exceptions import ParameterError

_F64 = np.dtype(np.float64)


def _is_text(v: Any) -> bool:
    """Text, or a byte buffer (which numpy would parse as digits)."""
    if isinstance(v, memoryview):
        return v.format in ("B", "b", "c")
    return isinstance(v, str | bytes | bytearray) or (
        isinstance(v, np.ndarray) and v.dtype.kind in ("S", "U")
    )


def _is_complex(v: Any) -> bool:
    return isinstance(v, complex | np.complexfloating) or (
        isinstance(v, np.ndarray) and v.dtype.kind == "c"
    )


def _is_bool(v: Any) -> bool:
    return isinstance(v, bool | np.bool_) or (isinstance(v, np.ndarray) and v.dtype.kind == "b")


def _has_bool(value: Any) -> bool:
    """A bool anywhere in a (nested) list or tuple (numpy would read it as 0 or 1)."""
    if isinstance(value, list | tuple):
        return any(_has_bool(v) for v in value)
    return _is_bool(value)


def as_real_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a new float array (any shape; not checked for finiteness).

    Raises:
        ParameterError: named ``name``, for None (also as an entry: numpy would make it
            NaN), a bool (numpy would make it 0 or 1), complex input, text (numpy would
            parse ``"1e4"``), ragged nesting, numbers too large for a float, or anything
            else that is not numeric.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:  # the common case, quickly
        return value.copy()
    if value is None:
        raise ParameterError(name, value, "must be numeric")
    if _has_bool(value):
        raise ParameterError(name, value, "must be numeric, not True or False")
    inferred = None  # the array numpy makes of a list or tuple (its dtype tells the kind)
    if isinstance(value, list | tuple):
        try:
            inferred = np.asarray(value)
        except ValueError as exc:  # ragged nesting
            raise ParameterError(name, value, "must be numeric, not a ragged nesting") from exc
        except (TypeError, OverflowError) as exc:
            raise ParameterError(name, value, "must be numeric") from exc
    elif isinstance(value, np.ndarray):
        inferred = value
    entries = inferred.ravel() if inferred is not None and inferred.dtype.kind == "O" else ()
    if (
        _is_complex(inferred if inferred is not None else value)
        or np.iscomplexobj(value)
        or any(_is_complex(v) for v in entries)
    ):
        raise ParameterError(name, value, "must be real (complex input is not accepted)")
    if _is_text(inferred if inferred is not None else value) or any(_is_text(v) for v in entries):
        raise ParameterError(name, value, "must be numeric, not text")
    if any(v is None for v in entries):
        raise ParameterError(name, value, "must be numeric (an entry is None)")
    if any(_has_bool(v) for v in entries):  # an object array holding a bool
        raise ParameterError(name, value, "must be numeric, not True or False")
    try:
        return np.array(value, dtype=float)
    except OverflowError as exc:
        raise ParameterError(name, value, "must be finite (too large for a float)") from exc
    except (TypeError, ValueError) as exc:
        raise ParameterError(name, value, "must be numeric") from exc


def all_finite(a: np.ndarray) -> bool:
    """True when every entry of the float array ``a`` is finite.

    A finite sum proves it (a NaN or an Inf makes the sum NaN or Inf); a sum that
    overflows is decided entry by entry. For the small arrays of a control step this is
    several times faster than ``np.isfinite(a).all()``, which larger arrays use.
    """
    if a.size > 64:
        return bool(np.isfinite(a).all())
    entries = a.tolist() if a.ndim == 1 else a.ravel().tolist()
    return math.isfinite(sum(entries)) or bool(np.isfinite(a).all())


def freeze_arrays(value: Any) -> None:
    """Make every numpy array in ``value`` read-only: the value itself, the items of a
    tuple, list or dict, and the fields of a dataclass instance, recursively (records and
    values; other objects are left alone). Unpickling and ``copy.deepcopy`` bring arrays
    back writable; the objects whose arrays are read-only call this in ``__setstate__``."""
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
    elif isinstance(value, tuple | list):
        for item in value:
            freeze_arrays(item)
    elif isinstance(value, dict):
        for item in value.values():
            freeze_arrays(item)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            freeze_arrays(getattr(value, f.name, None))


def as_finite_vector(name: str, value: Any, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a new 1-D float array, checking its size and finiteness.

    The result never shares memory with ``value``.
    """
    if type(value) is np.ndarray and value.dtype is _F64 and value.ndim == 1:
        if size is not None and value.shape[0] != size:
            raise ParameterError(name, value, f"must have shape ({size},), got {value.shape}")
        out = value.copy()
        if not all_finite(out):
            raise ParameterError(name, value, "must be finite (no NaN or Inf)")
        return out
    try:
        ndim = np.ndim(value)
    except (TypeError, ValueError) as exc:  # ragged nesting
        raise ParameterError(name, value, "must be a vector of numbers") from exc
    arr = as_real_array(name, value).reshape(-1) if ndim <= 1 else None
    if arr is None:
        raise ParameterError(
            name, value, f"must be a vector, not an array of shape {np.shape(value)}"
        )
    if size is not None and arr.shape != (size,):
        raise ParameterError(name, value, f"must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, "must be finite (no NaN or Inf)")
    return arr


def as_positive_scalar(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    arr = as_real_array(name, value)
    if arr.ndim != 0:
        raise ParameterError(name, value, "must be a number")
    x = float(arr)
    if not np.isfinite(x) or x <= 0.0:
        raise ParameterError(name, value, "must be finite and > 0")
    return x


def as_nonnegative_scalar(name: str, value: Any, unit: str = "") -> float:
    """Return ``value`` as a finite float >= 0 (``unit`` only words the error)."""
    arr = as_real_array(name, value)
    if arr.ndim != 0:
        raise ParameterError(name, value, "must be a number")
    x = float(arr)
    if not np.isfinite(x) or x < 0.0:
        raise ParameterError(name, value, f"must be finite and >= 0{', ' + unit if unit else ''}")
    return x


def as_matrix(name: str, value: Any, n: int, *, spd: bool, allow_zero: bool = False) -> np.ndarray:
    """Return an (n, n) matrix from a scalar, a length-n diagonal or an (n, n) matrix.

    Args:
        name: Parameter name used in error messages.
        value: Scalar (isotropic), vector (diagonal) or square matrix.
        n: Task dimension.
        spd: Require symmetric positive definite. Otherwise symmetric positive
            semi-definite (gains), with ``allow_zero`` deciding whether all-zero is accepted.
        allow_zero: With ``spd=False``, accept the zero matrix.
    """
    arr = as_real_array(name, value)
    if arr.ndim == 0:
        mat = float(arr) * np.eye(n)
    elif arr.ndim == 1:
        if arr.shape != (n,):
            raise ParameterError(
                name, value, f"a diagonal must have {n} entries, got {arr.shape[0]}"
            )
        mat = np.diag(arr)
    elif arr.ndim == 2:
        if arr.shape != (n, n):
            raise ParameterError(name, value, f"must have shape ({n}, {n}), got {arr.shape}")
        mat = arr.copy()
    else:
        raise ParameterError(
            name, value, f"must be a scalar, a vector or a matrix, got ndim={arr.ndim}"
        )
    if not np.all(np.isfinite(mat)):
        raise ParameterError(name, value, "must be finite (no NaN or Inf)")
    if not np.allclose(mat, mat.T, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(mat).max())):
        raise ParameterError(name, value, "must be symmetric")
    mat = 0.5 * (mat + mat.T)
    eig = np.linalg.eigvalsh(mat)
    if spd:
        if eig.min() <= 0.0:
            raise ParameterError(
                name, value, f"must be positive definite (smallest eigenvalue {eig.min():.3g})"
            )
    else:
        if eig.min() < -1e-12 * max(1.0, abs(eig.max())):
            raise ParameterError(
                name, value, f"must be positive semi-definite (smallest eigenvalue {eig.min():.3g})"
            )
        if not allow_zero and np.all(mat == 0.0):
            raise ParameterError(name, value, "must not be zero")
    return mat


def as_joint_gain(name: str, value, nv: int, unit: str) -> np.ndarray:
    """A per-joint gain (nv,) from a scalar or a vector, checked finite and >= 0 (``unit``
    only words the error)."""
    if np.ndim(value) == 0:
        value = [as_nonnegative_scalar(name, value, unit)] * nv
    arr = as_finite_vector(name, value, nv)
    if np.any(arr < 0.0):
        raise ParameterError(name, value, "must be >= 0" + (f", {unit}" if unit else ""))
    return arr


def as_flag(name: str, value: Any) -> bool:
    """``value`` as a bool: only True or False (a numpy bool too), never a truthy object."""
    if not isinstance(value, bool | np.bool_):
        raise ParameterError(name, value, "must be True or False")
    return bool(value)


def as_stability_margin(value: Any) -> float:
    """A sampled loop's stability margin: a float with ``0 <= margin < 1`` (the spectral
    radius must stay at most ``1 - margin``); ParameterError named ``stability_margin``."""
    margin = as_nonnegative_scalar("stability_margin", value)
    if not margin < 1.0:
        raise ParameterError("stability_margin", value, "must be below 1")
    return margin


def as_force_map(
    name: str, value: Any, frames: Sequence[str], dims: Sequence[int]
) -> tuple[np.ndarray, ...]:
    """A mapping ``frame name -> force`` as one new float vector per frame of ``frames``
    (``dims[i]`` entries each; a frame missing from the mapping has zero force).

    Raises:
        ParameterError: not a mapping, a key that is not one of ``frames`` (named), or a
            force of the wrong size or not finite (named ``name[frame]``).
    """
    if not isinstance(value, Mapping):
        raise ParameterError(name, value, "must map frame names to forces")
    unknown = [f for f in value if f not in frames]
    if unknown:
        raise ParameterError(name, unknown[0], f"{unknown[0]!r} is not one of {list(frames)}")
    return tuple(
        as_finite_vector(f"{name}[{f!r}]", value[f], m) if f in value else np.zeros(m)
        for f, m in zip(frames, dims, strict=True)
    )
