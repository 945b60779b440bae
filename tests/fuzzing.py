"""The one budget of every property-based (hypothesis) test: small in ``make test`` and CI, long in
``make fuzz``.

``WAISTMODEL_FUZZ_SCALE`` multiplies every test's number of examples (``make fuzz`` sets 50) and
lifts the derandomisation, so that a long run explores new inputs instead of repeating CI's.
"""

from __future__ import annotations

import os
import resource
import signal
import sys
from contextlib import contextmanager
from datetime import timedelta
from pathlib import Path

from hypothesis import HealthCheck, settings

SCALE = max(1, int(os.environ.get("WAISTMODEL_FUZZ_SCALE", "1")))
HANG_LIMIT_S = 10.0  # a single read taking longer than this is a hang


def fuzz_settings(max_examples: int, deadline_s: float = 3.0) -> settings:
    """Hypothesis settings for a property: ``max_examples`` in CI, times the scale in a long run."""
    return settings(
        max_examples=max_examples * SCALE,
        deadline=timedelta(seconds=deadline_s),
        derandomize=SCALE == 1,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


class _Hang(Exception):
    pass


def _address_space_bytes() -> int | None:
    try:
        status = Path("/proc/self/status").read_text()
    except OSError:
        return None
    kilobytes = next((line.split()[1] for line in status.splitlines() if line[:7] == "VmSize:"), 0)
    return int(kilobytes) * 1024 or None


@contextmanager
def hang_guard(seconds: float = HANG_LIMIT_S, headroom_bytes: int = 2 << 30):
    """Fail (instead of blocking the suite) if the body runs longer than ``seconds``; on Linux,
    also cap the process's address space ``headroom_bytes`` above its size, so that a reader
    regression that allocates without bound fails here instead of exhausting the machine."""

    def alarm(signum, frame):
        raise _Hang(f"reading took longer than {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    size = _address_space_bytes() if sys.platform == "linux" else None
    limits = resource.getrlimit(resource.RLIMIT_AS) if size else None
    if size and limits[0] == resource.RLIM_INFINITY:
        resource.setrlimit(resource.RLIMIT_AS, (size + headroom_bytes, limits[1]))
    try:
        yield
    finally:
        if limits is not None:
            resource.setrlimit(resource.RLIMIT_AS, limits)
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
