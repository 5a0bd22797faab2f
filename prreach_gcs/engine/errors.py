"""Domain errors of the PRReach engine.

Each error also subclasses the builtin a caller would naturally catch (the python-control
habit), so ``except ValueError`` keeps working for code that does not know our types.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ArgumentError",
    "DimensionError",
    "EngineError",
    "GeometryError",
    "InfeasibleError",
    "NonFiniteError",
    "check_matrix",
]


class EngineError(Exception):
    """Base class of every error the engine raises on purpose."""


class ArgumentError(EngineError, ValueError):
    """An argument is out of its domain (a step, a degree, a form, a horizon)."""


class DimensionError(EngineError, ValueError):
    """An array has the wrong shape."""


class NonFiniteError(EngineError, ValueError):
    """An array holds NaN or infinity where a number is needed."""


class GeometryError(EngineError, ValueError):
    """A set or map geometry is empty, degenerate or invalid."""


class InfeasibleError(EngineError, RuntimeError):
    """The risk thresholds cannot be met (or were not met by the optimiser)."""


def check_matrix(
    name: str,
    value: object,
    shape: tuple[int | None, ...],
) -> np.ndarray:
    """Return ``value`` as a finite float array of ``shape`` or raise a precise error.

    ``None`` in ``shape`` accepts any size along that axis.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        wanted = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise DimensionError(
            f"Incompatible dimensions of {name}; expected {wanted} but found {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"{name} contains NaN or infinite entries")
    return array
