"""HIL: ``ogtool offsets`` and the dial indicator node against the real og-plant on vcan0.

og-plant alone (no og-firmware: the drives sit in Switch on disabled), its plant with encoder
offsets and a --store file: the offsets are written and stored, og-plant restarted with the same
store, and 0x607C and 0x6064 read back shifted by the offsets; the indicator (node 0x20) answers
over python canopen with config/indicator.eds. Run with make hil-system (tools/vcan-run).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import canopen
import pytest
from conftest import IFACE, ROOT, plant_ini_with, start_plant

DRIVE_EDS = ROOT / "config" / "drive.eds"
INDICATOR_EDS = ROOT / "config" / "indicator.eds"
INC_PER_M = 960_000
L_M = 0.775
OFFSETS_M = (3.0e-3, -2.0e-3, 1.0e-3)  # the plant's true encoder offsets
OFFSETS_INC = tuple(round(v * INC_PER_M) for v in OFFSETS_M)


class Plant:
    """og-plant with a plant file and a store file, restartable."""

    def __init__(self, tmp_path: Path) -> None:
        self.ini = plant_ini_with(
            tmp_path,
            "plant-offsets.ini",
            {("errors", "encoder_offset_m"): " ".join(map(str, OFFSETS_M))},
        )
        self.store = tmp_path / "drives.store"
        self.err = tmp_path / "og-plant.err"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        # No og-firmware here: the SYNC watchdog never arms.
        self.proc = start_plant(self.err.parent, 3, self.ini, self.store)

    def stop(self) -> None:
        if self.proc is None:
            return
        self.proc.send_signal(signal.SIGTERM)
        try:
            assert self.proc.wait(timeout=5) == 0, self.err.read_text()
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc = None


@pytest.fixture
def plant(tmp_path: Path) -> Iterator[Plant]:
    p = Plant(tmp_path)
    p.start()
    yield p
    p.stop()


class Bus:
    """A python canopen master with the three drives and the indicator as RemoteNodes."""

    def __init__(self) -> None:
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = 0.1
        self.network.connect(interface="socketcan", channel=IFACE)
        self.drives = {}
        for n in (1, 2, 3):
            node = canopen.RemoteNode(n, str(DRIVE_EDS))
            node.sdo.RESPONSE_TIMEOUT = 1.0
            self.network.add_node(node)
            self.drives[n] = node
        self.indicator = canopen.RemoteNode(0x20, str(INDICATOR_EDS))
        self.indicator.sdo.RESPONSE_TIMEOUT = 1.0
        self.network.add_node(self.indicator)

    def home_and_position(self) -> list[tuple[int, int]]:
        return [(int(d.sdo[0x607C].raw), int(d.sdo[0x6064].raw)) for d in self.drives.values()]

    def close(self) -> None:
        self.network.disconnect()


def ogtool(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ogtool.cli", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )


def test_offsets_written_and_stored_survive_an_og_plant_restart(
    plant: Plant, tmp_path: Path
) -> None:
    bus = Bus()
    try:
        before = bus.home_and_position()
        # The drives report q_true - offset (+ a home offset of 0); q_true = L at the iso pose.
        assert before == [(0, round(L_M * INC_PER_M) - OFFSETS_INC[i]) for i in range(3)]
        for d in bus.drives.values():
            assert int(d.sdo[0x6041].raw) & 0x4F == 0x40  # switch on disabled
    finally:
        bus.close()

    result = tmp_path / "result.json"
    result.write_text(
        json.dumps({"method": "nonlinear", "offsets_m": OFFSETS_M, "offsets_inc": OFFSETS_INC})
    )
    dry = ogtool("offsets", "write", str(result), "--can", IFACE, "--dry-run")
    assert dry.returncode == 0, dry.stderr
    assert "nothing written" in dry.stdout
    done = ogtool("offsets", "write", str(result), "--can", IFACE)
    print(done.stdout)
    assert done.returncode == 0, done.stderr
    assert "written and stored" in done.stdout

    # 0x6064 = encoder + 0x607C = q_true: the offsets cancel.
    expected = [(OFFSETS_INC[i], round(L_M * INC_PER_M)) for i in range(3)]
    bus = Bus()
    try:
        assert bus.home_and_position() == expected
    finally:
        bus.close()

    plant.stop()
    stored = plant.store.read_text()
    for i in range(3):
        assert f"{i + 1} 607C 00 {OFFSETS_INC[i]}\n" in stored, stored
    plant.start()
    bus = Bus()
    try:
        after = bus.home_and_position()
        assert after == expected
        assert [p - b[1] for (_, p), b in zip(after, before)] == list(OFFSETS_INC)
    finally:
        bus.close()
    read = ogtool("offsets", "read", "--can", IFACE)
    print(read.stdout)
    assert read.returncode == 0, read.stderr
    assert "node 1 (x): 0x607C     +2880 inc (+3.0000 mm)" in read.stdout
    # A second write of the same result is refused as ambiguous: nothing changes.
    again = ogtool("offsets", "write", str(result), "--can", IFACE)
    assert again.returncode == 1
    assert "--relative" in again.stderr


def test_indicator_node_answers_over_python_canopen(plant: Plant) -> None:
    bus = Bus()
    try:
        ind = bus.indicator
        assert int(ind.sdo[0x1000].raw) == 0x00060196
        assert ind.sdo[0x1008].raw == "og-plant dial indicator"
        with pytest.raises(canopen.SdoAbortedError) as e:
            ind.sdo[0x6004].raw  # noqa: B018 - not mounted yet
        assert e.value.code == 0x08000024
        assert int(ind.sdo[0x6503].raw) == 0x1001
        with pytest.raises(canopen.SdoAbortedError) as e:
            ind.sdo[0x2100][1].raw = 0x11  # axis = lateral
        assert e.value.code == 0x06090030
        ind.sdo[0x2100]["Placement code"].raw = 0x01  # leg x, probing along y
        assert int(ind.sdo[0x2100][2].raw) == 0 and int(ind.sdo[0x2100][3].raw) == 1
        assert int(ind.sdo[0x6004].raw) == 0
        ind.sdo["Preset value"].raw = 150
        assert int(ind.sdo[0x6004].raw) == 150
        assert int(ind.sdo[0x6503].raw) == 0
    finally:
        bus.close()
