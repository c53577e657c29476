"""Hardware-in-the-loop fixtures: og-plant and og-firmware on vcan0, a bus recorder.

Run through tools/vcan-run (make hil-system): vcan0 is up, natively or inside User-Mode Linux.
Two ways to run, docs/hil.md:
- lockstep (the default here): both programs with --clock bus and the machine's own
  configuration (config/orthoglide.ini: 1 ms, 3-period TPDO and SYNC watchdogs, 300 ms heartbeat
  consumers). The controller's time advances one period per SYNC whatever the host does, so
  the results are og-sim's, period for period, on any machine, however loaded.
- real time (the tests of real-time behaviour: the SYNC period, late-cycle accounting, the
  watchdog latency after a kill): --clock realtime with tests/hil/realtime.ini (2 ms, loose
  supervision: a UML guest on a shared host stalls now and then); they assert only what holds on
  a loaded 2-core machine and print the rest as figures.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import canopen
import pytest

# og-firmware's log against og-sim's, period by period: ogtool report --compare-logs's own.
from ogtool.report import compare_logs, motion_rows  # noqa: F401

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("OG_BIN", ROOT / "build" / "bin"))
IFACE = os.environ.get("OG_CAN_IFACE", "vcan0")
MACHINE_INI = ROOT / "config" / "orthoglide.ini"
PERIOD_S = 1e-3  # config/orthoglide.ini: the machine's servo period, run in lockstep
REALTIME_INI = ROOT / "tests" / "hil" / "realtime.ini"
REALTIME_PERIOD_S = 2e-3  # tests/hil/realtime.ini
NODES = (1, 2, 3)  # the drives x, y, z
DRIVE_EDS = ROOT / "config" / "drive.eds"
# The incremental encoders: 1 increment = 1/960 mm (config/orthoglide.ini [drive]).
INCREMENT_M = 1e-3 / 960


@dataclass
class Frame:
    t: float
    id: int
    data: bytes


# What the recorder keeps: NMT, SYNC, EMCY, z's TPDO1, TPDO2 (statusword), RPDO1 (torque) and
# RPDO2 (controlword), heartbeats: 8 frames per millisecond at 1 ms.
RECORDED = "000:7FF,080:7FC,183:7FF,200:7FC,280:7FC,300:7FC,700:7FC"
# candump's socket receive buffer (SO_RCVBUFFORCE as root): 8 MB, 30 s of the 1 ms bus, so that a
# loaded host that leaves candump unscheduled for a while costs it no frame.
RECORDER_RCVBUF = 8 << 20


@dataclass
class Recorder:
    """The frames of RECORDED on the bus with their kernel receive timestamps, by candump
    (kernel filters, a large receive buffer, line-buffered into a file, dropped frames
    monitored): a Python reader inside UML cannot keep up with the frames of a 1 ms run."""

    path: Path
    frames: list[Frame] = field(default_factory=list)
    dropped: int = 0
    _proc: subprocess.Popen[bytes] | None = None
    _offset: int = 0

    def start(self) -> None:
        with self.path.open("wb") as out:
            self._proc = subprocess.Popen(
                [
                    "stdbuf",
                    "-oL",
                    "candump",
                    "-L",
                    "-d",
                    "-r",
                    str(RECORDER_RCVBUF),
                    f"{IFACE},{RECORDED}",
                ],
                stdout=out,
            )
        time.sleep(0.1)

    def _read(self) -> None:
        with self.path.open("rb") as f:
            f.seek(self._offset)
            chunk = f.read()
        complete = chunk[: chunk.rfind(b"\n") + 1]
        self._offset += len(complete)
        for line in complete.decode().splitlines():
            if line.startswith("DROPCOUNT"):
                # DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 3)
                self.dropped = int(line.rsplit("total drops", 1)[1].strip(" )"))
                continue
            # (1797505680.327905) vcan0 080#
            ts, _, frame = line.split()
            cob, _, data = frame.partition("#")
            self.frames.append(Frame(float(ts.strip("()")), int(cob, 16), bytes.fromhex(data)))

    def settle(self, quiet_s: float = 0.3, timeout_s: float = 10.0) -> None:
        """Wait until candump has written everything: its file unchanged for quiet_s."""
        end = time.monotonic() + timeout_s
        size, since = -1, time.monotonic()
        while time.monotonic() < end:
            now_size = self.path.stat().st_size
            if now_size != size:
                size, since = now_size, time.monotonic()
            elif time.monotonic() - since >= quiet_s:
                return
            time.sleep(0.05)

    def stop(self) -> None:
        """Stop candump once it has caught up; a frame it dropped fails the test that reads."""
        if self._proc is not None:
            self.settle()
            self._proc.send_signal(signal.SIGINT)
            self._proc.wait(timeout=5)
            self._proc = None
        self._read()
        assert self.dropped == 0, f"candump dropped {self.dropped} frames: the record is incomplete"

    def of(self, cob_id: int) -> list[Frame]:
        self._read()
        return [f for f in self.frames if f.id == cob_id]


def statusword(f: Frame) -> int:
    return int.from_bytes(f.data[0:2], "little")


def is_operation_enabled(sw: int) -> bool:
    return sw & 0x6F == 0x27


def is_quick_stop_active(sw: int) -> bool:
    return sw & 0x6F == 0x07


def is_switch_on_disabled(sw: int) -> bool:
    return sw & 0x4F == 0x40


def wait_enabled(rec: Recorder, fw: subprocess.Popen[bytes], timeout: float) -> bool:
    """True once every drive reports Operation enabled on the record; False if og-firmware
    ended first or the time ran out."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and fw.poll() is None:
        last = [rec.of(0x280 + n) for n in NODES]
        if all(f and is_operation_enabled(statusword(f[-1])) for f in last):
            return True
        time.sleep(0.05)
    return False


