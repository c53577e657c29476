"""ogtool calibrate end to end: Table 7.4 through a CSV, RESULT.json, config, summary, methods."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ogtool.calib.calibrate import calibrate_file, write_result
from ogtool.calib.config import DEFAULT_ENCODER_INC_PER_MM, DEFAULT_LEG_LENGTH_M, read_config
from ogtool.calib.geometry import AXES, CONFIGURATIONS, ErrorParams
from ogtool.calib.synth import synthesize, write_synthetic_csv
from ogtool.calib.thesis import ANNEX_V_E1_MM, ANNEX_V_E2_MM
from ogtool.cli import main
from ogtool.errors import CalibrationError

REPO = Path(__file__).resolve().parents[2]
OFFSETS_M = np.array([2.5e-3, -1.5e-3, 3.5e-3])


def annex_v_csv(path: Path, e_mm: tuple[float, ...]) -> Path:
    """A measurement file whose max - min per configuration is annex V's E (min and iso 0)."""
    lines = ["axis,lateral,pose,reading_mm,repeat"]
    for (axis, lateral), e in zip(CONFIGURATIONS, e_mm):
        a, b = AXES[axis], AXES[lateral]
        lines += [f"{a},{b},iso,0,1", f"{a},{b},max,{e:.2f},1", f"{a},{b},min,0,1"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_calibrate_thesis6_reproduces_annex_v_offsets_from_its_two_data_sets(
    tmp_path: Path,
) -> None:
    # Annex V's code output rounded to the increment (960 inc/mm as annex V states); Table 7.4
    # prints 3610/3736/3879 and -286/-1134/+1799 (see test_calib_thesis for the 1.041e-3 mm
    # increment that gives the table exactly).
    for e_mm, expected in (
        (ANNEX_V_E1_MM, [3608, 3733, 3877]),
        (ANNEX_V_E2_MM, [-286, -1134, 1798]),
    ):
        path = annex_v_csv(tmp_path / "annex.csv", e_mm)
        out = tmp_path / "r.json"
        assert main(["calibrate", str(path), "--method", "thesis6", "-o", str(out)]) == 0
        doc = json.loads(out.read_text())
        assert doc["offsets_inc"] == expected
        assert doc["noise_factor"] == pytest.approx(1.8875, abs=1e-4)


def test_calibrate_nonlinear_cli_writes_result_json_with_every_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    meas = tmp_path / "meas.csv"
    truth = ErrorParams(encoder_offset_m=OFFSETS_M)
    write_synthetic_csv(meas, synthesize(truth, noise_mm=0.01, repeats=2, seed=3))
    out = tmp_path / "result.json"
    rc = main(["calibrate", str(meas), "--method", "nonlinear", "--params", "all", "-o", str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    for key in (
        "method",
        "offsets_m",
        "offsets_inc",
        "sigma_m",
        "residuals_mm",
        "rms_residual_mm",
        "max_residual_mm",
        "params",
        "identifiability",
    ):
        assert key in doc
    assert doc["method"] == "nonlinear" and doc["params_set"] == "all"
    assert len(doc["params"]) == 12 and len(doc["residuals_mm"]) == 24
    assert set(doc["identifiability"]) >= {"singular_values", "condition_number", "unidentifiable"}
    assert len(doc["identifiability"]["unidentifiable"]) >= 3
    r0 = doc["residuals_mm"][0]
    assert {r0["axis"], r0["lateral"], r0["pose"], r0["repeat"]} == {"x", "y", "max", 1}
    # offsets_inc = offsets_m x 960 inc/mm, rounded.
    assert doc["offsets_inc"] == [round(v * 960e3) for v in doc["offsets_m"]]
    assert not list(tmp_path.glob("*.tmp"))
    text = capsys.readouterr().out
    assert "offset x:" in text and "condition number" in text and "unidentifiable" in text


def test_calibrate_summary_of_each_method_names_offsets_sigma_and_residuals(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    meas = tmp_path / "meas.csv"
    write_synthetic_csv(meas, synthesize(ErrorParams(encoder_offset_m=OFFSETS_M), repeats=1))
    for method in ("thesis6", "thesis12", "nonlinear"):
        assert main(["calibrate", str(meas), "--method", method]) == 0
        text = capsys.readouterr().out
        assert f"method {method}" in text
        assert "inc" in text and "1 sigma" in text and "residuals: rms" in text
    assert not list(tmp_path.glob("*.json"))


def test_calibrate_nonlinear_residuals_are_zero_on_noiseless_data(tmp_path: Path) -> None:
    meas = tmp_path / "meas.csv"
    write_synthetic_csv(meas, synthesize(ErrorParams(encoder_offset_m=OFFSETS_M), repeats=2))
    result = calibrate_file(meas, "nonlinear")
    # The CSV holds 9 decimals (1e-9 mm): residuals within 1e-8 mm, offsets within 1e-8 m.
    assert result.max_residual_mm < 1e-8
    assert np.max(np.abs(np.array(result.offsets_m) - OFFSETS_M)) < 1e-8


def test_calibrate_thesis_methods_refuse_extended_parameter_sets(tmp_path: Path) -> None:
    meas = tmp_path / "meas.csv"
    write_synthetic_csv(meas, synthesize(ErrorParams(), repeats=1))
    with pytest.raises(CalibrationError, match="fits the offsets only"):
        calibrate_file(meas, "thesis12", "all")


@pytest.mark.parametrize("noise", ["0", "-0.01", "nan"])
def test_calibrate_refuses_a_non_positive_noise(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], noise: str
) -> None:
    meas = tmp_path / "meas.csv"
    write_synthetic_csv(meas, synthesize(ErrorParams(), repeats=1))
    out = tmp_path / "r.json"
    rc = main(
        ["calibrate", str(meas), "--method", "nonlinear", "--noise-mm", noise, "-o", str(out)]
    )
    assert rc == 1
    assert "noise" in capsys.readouterr().err
    assert not out.exists()


def test_config_defaults_equal_config_orthoglide_ini() -> None:
    cfg = read_config(REPO / "config" / "orthoglide.ini")
    assert cfg.leg_length_m == DEFAULT_LEG_LENGTH_M
    assert cfg.encoder_inc_per_mm == DEFAULT_ENCODER_INC_PER_MM


def test_config_encoder_resolution_scales_offsets_inc(tmp_path: Path) -> None:
    ini = tmp_path / "m.ini"
    ini.write_text("[drive]\nencoder_inc_per_mm = 1000 ; a finer encoder\n")
    meas = tmp_path / "meas.csv"
    write_synthetic_csv(meas, synthesize(ErrorParams(encoder_offset_m=OFFSETS_M), repeats=1))
    result = calibrate_file(meas, "nonlinear", config_path=ini)
    assert result.offsets_inc == [2500, -1500, 3500]
    assert result.config.leg_length_m == DEFAULT_LEG_LENGTH_M


def test_config_leg_length_enters_the_model(tmp_path: Path) -> None:
    # Readings of a 0.700 m machine solved with a 0.700 m config recover the offsets (1e-8 m).
    ini = tmp_path / "m.ini"
    ini.write_text("[geometry]\nleg_length_m = 0.700\n")
    meas = tmp_path / "meas.csv"
    truth = ErrorParams(encoder_offset_m=OFFSETS_M)
    write_synthetic_csv(meas, synthesize(truth, leg_length_m=0.700, repeats=1))
    result = calibrate_file(meas, "nonlinear", config_path=ini)
    assert np.max(np.abs(np.array(result.offsets_m) - OFFSETS_M)) < 1e-8


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("[drive]\nencoder_inc_per_mm = 0\n", r"encoder_inc_per_mm = '0': out of range"),
        ("[geometry]\nleg_length_m = 0.7 0.7 0.7\n", r"leg_length_m = .*expects one number"),
        ("[geometry]\nleg_length_m = long\n", r"leg_length_m = 'long': not a number"),
        ("no section\n", r"not a valid ini file"),
    ],
)
def test_config_refuses_a_bad_value_naming_file_and_key(
    tmp_path: Path, text: str, pattern: str
) -> None:
    ini = tmp_path / "bad.ini"
    ini.write_text(text)
    with pytest.raises(CalibrationError, match=r"bad.ini: .*" + pattern):
        read_config(ini)


def test_write_result_replaces_the_file_atomically(tmp_path: Path) -> None:
    meas = tmp_path / "meas.csv"
    write_synthetic_csv(meas, synthesize(ErrorParams(encoder_offset_m=OFFSETS_M), repeats=1))
    out = tmp_path / "r.json"
    out.write_text("old")
    write_result(out, calibrate_file(meas, "thesis12"))
    assert json.loads(out.read_text())["method"] == "thesis12"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["meas.csv", "r.json"]


def test_write_result_into_a_missing_folder_is_a_calibration_error(tmp_path: Path) -> None:
    meas = tmp_path / "meas.csv"
    write_synthetic_csv(meas, synthesize(ErrorParams(), repeats=1))
    with pytest.raises(CalibrationError, match="cannot write"):
        write_result(tmp_path / "absent" / "r.json", calibrate_file(meas, "thesis6"))


def test_calibrate_refuses_a_runaway_result_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # +19 mm at max and -19 mm at min everywhere: no plausible machine; thesis6 needs ~52 mm.
    lines = ["axis,lateral,pose,reading_mm,repeat"]
    for axis, lateral in CONFIGURATIONS:
        a, b = AXES[axis], AXES[lateral]
        lines += [f"{a},{b},iso,0,1", f"{a},{b},max,19,1", f"{a},{b},min,-19,1"]
    meas = tmp_path / "meas.csv"
    meas.write_text("\n".join(lines) + "\n")
    out = tmp_path / "r.json"
    assert main(["calibrate", str(meas), "--method", "thesis6", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "meas.csv: thesis6 gives encoder_offset_m[x]" in err and "beyond 0.05 m" in err
    assert not out.exists()


def test_calibrate_warns_when_the_model_leaves_residuals_above_the_noise(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 1 mrad tilts: offsets-only leaves ~0.1 mm residuals (warned), offsets+directions does not.
    tilts = np.array([[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]) * 1e-3
    truth = ErrorParams(encoder_offset_m=OFFSETS_M, axis_direction_error_rad=tilts)
    meas = tmp_path / "meas.csv"
    write_synthetic_csv(meas, synthesize(truth, noise_mm=0.01, repeats=2, seed=5))
    out = tmp_path / "r.json"
    assert main(["calibrate", str(meas), "--method", "nonlinear", "-o", str(out)]) == 0
    assert "WARNING: residual rms" in capsys.readouterr().out
    assert json.loads(out.read_text())["residuals_explained_by_noise"] is False
    args = ["--params", "offsets+directions"]
    assert main(["calibrate", str(meas), "--method", "nonlinear", *args, "-o", str(out)]) == 0
    assert "WARNING" not in capsys.readouterr().out
    assert json.loads(out.read_text())["residuals_explained_by_noise"] is True
