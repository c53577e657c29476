"""ogtool plot: PNGs for a well-formed log, named errors and nothing written for a bad one."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ogtool.cli import main
from ogtool.errors import OgToolError
from ogtool.plot import plot_log, required_columns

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
