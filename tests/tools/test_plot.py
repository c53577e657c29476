"""ogtool plot: PNGs for a well-formed log, named errors and nothing written for a bad one."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ogtool.cli import main
from ogtool.errors import OgToolError
from ogtool.logcsv import read_log
from ogtool.plot import plot_log, required_columns, tool_path_view

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def write_log(path: Path, rows: int = 200, drop: str | None = None, bad: str | None = None) -> None:
    cols = [c for c in required_columns() if c != drop]
    lines = [",".join(cols)]
    for k in range(rows):
        t = k * 1e-3
        vals = []
        for c in cols:
            if c == "t_s":
                vals.append(f"{t:.17g}")
            elif bad is not None and c == bad and k == 3:
                vals.append("oops")
            else:
                vals.append(f"{0.775 + 0.1 * math.sin(t * 5 + len(c)):.17g}")
        lines.append(",".join(vals))
    path.write_text("\n".join(lines) + "\n")


def test_plot_writes_one_png_per_figure(tmp_path: Path) -> None:
    log = tmp_path / "run.csv"
    write_log(log)
    written = plot_log(log, tmp_path / "plots")
    names = sorted(p.name for p in written)
    assert names == sorted(
        [
            "joint_positions.png",
            "joint_velocities.png",
            "joint_accelerations.png",
            "tracking_error.png",
            "forces.png",
            "tool_path.png",
        ]
    )
    for p in written:
        data = p.read_bytes()
        assert data[:8] == PNG_MAGIC
        assert len(data) > 10_000  # a drawn figure, not an empty canvas


def test_plot_refuses_a_log_missing_a_column_and_writes_nothing(tmp_path: Path) -> None:
    log = tmp_path / "run.csv"
    write_log(log, drop="qd2_m_s")
    with pytest.raises(OgToolError, match=r"run.csv:1: missing column\(s\) qd2_m_s"):
        plot_log(log, tmp_path / "plots")
    assert not (tmp_path / "plots").exists()


def test_plot_refuses_a_non_numeric_cell_naming_line_and_column(tmp_path: Path) -> None:
    log = tmp_path / "run.csv"
    write_log(log, bad="force3_n")
    with pytest.raises(OgToolError, match=r"run.csv:5: column force3_n: 'oops' is not a number"):
        plot_log(log, tmp_path / "plots")
    assert not (tmp_path / "plots").exists()


def test_cli_reports_errors_on_stderr_with_exit_status_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["plot", str(tmp_path / "absent.csv"), "-o", str(tmp_path / "p")])
    assert rc == 1
    assert "absent.csv: cannot read" in capsys.readouterr().err


def test_tool_path_view_finds_the_working_plane_and_magnifies_the_error(tmp_path: Path) -> None:
    """A circle of radius 150 mm in the zx plane (y fixed), measured 10 um outside it: the plane
    is (x, z) and the magnification draws 10 um as at most 5 % of the 300 mm extent, and more
    than half of it (1000: 10 mm; 5 % is 15 mm); rows with t_s = -1 (og-firmware outside the
    run) are left out."""
    cols = required_columns()
    lines = [",".join(cols)]
    for k in range(-20, 400):
        a = 2 * math.pi * max(k, 0) / 399
        r_d, r_m = 0.150, 0.150 + 10e-6
        val = {
            "t_s": k * 1e-3 if k >= 0 else -1.0,
            "px_d_m": r_d * math.cos(a),
            "pz_d_m": r_d * math.sin(a),
            "py_d_m": 0.05,
            "px_m": r_m * math.cos(a),
            "pz_m": r_m * math.sin(a),
            "py_m": 0.05,
        }
        if k < 0:
            val["px_m"] = 0.5  # outside the run: must not count
        lines.append(",".join(f"{val.get(c, 0.0):.17g}" for c in cols))
    log_path = tmp_path / "run.csv"
    log_path.write_text("\n".join(lines) + "\n")
    v = tool_path_view(read_log(log_path, cols))
    assert v.plane == (0, 2)
    assert v.max_error_m == pytest.approx(10e-6, rel=1e-6)
    assert v.magnification == 1000
    assert int(v.rows.sum()) == 400
