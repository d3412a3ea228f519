"""How many processes a sweep or a map uses: one meaning of ``workers`` everywhere.

``workers`` is the number of processes computing at once. ``None`` (the
default) means the cores this process may run on (``os.sched_getaffinity``,
else ``os.cpu_count``); ``1`` computes in the calling process, with no worker
process at all; ``N > 1`` starts at most N worker processes, and never more
than there are independent tasks (a sweep's branches, a map's chains of one
torque and direction), since a branch or a chain is sequential.
"""

from __future__ import annotations

import os

from ..model.case import CaseError


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def check_workers(workers, flag: str = "workers") -> int | None:
    """``workers`` if it is None or an integer >= 1, else a CaseError naming ``flag``."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise CaseError(f"{flag}: must be an integer >= 1 (1: in this process), got {workers!r}")
    return workers


def process_count(workers, tasks: int, flag: str = "workers") -> int:
    """Processes to use for ``tasks`` independent tasks: 1 means in this process."""
    check_workers(workers, flag)
    return max(1, min(available_cores() if workers is None else workers, tasks))
