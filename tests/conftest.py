"""Shared pytest configuration: hypothesis profiles.

``default`` keeps the local run short; ``ci`` (selected when the environment variable
``CI`` is set, or explicitly with ``HYPOTHESIS_PROFILE=ci``) draws more examples and is
derandomised so that a CI failure reproduces. CasADi evaluations make the first call of
a test slow (function construction), hence ``deadline=None`` everywhere.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "default",
    max_examples=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "ci",
    max_examples=100,
    deadline=None,
    derandomize=True,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(
    os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "default")
)
