"""chainopt's exceptions and warnings: one family, raised by the Python package and by the C core
(``chainopt._core`` takes its exception classes from this module when it is imported).

- :class:`ChainoptError` -- base of every error chainopt raises on its own account;
  - :class:`IntegrationError` (also a ``RuntimeError``) -- the integrator failed; carries the
    time and crank angle where;
  - :class:`ModelError` (also a ``ValueError``) -- the model cannot do what was asked: a
    seating the leg cannot reach, a rider file outside the gait2392 family, a ring the C core
    rejects;
  - :class:`AccuracyError` (also a ``RuntimeError``) -- a result whose own error estimate
    (e.g. the energy residual) says it cannot be trusted;
  - :class:`OptimizationError` (also a ``RuntimeError``) -- an optimization that produced no
    usable point;
  - :class:`CheckpointError` -- a checkpoint file cannot be used (unreadable, tampered with,
    locked by another process, of another run).

Bad arguments (a wrong type, a value out of range) raise the standard ``TypeError`` and
``ValueError`` with a message naming the argument and its value.
"""

from __future__ import annotations

import math


class ChainoptError(Exception):
    """Base class of chainopt's errors."""


class IntegrationError(ChainoptError, RuntimeError):
    """The integrator (CVODES) failed; ``time`` [s] and ``crank_angle`` [rad] say where (nan
    where the message says it), the message why, and ``status`` which failure it is: the C
    core's status name (``csrc/include/chainopt/chainopt.h``): ``"CO_ERR_CVODE"`` (the forward
    integration), ``"CO_ERR_NONFINITE"``, ``"CO_ERR_NONPERIODIC"`` (the motion fails the drift
    limit, ``drift_max``) or ``"CO_ERR_ADJOINT"`` (the adjoint method's backward pass); None
    when raised outside the core."""

    def __init__(self, message, time=math.nan, crank_angle=math.nan, status=None):
        super().__init__(message)
        self.time = float(time)
        self.crank_angle = float(crank_angle)
        self.status = None if status is None else str(status)

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""

    def __reduce__(self):  # picklable across processes (parallel studies)
        return (type(self), (str(self), self.time, self.crank_angle, self.status))


class ModelError(ChainoptError, ValueError):
    """The model cannot do what was asked (e.g. the leg cannot reach the pedal)."""


class AccuracyError(ChainoptError, RuntimeError):
    """A result's own error estimate says it cannot be trusted (see the message)."""


class OptimizationError(ChainoptError, RuntimeError):
    """An optimization produced no usable point."""


class CheckpointError(ChainoptError):
    """A checkpoint file cannot be used: unreadable, not a chainopt checkpoint, of another
    format version, tampered with, locked by another writer, or its state does not fit the run
    being resumed."""


class ChainoptWarning(UserWarning):
    """Something in a result deserves attention (model limits reached, a large energy
    residual)."""
