"""Hardware-in-the-loop: part programs and the MDI socket of og-firmware against og-plant."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import time
from pathlib import Path

from conftest import BIN, HIL_INI, ROOT, firmware_cmd, run_firmware

from ogtool.mdi import MdiClient

PROGRAM = ROOT / "examples" / "thesis_circle.ngc"


def _og_sim_program(program: Path) -> dict:
    out = subprocess.run(
        [
            str(BIN / "og-sim"),
            "--config",
            str(HIL_INI),
            "--plant",
            str(ROOT / "config" / "plant.ini"),
            "--program",
            str(program),
        ],
        capture_output=True,
        check=True,
        cwd=ROOT,
    )
    return json.loads(out.stdout)


def test_thesis_program_runs_to_its_end_and_tracks_within_twice_og_sim(
    plant: object, tmp_path: Path
) -> None:
    rc, hil, err = run_firmware(tmp_path, "--program", str(PROGRAM))
    assert rc == 0, err + (tmp_path / "og-plant.err").read_text()
    sim = _og_sim_program(PROGRAM)
    print(f"HIL {json.dumps(hil)}\nog-sim {json.dumps(sim)}")
    assert hil["fault"] == ""
    # The program's lines all ran: the rapid (8), the dwell (9), the arc (10).
    lines = {e["line"] for e in hil["by_line"]}
    assert {8, 9, 10} <= lines
    assert hil["max_joint_error_m"] <= 2 * sim["max_joint_error_m"]
    assert hil["rms_joint_error_m"] <= 2 * sim["rms_joint_error_m"]


def test_a_refused_program_moves_nothing_and_names_the_line(tmp_path: Path) -> None:
    # No og-plant: the refusal comes before the bus is opened.
    bad = ROOT / "examples" / "out_of_workspace.ngc"
    rc, _, err = run_firmware(tmp_path, "--program", str(bad))
    assert rc == 1
    assert "out_of_workspace.ngc: line 5: workspace max, axis x" in err
    assert "nothing moved" in err


def _wait_socket(path: Path, proc: subprocess.Popen[bytes], timeout: float = 10) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        assert time.monotonic() < end, "no MDI socket"
        time.sleep(0.05)


def test_mdi_round_trip_moves_reports_refuses_and_stops(plant: object, tmp_path: Path) -> None:
    sock_path = tmp_path / "mdi.sock"
    summary = tmp_path / "s.json"
    fw = subprocess.Popen(
        firmware_cmd("--mdi", str(sock_path), "--summary-json", str(summary)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=ROOT,
    )
    try:
        _wait_socket(sock_path, fw)
        assert stat.S_IMODE(os.stat(sock_path).st_mode) == 0o660
        c = MdiClient(sock_path, timeout_s=30)
        # Ready once the drives are enabled and the first hold is over.
        end = time.monotonic() + 10
        while c.status()["phase"] != "run":
            assert time.monotonic() < end, "og-firmware never reached its run phase"
            time.sleep(0.1)
        assert c.request("G90 G21") == "ok"
        assert c.request("G0 X10 Y-20 Z5") == "ok"
        st = c.status()
        assert st["state"] == "idle" and st["fault"] == ""
        # The measured pose is where the move was asked to end, within 50 um (HIL at 4 ms).
        for got, want in zip(st["p_m"], (0.010, -0.020, 0.005)):
            assert abs(got - want) < 50e-6, st
        # Refused before anything moves, with the place.
        err = c.request("G0 X500")
        assert err.startswith("error: line 3: workspace max, axis x"), err
        assert c.request("G5").startswith("error: line 4, column 1: unknown G code")
        # A status request while a move runs answers at once; '!' stops it along its path.
        c.send("G1 X-60 F1200")
        time.sleep(0.5)
        st = c.status()
        assert st["state"] == "running" and st["line"] == 5, st
        c.send("!")
        stopped = c.reply()
        assert stopped.startswith("error: stopped: request 5 ended at x "), stopped
        assert c.reply() == "ok"
        st = c.status()
        assert st["state"] == "idle"
        assert -0.060 < st["p_m"][0] < 0.010
        # The next request starts from where the machine stopped.
        assert c.request("G91 G0 Y1") == "ok"
        st = c.status()
        assert abs(st["p_m"][1] - (-0.019)) < 50e-6, st
        c.close()
    finally:
        fw.send_signal(15)
        _, err_text = fw.communicate(timeout=20)
    assert not sock_path.exists(), "the socket file stays after the end"
    data = json.loads(summary.read_text())
    assert data["fault"] in ("", "stop requested"), err_text.decode()
