"""Hardware-in-the-loop fixtures: og-plant and og-firmware on vcan0, a bus recorder.

Run through tools/vcan-run (make hil): vcan0 is up, natively or inside User-Mode Linux.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import can
import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("OG_BIN", ROOT / "build" / "bin"))
IFACE = os.environ.get("OG_CAN_IFACE", "vcan0")
HIL_INI = ROOT / "tests" / "hil" / "hil.ini"
PERIOD_S = 4e-3  # tests/hil/hil.ini: the servo period of HIL runs inside User-Mode Linux


@dataclass
class Frame:
    t: float
    id: int
    data: bytes


@dataclass
class Recorder:
    """Every frame on the bus, with its receive timestamp, from a python-can socket."""

    frames: list[Frame] = field(default_factory=list)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def start(self) -> None:
        self._bus = can.Bus(interface="socketcan", channel=IFACE, receive_own_messages=False)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._bus.recv(timeout=0.05)
            if msg is not None and not msg.is_error_frame:
                self.frames.append(Frame(msg.timestamp, msg.arbitration_id, bytes(msg.data)))

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self._bus.shutdown()

    def of(self, cob_id: int) -> list[Frame]:
        return [f for f in list(self.frames) if f.id == cob_id]


def statusword(f: Frame) -> int:
    return int.from_bytes(f.data[0:2], "little")


def is_operation_enabled(sw: int) -> bool:
    return sw & 0x6F == 0x27


def is_quick_stop_active(sw: int) -> bool:
    return sw & 0x6F == 0x07


def is_switch_on_disabled(sw: int) -> bool:
    return sw & 0x4F == 0x40


@pytest.fixture
def recorder() -> Iterator[Recorder]:
    r = Recorder()
    r.start()
    yield r
    r.stop()


def plant_ini_with(tmp_path: Path, name: str, values: dict[tuple[str, str], str]) -> Path:
    """config/plant.ini with the keys values[(section, key)] set, written to tmp_path/name; every
    key must be in the shipped file."""
    lines, section, done = [], "", set()
    for line in (ROOT / "config" / "plant.ini").read_text().splitlines():
        s = line.strip()
        if s.startswith("["):
            section = s.strip("[]")
        key = s.split("=", 1)[0].strip() if "=" in s and not s.startswith(";") else ""
        if (section, key) in values:
            line = f"{key} = {values[(section, key)]}"
            done.add((section, key))
        lines.append(line)
    assert done == set(values), f"not in config/plant.ini: {set(values) - done}"
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def start_plant(
    tmp_path: Path,
    sync_loss_periods: int,
    plant_ini: Path | None = None,
    store: Path | None = None,
) -> subprocess.Popen[bytes]:
    """og-plant on the HIL bus (plant file, default config/plant.ini; optional --store file),
    real-time priority, its stderr appended to tmp_path/og-plant.err; running when it returns."""
    err = tmp_path / "og-plant.err"
    cmd = [
        str(BIN / "og-plant"),
        "--can",
        IFACE,
        "--plant",
        str(plant_ini or ROOT / "config" / "plant.ini"),
        "--rt",
        "60",
        "--sync-loss-periods",
        str(sync_loss_periods),
    ]
    if store is not None:
        cmd += ["--store", str(store)]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err.open("ab"), cwd=ROOT)
    time.sleep(0.3)
    assert p.poll() is None, err.read_text()
    return p


def stop_plant(p: subprocess.Popen[bytes]) -> None:
    """SIGTERM, then SIGKILL after 5 s."""
    p.send_signal(signal.SIGTERM)
    try:
        p.wait(timeout=5)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


@pytest.fixture
def plant(tmp_path: Path) -> Iterator[subprocess.Popen[bytes]]:
    """og-plant as the three drives, fresh for each test. Its SYNC watchdog waits 250 periods
    (1 s) here: inside UML the host stalls the whole guest now and then for more than 3 periods
    (seen: > 100 ms, docs/hil.md), which is the host's doing, not a lost controller; the kill
    test uses plant_strict."""
    p = start_plant(tmp_path, 250)
    yield p
    stop_plant(p)


@pytest.fixture
def plant_strict(tmp_path: Path) -> Iterator[subprocess.Popen[bytes]]:
    """og-plant with the drives' own 3-period SYNC watchdog, as on the machine."""
    p = start_plant(tmp_path, 3)
    yield p
    stop_plant(p)


def firmware_cmd(*args: str) -> list[str]:
    """og-firmware on the HIL bus with the HIL configuration, real-time priority, more args."""
    return [str(BIN / "og-firmware"), "--can", IFACE, "--config", str(HIL_INI), "--rt", "50", *args]


def run_firmware(tmp_path: Path, *args: str, timeout: float = 120) -> tuple[int, dict, str]:
    """Run og-firmware to its end; return its exit status, summary and stderr."""
    summary = tmp_path / "summary.json"
    proc = subprocess.run(
        firmware_cmd("--summary-json", str(summary), *args),
        capture_output=True,
        timeout=timeout,
        cwd=ROOT,
    )
    data = json.loads(summary.read_text()) if summary.exists() else {}
    if proc.returncode != 0:
        # On the record even when the test is rerun (pytest-rerunfailures keeps no traceback).
        print(f"og-firmware {' '.join(args)}: exit {proc.returncode}: {proc.stderr.decode()}")
    return proc.returncode, data, proc.stderr.decode()
