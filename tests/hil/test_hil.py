"""Hardware-in-the-loop: og-firmware drives og-plant's three CiA 402 drives over vcan0."""

from __future__ import annotations

import json
import re
import signal
import statistics
import subprocess
import time
from pathlib import Path

import can
import canopen
import numpy as np
import pytest
from conftest import (
    DRIVE_EDS,
    IFACE,
    INCREMENT_M,
    NODES,
    PERIOD_S,
    REALTIME_INI,
    REALTIME_PERIOD_S,
    ROOT,
    Recorder,
    firmware_cmd,
    is_quick_stop_active,
    is_switch_on_disabled,
    motion_rows,
    og_sim,
    positions_inc,
    run_firmware,
    start_plant,
    statusword,
    stop_plant,
    wait_enabled,
)


def test_boot_reaches_operation_enabled_within_1_s(plant: object, tmp_path: Path) -> None:
    rc, summary, err = run_firmware(tmp_path, "--duration", "2")
    assert rc == 0, err
    assert summary["fault"] == ""
    assert 0 < summary["boot_to_enabled_s"] < 1.0, summary


def _max_joint_error_after(log: Path, t0_s: float) -> float:
    cols = motion_rows(log, ["t_s", *(f"q{i}{d}_m" for i in (1, 2, 3) for d in ("", "_d"))])
    late = cols["t_s"] >= t0_s
    return max(float(np.max(np.abs(cols[f"q{i}_d_m"] - cols[f"q{i}_m"])[late])) for i in (1, 2, 3))


def test_lockstep_thesis_path_at_1_ms_runs_with_every_frame_and_tracks_as_og_sim(
    plant: object, tmp_path: Path
) -> None:
    """The machine's configuration at 1 ms over the CAN stack, in lockstep, on the 12 s thesis
    path (--path: an approach from the isotropic pose and a hold first, where og-sim starts at
    rest on the path, so the errors are compared by bound, not period by period as the program
    tests in test_program_mdi do). The path starts with the integral the approach ended with
    (restore_integral): the hold's wind-up against static friction does not reach the path, and
    the whole run tracks as og-sim's (measured 2.6 um against 3.4 um; 82 um in the first 0.3 s
    before the integral was restored)."""
    rc, hil, err = run_firmware(tmp_path, "--duration", "12", "--log", str(tmp_path / "hil.csv"))
    assert rc == 0, err + (tmp_path / "og-plant.err").read_text()
    sim = og_sim("--log", str(tmp_path / "sim.csv"))
    # After the start's transient (the first 0.3 s), period by period from the logs.
    late = [_max_joint_error_after(tmp_path / f, 0.3) for f in ("hil.csv", "sim.csv")]
    print(
        f"lockstep 1 ms thesis path: max joint error {hil['max_joint_error_m'] * 1e6:.2f} um "
        f"(og-sim {sim['max_joint_error_measured_m'] * 1e6:.2f} um), after 0.3 s "
        f"{late[0] * 1e6:.2f} um (og-sim {late[1] * 1e6:.2f} um); wall {hil['wall_s']:.1f} s "
        f"for {hil['cycles']} cycles, lag {hil['lockstep_lag_s']:.2f} s, "
        f"{hil['cpu_us_per_cycle']:.0f} us CPU per cycle"
    )
    assert hil["clock"] == "bus" and hil["fault"] == ""
    assert hil["path_cycles"] == round(12 / PERIOD_S)
    assert late[0] <= 2 * late[1] + INCREMENT_M
    assert hil["max_joint_error_m"] <= 1.2 * sim["max_joint_error_measured_m"] + INCREMENT_M
    # Nothing lost on the bus, no cycle without its feedback, no skipped period.
    assert hil["lost_frames"] == 0 and hil["tpdo_missing_cycles"] == 0
    assert hil["feedback_timeouts"] == 0 and hil["skipped_syncs"] == 0
    assert abs(hil["bus_load_worst"] - 0.685) < 0.001


