"""The bus capture: every frame of a run, written outside the control loop.

Writing a candump or BLF file is Python work per frame (a python-can
Message, its formatting): about 9,000 frames a second at 1 kHz. Done by a
thread of the loop's process, that work holds the interpreter lock in
bursts, and the loop waits for it: with such a writer 1.4-5 % of the ticks
missed their slot, without it 0.07 %. So the loop only appends a fixed
23-byte record per frame to a buffer (`record`, `record_sent`: never
blocking, never raising); a thread hands the buffer every `_FLUSH_S` to a
process of its own through a pipe (the write releases the interpreter
lock), and that process (this file alone, not the package) keeps
the records as they come in `<file>.part`, at the cost of a copy. When the
pipe ends (the capture's `stop`, or the host's death) it writes the file
with python-can's Logger (about 15 µs a frame, 1-2 s after a walk of 20
steps) and removes the .part: formatting as the frames came would take a
seventh of a CPU from the loop and its emulator. It sits in a session of its
own and ignores SIGINT, SIGTERM and SIGHUP. Best effort: a file that cannot
be written (a full disk) ends that process, the reason is kept in `error`,
and the frames not written are counted in `lost`; the run and its safe stop
go on.
"""

import json
import logging
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

log = logging.getLogger(__name__)

# One frame: time (time.time(), s), bus index, arbitration id, flags, length, data.
_RECORD = struct.Struct("<dBIBB8s")
_EXTENDED, _REMOTE, _ERROR, _RX = 1, 2, 4, 8
# The loop's buffer goes to the writing process this often (s).
_FLUSH_S = 0.05
# Beyond this many bytes waiting (the process stalled), frames are lost.
_MAX_WAITING = 32 << 20
# Stopping waits this long for the writing process to finish the file (s);
# after that it finishes on its own.
_FINISH_S = 10.0


# The writing process runs this file alone: importing the package (Drake,
# the compiled kernels) would take 1.5 s of a CPU just as the loop starts.
_BOOT = (
    "import runpy, sys; del sys.path[0], sys.argv[0]; "
    "runpy.run_path(sys.argv[0], run_name='__main__')"
)


class BusCapture:
    """Every frame of a run into `path` (.log: candump; .blf: Vector), best
    effort (see the module docstring). `channels` names each bus index in
    the file."""

    def __init__(self, path: Path, channels):
        self.path = Path(path)
        self.error: str | None = None
        self.lost = 0
        self._recorded = 0
        self._lock = threading.Lock()
        self._buffer = bytearray()
        self._process = None
        self._ending = threading.Event()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._process = subprocess.Popen(
                [sys.executable, "-c", _BOOT, __file__, str(self.path), json.dumps(list(channels))],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                start_new_session=True,  # a terminal's Ctrl-C is the host's, not its
            )
        except OSError as e:
            self.error = f"cannot be opened: {e}"
            log.error("bus capture %s %s; the run goes on without it", self.path, self.error)
        self._thread = threading.Thread(target=self._hand_over, name="saurian-capture", daemon=True)
        self._thread.start()

    def record(self, bus: int, msg) -> None:
        """Keeps a frame received on bus index `bus` (a python-can Message)."""
        flags = (
            (_EXTENDED if msg.is_extended_id else 0)
            | (_REMOTE if msg.is_remote_frame else 0)
            | (_ERROR if msg.is_error_frame else 0)
            | _RX
        )
        self._keep(msg.timestamp, bus, msg.arbitration_id, flags, bytes(msg.data))

    def record_sent(self, bus: int, arbitration_id: int, data: bytes) -> None:
        """Keeps a standard frame this end sent on bus index `bus`, stamped now."""
        self._keep(time.time(), bus, arbitration_id, 0, data)

    def _keep(self, stamp, bus, arbitration_id, flags, data) -> None:
        record = _RECORD.pack(stamp, bus, arbitration_id, flags, len(data), data)
        with self._lock:
            self._recorded += 1
            if self.error is not None or len(self._buffer) > _MAX_WAITING:
                self.lost += 1
            else:
                self._buffer += record

    def _hand_over(self) -> None:
        """The buffer to the writing process, every _FLUSH_S, until stopped."""
        while True:
            ending = self._ending.wait(_FLUSH_S)
            with self._lock:
                data, self._buffer = self._buffer, bytearray()
            if data and self._process is not None and self.error is None:
                try:
                    self._process.stdin.write(data)
                    self._process.stdin.flush()
                except (OSError, ValueError) as e:  # the process ended: why, at stop
                    with self._lock:
                        self.error = f"write failed: {e}"
            if ending:
                return

    def stop(self) -> None:
        """Hands over what is left and waits for the file to be finished."""
        self._ending.set()
        self._thread.join(timeout=_FINISH_S)
        if self._process is None:
            return
        try:  # closes the pipe: the end of the records
            out, err = self._process.communicate(timeout=_FINISH_S)
        except (OSError, ValueError):  # a broken pipe: the process ended, its report is lost
            out, err = b"", b""
        except subprocess.TimeoutExpired:
            log.warning(
                "bus capture %s: still being written by process %d, which finishes it",
                self.path,
                self._process.pid,
            )
            return
        report = out.decode(errors="replace").strip().splitlines()
        written, _, problem = (report[-1] if report else "0").partition(" ")
        if self._process.returncode != 0 or problem:
            last = err.decode(errors="replace").strip().splitlines()
            reason = problem or (last[-1] if last else f"exit code {self._process.returncode}")
            self.error = f"write failed: {reason}"
        self.lost = max(self.lost, self._recorded - (int(written) if written.isdigit() else 0))
        if self.error or self.lost:
            log.warning("bus capture %s: %d frames lost (%s)", self.path, self.lost, self.error)


