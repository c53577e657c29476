"""HIL, end to end: a plant with encoder offsets of a few mm -> ogtool measure (og-firmware's MDI
socket + the dial indicator node over CANopen) -> ogtool calibrate -> ogtool offsets write (stored)
-> og-plant and og-firmware restarted -> measured again: the offsets are recovered within the
reported 3 sigma and every residual reading (mean of its 2 repeats, so sigma/sqrt(2) of noise) is
within 3x the indicator noise. Bad inputs are refused with nothing written. Run through
tools/vcan-run (make hil-system, make test)."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import IFACE, ROOT, firmware_cmd, plant_ini_with, start_plant, stop_plant

OFFSETS_M = (3.0e-3, -2.0e-3, 2.5e-3)  # the plant's hidden encoder offsets
NOISE_M = 10e-6  # the indicator's noise (plant [indicator] noise_m), = --noise-mm 0.01


class Rig:
    """og-plant (with a store file) and og-firmware --mdi, restartable."""

    def __init__(self, tmp_path: Path) -> None:
        self.tmp = tmp_path
        self.ini = plant_ini_with(
            tmp_path,
            "plant-cal.ini",
            {
                ("errors", "encoder_offset_m"): " ".join(map(str, OFFSETS_M)),
                ("indicator", "noise_m"): str(NOISE_M),
            },
        )
        self.store = tmp_path / "drives.store"
        self.sock = tmp_path / "mdi.sock"
        self.plant: subprocess.Popen[bytes] | None = None
        self.fw: subprocess.Popen[bytes] | None = None
        self.starts = 0

    def start(self) -> None:
        self.starts += 1
        # SYNC watchdog 1 s: the ogtool processes starting inside UML stall the guest for 100s
        # of ms.
        self.plant = start_plant(self.tmp, 3, self.ini, self.store)
        self.fw = subprocess.Popen(
            firmware_cmd("--mdi", str(self.sock), "--log", str(self.tmp / f"fw-{self.starts}.csv")),
            stdout=subprocess.DEVNULL,
            stderr=(self.tmp / "og-firmware.err").open("ab"),
            cwd=ROOT,
        )
        end = time.monotonic() + 10
        while not self.sock.exists():
            assert self.fw.poll() is None, (self.tmp / "og-firmware.err").read_text()
            assert time.monotonic() < end, "no MDI socket"
            time.sleep(0.05)
        # Ready once the drives are enabled: the first hold is 0.5 s.
        time.sleep(1.5)

    def stop_firmware(self) -> None:
        if self.fw is not None:
            self.fw.send_signal(signal.SIGTERM)
            self.fw.wait(timeout=20)
            self.fw = None

    def stop(self) -> None:
        self.stop_firmware()
        if self.plant is not None:
            stop_plant(self.plant)
            self.plant = None


def ogtool(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ogtool.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def _measure(rig: Rig, out: Path) -> list[dict[str, str]]:
    r = ogtool("measure", "--can", IFACE, "--mdi", str(rig.sock), "--repeats", "2", "-o", str(out))
    if r.returncode != 0:
        print(f"ogtool measure: exit {r.returncode}: {r.stderr.splitlines()[-1:]}")
        print((rig.tmp / "og-firmware.err").read_text())
        print((rig.tmp / "og-plant.err").read_text()[-2000:])
    assert r.returncode == 0, r.stderr + (rig.tmp / "og-firmware.err").read_text()
    with out.open() as f:
        return list(csv.DictReader(f))


def _mean_readings_mm(rows: list[dict[str, str]]) -> list[float]:
    """The max and min readings (the indicator is zeroed at iso when mounted) of each
    configuration, averaged over the repeats: 12 values."""
    acc: dict[tuple[str, str, str], list[float]] = {}
    for r in rows:
        if r["pose"] != "iso":
            acc.setdefault((r["axis"], r["lateral"], r["pose"]), []).append(float(r["reading_mm"]))
    return [sum(v) / len(v) for v in acc.values()]


def test_measure_calibrate_write_restart_and_measure_again(tmp_path: Path) -> None:
    rig = Rig(tmp_path)
    try:
        rig.start()
        rows = _measure(rig, tmp_path / "before.csv")
        before = _mean_readings_mm(rows)
        assert len(rows) == 36
        assert max(abs(v) for v in before) > 1.0  # mm: the offsets are visible

        result = tmp_path / "result.json"
        r = ogtool(
            "calibrate",
            str(tmp_path / "before.csv"),
            "--method",
            "nonlinear",
            "--params",
            "offsets",
            "--noise-mm",
            "0.01",
            "-o",
            str(result),
        )
        assert r.returncode == 0, r.stderr
        res = json.loads(result.read_text())
        print(r.stdout)
        for got, want, sigma in zip(res["offsets_m"], OFFSETS_M, res["sigma_m"]):
            assert abs(got - want) <= 3 * sigma, (res["offsets_m"], res["sigma_m"])

        # A bad result file is refused with nothing written; then the real one is written.
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps({**res, "offsets_inc": [1, "x", 3]}))
        rig.stop_firmware()  # the drives must not be in Operation enabled
        r = ogtool("offsets", "write", str(bad), "--can", IFACE)
        assert r.returncode == 1 and "offsets_inc" in r.stderr, r.stderr
        r = ogtool("offsets", "read", "--can", IFACE)
        assert r.returncode == 0, r.stderr
        r = ogtool("offsets", "write", str(result), "--can", IFACE)
        assert r.returncode == 0, r.stderr

        # Restart the drives (the store reloads 0x607C) and the controller, measure again.
        rig.stop()
        rig.start()
        after = _mean_readings_mm(_measure(rig, tmp_path / "after.csv"))
        worst = max(abs(v) for v in after)
        print(
            f"before: max |reading| {max(abs(v) for v in before):.3f} mm; "
            f"after: {worst * 1e3:.1f} um (bound {3 * NOISE_M * 1e6:.0f} um)"
        )
        assert worst <= 3 * NOISE_M * 1e3
    finally:
        rig.stop()
