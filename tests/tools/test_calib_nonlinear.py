"""The exact forward model and the nonlinear fit: linearisation, recovery, bias, identifiability."""

from __future__ import annotations

import numpy as np
import pytest

from ogtool.calib.geometry import (
    CONFIGURATIONS,
    PARAM_NAMES,
    ErrorParams,
    LinearCoefficients,
    TrueGeometry,
    axis_direction,
    nominal_mgi,
    predict_readings_mm,
)
from ogtool.calib.nonlinear import PARAM_SETS, fit_nonlinear
from ogtool.calib.synth import synthesize

L_M = 0.775
OFFSETS_M = np.array([2.5e-3, -1.5e-3, 3.5e-3])
TILTS_RAD = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0]]) * 1e-3


def test_forward_model_at_zero_errors_reads_zero_everywhere() -> None:
    # The nominal machine keeps every leg parallel to its axis: readings 0 within 1e-12 mm.
    for v in predict_readings_mm(ErrorParams(), L_M).values():
        assert abs(v) < 1e-12


def test_true_geometry_at_zero_errors_is_the_nominal_model() -> None:
    # fk(mgi(p)) = p for the nominal machine, within 1e-14 m.
    geo = TrueGeometry.of(ErrorParams(), L_M)
    for p in ([0.0, 0.0, 0.0], [0.15, 0.0, 0.0], [-0.27, 0.05, 0.1], [0.1, -0.2, 0.18]):
        pv = np.array(p)
        assert np.max(np.abs(geo.fk(nominal_mgi(pv, L_M), pv + 1e-3) - pv)) < 1e-14


def test_axis_direction_tilts_follow_the_plant_convention() -> None:
    # x tilted by a toward y and b toward z: d = (cos b cos a, cos b sin a, sin b).
    d = axis_direction([0.01, 0.02], 0)
    np.testing.assert_allclose(
        d, [np.cos(0.02) * np.cos(0.01), np.cos(0.02) * np.sin(0.01), np.sin(0.02)], atol=1e-16
    )
    # z: toward x first, then toward y.
    d = axis_direction([0.01, 0.02], 2)
    assert d[0] == pytest.approx(np.cos(0.02) * np.sin(0.01)) and d[1] == pytest.approx(
        np.sin(0.02)
    )


def test_forward_model_linearises_to_c_on_the_axis_and_b_on_the_lateral_offset() -> None:
    # Central differences, step 1e-7 m: truncation ~ (h/L)^2 ~ 1e-14, rounding ~ 1e-16 * 1 m / h
    # ~ 1e-9; tolerance 1e-8 on the dimensionless coefficients.
    co = LinearCoefficients.of(L_M)
    h = 1e-7
    for k in range(3):
        plus = predict_readings_mm(ErrorParams.from_names({PARAM_NAMES[k]: h}), L_M)
        minus = predict_readings_mm(ErrorParams.from_names({PARAM_NAMES[k]: -h}), L_M)
        for axis, lateral in CONFIGURATIONS:
            for pose, on_axis, on_lateral in (("max", co.c1, co.b1), ("min", co.c2, co.b2)):
                key = (axis, lateral, pose)
                slope = (plus[key] - minus[key]) / (2 * h) * 1e-3
                expected = on_axis if k == axis else on_lateral if k == lateral else 0.0
                assert slope == pytest.approx(expected, abs=1e-8), (key, k)


def test_nonlinear_recovers_offsets_from_noiseless_data_within_1e_9_m() -> None:
    meas = synthesize(ErrorParams(encoder_offset_m=OFFSETS_M), noise_mm=0.0, repeats=1)
    fit = fit_nonlinear(meas, "offsets", L_M, 0.01)
    assert np.max(np.abs(fit.params.encoder_offset_m - OFFSETS_M)) < 1e-9
    assert max(abs(p - d.value_mm) for p, d in zip(fit.predicted_mm, meas.differences())) < 1e-9


def test_offsets_plus_lengths_recovers_a_noiseless_truth_with_length_errors_within_1e_9_m() -> None:
    lengths = np.array([0.2e-3, -0.1e-3, 0.05e-3])
    truth = ErrorParams(encoder_offset_m=OFFSETS_M, leg_length_error_m=lengths)
    fit = fit_nonlinear(synthesize(truth, noise_mm=0.0, repeats=2), "offsets+lengths", L_M, 0.01)
    assert np.max(np.abs(fit.params.encoder_offset_m - OFFSETS_M)) < 1e-9
    assert np.max(np.abs(fit.params.leg_length_error_m - lengths)) < 1e-9