def command_intervals(path) -> dict:
    """From a capture's timestamps: per (channel, drive id), the intervals (s)
    between the torque commands the host sent (special frames left out)."""
    import can  # here: the writing process runs this file without it

    stamps: dict = {}
    for msg in can.LogReader(str(path)):
        data = bytes(msg.data)
        if msg.is_rx or msg.is_error_frame or len(data) != 8 or data[:7] == b"\xff" * 7:
            continue
        stamps.setdefault((str(msg.channel), msg.arbitration_id), []).append(msg.timestamp)
    return {key: [b - a for a, b in zip(times, times[1:])] for key, times in stamps.items()}


def _write(path: str, channels: list) -> int:
    """The writing process: the records from stdin, until EOF, into
    `path`.part as they come (raw: no work per frame while the loop runs),
    then into `path` (python-can's Logger); the .part is then removed.

    Prints "N" (frames written) on its last line, or "N reason" if writing
    failed (the .part is then kept); returns the exit code.
    """
    for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(number, signal.SIG_IGN)
    os.nice(10)
    part = Path(f"{path}.part")
    written = 0
    try:
        with part.open("wb") as raw:
            while chunk := sys.stdin.buffer.read1(1 << 16):
                raw.write(chunk)
                raw.flush()
        import can  # here: the host's end never formats frames

        writer = can.Logger(path)
        data = part.read_bytes()
        for offset in range(0, len(data) - _RECORD.size + 1, _RECORD.size):
            stamp, bus, arbitration_id, flags, length, payload = _RECORD.unpack_from(data, offset)
            writer.on_message_received(
                can.Message(
                    timestamp=stamp,
                    arbitration_id=arbitration_id,
                    is_extended_id=bool(flags & _EXTENDED),
                    is_remote_frame=bool(flags & _REMOTE),
                    is_error_frame=bool(flags & _ERROR),
                    is_rx=bool(flags & _RX),
                    data=payload[:length],
                    channel=channels[bus] if bus < len(channels) else bus,
                )
            )
            written += 1
        writer.stop()
        part.unlink()
    except Exception as e:  # a full disk, a bad path: reported, not raised
        print(f"{written} {type(e).__name__}: {e}", flush=True)
        return 1
    print(written, flush=True)
    return 0


if __name__ == "__main__":  # argv: [this file, path, channels] (see _BOOT)
    sys.exit(_write(sys.argv[1], json.loads(sys.argv[2])))
