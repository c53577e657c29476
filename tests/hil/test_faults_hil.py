"""Hardware-in-the-loop fault suite, in lockstep at the machine's 1 ms (config/orthoglide.ini):
a fault injected while the thesis program runs, its latency counted in servo periods on the bus
(SYNC frames from the injection to the first quick-stop controlword), every torque command after
it within the safe-stop bound, every drive disabled at the end and nothing moving after the stop.

Injected: og-plant killed, an EMCY from a drive, a drive leaving Operation enabled (its TPDO2),
a bus-off error frame of the controller, SIGINT to og-firmware. The faults that need the drives
to misbehave from inside (heartbeat lost, stuck axis, forged jump, SYNC lost, a drive faulting
itself) are the controller's unit tests over the fake bus (tests/firmware/test_app.c).
"""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import can
import pytest
from conftest import (
    IFACE,
    NODES,
    ROOT,
    Recorder,
    firmware_cmd,
    is_switch_on_disabled,
    positions_inc,
    start_plant,
    statusword,
    stop_plant,
    wait_enabled,
)

PROGRAM = ROOT / "examples" / "thesis_circle.ngc"
STOP_BOUND_PERMILLE = 400  # config/orthoglide.ini [servo] stop_force_max_permille
CAN_ERR_BUSOFF = 0x040  # <linux/can/error.h>


def _start(rig: Rig, tmp_path: Path) -> subprocess.Popen[bytes]:
    """og-firmware running the thesis program, once every drive is enabled and 0.3 s later."""
    rec = rig.rec
    fw = rig.fw = subprocess.Popen(
        firmware_cmd(
            "--program", str(PROGRAM), "--duration", "20", "--log", str(tmp_path / "fw.csv")
        ),
        stdout=subprocess.DEVNULL,
        stderr=(tmp_path / "og-firmware.err").open("wb"),
        cwd=ROOT,
    )
    if not wait_enabled(rec, fw, 20):
        assert fw.poll() is None, (tmp_path / "og-firmware.err").read_text()
        raise AssertionError("the drives never reached Operation enabled")
    time.sleep(0.3)
    assert fw.poll() is None, (tmp_path / "og-firmware.err").read_text()
    return fw


def _is_quick_stop_cw(data: bytes) -> bool:
    cw = int.from_bytes(data[0:2], "little")
    return cw & 0x0006 == 0x0002  # enable voltage, quick stop (active low)


def _analyse(
    rec: Recorder, t_inj: float, skip_node: int = 0, qs_before_ok: bool = False
) -> dict[str, float]:
    """Latency (SYNCs after t_inj up to the first quick-stop controlword of each drive but
    skip_node, whose own state machine left Operation enabled: the controller does not command
    it), the largest |RPDO1| from then on. The RPDOs of a lockstep cycle go out with the next
    SYNC, just before it: a quick stop of the cycle that took the frame counts 0 or 1 SYNC,
    whether the frame came before that cycle's SYNC or during its TPDO wait."""
    rec.stop()
    syncs = [f.t for f in rec.of(0x080)]
    out: dict[str, float] = {"latency_periods": 0, "max_torque_after": 0}
    t_first_qs = None
    for n in (n for n in NODES if n != skip_node):
        qs = [f for f in rec.of(0x300 + n) if _is_quick_stop_cw(f.data)]
        if not qs_before_ok:
            qs = [f for f in qs if f.t > t_inj]
        assert qs, f"node {n}: no quick-stop controlword after the injection"
        t_first_qs = qs[0].t if t_first_qs is None else min(t_first_qs, qs[0].t)
        periods = sum(1 for t in syncs if t_inj < t <= qs[0].t)
        out["latency_periods"] = max(out["latency_periods"], periods)
    assert t_first_qs is not None
    for n in NODES:
        for f in rec.of(0x200 + n):
            if f.t >= t_first_qs:
                out["max_torque_after"] = max(
                    out["max_torque_after"], abs(int.from_bytes(f.data[0:2], "little", signed=True))
                )
    return out


def _assert_stopped_and_still(rec: Recorder) -> None:
    """Every drive disabled (Switch on disabled, or Fault), nothing moving any more."""
    for n in NODES:
        sw = statusword(rec.of(0x280 + n)[-1])
        assert is_switch_on_disabled(sw) or sw & 0x4F == 0x08, f"node {n}: statusword {sw:#06x}"
    before = positions_inc()
    time.sleep(0.3)
    assert positions_inc() == before


def _send(frame: can.Message) -> float:
    """Send frame; its time on the bus (the kernel's timestamp of its own echo, not of another
    frame that came in meanwhile)."""
    with can.Bus(interface="socketcan", channel=IFACE, receive_own_messages=True) as bus:
        bus.send(frame)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            echo = bus.recv(timeout=0.5)
            if (
                echo is not None
                and echo.arbitration_id == frame.arbitration_id
                and bytes(echo.data) == bytes(frame.data)
            ):
                return float(echo.timestamp)
    raise AssertionError("the injected frame never came back from the bus")


