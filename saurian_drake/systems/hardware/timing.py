"""The hardware loop's wall-clock schedule, its record and its overrun watchdog.

In real time (`realtime_rate` r > 0) the tick at tick-clock time t = k·T
(T the control period) owns the slot s_k = t0 + k·T/r of the wall clock
(`time.monotonic`), t0 being the first tick's arrival: `LoopTiming.pace`
sleeps until the slot (an absolute schedule, never sleep(T), so delays do not
add up) and measures, per tick,

- its lateness: start - s_k;
- its duration (the whole loop's work in the cycle: exchange, controller,
  loggers, Drake): the next tick's arrival - its start.

A tick whose duration is longer than a slot is a deadline miss (its work
did not fit; a tick that starts late after one long tick but is itself short
is catching up, and its lateness tells). More than `watchdog.max_missed_ticks`
misses in a row, or a lateness beyond `watchdog.max_lateness_s`, is a loop
overrun: `pace` returns its reason and the interface stops the run. In
lockstep (r = 0) ticks follow one another at once: durations are measured,
slots and misses do not exist.
"""

import array
import math
import time

import numpy as np


def us_stats(values_s) -> dict:
    """Median, p99 and max of durations (s), in µs (None each if there are none)."""
    if not len(values_s):
        return {"median": None, "p99": None, "max": None}
    us = np.asarray(values_s) * 1e6
    return {
        "median": float(np.median(us)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
    }


class LoopTiming:
    """The schedule and record of one run's ticks (see the module docstring)."""

    def __init__(
        self,
        *,
        period_s: float,
        realtime_rate: float,
        max_missed_ticks: int,
        max_lateness_s: float,
    ):
        self.period_s = period_s
        self.realtime = realtime_rate > 0
        # Wall-clock length of one slot (s).
        self.slot_s = period_s / realtime_rate if self.realtime else 0.0
        self._max_missed = max_missed_ticks
        self._max_lateness = max_lateness_s
        self._t0: float | None = None
        self._in_a_row = 0
        self.misses = 0
        # Monotonic start of the current tick (s).
        self.tick_start = 0.0
        self._starts = array.array("d")
        self._lateness = array.array("d")
        self._durations = array.array("d")

    def pace(self, t: float) -> str | None:
        """Waits for the slot of tick-clock time t; returns an overrun's reason, if any."""
        now = time.monotonic()
        k = round(t / self.period_s)
        if self._starts:
            duration = now - self._starts[-1]
            self._durations.append(duration)
            if self.realtime and duration > self.slot_s:
                self.misses += 1
                self._in_a_row += 1
            else:
                self._in_a_row = 0
        if not self.realtime:
            self._start(now, 0.0)
            return None
        if self._t0 is None:
            self._t0 = now - k * self.slot_s
        slot = self._t0 + k * self.slot_s
        if now < slot:
            time.sleep(slot - now)
            now = time.monotonic()
        lateness = now - slot
        self._start(now, lateness)
        if self._in_a_row > self._max_missed:
            return (
                f"loop overrun: {self._in_a_row} deadline misses in a row (the last tick "
                f"took {self._durations[-1] * 1e3:.2f} ms of its {self.slot_s * 1e3:g} ms slot)"
            )
        if lateness > self._max_lateness:
            return (
                f"loop overrun: the tick at t = {t:.3f} s started {lateness * 1e3:.1f} ms "
                f"late (limit {self._max_lateness * 1e3:g} ms)"
            )
        return None

    def _start(self, now: float, lateness: float) -> None:
        self.tick_start = now
        self._starts.append(now)
        self._lateness.append(lateness)

    @property
    def ticks(self) -> int:
        return len(self._starts)

    def arrays(self) -> dict:
        """Per tick: start (s from the first), lateness and duration (s; the last has none)."""
        starts = np.array(self._starts, dtype=float)
        return {
            "start_s": starts - starts[0] if len(starts) else starts,
            "lateness_s": np.array(self._lateness, dtype=float),
            "duration_s": np.array(self._durations, dtype=float),
        }

    def summary(self) -> dict:
        """`metrics.json`'s hardware.timing: µs figures of the ticks."""

        a = self.arrays()
        ticks = self.ticks
        return {
            "mode": "real time" if self.realtime else "lockstep",
            "period_us": self.period_s * 1e6,
            "slot_us": self.slot_s * 1e6 if self.realtime else None,
            "ticks": ticks,
            "tick_us": us_stats(a["duration_s"]),
            "command_period_us": us_stats(np.diff(a["start_s"])),
            "deadline_misses": self.misses if self.realtime else None,
            "deadline_miss_share": (self.misses / ticks if ticks else 0.0)
            if self.realtime
            else None,
            "worst_lateness_us": float(a["lateness_s"].max() * 1e6) if ticks else None,
        }

    def plot(self, path) -> None:
        """Tick durations and start lateness against the slot, as a PNG."""
        # Here: matplotlib only for this picture, after a run, never in the loop.
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        a = self.arrays()
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        start = a["start_s"][: len(a["duration_s"])]
        top.plot(start, a["duration_s"] * 1e3, ".", ms=2, label="tick duration")
        budget = self.slot_s if self.realtime else self.period_s
        top.axhline(budget * 1e3, color="r", lw=0.8, label=f"period {budget * 1e3:g} ms")
        top.set_ylabel("duration (ms)")
        top.set_yscale("log")
        top.legend(loc="upper right", fontsize=8)
        s = self.summary()
        misses = (
            f", {s['deadline_misses']} deadline misses ({100 * s['deadline_miss_share']:.2f} %)"
            if self.realtime
            else " (lockstep: no slots)"
        )
        median = s["tick_us"]["median"]
        top.set_title(
            f"{s['ticks']} ticks, median {median if median is not None else math.nan:.0f} µs"
            f"{misses}"
        )
        bottom.plot(a["start_s"], a["lateness_s"] * 1e3, ".", ms=2, color="C1")
        # The overrun limit, unless it is far off the scale (a disarmed rule).
        if self.realtime and self._max_lateness <= 20 * self.slot_s:
            bottom.axhline(
                self._max_lateness * 1e3, color="r", lw=0.8, ls=":", label="overrun limit"
            )
            bottom.legend(loc="upper right", fontsize=8)
        bottom.set_ylabel("start lateness (ms)")
        bottom.set_xlabel("wall time since the first tick (s)")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
