"""The exceptions rwsteer raises on purpose, in one place.

Every class here is also importable from the module that raises it (for example
``from rwsteer.models import ParameterError`` or ``from rwsteer.design import
RiccatiError``); those names are re-exports of the same class objects, so ``except``
clauses work whichever import path was used.

Hierarchy::

    ValueError
    └── ParameterError
        ├── NumericalError
        ├── RiccatiError
        └── SteadyStateError
    FileExistsError
    └── OutputExistsError

This module imports nothing from the rest of rwsteer, so every layer (``models``,
``design``, ``studies``, the command line) can use it.
"""

from __future__ import annotations

import os

__all__ = [
    "NumericalError",
    "OutputExistsError",
    "ParameterError",
    "RiccatiError",
    "SteadyStateError",
]


class ParameterError(ValueError):
    """A parameter, speed, weight or vehicle file is not admissible.

    The message names the offending argument, its value (with its unit where it has
    one) and what is allowed. A subclass of :class:`ValueError`, so ``except
    ValueError`` catches it too; the command line reports it as one line (exit
    status 2).
    """


class NumericalError(ParameterError):
    """A computed matrix, gain or pole is not finite although every input is admissible.

    The last guard of :func:`rwsteer.models.linearize`,
    :func:`rwsteer.models.linearize_sweep` and :func:`rwsteer.design.design`: a
    combination of admissible parameters, speeds and options that double precision
    cannot carry through (an overflow or a division by an underflowed product). The
    message names the quantity, the speed and the inputs involved. A
    :class:`ParameterError` (and so a :class:`ValueError`), so the command line reports
    it as one line (exit status 2) instead of a ``LinAlgError`` traceback.
    """


class RiccatiError(ParameterError):
    """No acceptable stabilising Riccati solution for the given plant and weights.

    Raised by the LQR solvers (:func:`rwsteer.design.lqr`,
    :func:`rwsteer.design.lqr_batch` and the designs built on them) when the pair
    ``(A, B)`` is not stabilisable, ``(Q − N R⁻¹ Nᵀ, A − B R⁻¹ Nᵀ)`` has an
    unobservable mode on the imaginary axis, the computed solution fails the residual
    check or the closed loop is not stable. A :class:`ParameterError` (and so a
    :class:`ValueError`), so the command line reports it as one line.
    """


class SteadyStateError(ParameterError):
    """No steady state exists (or none was found) for the requested input.

    Raised by the nonlinear steady-state solvers of :mod:`rwsteer.models` when the
    requested steering angle or lateral acceleration lies beyond what the saturating
    tyres allow on the steady-state branch connected to straight running. A
    :class:`ParameterError` (hence a :class:`ValueError`).
    """


class OutputExistsError(FileExistsError):
    """The output folder already holds results and ``force`` was not given.

    Raised by the writers of studies, figures and exported C code before anything is
    written; pass ``force=True`` (``--force`` on the command line) to overwrite. A
    :class:`FileExistsError` (and so an :class:`OSError`).

    Parameters
    ----------
    path
        The output folder; kept as :attr:`path` so that a front end can word its own
        advice (the command line says ``--force``).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)
        super().__init__(f"output folder {self.path!r} is not empty; pass force=True to overwrite")