@dataclass
class Rig:
    plant: subprocess.Popen[bytes]
    rec: Recorder
    fw: subprocess.Popen[bytes] | None = None


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    """og-plant (lockstep) and the recorder; og-firmware, once started, is killed at the end
    whatever happened (a controller left running would share the bus with the next test's)."""
    r = Rig(start_plant(tmp_path), Recorder(tmp_path / "recorded.log"))
    r.rec.start()
    yield r
    if r.fw is not None and r.fw.poll() is None:
        r.fw.kill()
        r.fw.wait()
    r.rec.stop()
    if r.plant.poll() is None:
        stop_plant(r.plant)


def _finish(fw: subprocess.Popen[bytes], tmp_path: Path, want_exit: int) -> str:
    fw.wait(timeout=15)
    err = (tmp_path / "og-firmware.err").read_text()
    assert fw.returncode == want_exit, err
    return err


def test_og_plant_killed_stops_every_drive_within_3_periods(rig: Rig, tmp_path: Path) -> None:
    rec = rig.rec
    fw = _start(rig, tmp_path)
    rig.plant.send_signal(signal.SIGKILL)
    rig.plant.wait()
    err = _finish(fw, tmp_path, 1)
    rec.settle()
    t_last = max(f.t for f in rec.of(0x183))  # the plant's last TPDO1 (its nodes send together)
    r = _analyse(rec, t_last)
    print(f"og-plant killed: {r}; {err.strip().splitlines()[0]}")
    assert "drive feedback (TPDO) missing" in err and "node " in err
    assert r["latency_periods"] <= 3
    assert r["max_torque_after"] <= STOP_BOUND_PERMILLE


@pytest.mark.parametrize(
    ("what", "frame", "fault", "skip_node"),
    [
        (
            "EMCY 0x2310 from node 2",
            can.Message(
                arbitration_id=0x082,
                is_extended_id=False,
                data=bytes([0x10, 0x23, 0x02, 0, 0, 0, 0, 0]),
            ),
            "drive emergency 0x2310 (axis y, node 2)",
            0,
        ),
        (
            "node 3 leaving Operation enabled",
            can.Message(arbitration_id=0x283, is_extended_id=False, data=bytes([0x40, 0x02, 0x0A])),
            "(axis z, node 3)",
            3,
        ),
    ],
)
def test_a_drive_fault_stops_every_drive_in_its_cycle(
    rig: Rig, tmp_path: Path, what: str, frame: can.Message, fault: str, skip_node: int
) -> None:
    rec = rig.rec
    fw = _start(rig, tmp_path)
    t_inj = _send(frame)
    err = _finish(fw, tmp_path, 1)
    r = _analyse(rec, t_inj, skip_node)
    print(f"{what}: {r}; {err.strip().splitlines()[0]}")
    assert fault in err, err
    assert r["latency_periods"] <= 1
    assert r["max_torque_after"] <= STOP_BOUND_PERMILLE
    _assert_stopped_and_still(rec)


def test_bus_off_stops_every_drive_in_its_cycle(rig: Rig, tmp_path: Path) -> None:
    rec = rig.rec
    fw = _start(rig, tmp_path)
    # The controller's error frame "bus-off", timed by its own echo as every injected frame.
    t_inj = _send(
        can.Message(
            arbitration_id=CAN_ERR_BUSOFF,
            is_extended_id=False,
            is_error_frame=True,
            dlc=8,
            data=bytes(8),
        )
    )
    err = _finish(fw, tmp_path, 1)
    r = _analyse(rec, t_inj)
    print(f"bus-off: {r}; {err.strip().splitlines()[0]}")
    assert "bus" in err
    assert r["latency_periods"] <= 1
    assert r["max_torque_after"] <= STOP_BOUND_PERMILLE


def test_sigint_stops_every_drive_under_control_in_its_cycle(rig: Rig, tmp_path: Path) -> None:
    rec = rig.rec
    fw = _start(rig, tmp_path)
    fw.send_signal(signal.SIGINT)
    # A signal has no echo on the bus: the latency is counted from when the kill returned, so a
    # SYNC that went out while this process waited to be scheduled again is not counted (a
    # lower bound; the exact count is test_app's).
    t_inj = time.time()
    _finish(fw, tmp_path, 0)
    r = _analyse(rec, t_inj, qs_before_ok=True)
    print(f"SIGINT: {r}")
    assert r["latency_periods"] <= 1
    assert r["max_torque_after"] <= STOP_BOUND_PERMILLE
    _assert_stopped_and_still(rec)
