"""The emulated plant's slot clock: its k-th step in the k-th slot.

The slots are [t0 + k·T, t0 + (k + 1)·T) of the wall clock
(`time.monotonic`), T the slot's length. A step is due once its slot has
opened and every drive has had a command since the step before, or at
mid-slot without them. Late by more than `max_late_s`, the clock gives up
the lost slots (the current one opens now). With a `lead`, the first slot
opens that share of a slot before the host's release, and each commanded
step moves the clock `gain` times the phase error of the host's latest
command against that lead (at most `max_shift` of a slot): the slots keep
opening a lead before the host's commands of a tick come, as a drive's
clock synchronised to its master's would. Without (the defaults), the first
slot opens at the release and the clock runs on its own.

`SlotClock` keeps no time of its own: each call is given `now`, and it
says when to look again.
"""


class SlotClock:
    """The schedule of an emulated plant's steps (see the module docstring)."""

    def __init__(
        self,
        slot_s: float,
        *,
        max_late_s: float,
        lead: float = 0.0,
        gain: float = 0.0,
        max_shift: float = 0.0,
    ):
        self.slot_s = slot_s
        self._max_late_s = max_late_s
        self._lead, self._gain, self._max_shift = lead, gain, max_shift
        # When the current slot opened (monotonic, s); None before the release.
        self.opening: float | None = None

    def follow(self, now: float, released_at: float) -> None:
        """Before a look at `now`, released at `released_at`: the first slot
        opens a lead before the release; more than `max_late_s` late, the
        current one opens now."""
        if self.opening is None:
            self.opening = released_at - self._lead * self.slot_s
        elif now - self.opening > self._max_late_s:
            self.opening = now

    def due(self, now: float, commanded: bool) -> float | None:
        """None when the step is due at `now` (`commanded`: every drive has
        had a command since the step before), else when to look again: the
        slot's opening, or (open and not commanded) its middle."""
        if now < self.opening:
            return self.opening
        middle = self.opening + self.slot_s / 2
        if commanded or now >= middle:
            return None
        return middle

    def step(self, commanded_at: float | None = None) -> None:
        """After the step: the next slot, moved toward the host's phase by
        its latest command's time `commanded_at` (None: the step was not
        commanded, the clock keeps its phase)."""
        shift = 0.0
        if commanded_at is not None:
            error = commanded_at - self.opening - self._lead * self.slot_s
            bound = self._max_shift * self.slot_s
            shift = min(max(self._gain * error, -bound), bound)
        self.opening += self.slot_s + shift
