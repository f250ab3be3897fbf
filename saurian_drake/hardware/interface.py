"""The CanHardwareInterface LeafSystem: the robot's drives and boom over CAN."""

import atexit
import logging

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from saurian_drake.hardware.config import JOINTS, CanHardware, drive_of
from saurian_drake.hardware.protocol import (
    BOOM_LENGTH,
    REPLY_LENGTH,
    JointScale,
    decode_boom,
    decode_reply,
)
from saurian_drake.hardware.transport import CanFault, CanTransport

log = logging.getLogger(__name__)

# Layout of the bookkeeping state: when each drive last answered, when the
# boom last sent a frame (s, the tick clock), and whether the boom rates'
# filter holds a value yet.
_REPLY_TIMES = slice(0, 4)
_BOOM_TIME = 4
_RATES_STARTED = 5
# Sums of tick periods carry rounding: a timeout of 5 periods is not yet
# exceeded after 5 of them.
_CLOCK_TOLERANCE_S = 1e-9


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
    Each tick (`period_s`) it sends every drive a pure torque command (the
    input, clamped per joint) and collects the replies before the deadline:
    joint angles and rates come from the drives, the boom pose from its
    newest frame, the boom rates from its difference quotients through a
    first-order low-pass filter. The output is what the latest tick measured.

    Faults end the run in the safe stop (zero torque and "exit motor mode" to
    every drive) and the tick returns ReachedTermination with the reason: a
    drive silent for longer than `watchdog.reply_timeout_s`, a boom frame
    older than `watchdog.boom_timeout_s`, a joint beyond its limits, an
    implausible (corrupt) reply, a reply from an unknown id, a non-finite
    command (never sent), a bus error (error frame, bus-off, failed send).
    Timeouts count in the tick clock (real time on a robot). MIT replies
    carry no sequence number: a reply that misses its own tick's deadline
    is dropped when the next tick starts, but one that lands in a later
    tick's window passes for that tick's; delays longer than the silence
    timeout end the run, shorter ones show as stale readings.
    """

    def __init__(self, config: CanHardware, transport: CanTransport, *, period_s: float):
        super().__init__()
        self._config = config
        self._transport = transport
        self._period = period_s
        self._scales = [JointScale(drive_of(config, j)) for j in JOINTS]
        self._joint_of = {address: JOINTS.index(j) for j, address in transport.address.items()}
        self._rate_time_constant = 1.0 / (2.0 * np.pi * config.boom.rate_cutoff_Hz)
        self._actuation = self.DeclareVectorInputPort("actuation", 4)
        self._measured = self.DeclareDiscreteState(14)
        self._book = self.DeclareDiscreteState(6)
        self.DeclareStateOutputPort("measured_state", self._measured)
        self.DeclareInitializationDiscreteUpdateEvent(self._start)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period_s, offset_sec=0.0, update=self._tick
        )

    # ---- events ---------------------------------------------------------

    def _start(self, context, discrete_state):
        if not self._transport.is_open:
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
        book = np.zeros(6)
        # The start's reading counts as taken one tick before the first.
        t_start = context.get_time() - self._period
        book[_BOOM_TIME] = t_start
        reason = self._read_replies(received.replies, t_start, measured, book, check_jumps=False)
        if reason is None and len(received.boom.data) != BOOM_LENGTH:
            reason = f"malformed boom frame: {received.boom.data.hex(' ')}"
        if reason is not None:
            self._transport.safe_stop(reason)
            return EventStatus.Failed(self, f"safe stop: {reason}")
        pose = decode_boom(received.boom.data)
        measured[:3] = [pose.hip_travel_m, pose.hip_height_m, pose.torso_pitch_rad]
        discrete_state.set_value(self._measured, measured)
        discrete_state.set_value(self._book, book)
        return EventStatus.Succeeded()

    def _tick(self, context, discrete_state):
        t = context.get_time()
        measured = context.get_discrete_state(self._measured).CopyToVector()
        book = context.get_discrete_state(self._book).CopyToVector()
        torques = self._actuation.Eval(context)
        if not np.all(np.isfinite(torques)):
            bad = [f"{j} = {u}" for j, u in zip(JOINTS, torques) if not np.isfinite(u)]
            return self._stop(f"non-finite torque command ({', '.join(bad)}), not sent")
        commands = {j: s.torque_command(u) for j, s, u in zip(JOINTS, self._scales, torques)}
        try:
            received = self._transport.exchange(commands)
        except CanFault as e:
            return self._stop(str(e))
        reason = (
            (received.errors[0] if received.errors else None)
            or self._read_replies(received.replies, t, measured, book, check_jumps=True)
            or self._read_boom(received.boom, t, measured, book)
            or self._check_silence(t, book)
        )
        if reason is not None:
            return self._stop(reason)
        discrete_state.set_value(self._measured, measured)
        discrete_state.set_value(self._book, book)
        return EventStatus.Succeeded()

    def _stop(self, reason: str):
        self._transport.safe_stop(reason)
        # Not EventStatus.Failed: from an update inside AdvanceTo, pydrake
        # 1.51 crashes formatting its message (it names a Python system
        # without holding the GIL). The reason is the status's message.
        return EventStatus.ReachedTermination(self, f"safe stop: {reason}")

    # ---- frames to state ------------------------------------------------

    def _name(self, j: int) -> str:
        bus, drive_id = self._transport.address[JOINTS[j]]
        return f"drive {JOINTS[j]} (id {drive_id}, bus {bus})"

    def _read_replies(self, replies, t, measured, book, *, check_jumps) -> str | None:
        """Updates the joints from the replies; returns a fault, if any."""
        answered = set()
        for bus, msg in replies:
            if msg.dlc != REPLY_LENGTH or msg.is_remote_frame:
                return f"malformed reply on bus {bus}: {msg.dlc} bytes {msg.data.hex(' ')}"
            j = self._joint_of.get((bus, msg.data[0]))
            if j is None:
                return f"reply from unknown drive id {msg.data[0]} on bus {bus}"
            if j in answered:
                log.warning("%s answered twice in one tick; the newest counts", self._name(j))
            answered.add(j)
            scale = self._scales[j]
            reply = decode_reply(msg.data, scale.drive.ranges)
            angle = scale.joint_angle(reply.position_rad)
            if check_jumps:
                dt = t - book[_REPLY_TIMES][j]
                jump = abs(angle - measured[3 + j])
                if jump > scale.max_rate_rad_per_s * dt + self._config.watchdog.position_jump_rad:
                    return (
                        f"{self._name(j)}: implausible reply, position jumped "
                        f"{jump:.3f} rad in {dt * 1e3:.1f} ms"
                    )
            lo, hi = scale.drive.limits_rad
            if not lo <= angle <= hi:
                return (
                    f"{self._name(j)}: position {angle:.3f} rad beyond its limits [{lo}, {hi}] rad"
                )
            measured[3 + j] = angle
            measured[10 + j] = scale.joint_rate(reply.velocity_rad_per_s)
            book[j] = t
        return None

    def _read_boom(self, msg, t, measured, book) -> str | None:
        """Updates the boom pose and filtered rates; returns a fault, if any."""
        if msg is None:
            age = t - book[_BOOM_TIME]
            if age > self._config.watchdog.boom_timeout_s + _CLOCK_TOLERANCE_S:
                return (
                    f"boom node: no frame for {age * 1e3:.1f} ms (timeout "
                    f"{self._config.watchdog.boom_timeout_s * 1e3:g} ms)"
                )
            return None
        if len(msg.data) != BOOM_LENGTH:
            return f"malformed boom frame: {msg.data.hex(' ')}"
        pose = decode_boom(msg.data)
        new = np.array([pose.hip_travel_m, pose.hip_height_m, pose.torso_pitch_rad])
        dt = t - book[_BOOM_TIME]
        raw = (new - measured[:3]) / dt
        if book[_RATES_STARTED]:
            measured[7:10] += dt / (dt + self._rate_time_constant) * (raw - measured[7:10])
        else:
            measured[7:10] = raw
            book[_RATES_STARTED] = 1.0
        measured[:3] = new
        book[_BOOM_TIME] = t
        return None

    def _check_silence(self, t, book) -> str | None:
        timeout = self._config.watchdog.reply_timeout_s
        for j in range(4):
            silent = t - book[_REPLY_TIMES][j]
            if silent > timeout + _CLOCK_TOLERANCE_S:
                return (
                    f"{self._name(j)}: no reply for {silent * 1e3:.1f} ms "
                    f"(timeout {timeout * 1e3:g} ms)"
                )
        return None