def test_offsets_plus_directions_recovers_a_noiseless_rotation_free_truth_within_2e_8_m() -> None:
    # Tilts free of net rotation (x0 = y1, y0 = z1, z0 = x1). The fit holds the three rotation
    # combinations (first-order null) at zero along the directions the Jacobian gives at its
    # start; those differ from the truth's by O(offset / L), which costs ~5e-9 m: tolerance 2e-8 m.
    tilts = np.array([[0.5, 0.8], [-0.3, 0.5], [0.8, -0.3]]) * 1e-3
    truth = ErrorParams(encoder_offset_m=OFFSETS_M, axis_direction_error_rad=tilts)
    meas = synthesize(truth, noise_mm=0.0, repeats=2)
    fit = fit_nonlinear(meas, "offsets+directions", L_M, 0.01)
    assert np.max(np.abs(fit.params.encoder_offset_m - OFFSETS_M)) < 2e-8
    # The tilts carry that O(offset / L) x 1 mrad ~ 5 µrad rotation difference: tolerance 1e-5.
    assert np.max(np.abs(fit.params.axis_direction_error_rad - tilts)) < 1e-5


def test_nonlinear_recovers_offsets_from_noisy_data_within_3_sigma() -> None:
    # sigma 10 µm, 10 µm resolution, 4 repeats; every offset within 3 reported sigma (~9 µm).
    truth = ErrorParams(encoder_offset_m=OFFSETS_M)
    for seed in range(3):
        meas = synthesize(truth, noise_mm=0.01, repeats=4, seed=seed, resolution_mm=0.01)
        fit = fit_nonlinear(meas, "offsets", L_M, 0.01)
        sigma = np.array([fit.sigma[n] for n in PARAM_SETS["offsets"]])
        assert np.all(sigma > 5e-6) and np.all(sigma < 2e-5)
        assert np.all(np.abs(fit.params.encoder_offset_m - OFFSETS_M) < 3 * sigma)


def test_reported_sigma_matches_the_spread_of_offsets_over_noise_draws() -> None:
    # 120 draws x 3 axes: the sample std estimates sigma within ~4 % (1 sigma); tolerance 15 %.
    truth = ErrorParams(encoder_offset_m=OFFSETS_M)
    errors = []
    sigma = 0.0
    for seed in range(120):
        meas = synthesize(truth, noise_mm=0.01, repeats=2, seed=100 + seed)
        fit = fit_nonlinear(meas, "offsets", L_M, 0.01)
        errors.append(fit.params.encoder_offset_m - OFFSETS_M)
        sigma = float(np.mean([fit.sigma[n] for n in PARAM_SETS["offsets"]]))
    spread = float(np.std(np.array(errors)))
    assert spread == pytest.approx(sigma, rel=0.15)


def test_axis_tilts_bias_the_offsets_only_fit_and_extended_sets_recover_better() -> None:
    truth = ErrorParams(encoder_offset_m=OFFSETS_M, axis_direction_error_rad=TILTS_RAD)
    clean = synthesize(truth, noise_mm=0.0, repeats=2)
    err = {
        s: np.max(np.abs(fit_nonlinear(clean, s, L_M, 0.01).params.encoder_offset_m - OFFSETS_M))
        for s in ("offsets", "offsets+directions", "all")
    }
    # 1 mrad tilts bias offsets-only by ~0.28 mm at most (noiseless: a pure model error).
    assert err["offsets"] > 200e-6
    # offsets+directions contains the truth up to a global rotation (second order): < 5 µm.
    assert err["offsets+directions"] < 5e-6
    # all: the common mode (offsets + lengths + symmetric tilt) is held at zero, so the tilts'
    # mean leaks into the offsets: bias ~0.12 mm, still under half the offsets-only bias.
    assert err["all"] < err["offsets"] / 2
    # With noise (sigma 10 µm, 2 repeats) offsets+directions stays within 3 reported sigma (~25 µm).
    noisy = synthesize(truth, noise_mm=0.01, repeats=2, seed=7, resolution_mm=0.01)
    fit = fit_nonlinear(noisy, "offsets+directions", L_M, 0.01)
    sigma = np.array([fit.sigma[n] for n in PARAM_SETS["offsets"]])
    assert np.all(np.abs(fit.params.encoder_offset_m - OFFSETS_M) < 3 * sigma)


