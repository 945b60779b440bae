"""The one budget of every property-based (hypothesis) test: small in ``make test`` and CI, long in
``make fuzz``.

``WAISTMODEL_FUZZ_SCALE`` multiplies every test's number of examples (``make fuzz`` sets 50) and
lifts the derandomisation, so that a long run explores new inputs instead of repeating CI's.
"""

from __future__ import annotations

import os
from datetime import timedelta

from hypothesis import HealthCheck, settings

SCALE = max(1, int(os.environ.get("WAISTMODEL_FUZZ_SCALE", "1")))


def fuzz_settings(max_examples: int, deadline_s: float = 3.0) -> settings:
    """Hypothesis settings for a property: ``max_examples`` in CI, times the scale in a long run."""
    return settings(
        max_examples=max_examples * SCALE,
        deadline=timedelta(seconds=deadline_s),
        derandomize=SCALE == 1,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
