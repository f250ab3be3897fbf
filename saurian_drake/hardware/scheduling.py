"""Where the OS runs a real-time loop's thread: its policy, priority and CPUs.

A 1 kHz loop in Python on a shared machine is late whenever the OS gives its
CPU to something else: a build, a browser, the other processes of the run.
Linux's SCHED_FIFO policy lets a thread preempt every normal (SCHED_OTHER)
thread the moment it is runnable, and an affinity keeps it on CPUs of its
own; both apply to the calling thread only (threads it starts later inherit
them, those started before keep theirs). Setting them needs CAP_SYS_NICE
(root, or an `rtprio` limit in /etc/security/limits.conf); when the OS
refuses, the loop runs as before and the refusal is returned for a warning.
The kernel's real-time throttling (`/proc/sys/kernel/sched_rt_runtime_us`,
by default 95 % of each second) keeps a runaway loop from taking a CPU
whole.
"""

import dataclasses
import os


@dataclasses.dataclass(frozen=True)
class Placement:
    """A thread's policy, priority and CPUs, as they were or are asked for."""

    policy: int
    priority: int
    cpus: frozenset


def current() -> Placement:
    """The calling thread's placement."""
    return Placement(
        os.sched_getscheduler(0),
        os.sched_getparam(0).sched_priority,
        frozenset(os.sched_getaffinity(0)),
    )


def place(priority: int, cpus) -> tuple[Placement, list[str]]:
    """Puts the calling thread at SCHED_FIFO `priority` (0: leaves its policy)
    on `cpus` (empty: leaves its affinity). Returns its placement before, to
    restore, and what the OS refused (empty: all was done)."""
    before = current()
    refused = []
    if cpus:
        try:
            os.sched_setaffinity(0, set(cpus))
        except OSError as e:
            refused.append(f"CPUs {sorted(cpus)}: {e.strerror}")
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as e:
            refused.append(
                f"SCHED_FIFO priority {priority}: {e.strerror} (needs CAP_SYS_NICE: root or "
                "an rtprio limit)"
            )
    return before, refused


def restore(placement: Placement) -> None:
    """Puts the calling thread back where `placement` says."""
    os.sched_setscheduler(0, placement.policy, os.sched_param(placement.priority))
    os.sched_setaffinity(0, placement.cpus)