def _span_residual(vectors: np.ndarray, basis: np.ndarray) -> float:
    """Largest norm of a unit vector's component outside the span of basis (columns)."""
    q, _ = np.linalg.qr(basis)
    worst = 0.0
    for v in vectors.T:
        u = v / np.linalg.norm(v)
        worst = max(worst, float(np.linalg.norm(u - q @ (q.T @ u))))
    return worst


def test_identifiability_of_all_names_three_rotations_and_the_common_mode() -> None:
    meas = synthesize(ErrorParams(), noise_mm=0.0, repeats=2)
    fit = fit_nonlinear(meas, "all", L_M, 0.01)
    ident = fit.identifiability
    names = PARAM_SETS["all"]
    assert len(ident.unidentifiable) == 4
    basis = np.array([[c.weights.get(n, 0.0) for n in names] for c in ident.unidentifiable]).T

    def vec(weights: dict[str, float]) -> np.ndarray:
        return np.array([weights.get(n, 0.0) for n in names])

    rotations = np.column_stack(
        [
            # about z: x toward y +1, y toward x (its [1]) -1; about x; about y.
            vec({"axis_direction_error_x_rad[0]": 1, "axis_direction_error_y_rad[1]": -1}),
            vec({"axis_direction_error_y_rad[0]": 1, "axis_direction_error_z_rad[1]": -1}),
            vec({"axis_direction_error_z_rad[0]": 1, "axis_direction_error_x_rad[1]": -1}),
        ]
    )
    # Weights under 0.02 are dropped from the names: tolerance 0.05 on the span.
    assert _span_residual(rotations, basis) < 0.05
    # The common mode: 1 mm on every offset, ~1.06 mm on every leg, ~-0.16 mrad on every tilt.
    common = vec(
        {
            **{n: 1.0 for n in names[:3]},
            **{n: 1.0594 for n in names[3:6]},
            **{n: -0.1623 for n in names[6:]},
        }
    )
    assert _span_residual(common[:, None], basis) < 0.05
    # Each combination's singular value is tiny against the largest (first-order null).
    assert all(c.singular_value < 1e-6 * max(ident.singular_values) for c in ident.unidentifiable)
    assert np.isinf(ident.condition_number) or ident.condition_number > 1e6


def test_identifiability_of_offsets_only_is_well_conditioned() -> None:
    meas = synthesize(ErrorParams(encoder_offset_m=OFFSETS_M), noise_mm=0.0, repeats=2)
    ident = fit_nonlinear(meas, "offsets", L_M, 0.01).identifiability
    assert ident.unidentifiable == [] and ident.weak == []
    assert ident.condition_number < 2.0


def test_identifiability_of_offsets_plus_lengths_reports_offset_plus_length_as_weak() -> None:
    # Δρ_i + ΔL_i moves carriage and leg end together; only the other legs' tilt at max/min
    # sees it (singular value ~0.014 against ~1.5): 1 sigma ~0.7 mm with sigma 10 µm, 2 repeats.
    meas = synthesize(ErrorParams(encoder_offset_m=OFFSETS_M), noise_mm=0.0, repeats=2)
    fit = fit_nonlinear(meas, "offsets+lengths", L_M, 0.01)
    ident = fit.identifiability
    assert ident.unidentifiable == []
    assert len(ident.weak) == 3
    names = PARAM_SETS["offsets+lengths"]
    basis = np.array([[c.weights.get(n, 0.0) for n in names] for c in ident.weak]).T
    sums = np.zeros((6, 3))
    for i in range(3):
        sums[i, i] = 1.0
        sums[3 + i, i] = 1.0
    # The weak subspace is (nearly) that of offset_i + length_i: tolerance 0.05.
    assert _span_residual(sums, basis) < 0.05
    assert all(0.3 < c.sigma_scaled < 1.0 for c in ident.weak)
    assert all(fit.sigma[n] > 2e-4 for n in names[:3])
