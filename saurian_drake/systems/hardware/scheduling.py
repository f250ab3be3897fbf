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

A loop that sleeps between its ticks leaves its CPU idle, and an idle CPU
halts; in a virtual machine the hypervisor then takes the virtual CPU off
its core and gives it back when it is woken, sometimes milliseconds late
(this project's 2-vCPU Firecracker VM halts at once: `cpuidle_haltpoll`
with `haltpoll.guest_halt_poll_ns=0`; an empty 1 kHz loop asleep there
woke a period late 1-7 times in 5 s, worst 5 ms: `saurian bench
--hardware`'s floor). `poll_idle` asks the kernel, through the CPU's PM QoS
resume latency (`/sys/devices/system/cpu/cpuN/power/pm_qos_resume_latency_us`
set to "n/a": no wake-up latency allowed), to poll instead of halting on
the loop's CPUs while it runs (the same empty loop: never a period late,
worst 0.2-0.3 ms).
Such a CPU is busy for the hypervisor all the time: keep it to the loop's
own CPUs (with both vCPUs of this VM polling, the VM was held up to 14 ms).
Writing it needs root; refused, the loop runs as before and the refusal is
returned for a warning.
"""

import dataclasses
import os
from pathlib import Path

# Where the kernel shows each CPU (cpuN/power/pm_qos_resume_latency_us).
CPU_SYSFS = Path("/sys/devices/system/cpu")
# The resume latency that keeps a CPU out of every idle state but polling.
_NO_LATENCY = "n/a"


@dataclasses.dataclass(frozen=True)
class Placement:
    """A thread's policy, priority and CPUs, as they were or are asked for."""

    policy: int
    priority: int
    cpus: frozenset
    # CPU -> its PM QoS resume latency before `place` kept it polling.
    resume_latency: tuple = ()


def current() -> Placement:
    """The calling thread's placement."""
    return Placement(
        os.sched_getscheduler(0),
        os.sched_getparam(0).sched_priority,
        frozenset(os.sched_getaffinity(0)),
    )


def _latency_file(cpu: int) -> Path:
    return CPU_SYSFS / f"cpu{cpu}" / "power" / "pm_qos_resume_latency_us"


def place(priority: int, cpus, *, poll_idle: bool = False) -> tuple[Placement, list[str]]:
    """Puts the calling thread at SCHED_FIFO `priority` (0: leaves its policy)
    on `cpus` (empty: leaves its affinity), and with `poll_idle` keeps those
    CPUs polling when idle (see the module docstring). Returns its placement
    before, to restore, and what the OS refused (empty: all was done)."""
    before = current()
    refused = []
    if poll_idle:
        kept = []
        for cpu in sorted(cpus):
            path = _latency_file(cpu)
            try:
                previous = path.read_text().strip()
                path.write_text(_NO_LATENCY)
                kept.append((cpu, previous))
            except OSError as e:
                refused.append(f"polling when idle on CPU {cpu} ({path}): {e.strerror}")
        before = dataclasses.replace(before, resume_latency=tuple(kept))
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
    """Puts the calling thread back where `placement` says, and its CPUs'
    idle states as they were."""
    os.sched_setscheduler(0, placement.policy, os.sched_param(placement.priority))
    os.sched_setaffinity(0, placement.cpus)
    for cpu, previous in placement.resume_latency:
        try:
            _latency_file(cpu).write_text(previous)
        except OSError:  # as it was when taken: nothing more can be done
            pass
