"""``--jobs``: how many simulation processes a command may start at once."""

from __future__ import annotations

import os

from hyon.scenario.errors import ScenarioError

# Each job is a process importing pydrake (a few hundred MB); more than a few
# per CPU only share the CPUs and the memory.
JOBS_PER_CPU = 4


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity, e.g. under taskset or
    a container's cpuset), not the machine's count."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def max_jobs() -> int:
    return JOBS_PER_CPU * usable_cpus()


def check_jobs(jobs: int | None) -> None:
    """Refuses a ``--jobs`` below 1 or above ``max_jobs()`` (None: the default)."""
    if jobs is None:
        return
    if jobs < 1:
        raise ScenarioError(f"--jobs {jobs}: must be at least 1")
    if jobs > max_jobs():
        raise ScenarioError(f"--jobs {jobs}: at most {max_jobs()} ({JOBS_PER_CPU} per CPU "
                            f"this process may use, of which there are {usable_cpus()})")
