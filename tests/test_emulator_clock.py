"""The emulated plant's slot clock alone: its k-th step in the k-th slot."""

import pytest

from saurian_drake.systems.emulator.clock import SlotClock

SLOT = 1e-3


def test_commanded_steps_fall_on_t0_plus_k_slots():
    dut = SlotClock(SLOT, max_late_s=0.05)
    t0 = 100.0
    dut.follow(t0, t0)
    assert dut.opening == t0
    for k in range(1000):
        now = t0 + k * SLOT + 0.3 * SLOT
        dut.follow(now, t0)
        assert dut.due(now, commanded=True) is None
        dut.step()
        assert dut.opening == pytest.approx(t0 + (k + 1) * SLOT, abs=1e-9)


def test_a_slot_waits_for_its_opening_then_for_commands_until_mid_slot():
    dut = SlotClock(SLOT, max_late_s=0.05)
    dut.follow(10.0, 10.0)
    dut.step()  # the next slot opens at 10.001
    assert dut.due(10.0005, commanded=True) == dut.opening
    assert dut.due(10.0005, commanded=False) == dut.opening
    assert dut.due(10.0012, commanded=False) == pytest.approx(10.0015)
    assert dut.due(10.0012, commanded=True) is None
    assert dut.due(10.0015, commanded=False) is None  # mid-slot: steps without


def test_late_it_catches_up_then_beyond_max_late_it_gives_up_the_lost_slots():
    dut = SlotClock(SLOT, max_late_s=0.05)
    dut.follow(0.0, 0.0)
    now = 0.0105  # ten slots late: they are due at once, one after the other
    steps = 0
    while dut.due(now, commanded=True) is None:
        dut.step()
        steps += 1
        dut.follow(now, 0.0)
    assert steps == 11
    dut.follow(1.0, 0.0)  # far beyond max_late_s: the current slot opens now
    assert dut.opening == 1.0


def test_with_a_lead_it_opens_before_the_release_and_follows_the_hosts_phase():
    gain, lead, max_shift = 0.05, 0.1, 0.05
    dut = SlotClock(SLOT, max_late_s=0.05, lead=lead, gain=gain, max_shift=max_shift)
    dut.follow(5.0, 5.0)
    assert dut.opening == pytest.approx(5.0 - lead * SLOT)
    # A host whose commands come 0.4 slot after each of its ticks (t0 = 5).
    host = 0.4 * SLOT
    for k in range(400):
        opening = dut.opening
        commanded_at = 5.0 + k * SLOT + host
        error = commanded_at - opening - lead * SLOT
        dut.step(commanded_at)
        shift = dut.opening - opening - SLOT
        assert abs(shift) <= max_shift * SLOT + 1e-15
        assert shift == pytest.approx(max(min(gain * error, max_shift * SLOT), -max_shift * SLOT))
    # It has come to open a lead before the host's commands.
    assert dut.opening + lead * SLOT == pytest.approx(5.0 + 400 * SLOT + host, abs=1e-6 * SLOT)
    # An uncommanded step keeps the phase.
    opening = dut.opening
    dut.step()
    assert dut.opening == opening + SLOT
