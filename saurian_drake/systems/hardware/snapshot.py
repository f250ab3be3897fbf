"""The hardware loop's ticks in shared memory, for a viewer in another process.

`LiveSnapshot` is one block of `multiprocessing.shared_memory`, float64
throughout: a header, then a ring of the last `slots` ticks. The loop
(`CanHardwareInterface` with a snapshot) writes each tick's record
(`write`: its tick-clock time, the measured state and the commanded
torques; well under a microsecond, no allocation, no lock, no system call)
and polls the stop flag (`stop_requested`); a viewer reads the ticks it has
not seen yet (`read_new`) and asks for the stop (`request_stop`).

Each slot is its own sequence lock: the writer marks it torn (-1) before
writing and stamps it with its tick number after, then advances the head;
a reader copies a slot and keeps it only if its stamp is the tick it wanted
both before and after the copy. The interpreter issues the stores in
program order, and x86 (total store order) shows them to other cores in
that order; on a weaker machine (ARM) a torn record could in principle
pass, which costs the viewer one wrong frame and the loop nothing. A reader
that falls more than the ring behind loses the oldest ticks, and says how
many.

Header: [stop flag, head, slots, end flag]. The stop flag is 0, or the
wall-clock time (`time.time()`) at which the viewer saw the click; the end
flag, set by the run's owner, tells the viewer that the run is over.
"""

from multiprocessing import shared_memory

import numpy as np

# A tick's record: [tick-clock time s, measured state (14), torques (4) N·m].
RECORD_SIZE = 1 + 14 + 4
TIME, STATE, TORQUES = 0, slice(1, 15), slice(15, 19)
_STOP, _HEAD, _SLOTS, _END = 0, 1, 2, 3
_HEADER = 4
_TORN = -1.0


class LiveSnapshot:
    """The shared block (see the module docstring); `create` it, or attach by `name`.

    The creator owns the block: `close()` then unlinks it. Each side should
    close its own view when done.
    """

    def __init__(self, name: str | None = None, *, slots: int = 512):
        create = name is None
        if create and (slots < 1 or slots & (slots - 1)):
            raise ValueError(f"slots must be a power of two, got {slots}")
        size = 8 * (_HEADER + slots * (1 + RECORD_SIZE))
        self._memory = shared_memory.SharedMemory(
            name=name, create=create, size=size if create else 0
        )
        self._owner = create
        block = np.ndarray((self._memory.size // 8,), dtype=np.float64, buffer=self._memory.buf)
        if create:
            block[:] = 0.0
            block[_SLOTS] = slots
        self._slots = int(block[_SLOTS])
        self._block = block
        self._ring = block[_HEADER : _HEADER + self._slots * (1 + RECORD_SIZE)].reshape(
            self._slots, 1 + RECORD_SIZE
        )
        # One view per slot, made now: a tick only indexes a list.
        self._rows = list(self._ring)
        self._written = 0
        self._mask = self._slots - 1

    @property
    def name(self) -> str:
        return self._memory.name

    @property
    def slots(self) -> int:
        return self._slots

    # ---- the loop's side ------------------------------------------------

    def write(self, t: float, measured, torques) -> None:
        """Publishes one tick's record (measured: 14, torques: 4)."""
        k = self._written
        self._written = k + 1
        row = self._rows[k & self._mask]
        row[0] = _TORN
        row[1] = t
        row[2:16] = measured
        row[16:20] = torques
        row[0] = k
        self._block[_HEAD] = k + 1

    def stop_requested(self) -> bool:
        """Whether the viewer has asked for the stop."""
        return self._block[_STOP] != 0.0

    def end(self) -> None:
        """Tells the viewer that the run is over."""
        self._block[_END] = 1.0

    # ---- the viewer's side ----------------------------------------------

    def request_stop(self, at: float) -> None:
        """Asks the loop for the safe stop (`at`: when the click was seen, time.time())."""
        if self._block[_STOP] == 0.0:
            self._block[_STOP] = at

    @property
    def stop_at(self) -> float | None:
        """When the viewer saw the click (time.time()), if it did."""
        at = float(self._block[_STOP])
        return at if at != 0.0 else None

    @property
    def ended(self) -> bool:
        return self._block[_END] != 0.0

    @property
    def head(self) -> int:
        """How many ticks have been written."""
        return int(self._block[_HEAD])

    def read_new(self, after: int) -> tuple[int, np.ndarray, int]:
        """The ticks numbered `after` and later that the ring still holds:
        (the next tick to ask for, records (n x RECORD_SIZE), ticks lost
        because the reader fell behind or a slot was overwritten mid-copy)."""
        head = int(self._block[_HEAD])
        first = max(after, head - self._slots)
        lost = first - after
        records = []
        for k in range(first, head):
            row = self._ring[k % self._slots]
            if row[0] != k:
                lost += 1
                continue
            record = row[1:].copy()
            if row[0] != k:  # overwritten while copied
                lost += 1
                continue
            records.append(record)
        out = np.array(records) if records else np.zeros((0, RECORD_SIZE))
        return head, out, lost

    def close(self) -> None:
        """Drops this side's view (and, for the creator, the block)."""
        self._rows = []
        self._ring = self._block = None
        self._memory.close()
        if self._owner:
            self._memory.unlink()
