"""ogtool report: the figures of a HIL run, its log against og-sim's period by period."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ogtool.errors import OgToolError
from ogtool.report import compare_logs, hil_report

COLS = "t_s,q1_m,q2_m,q3_m,cmd1_permille,cmd2_permille,cmd3_permille"


def _log(path: Path, rows: list[tuple[float, ...]], extra_first: str = "") -> Path:
    lines = [extra_first + COLS] + [",".join(str(v) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_compare_logs_counts_differing_commands_and_the_largest_joint_gap(tmp_path: Path) -> None:
    sim = _log(
        tmp_path / "sim.csv", [(0.0, 0.1, 0.2, 0.3, 5, 6, 7), (0.001, 0.1, 0.2, 0.3, 5, 6, 7)]
    )
    # og-firmware's log: rows before the motion (t_s = -1) are left out; one command differs.
    hil = _log(
        tmp_path / "hil.csv",
        [
            (-1, 9, 9, 9, 0, 0, 0),
            (0.0, 0.1, 0.2, 0.3000004, 5, 6, 7),
            (0.001, 0.1, 0.2, 0.3, 5, 6, 8),
        ],
    )
    c = compare_logs(hil, sim)
    assert c["rows"] == 2
    assert c["cmd_mismatches"] == 1
    assert c["max_joint_difference_m"] == pytest.approx(4e-7, abs=1e-12)


def test_compare_logs_refuses_a_log_without_commands_naming_the_column(tmp_path: Path) -> None:
    sim = _log(tmp_path / "sim.csv", [(0.0, 0.1, 0.2, 0.3, 5, 6, 7)])
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,q1_m,q2_m,q3_m\n0,0.1,0.2,0.3\n")
    with pytest.raises(OgToolError, match="cmd1_permille"):
        compare_logs(bad, sim)


def test_report_takes_og_sims_measured_errors_and_says_the_clock(tmp_path: Path) -> None:
    line = {"line": 8, "max_joint_error_m": 1.277e-4, "rms_joint_error_m": 7e-5}
    hil = {
        "cycles": 100,
        "max_joint_error_m": 1.277e-4,
        "rms_joint_error_m": 1e-5,
        "clock": "bus",
        "wall_s": 1.5,
        "lockstep_lag_s": 0.2,
        "cpu_us_per_cycle": 600,
        "by_line": [line],
    }
    sim = {
        "cycles": 100,
        "max_joint_error_m": 1.272e-4,
        "rms_joint_error_m": 1e-5,
        "max_joint_error_measured_m": 1.277e-4,
        "by_line": [{**line, "max_joint_error_m": 1.272e-4}],
        "by_line_measured": [line],
    }
    (tmp_path / "hil.json").write_text(json.dumps(hil))
    (tmp_path / "sim.json").write_text(json.dumps(sim))
    text = hil_report(tmp_path / "hil.json", tmp_path / "sim.json", None)
    assert "lockstep (bus clock): 100 cycles in 1.50 s" in text
    assert "og-sim (same config): max 127.7 um (as measured by the encoders)" in text
    assert "line 8: max 127.7 um, RMS 70.0 um  (og-sim 127.7 um, difference 0.000 um)" in text