def test_realtime_run_syncs_on_its_period_and_accounts_for_every_period(
    plant_realtime: object, tmp_path: Path
) -> None:
    """Real time (2 ms, tests/hil/realtime.ini): what holds on a loaded host is asserted (the
    median SYNC period, every period of the grid either sent or counted as skipped, the path run
    to its end); the mean period, the late cycles and the tracking are printed as figures."""
    dump = tmp_path / "bus.log"
    with dump.open("wb") as out:
        candump = subprocess.Popen(["candump", "-L", f"{IFACE},080:7FF"], stdout=out)
        try:
            rc, hil, err = run_firmware(tmp_path, "--duration", "6", clock="realtime")
        finally:
            candump.send_signal(signal.SIGINT)
            candump.wait(timeout=5)
    assert rc == 0, err + (tmp_path / "og-plant.err").read_text()
    sim = og_sim("--duration", "6", config=REALTIME_INI)
    syncs = [m.timestamp for m in can.LogReader(str(dump)) if m.arbitration_id == 0x080]
    periods = [b - a for a, b in zip(syncs, syncs[1:])]
    mean, median = statistics.fmean(periods), statistics.median(periods)
    print(
        f"real time {REALTIME_PERIOD_S * 1e3:.0f} ms: {len(syncs)} SYNC, mean period "
        f"{mean * 1e6:.1f} us, median {median * 1e6:.1f} us, max {max(periods) * 1e6:.0f} us, "
        f"late cycles {hil['late_cycles']}, skipped {hil['skipped_syncs']}, TPDO missing "
        f"{hil['tpdo_missing_cycles']}; max joint error {hil['max_joint_error_m'] * 1e6:.1f} um "
        f"(og-sim {sim['max_joint_error_m'] * 1e6:.1f} um)"
    )
    assert hil["path_cycles"] == round(6 / REALTIME_PERIOD_S)
    assert abs(median - REALTIME_PERIOD_S) <= 0.01 * REALTIME_PERIOD_S
    # Every period of the grid between the first and the last SYNC is a SYNC on the bus or a
    # skipped one in the controller's count (a SYNC sent after the recorder stopped is neither).
    grid = round((syncs[-1] - syncs[0]) / REALTIME_PERIOD_S) + 1
    assert abs(len(syncs) + hil["skipped_syncs"] - grid) <= 2, (len(syncs), grid)


def test_python_canopen_reads_each_drive_and_gets_an_abort_for_an_absent_object(
    plant: object,
) -> None:
    network = canopen.Network()
    network.connect(interface="socketcan", channel=IFACE)
    try:
        for n in NODES:
            node = canopen.RemoteNode(n, str(DRIVE_EDS))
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


def _start_enabled(rec: Recorder, *args: str, clock: str = "bus") -> subprocess.Popen[bytes]:
    """og-firmware running with every drive enabled."""
    fw = subprocess.Popen(
        firmware_cmd("--duration", "30", *args, clock=clock),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=ROOT,
    )
    if not wait_enabled(rec, fw, 10):
        fw.kill()
        _, err = fw.communicate()
        raise AssertionError(f"the drives did not reach Operation enabled: {err.decode()}")
    return fw


def _kill_and_measure(rec: Recorder, fw: subprocess.Popen[bytes], after_s: float) -> list[float]:
    """SIGKILL og-firmware after_s s after every drive is enabled; each drive's delay from the
    last SYNC to its Quick stop active, with the z axis held (0x6064 by SDO: within 1 mm)."""
    try:
        time.sleep(0.2)  # holding the start pose
        assert fw.poll() is None
        fw.send_signal(signal.SIGKILL)
        fw.wait(timeout=5)
        time.sleep(after_s)
    finally:
        if fw.poll() is None:
            fw.kill()
    rec.settle()
    last_sync = rec.of(0x080)[-1].t
    z_before = int.from_bytes(rec.of(0x183)[-1].data[0:4], "little", signed=True)
    delays = []
    for n in NODES:
        stops = [f for f in rec.of(0x280 + n) if f.t > last_sync]
        qs = [f for f in stops if is_quick_stop_active(statusword(f))]
        assert qs, f"node {n} never reported Quick stop active after the last SYNC"
        delays.append(qs[0].t - last_sync)
    (z_after,) = positions_inc((3,))
    assert abs(z_after - z_before) < 960, (z_before, z_after)  # 1 mm = 960 increments
    return delays


