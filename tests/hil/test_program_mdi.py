"""Hardware-in-the-loop: part programs and the MDI socket of og-firmware against og-plant."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import time
from pathlib import Path

from conftest import (
    INCREMENT_M,
    ROOT,
    assert_by_line_equal,
    compare_logs,
    firmware_cmd,
    og_sim,
    run_firmware,
)

from ogtool.mdi import MdiClient

PROGRAM = ROOT / "examples" / "thesis_circle.ngc"

# How long a wait for the controller to reach a state may take before the test calls it a hang.
# A guard, not a timing bound: the M0 program's run takes 23 s on an idle 2-core host, 38 s with
# four busy loops beside it, and more on a host that also compiles; vcan-run ends the session
# anyway at OG_VCAN_TIMEOUT (600 s).
HANG_GUARD_S = 300.0


def test_lockstep_thesis_program_at_1_ms_equals_og_sim_period_by_period(
    plant: object, tmp_path: Path
) -> None:
    rc, hil, err = run_firmware(
        tmp_path, "--program", str(PROGRAM), "--log", str(tmp_path / "hil.csv")
    )
    assert rc == 0, err + (tmp_path / "og-plant.err").read_text()
    sim = og_sim("--program", str(PROGRAM), "--log", str(tmp_path / "sim.csv"))
    cmp = compare_logs(tmp_path / "hil.csv", tmp_path / "sim.csv")
    gap = assert_by_line_equal(hil, sim)
    print(
        f"lockstep 1 ms thesis program: {cmp}, per-line gap {gap * 1e6:.3f} um; HIL "
        f"{json.dumps(hil['by_line'])}"
    )
    assert hil["fault"] == ""
    # The program's lines all ran: the rapid (8), the dwell (9), the arc (10).
    assert {8, 9, 10} <= {e["line"] for e in hil["by_line"]}
    assert cmp["cmd_mismatches"] == 0 and cmp["rows"] >= cmp["rows_sim"] - 1
    assert cmp["max_joint_difference_m"] <= INCREMENT_M / 2 + 1e-9


def test_lockstep_program_with_m0_resumed_over_mdi_equals_og_sim(
    plant: object, tmp_path: Path
) -> None:
    """examples/inch_pause.ngc: the program stops at its M0 until the operator resumes it with
    '~' over the MDI socket. og-sim, told how long the pause lasted (--pause-cycles, from the
    run's summary), gives the same commands period by period and the same per-line errors."""
    program = ROOT / "examples" / "inch_pause.ngc"
    sock_path = tmp_path / "mdi.sock"
    summary = tmp_path / "s.json"
    fw = subprocess.Popen(
        firmware_cmd(
            "--program",
            str(program),
            "--mdi",
            str(sock_path),
            "--summary-json",
            str(summary),
            "--log",
            str(tmp_path / "hil.csv"),
        ),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=ROOT,
    )
    try:
        _wait_socket(sock_path, fw)
        c = MdiClient(sock_path, timeout_s=60)
        end = time.monotonic() + HANG_GUARD_S
        while c.status()["state"] != "paused":
            assert time.monotonic() < end, "the program never reached its M0"
            time.sleep(0.05)
        assert c.status()["line"] == 5  # N4 M0, the 5th line of the file
        time.sleep(0.3)
        assert c.request("~") == "ok"
        assert c.request("~") == "error: not paused"
        while (st := c.status())["state"] != "idle":
            assert time.monotonic() < end, "the program never ended"
            time.sleep(0.05)
        # Held after the program for 0.6 s of the controller's time, as og-sim holds 0.5 s.
        while c.status()["cycles"] < st["cycles"] + 600:
            assert time.monotonic() < end, "og-firmware stopped cycling"
            time.sleep(0.05)
        c.close()
    finally:
        fw.send_signal(15)
        _, err_text = fw.communicate(timeout=20)
    hil = json.loads(summary.read_text())
    assert hil["fault"] in ("", "stop requested"), err_text.decode()
    assert len(hil["pause_cycles"]) == 1 and hil["pause_cycles"][0] > 0, hil["pause_cycles"]
    sim = og_sim(
        "--program",
        str(program),
        "--log",
        str(tmp_path / "sim.csv"),
        "--pause-cycles",
        ",".join(str(n) for n in hil["pause_cycles"]),
    )
    cmp = compare_logs(tmp_path / "hil.csv", tmp_path / "sim.csv")
    # Line 0 (holding) differs in length only: the MDI session held on until SIGTERM.
    gap = assert_by_line_equal(hil, sim, skip_lines={0})
    print(
        f"lockstep 1 ms, M0 held {hil['pause_cycles'][0]} periods: {cmp}, per-line gap "
        f"{gap * 1e6:.3f} um"
    )
    assert cmp["cmd_mismatches"] == 0 and cmp["rows"] >= cmp["rows_sim"] - 1
    assert cmp["max_joint_difference_m"] <= INCREMENT_M / 2 + 1e-9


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
        end = time.monotonic() + HANG_GUARD_S
        while c.status()["phase"] != "run":
            assert time.monotonic() < end, "og-firmware never reached its run phase"
            time.sleep(0.1)
        assert c.request("G90 G21") == "ok"
        assert c.request("G0 X10 Y-20 Z5") == "ok"
        st = c.status()
        assert st["state"] == "idle" and st["fault"] == ""
        # The measured pose is where the move was asked to end, within 50 um.
        for got, want in zip(st["p_m"], (0.010, -0.020, 0.005)):
            assert abs(got - want) < 50e-6, st
        # Refused before anything moves, with the place.
        err = c.request("G0 X500")
        assert err.startswith("error: line 3: workspace max, axis x"), err
        assert c.request("G6").startswith("error: line 4, column 1: unknown G code")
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
        # Spindle and coolant words (an external spindle: the words are passed on) are in the
        # status from the next move on, as every block carries them.
        assert c.request("S12000 M3 M8") == "ok"
        assert c.request("G91 G0 Y1") == "ok"
        st = c.status()
        assert (st["spindle"], st["spindle_rpm"], st["coolant"]) == ("cw", 12000, "flood"), st
        assert c.request("M5 M9 G0 Y-1") == "ok"
        st = c.status()
        assert (st["spindle"], st["coolant"], st["tool"]) == ("off", "off", 0), st
        c.close()
    finally:
        fw.send_signal(15)
        _, err_text = fw.communicate(timeout=20)
    assert not sock_path.exists(), "the socket file stays after the end"
    data = json.loads(summary.read_text())
    assert data["fault"] in ("", "stop requested"), err_text.decode()


def test_a_cam_program_runs_and_logs_its_spindle_words(plant: object, tmp_path: Path) -> None:
    """A program in a GRBL sender's shape (tests/gcode/grbl_style_engrave.ngc) in its work
    coordinate system (tests/gcode/corpus.ini: G54 100 mm off), in lockstep: it runs to its end,
    and og-firmware logs the spindle words for the operator or PLC who runs the spindle."""
    program = ROOT / "tests" / "gcode" / "grbl_style_engrave.ngc"
    corpus = ROOT / "tests" / "gcode" / "corpus.ini"
    summary = tmp_path / "s.json"
    proc = subprocess.run(
        firmware_cmd(
            "--config", str(corpus), "--program", str(program), "--summary-json", str(summary)
        ),
        capture_output=True,
        timeout=180,
        cwd=ROOT,
    )
    out = proc.stdout.decode()
    assert proc.returncode == 0, proc.stderr.decode()
    data = json.loads(summary.read_text())
    assert data["fault"] == ""
    # M03 S10000 (line 5) shows from the dwell on line 6, M05 (line 15) from the rapid on line 17:
    # the log names the line of the first block that carries the change.
    assert "spindle cw 10000 rpm, coolant off, tool 0" in out, out
    assert "spindle off 10000 rpm" in out, out
    print(f"CAM program in HIL: max joint error {data['max_joint_error_m'] * 1e6:.1f} um; {out}")


def test_lockstep_blended_chord_circle_equals_og_sim_period_by_period(
    plant: object, tmp_path: Path
) -> None:
    """A 10 mm circle of 0.1 mm G1 chords at F6000 under G64 P0.01: blended, it runs at its
    feed (0.69 s of circle where exact stop takes 31 s), and over the CAN stack in lockstep it is
    og-sim's run command for command."""
    import math

    rows = ["G21 G90 G17 G64 P0.01", "G0 X10 Y0 Z0", "G1 F6000"]
    for k in range(1, 629):
        a = 2 * math.pi * k / 628
        rows.append(f"X{10 * math.cos(a):.5f} Y{10 * math.sin(a):.5f}")
    program = tmp_path / "circle.ngc"
    program.write_text("\n".join([*rows, "M2"]) + "\n")
    rc, hil, err = run_firmware(
        tmp_path, "--program", str(program), "--log", str(tmp_path / "hil.csv")
    )
    assert rc == 0, err + (tmp_path / "og-plant.err").read_text()
    sim = og_sim("--program", str(program), "--log", str(tmp_path / "sim.csv"))
    cmp = compare_logs(tmp_path / "hil.csv", tmp_path / "sim.csv")
    gap = assert_by_line_equal(hil, sim)
    print(
        f"lockstep blended chord circle: {cmp}, per-line gap {gap * 1e6:.3f} um; HIL max "
        f"{hil['max_joint_error_m'] * 1e6:.1f} um, {hil['path_cycles']} cycles of program"
    )
    assert hil["fault"] == ""
    assert cmp["cmd_mismatches"] == 0 and cmp["rows"] >= cmp["rows_sim"] - 1
    assert cmp["max_joint_difference_m"] <= INCREMENT_M / 2 + 1e-9
