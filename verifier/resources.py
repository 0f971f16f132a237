"""Resource limits and progress reports shared by the engines.

Engines never print.  They accept a :class:`Limits` value (state count,
memory, wall-clock deadline) and an optional ``progress`` callable that they
call with a :class:`Progress` record about once per BFS layer or chunk; the
CLI decides whether and how to show it.  When a limit is reached an engine
stops cleanly and returns an ``UNKNOWN`` result that says which limit it was,
so a run that would exhaust memory ends as "state limit reached" (exit 3)
instead of being killed by the kernel.

The memory guard reads the resident set size from ``/proc/self/statm`` and
the machine's available memory from ``/proc/meminfo`` (Linux); elsewhere only
the explicit limits apply.
"""

from __future__ import annotations

import os
import resource
import time
from dataclasses import dataclass, field

__all__ = ["Limits", "Progress", "rss_bytes", "peak_rss_bytes", "available_bytes", "total_memory_bytes"]

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def rss_bytes() -> int:
    """Current resident set size of this process (0 if unknown)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * _PAGE
    except (OSError, ValueError, IndexError):
        return 0


def peak_rss_bytes() -> int:
    """Peak resident set size of this process so far."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(r) * 1024  # Linux reports KiB


def _meminfo(field_name: str) -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith(field_name + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        return None
    return None


def available_bytes() -> int | None:
    """MemAvailable of the machine, or None if unknown."""
    return _meminfo("MemAvailable")


def total_memory_bytes() -> int | None:
    return _meminfo("MemTotal")


@dataclass(frozen=True)
class Progress:
    """What an engine reports while it runs."""

    phase: str
    states: int
    transitions: int
    depth: int
    frontier: int
    seconds: float
    #: SAT engines: clauses given to the solvers so far (they enumerate no states)
    clauses: int = 0


@dataclass(frozen=True)
class Limits:
    """Resource limits of one engine run.

    Attributes
    ----------
    max_states : int or None
        Stop when more states than this have been found.
    memory_bytes : int or None
        Stop when the process's resident memory exceeds this; ``None`` means
        "leave at least :attr:`memory_reserve` bytes of the machine free".
    memory_reserve : int
        Bytes of available memory the guard keeps free (default 768 MiB).
    deadline : float or None
        ``time.monotonic()`` value after which to stop.
    """

    max_states: int | None = None
    memory_bytes: int | None = None
    memory_reserve: int = 768 << 20
    deadline: float | None = None
    _started: float = field(default_factory=time.monotonic, compare=False, repr=False)

    @classmethod
    def with_timeout(cls, seconds: float | None, **kw) -> "Limits":
        return cls(deadline=None if seconds is None else time.monotonic() + seconds, **kw)

    def exceeded(self, states: int) -> str | None:
        """The reason to stop now, or None to go on (memory is read at most every 0.2 s)."""
        if self.max_states is not None and states > self.max_states:
            return f"state limit reached ({self.max_states:,} states)"
        now = time.monotonic()
        if self.deadline is not None and now > self.deadline:
            return "time limit reached"
        if now - _LAST_MEMORY_CHECK[0] < 0.2:
            return None
        _LAST_MEMORY_CHECK[0] = now
        if self.memory_bytes is not None:
            if rss_bytes() > self.memory_bytes:
                return f"memory limit reached ({self.memory_bytes / 2**30:.1f} GiB)"
        else:
            avail = available_bytes()
            if avail is not None and avail < self.memory_reserve:
                return f"memory limit reached (less than {self.memory_reserve >> 20} MiB of memory left)"
        return None


NO_LIMITS = Limits()
_LAST_MEMORY_CHECK = [0.0]