def test_killing_og_firmware_in_real_time_trips_the_drives_sync_watchdog(
    plant_realtime: object, recorder: Recorder, tmp_path: Path
) -> None:
    """Real time, the drives' SYNC watchdog at 250 periods (0.5 s at 2 ms: a loaded host stalls a
    UML guest for 10s to 100s of ms, which a 3-period watchdog would rightly take for a lost
    controller). Asserted: every drive quick-stops, not before the watchdog's time (not a stale
    frame) and within 250 ms after it; the latency is printed. The 3-period bound itself is
    asserted where time is the test's own: the drives' unit tests (test_drive_bus), the
    controller's (test_app) and the lockstep kill test below."""
    fw = _start_enabled(recorder, clock="realtime")
    delays = _kill_and_measure(recorder, fw, 1.5)
    watchdog_s = 250 * REALTIME_PERIOD_S
    print(
        f"real time {REALTIME_PERIOD_S * 1e3:.0f} ms: quick stop after the last SYNC: "
        f"{[round(d * 1e3, 2) for d in delays]} ms (watchdog {watchdog_s * 1e3:.0f} ms)"
    )
    assert min(delays) >= watchdog_s - REALTIME_PERIOD_S
    assert max(delays) <= watchdog_s + 0.25


def test_lockstep_killing_og_firmware_quick_stops_every_drive_once_the_bus_is_silent(
    tmp_path: Path, recorder: Recorder
) -> None:
    """Lockstep, the machine's 3-period SYNC watchdog: the drives' time stands still between
    SYNCs, so a dead controller is found by the wall-clock bound (--bus-timeout-ms 300 here):
    then their clock runs on the wall clock from the last SYNC and the watchdog trips at once."""
    p = start_plant(tmp_path, 3, bus_timeout_ms=300)
    try:
        fw = _start_enabled(recorder)
        delays = _kill_and_measure(recorder, fw, 1.0)
    finally:
        stop_plant(p)
    print(
        f"lockstep: quick stop {[round(d * 1e3, 1) for d in delays]} ms after the last SYNC "
        f"(bus timeout 300 ms)"
    )
    assert min(delays) >= 0.3
    assert max(delays) <= 0.3 + 0.25
    plant_err = (tmp_path / "og-plant.err").read_text()
    assert re.search(r"bus clock, [1-9][0-9]* fall-backs on the wall clock", plant_err), plant_err


def test_sigterm_stops_under_control_and_disables_every_drive(
    plant: object, recorder: Recorder, tmp_path: Path
) -> None:
    fw = _start_enabled(recorder, "--summary-json", str(tmp_path / "s.json"))
    time.sleep(1.0)
    fw.send_signal(signal.SIGTERM)
    _, err = fw.communicate(timeout=10)
    recorder.settle()  # candump's last lines
    summary = json.loads((tmp_path / "s.json").read_text())
    last = [statusword(recorder.of(0x280 + n)[-1]) for n in NODES]
    print(
        f"SIGTERM: exit {fw.returncode}, fault '{summary['fault']}', last statuswords "
        f"{[hex(sw) for sw in last]}; {err.decode().strip()}"
    )
    assert fw.returncode == 0, err.decode()
    assert summary["fault"] == "stop requested"
    for sw in last:
        assert is_switch_on_disabled(sw)
