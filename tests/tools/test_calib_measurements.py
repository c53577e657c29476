"""Measurement files: every bad input is refused naming file, row and field; nothing is written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ogtool.calib.geometry import ErrorParams
from ogtool.calib.measurements import read_measurements
from ogtool.calib.synth import synthesize, write_synthetic_csv
from ogtool.cli import main
from ogtool.errors import MeasurementFileError, OgToolError

TRUTH = ErrorParams(encoder_offset_m=np.array([2.5e-3, -1.5e-3, 3.5e-3]))


def good_lines() -> list[str]:
    """A valid file's lines: header then 6 configurations x 2 repeats x 3 poses."""
    meas = synthesize(TRUTH, noise_mm=0.0, repeats=2)
    path_text = [
        "axis,lateral,pose,reading_mm,repeat",
        *[
            f"{'xyz'[r.axis]},{'xyz'[r.lateral]},{r.pose},{r.reading_mm:.9f},{r.repeat}"
            for r in meas.readings
        ],
    ]
    return path_text


def write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "meas.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def cell(line: str, field: int, value: str) -> str:
    parts = line.split(",")
    parts[field] = value
    return ",".join(parts)


def refuse(
    tmp_path: Path, lines: list[str], pattern: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Both the reader and `ogtool calibrate -o` refuse the file; no result file appears."""
    path = write(tmp_path, lines)
    with pytest.raises(MeasurementFileError, match=pattern):
        read_measurements(path)
    out = tmp_path / "result.json"
    rc = main(["calibrate", str(path), "--method", "nonlinear", "-o", str(out)])
    assert rc == 1
    err = capsys.readouterr().err
    assert "meas.csv" in err
    assert not out.exists()
    assert not list(tmp_path.glob("*.tmp"))


def test_calibrate_accepts_the_good_file_and_extra_encoder_columns(tmp_path: Path) -> None:
    lines = good_lines()
    base = read_measurements(write(tmp_path, lines))
    extra = [lines[0] + ",q_x_inc,q_y_inc,q_z_inc"] + [ln + ",1,2,3" for ln in lines[1:]]
    with_extra = read_measurements(write(tmp_path, extra))
    assert [(r.axis, r.lateral, r.pose, r.reading_mm, r.repeat) for r in base.readings] == [
        (r.axis, r.lateral, r.pose, r.reading_mm, r.repeat) for r in with_extra.readings
    ]
    assert len(base.readings) == 36


def test_calibrate_accepts_columns_in_any_order_and_upper_case_labels(tmp_path: Path) -> None:
    lines = good_lines()
    reordered = ["repeat,reading_mm,pose,lateral,axis"]
    for ln in lines[1:]:
        a, lat, pose, v, rep = ln.split(",")
        reordered.append(f"{rep},{v},{pose.upper()},{lat.upper()}, {a}")
    meas = read_measurements(write(tmp_path, reordered))
    assert len(meas.readings) == 36


def test_calibrate_rejects_a_file_without_header(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    refuse(tmp_path, good_lines()[1:], r"meas.csv:1: header lacks column\(s\)", capsys)


def test_calibrate_rejects_an_empty_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    refuse(tmp_path, [], r"meas.csv: empty file", capsys)


def test_calibrate_rejects_a_missing_configuration(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = [ln for ln in good_lines() if not ln.startswith("z,y,")]
    refuse(tmp_path, lines, r"meas.csv: missing configuration Z_y \(axis=z lateral=y\)", capsys)


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-inf"])
def test_calibrate_rejects_a_non_finite_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    lines = good_lines()
    lines[5] = cell(lines[5], 3, value)
    refuse(tmp_path, lines, rf"meas.csv:6: field reading_mm: '{value}' is not finite", capsys)


def test_calibrate_rejects_a_non_numeric_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = good_lines()
    lines[7] = cell(lines[7], 3, "0,12".replace(",", ";"))
    refuse(tmp_path, lines, r"meas.csv:8: field reading_mm: '0;12' is not a number", capsys)


def test_calibrate_rejects_duplicate_reading_row(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = good_lines()
    lines.insert(10, lines[3])
    refuse(
        tmp_path,
        lines,
        r"meas.csv:11: duplicate reading axis=x lateral=y pose=min repeat=1 \(first at line 4\)",
        capsys,
    )


@pytest.mark.parametrize(("field", "name"), [(0, "axis"), (1, "lateral")])
def test_calibrate_rejects_an_unknown_axis_label(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], field: int, name: str
) -> None:
    lines = good_lines()
    lines[2] = cell(lines[2], field, "w")
    refuse(tmp_path, lines, rf"meas.csv:3: field {name}: unknown axis label 'w'", capsys)


def test_calibrate_rejects_an_unknown_pose_label(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = good_lines()
    lines[4] = cell(lines[4], 2, "middle")
    refuse(tmp_path, lines, r"meas.csv:5: field pose: unknown pose label 'middle'", capsys)


def test_calibrate_rejects_lateral_equal_to_axis(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = good_lines()
    lines[1] = cell(lines[1], 1, "x")
    refuse(tmp_path, lines, r"meas.csv:2: field lateral: 'x' equals the axis", capsys)


@pytest.mark.parametrize("value", ["25", "-20.5"])
def test_calibrate_rejects_an_out_of_range_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    lines = good_lines()
    lines[9] = cell(lines[9], 3, value)
    refuse(tmp_path, lines, rf"meas.csv:10: field reading_mm: {value} mm is out of range", capsys)


@pytest.mark.parametrize("value", ["1.5", "a", "-1", ""])
def test_calibrate_rejects_a_non_integer_repeat(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    lines = good_lines()
    lines[12] = cell(lines[12], 4, value)
    refuse(tmp_path, lines, rf"meas.csv:13: field repeat: '{value}' is not a whole number", capsys)


def test_calibrate_rejects_a_repeat_missing_its_iso_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = good_lines()
    # Line 8 is the iso reading of Y_x repeat 1 (rows: X_y r1, X_y r2, Y_x r1, ...).
    assert lines[7].startswith("y,x,iso,") and lines[7].endswith(",1")
    del lines[7]
    refuse(
        tmp_path,
        lines,
        r"meas.csv:8: missing iso reading \(the zero of that repeat\) of axis=y lateral=x "
        r"repeat=1",
        capsys,
    )


def test_calibrate_rejects_a_repeat_missing_its_min_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = good_lines()
    assert lines[3].startswith("x,y,min,")
    del lines[3]
    refuse(tmp_path, lines, r"meas.csv:2: missing min reading of axis=x lateral=y repeat=1", capsys)


def test_calibrate_rejects_a_row_with_a_wrong_field_count(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = good_lines()
    lines[6] += ",7"
    refuse(tmp_path, lines, r"meas.csv:7: 6 fields, the header has 5", capsys)


def test_calibrate_rejects_a_header_only_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    refuse(tmp_path, good_lines()[:1], r"meas.csv: no data rows", capsys)


def test_calibrate_failure_leaves_an_existing_result_untouched(tmp_path: Path) -> None:
    lines = good_lines()
    lines[5] = cell(lines[5], 3, "nan")
    path = write(tmp_path, lines)
    out = tmp_path / "result.json"
    out.write_text("previous\n")
    assert main(["calibrate", str(path), "--method", "thesis6", "-o", str(out)]) == 1
    assert out.read_text() == "previous\n"


def test_calibrate_reports_an_absent_file_as_a_tool_error(tmp_path: Path) -> None:
    with pytest.raises(OgToolError, match=r"absent.csv: cannot read"):
        read_measurements(tmp_path / "absent.csv")


def test_synthetic_csv_round_trips_through_the_reader(tmp_path: Path) -> None:
    meas = synthesize(TRUTH, noise_mm=0.01, repeats=3, seed=4, indicator_zero_mm=1.25)
    path = tmp_path / "synth.csv"
    write_synthetic_csv(path, meas)
    back = read_measurements(path)
    # Readings are written with 9 decimals: round trip within 1e-9 mm.
    for a, b in zip(meas.differences(), back.differences()):
        assert (a.axis, a.lateral, a.pose, a.repeat) == (b.axis, b.lateral, b.pose, b.repeat)
        assert a.value_mm == pytest.approx(b.value_mm, abs=1e-9)
