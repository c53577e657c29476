"""Hardware-in-the-loop: og-firmware drives og-plant's three CiA 402 drives over vcan0."""

from __future__ import annotations

import json
import signal
import statistics
import subprocess
import time
from pathlib import Path

import can
import canopen
import pytest
from conftest import (
    BIN,
    HIL_INI,
    IFACE,
    PERIOD_S,
    ROOT,
    Recorder,
    firmware_cmd,
    is_operation_enabled,
    is_quick_stop_active,
    is_switch_on_disabled,
    run_firmware,
    statusword,
)

NODES = (1, 2, 3)
EDS = ROOT / "config" / "drive.eds"


def test_boot_reaches_operation_enabled_within_1_s(plant: object, tmp_path: Path) -> None:
    rc, summary, err = run_firmware(tmp_path, "--duration", "2")
    assert rc == 0, err
    assert summary["fault"] == ""
    assert 0 < summary["boot_to_enabled_s"] < 1.0, summary


def test_thesis_run_tracks_within_twice_og_sim_and_syncs_every_ms(
    plant: object, tmp_path: Path
) -> None:
    dump = tmp_path / "bus.log"
    with dump.open("wb") as out:
        candump = subprocess.Popen(["candump", "-L", IFACE], stdout=out)
        try:
            rc, hil, err = run_firmware(tmp_path, "--duration", "12")
        finally:
            candump.send_signal(signal.SIGINT)
            candump.wait(timeout=5)
    assert rc == 0, err + (tmp_path / "og-plant.err").read_text()
    sim = json.loads(
        subprocess.run(
            [
                str(BIN / "og-sim"),
                "--config",
                str(HIL_INI),
                "--plant",
                str(ROOT / "config" / "plant.ini"),
            ],
            capture_output=True,
            check=True,
            cwd=ROOT,
        ).stdout
    )
    print(f"HIL {json.dumps(hil)}\nog-sim {json.dumps(sim)}")
    assert hil["path_cycles"] == round(12 / PERIOD_S)
    assert hil["max_joint_error_m"] <= 2 * sim["max_joint_error_m"]
    assert hil["rms_joint_error_m"] <= 2 * sim["rms_joint_error_m"]

    # The recorded log is candump's format, readable by python-can: SYNC on the period. The
    # median is asserted; the mean (which host stalls lengthen) is printed for the record.
    syncs = [m.timestamp for m in can.LogReader(str(dump)) if m.arbitration_id == 0x080]
    assert len(syncs) > 12 / PERIOD_S
    periods = [b - a for a, b in zip(syncs, syncs[1:])]
    mean = statistics.fmean(periods)
    median = statistics.median(periods)
    print(
        f"SYNC: {len(syncs)} frames, mean period {mean * 1e6:.1f} us,"
        f" max {max(periods) * 1e6:.0f} us"
    )
    assert abs(median - PERIOD_S) <= 0.01 * PERIOD_S


def test_python_canopen_reads_each_drive_and_gets_an_abort_for_an_absent_object(
    plant: object,
) -> None:
    network = canopen.Network()
    network.connect(interface="socketcan", channel=IFACE)
    try:
        for n in NODES:
            node = canopen.RemoteNode(n, str(EDS))
            network.add_node(node)
            assert node.sdo.upload(0x1000, 0) == (0x00020192).to_bytes(4, "little")
            sw = int.from_bytes(node.sdo.upload(0x6041, 0), "little")
            assert sw & 0x4F == 0x40  # switch on disabled: nobody enabled it
            assert node.sdo["Modes of operation display"].raw in (0, 10)
            node.sdo.upload(0x6064, 0)
            with pytest.raises(canopen.SdoAbortedError) as e:
                node.sdo.upload(0x2345, 0)
            assert e.value.code == 0x06020000
    finally:
        network.disconnect()


def _wait_enabled(rec: Recorder, fw: subprocess.Popen[bytes], timeout: float) -> bool:
    """True once every drive reports Operation enabled; False if og-firmware ended first or the
    time ran out (a host stall inside UML can trip the strict 3-period watchdog on the way)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and fw.poll() is None:
        last = [rec.of(0x280 + n) for n in NODES]
        if all(f and is_operation_enabled(statusword(f[-1])) for f in last):
            return True
        time.sleep(0.05)
    return False


def _start_enabled(rec: Recorder, *args: str, attempts: int = 3) -> subprocess.Popen[bytes]:
    """og-firmware running with every drive enabled. The precondition is retried (each try
    restarts the drives by NMT) when the host stalled the start; the property under test is not."""
    for _ in range(attempts):
        fw = subprocess.Popen(
            firmware_cmd("--duration", "30", *args),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            cwd=ROOT,
        )
        if _wait_enabled(rec, fw, 5):
            return fw
        fw.kill()
        _, err = fw.communicate()
        print(f"og-firmware did not enable the drives: {err.decode()}")
        time.sleep(0.2)
    raise AssertionError(f"the drives did not reach Operation enabled in {attempts} tries")


def test_killing_og_firmware_quick_stops_every_drive_within_3_periods(
    plant_strict: object, recorder: Recorder, tmp_path: Path
) -> None:
    fw = _start_enabled(recorder)
    try:
        time.sleep(0.2)  # holding the start pose
        assert fw.poll() is None
        fw.send_signal(signal.SIGKILL)
        fw.wait(timeout=5)
        time.sleep(0.5)
    finally:
        if fw.poll() is None:
            fw.kill()
    last_sync = recorder.of(0x080)[-1].t
    z_before = int.from_bytes(recorder.of(0x183)[-1].data[0:4], "little", signed=True)
    delays = []
    for n in NODES:
        stops = [f for f in recorder.of(0x280 + n) if f.t > last_sync]
        qs = [f for f in stops if is_quick_stop_active(statusword(f))]
        assert qs, f"node {n} never reported Quick stop active after the last SYNC"
        delays.append(qs[0].t - last_sync)
    print(f"quick stop after the last SYNC: {[round(d * 1e3, 2) for d in delays]} ms")
    # The drives trip after 3 missed SYNCs; 1 ms of allowance for the host's scheduling.
    assert max(delays) <= 3 * PERIOD_S + 1e-3
    assert min(delays) >= 2 * PERIOD_S  # and not before: it is the watchdog, not a stale frame

    # The z axis is held, not dropped: 0x6064 by SDO, 1 mm = 960 increments.
    network = canopen.Network()
    network.connect(interface="socketcan", channel=IFACE)
    try:
        node = canopen.RemoteNode(3, str(EDS))
        network.add_node(node)
        z_after = int.from_bytes(node.sdo.upload(0x6064, 0), "little", signed=True)
    finally:
        network.disconnect()
    assert abs(z_after - z_before) < 960


def test_sigterm_stops_under_control_and_disables_every_drive(
    plant: object, recorder: Recorder, tmp_path: Path
) -> None:
    fw = _start_enabled(recorder, "--summary-json", str(tmp_path / "s.json"))
    time.sleep(1.0)
    fw.send_signal(signal.SIGTERM)
    _, err = fw.communicate(timeout=10)
    summary = json.loads((tmp_path / "s.json").read_text())
    last = [statusword(recorder.of(0x280 + n)[-1]) for n in NODES]
    # On the record even when the test is rerun (pytest-rerunfailures keeps no traceback).
    print(f"SIGTERM: exit {fw.returncode}, fault '{summary['fault']}', last statuswords "
          f"{[hex(sw) for sw in last]}; {err.decode().strip()}")
    assert fw.returncode == 0, err.decode()
    assert summary["fault"] == "stop requested"
    for sw in last:
        assert is_switch_on_disabled(sw)
