"""The CanHardwareInterface LeafSystem: the robot's drives and boom over CAN."""

import atexit
import gc
import logging
import math
import time

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from saurian_drake.model.falls import FALL_PREFIX, WALKING, fall_code, fall_message
from saurian_drake.systems.hardware import scheduling
from saurian_drake.systems.hardware.config import JOINTS, CanHardware, drive_of
from saurian_drake.systems.hardware.protocol import (
    BOOM_LENGTH,
    REPLY_LENGTH,
    JointScale,
    decode_boom,
    decode_reply,
)
from saurian_drake.systems.hardware.timing import LoopTiming
from saurian_drake.systems.hardware.transport import CanFault, CanTransport

log = logging.getLogger(__name__)

# The safe stop's reason when the live view's Stop button asked for it.
STOPPED_FROM_PAGE = "stopped from the page"

# Layout of the bookkeeping state. Wall clock (time.monotonic): when each
# drive's reply last arrived, when the boom's frame last arrived, when its
# content last changed. Tick clock: when the boom frame the rates use came.
# Then whether the rates' filter holds a value yet, and the joint angles
# when the boom's content last changed.
_REPLY_ARRIVALS = slice(0, 4)
_BOOM_ARRIVAL = 4
_BOOM_CHANGED = 5
_BOOM_TICK = 6
_RATES_STARTED = 7
_JOINTS_AT_CHANGE = slice(8, 12)
_BOOK_SIZE = 12