def positions_inc(nodes: tuple[int, ...] = NODES) -> list[int]:
    """0x6064 (position actual, increments) of each drive of nodes, by SDO."""
    network = canopen.Network()
    network.connect(interface="socketcan", channel=IFACE)
    try:
        out = []
        for n in nodes:
            node = canopen.RemoteNode(n, str(DRIVE_EDS))
            network.add_node(node)
            out.append(int.from_bytes(node.sdo.upload(0x6064, 0), "little", signed=True))
        return out
    finally:
        network.disconnect()


@pytest.fixture
def recorder(tmp_path: Path) -> Iterator[Recorder]:
    r = Recorder(tmp_path / "recorded.log")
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
    sync_loss_periods: int = 3,
    plant_ini: Path | None = None,
    store: Path | None = None,
    clock: str = "bus",
    bus_timeout_ms: int = 3000,
) -> subprocess.Popen[bytes]:
    """og-plant on the HIL bus (plant file, default config/plant.ini; optional --store file),
    in lockstep (clock "bus") or real time ("realtime", with real-time priority), its stderr
    appended to tmp_path/og-plant.err; running when it returns. Lockstep runs without SCHED_FIFO:
    a lockstep loop slower than real time never sleeps, and at a real-time priority it would
    starve every other process of the guest (the test's own SDO client, candump)."""
    err = tmp_path / "og-plant.err"
    cmd = [
        str(BIN / "og-plant"),
        "--can",
        IFACE,
        "--plant",
        str(plant_ini or ROOT / "config" / "plant.ini"),
        *(["--rt", "60"] if clock == "realtime" else []),
        "--sync-loss-periods",
        str(sync_loss_periods),
        "--clock",
        clock,
        "--bus-timeout-ms",
        str(bus_timeout_ms),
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
    """og-plant as the three drives in lockstep, with the machine's 3-period SYNC watchdog
    (counted in SYNC periods; after 3 s of wall time without SYNC it runs on the wall clock and
    trips), fresh for each test."""
    p = start_plant(tmp_path)
    yield p
    stop_plant(p)


@pytest.fixture
def plant_realtime(tmp_path: Path) -> Iterator[subprocess.Popen[bytes]]:
    """og-plant on the wall clock, its SYNC watchdog at 250 periods (0.5 s at 2 ms): inside UML
    the host stalls the whole guest now and then for more than 3 periods (docs/hil.md)."""
    p = start_plant(tmp_path, 250, clock="realtime")
    yield p
    stop_plant(p)


@pytest.fixture
def plant_strict(tmp_path: Path) -> Iterator[subprocess.Popen[bytes]]:
    """og-plant on the wall clock with the drives' own 3-period SYNC watchdog, as on the
    machine."""
    p = start_plant(tmp_path, 3, clock="realtime")
    yield p
    stop_plant(p)


def firmware_cmd(*args: str, clock: str = "bus") -> list[str]:
    """og-firmware on the HIL bus, more args: in lockstep with the machine's configuration
    (clock "bus"), or in real time with tests/hil/realtime.ini and real-time priority
    ("realtime")."""
    ini = MACHINE_INI if clock == "bus" else REALTIME_INI
    return [
        str(BIN / "og-firmware"),
        "--can",
        IFACE,
        "--config",
        str(ini),
        "--clock",
        clock,
        *(["--rt", "50"] if clock == "realtime" else []),
        *args,
    ]


def run_firmware(
    tmp_path: Path, *args: str, timeout: float = 180, clock: str = "bus"
) -> tuple[int, dict, str]:
    """Run og-firmware to its end; return its exit status, summary and stderr."""
    summary = tmp_path / "summary.json"
    proc = subprocess.run(
        firmware_cmd("--summary-json", str(summary), *args, clock=clock),
        capture_output=True,
        timeout=timeout,
        cwd=ROOT,
    )
    data = json.loads(summary.read_text()) if summary.exists() else {}
    if proc.returncode != 0:
        print(f"og-firmware {' '.join(args)}: exit {proc.returncode}: {proc.stderr.decode()}")
    return proc.returncode, data, proc.stderr.decode()


def og_sim(*args: str, config: Path = MACHINE_INI) -> dict:
    """og-sim with config and config/plant.ini, more args; its JSON summary."""
    out = subprocess.run(
        [
            str(BIN / "og-sim"),
            "--config",
            str(config),
            "--plant",
            str(ROOT / "config" / "plant.ini"),
            *args,
        ],
        capture_output=True,
        check=True,
        cwd=ROOT,
    )
    return json.loads(out.stdout)


def assert_by_line_equal(
    hil: dict, sim: dict, tol_m: float = 0.1e-6, skip_lines: set[int] | None = None
) -> float:
    """Per program line (but skip_lines), og-firmware's max and RMS joint errors equal og-sim's
    measured ones (the same joints as the controller sees them) within tol_m; returns the
    largest gap."""
    skip = skip_lines or set()
    want = {e["line"]: e for e in sim["by_line_measured"] if e["line"] not in skip}
    got = {e["line"]: e for e in hil["by_line"] if e["line"] not in skip}
    assert set(got) == set(want), (got, want)
    gap = 0.0
    for line, e in got.items():
        for key in ("max_joint_error_m", "rms_joint_error_m"):
            gap = max(gap, abs(e[key] - want[line][key]))
    assert gap <= tol_m, (hil["by_line"], sim["by_line_measured"])
    return gap
