"""The public exceptions module :mod:`rwsteer.errors`.

Every exception class is defined once, in :mod:`rwsteer.errors`; the names that the
other modules export are the same class objects (re-exports, not copies), so an
``except`` clause catches the error whichever import path the caller used.
"""

from __future__ import annotations

import pytest

import rwsteer._io
import rwsteer.design
import rwsteer.design.riccati
import rwsteer.errors
import rwsteer.models
import rwsteer.models.nonlinear
import rwsteer.models.parameters
from rwsteer.errors import OutputExistsError, ParameterError, RiccatiError, SteadyStateError


def test_re_exports_are_the_same_class_objects() -> None:
    assert rwsteer.models.ParameterError is ParameterError
    assert rwsteer.models.parameters.ParameterError is ParameterError
    assert rwsteer.models.SteadyStateError is SteadyStateError
    assert rwsteer.models.nonlinear.SteadyStateError is SteadyStateError
    assert rwsteer.design.RiccatiError is RiccatiError
    assert rwsteer.design.riccati.RiccatiError is RiccatiError
    assert rwsteer._io.OutputExistsError is OutputExistsError


def test_hierarchy() -> None:
    assert issubclass(ParameterError, ValueError)
    assert issubclass(RiccatiError, ParameterError)
    assert issubclass(SteadyStateError, ParameterError)
    assert issubclass(OutputExistsError, FileExistsError)
    assert not issubclass(OutputExistsError, ParameterError)


def test_every_public_class_is_documented_and_defined_here() -> None:
    for name in rwsteer.errors.__all__:
        cls = getattr(rwsteer.errors, name)
        assert isinstance(cls, type) and issubclass(cls, Exception), name
        assert cls.__module__ == "rwsteer.errors", name
        assert cls.__doc__ and len(cls.__doc__.strip()) > 40, name


def test_errors_raised_by_the_models_are_caught_by_the_public_class() -> None:
    with pytest.raises(rwsteer.errors.ParameterError, match="speed"):
        rwsteer.models.validate_speed(-1.0)