class CanHardwareInterface(LeafSystem):
    """The robot behind the station's ports, over CAN (MIT-mode drives).

    .. pydrake_system::

        name: CanHardwareInterface
        input_ports:
        - actuation (4: [h_l, h_r, k_l, k_r] joint torques, N·m)
        output_ports:
        - measured_state (14: [hip_x, hip_z, q_T, h_l, h_r, k_l, k_r] in m
          and rad, then their rates)

    At initialization every drive enters motor mode and must answer, and a
    boom frame must come (else the start fails naming what is missing).
    Each tick (`period_s`) it waits for its slot of the wall clock (real
    time; see `hardware.timing`), sends every drive a pure torque command
    (the input, clamped per joint) and collects the replies before the
    deadline (`watchdog.reply_deadline_s` after the tick's start): joint
    angles and rates come from the drives, the boom pose from its newest
    frame, the boom rates from its difference quotients (tick clock)
    through a first-order low-pass filter. The output is what the latest
    tick measured.

    Faults end the run in the safe stop (zero torque and "exit motor mode" to
    every drive) and the tick returns ReachedTermination with the reason:
    a loop overrun; a non-finite torque command, or one beyond
    `watchdog.max_command_ratio` times the drive's `max_torque_Nm` (a
    controller fault; neither is sent); a bus error (error frame, bus-off,
    failed send, reader exception) or a frame of an unknown id; a malformed
    or implausible reply (a position jump, a rate beyond `max_rate_rad_per_s`,
    a torque beyond `watchdog.max_reply_torque_ratio` times `max_torque_Nm`);
    a joint beyond its limits; a drive silent for longer than
    `watchdog.reply_timeout_s`; a boom frame older than
    `watchdog.boom_timeout_s`; a frozen boom node (its frames bit-identical
    for longer than `watchdog.boom_frozen_s` while a joint moved more than
    `watchdog.boom_frozen_motion_rad`); with `fall_limits`, a fall
    (`model.falls.fall_code`, compiled, on the tick's measured state: the
    stop's reason and the status's message then start with "fall: ", as the
    walk's monitor's do). Silences and ages count in wall-clock
    time. MIT replies carry no sequence number: a reply that misses its own
    tick's deadline is dropped when the next tick starts, but one that lands
    in a later tick's window passes for that tick's; delays longer than the
    silence timeout end the run, shorter ones show as stale readings.

    The wall-clock schedule and its record (`timing`) live outside the
    context: they are the run's, like the buses.
    """

    def __init__(
        self,
        config: CanHardware,
        transport: CanTransport,
        *,
        period_s: float,
        drive_damping_Nms_per_rad: float = 0.0,
        fall_limits=None,
        terrain_segments=None,
        snapshot=None,
    ):
        """`fall_limits` (a `model.falls.FallLimits`; None: no fall check) and
        `terrain_segments` ([x0, z0, x1, z1] rows, m) say what a fall is.
        With a `snapshot` (a `hardware.snapshot.LiveSnapshot`) each tick
        first polls its stop flag (set: the safe stop, reason
        `STOPPED_FROM_PAGE`) and, after the tick, writes its record there;
        without one the tick is exactly the plain one."""
        super().__init__()
        self._snapshot = snapshot
        self._fall = None
        if fall_limits is not None:
            self._fall = (
                np.ascontiguousarray(terrain_segments, dtype=float),
                float(fall_limits.min_hip_height_m),
                float(fall_limits.max_torso_pitch_rad),
            )
        # The tick's measured state for the fall check (compiled: an array).
        self._y = np.zeros(14)
        if self._fall is not None:
            fall_code(self._y, *self._fall)  # compiled (or loaded) now, not in a tick
        # The drives' own rate loop (joint side): commands then carry it
        # with the rates measured last (`JointScale.torque_command`).
        self._drive_damping = drive_damping_Nms_per_rad
        self._config = config
        self._transport = transport
        self._period = period_s
        self._scales = [JointScale(drive_of(config, j)) for j in JOINTS]
        self._joint_of = {address: JOINTS.index(j) for j, address in transport.address.items()}
        self._rate_time_constant = 1.0 / (2.0 * np.pi * config.boom.rate_cutoff_Hz)
        watchdog = config.watchdog
        self._command_bounds = [
            watchdog.max_command_ratio * s.drive.max_torque_Nm for s in self._scales
        ]
        # Where the loop's thread ran before the run (None: not moved).
        self._placement = None
        # Replies of a drive that came twice in one tick (one of them late).
        self.duplicate_replies = 0
        self.timing = LoopTiming(
            period_s=period_s,
            realtime_rate=config.realtime_rate,
            max_missed_ticks=watchdog.max_missed_ticks,
            max_lateness_s=watchdog.max_lateness_s,
        )
        self._actuation = self.DeclareVectorInputPort("actuation", 4)
        self._measured = self.DeclareDiscreteState(14)
        self._book = self.DeclareDiscreteState(_BOOK_SIZE)
        self.DeclareStateOutputPort("measured_state", self._measured)
        self.DeclareInitializationDiscreteUpdateEvent(self._start)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period_s,
            offset_sec=0.0,
            update=self._tick if snapshot is None else self._watched_tick,
        )

    def stop(self, reason: str | None = None) -> None:
        """The safe stop now (a normal end without a reason)."""
        self._transport.safe_stop(reason)

    # ---- events ---------------------------------------------------------

    def _start(self, context, discrete_state):
        in_session = self._transport.is_open  # hardware_session opened it
        if not in_session:
            log.warning(
                "the CAN station was built outside hardware_session(): "
                "a normal end leaves the drives in motor mode until exit"
            )
            try:
                self._transport.open()
            except CanFault as e:
                return EventStatus.Failed(self, str(e))
            atexit.register(self._transport.close)
        try:
            received = self._transport.start()
        except CanFault as e:
            self._transport.safe_stop(str(e))
            return EventStatus.Failed(self, f"safe stop: {e}")
        measured = np.zeros(14)
        book = np.zeros(_BOOK_SIZE)
        # The start's boom reading counts as taken one tick before the first.
        book[_BOOM_TICK] = context.get_time() - self._period
        book[_BOOM_ARRIVAL] = book[_BOOM_CHANGED] = received.boom_arrival
        reason = self._read_replies(received.replies, measured, book, check_jumps=False)
        if reason is None and len(received.boom.data) != BOOM_LENGTH:
            reason = f"malformed boom frame: {received.boom.data.hex(' ')}"
        if reason is not None:
            self._transport.safe_stop(reason)
            return EventStatus.Failed(self, f"safe stop: {reason}")
        pose = decode_boom(received.boom.data)
        measured[:3] = [pose.hip_travel_m, pose.hip_height_m, pose.torso_pitch_rad]
        book[_JOINTS_AT_CHANGE] = measured[3:7]
        discrete_state.set_value(self._measured, measured)
        discrete_state.set_value(self._book, book)
        if in_session:
            # What exists now lives for the run: no collection scans it again
            # (a full one takes tens of ms, beyond a reply deadline, in
            # lockstep too); the session's end unfreezes it.
            gc.freeze()
            if self.timing.realtime:
                self._place_loop()
        return EventStatus.Succeeded()

    def _place_loop(self) -> None:
        """The loop's thread where `hardware.scheduling` says, until `release_loop`."""
        wanted = self._config.scheduling
        self._placement, refused = scheduling.place(
            wanted.fifo_priority, wanted.cpus, poll_idle=wanted.poll_idle
        )
        for what in refused:
            log.warning("hardware.scheduling: the OS refused %s; the loop runs without it", what)

    def release_loop(self) -> None:
        """The loop's thread back where it was before the run (the session's end)."""
        if self._placement is not None:
            scheduling.restore(self._placement)
            self._placement = None

    def _tick(self, context, discrete_state):
        t = context.get_time()
        overrun = self.timing.pace(t)
        if overrun is not None:
            return self._stop(overrun)
        torques = self._actuation.Eval(context).tolist()  # Python floats: cheaper here
        reason = self._check_commands(torques)
        if reason is not None:
            return self._stop(reason)
        kd = self._drive_damping
        rates = context.get_discrete_state(self._measured).value()[10:14]
        commands = {
            j: scale.torque_command(u, v, kd)
            for j, scale, u, v in zip(JOINTS, self._scales, torques, rates)
        }
        deadline = self.timing.tick_start + self._config.watchdog.reply_deadline_s
        try:
            received = self._transport.exchange(commands, deadline)
        except CanFault as e:
            return self._stop(str(e))
        # Silences and ages are judged at the end of the wait: a stall of this
        # thread after the replies came (the OS, another thread) is not a
        # drive's silence, but the next tick's lateness.
        now = min(time.monotonic(), deadline)
        # Plain lists: a tick's few scalar operations cost less than with numpy.
        measured = context.get_discrete_state(self._measured).CopyToVector().tolist()
        book = context.get_discrete_state(self._book).CopyToVector().tolist()
        if self.timing.ticks == 1:  # nothing was asked of the drives since the start
            start = self.timing.tick_start
            book[_REPLY_ARRIVALS] = [max(a, start) for a in book[_REPLY_ARRIVALS]]
        reason = (
            (received.errors[0] if received.errors else None)
            or self._read_replies(received.replies, measured, book, check_jumps=True)
            or self._read_boom(received, t, now, measured, book)
            or self._check_silence(now, book, self.timing.tick_start)
            or self._check_fall(measured)
        )
        if reason is not None:
            return self._stop(reason)
        discrete_state.set_value(self._measured, measured)
        discrete_state.set_value(self._book, book)
        return EventStatus.Succeeded()

    def _watched_tick(self, context, discrete_state):
        """The tick with a viewer: its Stop first, then the tick, then its record."""
        snapshot = self._snapshot
        if snapshot.stop_requested():
            return self._stop(STOPPED_FROM_PAGE)
        status = self._tick(context, discrete_state)
        snapshot.write(
            context.get_time(),
            discrete_state.get_value(self._measured),
            self._actuation.Eval(context),
        )
        return status

    def _stop(self, reason: str):
        self._transport.safe_stop(reason)
        # Not EventStatus.Failed: from an update inside AdvanceTo, pydrake
        # 1.51 crashes formatting its message (it names a Python system
        # without holding the GIL). The reason is the status's message.
        if reason.startswith(FALL_PREFIX):  # the walk's own word for it
            return EventStatus.ReachedTermination(self, reason)
        return EventStatus.ReachedTermination(self, f"safe stop: {reason}")

    def _check_fall(self, measured) -> str | None:
        """A fall in the tick's measured state, if any (compiled: a few µs)."""
        if self._fall is None:
            return None
        y = self._y
        y[:] = measured
        segments, min_hip_height, max_torso_pitch = self._fall
        code = fall_code(y, segments, min_hip_height, max_torso_pitch)
        if code == WALKING:
            return None
        return FALL_PREFIX + fall_message(code, y, segments)

    # ---- checks ---------------------------------------------------------

    def _check_commands(self, torques: list) -> str | None:
        """A controller fault in the torque commands, if any (then none is sent)."""
        if not all(map(math.isfinite, torques)):
            bad = [f"{j} = {u}" for j, u in zip(JOINTS, torques) if not math.isfinite(u)]
            return f"non-finite torque command ({', '.join(bad)}), not sent"
        if any(abs(u) > bound for u, bound in zip(torques, self._command_bounds)):
            bad = [
                f"{j} = {u:.4g} N·m"
                for j, u, bound in zip(JOINTS, torques, self._command_bounds)
                if abs(u) > bound
            ]
            ratio = self._config.watchdog.max_command_ratio
            return (
                f"controller fault: torque command {', '.join(bad)} beyond {ratio:g} × the "
                "drive's max_torque_Nm, not sent"
            )
        return None

    def _name(self, j: int) -> str:
        bus, drive_id = self._transport.address[JOINTS[j]]
        return f"drive {JOINTS[j]} (id {drive_id}, bus {bus})"

    def _read_replies(self, replies, measured, book, *, check_jumps) -> str | None:
        """Updates the joints from the replies; returns a fault, if any."""
        answered = set()
        watchdog = self._config.watchdog
        for bus, arrival, msg in replies:
            if msg.dlc != REPLY_LENGTH or msg.is_remote_frame:
                return f"malformed reply on bus {bus}: {msg.dlc} bytes {msg.data.hex(' ')}"
            j = self._joint_of[(bus, msg.data[0])]
            if j in answered:
                self.duplicate_replies += 1
                if self.duplicate_replies == 1:
                    log.warning(
                        "%s answered twice in one tick (a late reply); the newest counts, "
                        "later ones are counted in hardware.timing",
                        self._name(j),
                    )
            answered.add(j)
            scale = self._scales[j]
            drive = scale.drive
            reply = decode_reply(msg.data, drive.ranges)
            angle = scale.joint_angle(reply.position_rad)
            rate = scale.joint_rate(reply.velocity_rad_per_s)
            torque = scale.joint_torque(reply.torque_Nm)
            if check_jumps:
                dt = max(arrival - book[_REPLY_ARRIVALS][j], self._period)
                jump = abs(angle - measured[3 + j])
                if jump > scale.max_rate_rad_per_s * dt + watchdog.position_jump_rad:
                    return (
                        f"{self._name(j)}: implausible reply, position jumped "
                        f"{jump:.3f} rad in {dt * 1e3:.1f} ms"
                    )
            if abs(rate) > drive.max_rate_rad_per_s:
                return (
                    f"{self._name(j)}: implausible reply, rate {rate:.2f} rad/s beyond "
                    f"{drive.max_rate_rad_per_s:g} rad/s"
                )
            if abs(torque) > watchdog.max_reply_torque_ratio * drive.max_torque_Nm:
                return (
                    f"{self._name(j)}: implausible reply, torque {torque:.2f} N·m beyond "
                    f"{watchdog.max_reply_torque_ratio:g} × its {drive.max_torque_Nm:g} N·m"
                )
            lo, hi = drive.limits_rad
            if not lo <= angle <= hi:
                return (
                    f"{self._name(j)}: position {angle:.3f} rad beyond its limits [{lo}, {hi}] rad"
                )
            measured[3 + j] = angle
            measured[10 + j] = rate
            book[j] = arrival
        return None

    def _read_boom(self, received, t, now, measured, book) -> str | None:
        """Updates the boom pose and filtered rates; returns a fault, if any."""
        watchdog = self._config.watchdog
        msg = received.boom
        if msg is None:
            age = now - book[_BOOM_ARRIVAL]
            if age > watchdog.boom_timeout_s:
                return (
                    f"boom node: no frame for {age * 1e3:.1f} ms (timeout "
                    f"{watchdog.boom_timeout_s * 1e3:g} ms)"
                )
            return None
        if len(msg.data) != BOOM_LENGTH:
            return f"malformed boom frame: {msg.data.hex(' ')}"
        pose = decode_boom(msg.data)
        new = [pose.hip_travel_m, pose.hip_height_m, pose.torso_pitch_rad]
        old = list(measured[:3])
        book[_BOOM_ARRIVAL] = received.boom_arrival
        if new == old:
            frozen = received.boom_arrival - book[_BOOM_CHANGED]
            moved = max(abs(a - b) for a, b in zip(measured[3:7], book[_JOINTS_AT_CHANGE]))
            if frozen > watchdog.boom_frozen_s and moved > watchdog.boom_frozen_motion_rad:
                return (
                    f"boom node: frozen, the same frame for {frozen * 1e3:.1f} ms while "
                    f"the joints moved {moved:.3f} rad"
                )
        else:
            book[_BOOM_CHANGED] = received.boom_arrival
            book[_JOINTS_AT_CHANGE] = measured[3:7]
        dt = t - book[_BOOM_TICK]
        gain = dt / (dt + self._rate_time_constant) if book[_RATES_STARTED] else 1.0
        for i in range(3):
            measured[7 + i] += gain * ((new[i] - old[i]) / dt - measured[7 + i])
        book[_RATES_STARTED] = 1.0
        measured[:3] = new
        book[_BOOM_TICK] = t
        return None

    def _check_silence(self, now, book, tick_start) -> str | None:
        timeout = self._config.watchdog.reply_timeout_s
        for j in range(4):
            last = book[_REPLY_ARRIVALS][j]
            silent = now - last
            if last < tick_start and silent > timeout:  # it did not answer this tick
                return (
                    f"{self._name(j)}: no reply for {silent * 1e3:.1f} ms "
                    f"(timeout {timeout * 1e3:g} ms)"
                )
        return None
