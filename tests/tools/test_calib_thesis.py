"""Annex V's linear systems: Table 7.4 reproduced, coefficients, G, noise factor, row convention."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ogtool.calib.geometry import LinearCoefficients
from ogtool.calib.thesis import (
    ANNEX_V_E1_MM,
    ANNEX_V_E2_MM,
    ANNEX_V_ROWS12,
    annex_v_g12,
    annex_v_j6,
    annex_v_j12,
    annex_v_offsets_inc,
    noise_factor,
    physics_rows6,
    physics_rows12,
)

# Table 7.4 of the thesis (offsets in increments).
TABLE_7_4_SET1_INC = (3610, 3736, 3879)
TABLE_7_4_SET2_INC = (-286, -1134, 1799)


def test_annex_v_code_output_for_data_set_1_differs_from_table_7_4_by_under_3_inc() -> None:
    # What annex V's Matlab prints (pinv(J6) E_1 / 1.041666666666667e-3), rebuilt here from its
    # formulas; tolerance 1e-6 inc (double rounding only).
    out = annex_v_offsets_inc(ANNEX_V_E1_MM)
    s1, s2 = 150 / 775, 270 / 775
    t1, t2 = math.tan(math.asin(s1)), math.tan(math.asin(s2))
    b, c = s1 + s2, (t1 + t2) / 2 + (s1 * t1 - s2 * t2)
    j6 = np.array([[b, c, 0], [c, b, 0], [0, b, c], [0, c, b], [b, 0, c], [c, 0, b]])
    expected = np.linalg.pinv(j6) @ np.array(ANNEX_V_E1_MM) / 1.041666666666667e-3
    np.testing.assert_allclose(out, expected, atol=1e-6)
    # The table is 2 to 3 increments above: annex V's code does not print Table 7.4 exactly.
    diff = np.array(TABLE_7_4_SET1_INC) - out
    assert np.all(diff > 1.5) and np.all(diff < 3.0), diff


def test_table_7_4_offsets_are_annex_v_output_with_a_1_041e_3_mm_increment() -> None:
    # Dividing by 1.041e-3 mm (960.6 inc/mm) instead of 1.041666...e-3 mm gives every one of the
    # six published integers after rounding to the nearest increment.
    for e_mm, table in ((ANNEX_V_E1_MM, TABLE_7_4_SET1_INC), (ANNEX_V_E2_MM, TABLE_7_4_SET2_INC)):
        out = annex_v_offsets_inc(e_mm, inc_mm=1.041e-3)
        assert [round(v) for v in out] == list(table)


def test_annex_v_code_output_for_data_set_2_rounds_to_table_7_4_but_z() -> None:
    # With annex V's own increment the second set rounds to -286, -1134, +1798: z is one below.
    out = annex_v_offsets_inc(ANNEX_V_E2_MM)
    assert [round(v) for v in out] == [-286, -1134, 1798]


def test_design_coefficients_equal_annex_v_b_and_c_formulas() -> None:
    # Annex V: b = S1 + S2, c = (T1 + T2)/2 + (S1 T1 - S2 T2); tolerance 1e-15 (rounding).
    co = LinearCoefficients.of(0.775)
    s1, s2 = 0.150 / 0.775, 0.270 / 0.775
    t1, t2 = s1 / math.sqrt(1 - s1**2), s2 / math.sqrt(1 - s2**2)
    assert co.b == pytest.approx(s1 + s2, abs=1e-15)
    assert co.c == pytest.approx((t1 + t2) / 2 + (s1 * t1 - s2 * t2), abs=1e-15)
    assert (co.b1, co.b2) == pytest.approx((s1, -s2), abs=1e-15)
    assert (co.c1, co.c2) == pytest.approx(((0.5 + s1) * t1, -(0.5 - s2) * t2), abs=1e-15)


def test_annex_v_rows_put_b_on_the_moving_axis_where_the_derivation_puts_c() -> None:
    co = LinearCoefficients.of(0.775)
    j6, p6 = annex_v_j6(co), physics_rows6(co)
    # Row X_y: annex [b c 0], derived [c b 0]; the same swap on every row.
    np.testing.assert_array_equal(j6[0], [co.b, co.c, 0.0])
    np.testing.assert_array_equal(p6[0], [co.c, co.b, 0.0])
    j12, p12 = annex_v_j12(co), physics_rows12(co)
    for k, (axis, lateral, _) in enumerate(ANNEX_V_ROWS12):
        assert j12[k, axis] == p12[k, lateral] and j12[k, lateral] == p12[k, axis]


def test_annex_v_j12_rows_are_its_code_not_the_thesis_equation_7_7_typo() -> None:
    # Eq. 7.7 prints row 10 as "c1 0 c1"; annex V's code has [c1 0 b1] (Z_x at max) as row 6.
    co = LinearCoefficients.of(0.775)
    j12 = annex_v_j12(co)
    np.testing.assert_array_equal(j12[5], [co.c1, 0.0, co.b1])
    np.testing.assert_array_equal(
        j12[:4], [[co.b1, co.c1, 0], [co.c1, co.b1, 0], [co.b2, co.c2, 0], [co.c2, co.b2, 0]]
    )


def test_annex_v_g_couples_max_and_min_of_one_configuration_only() -> None:
    g = annex_v_g12()
    assert np.all(np.diag(g) == 2.0)
    for a, b in ((0, 2), (1, 3), (4, 6), (5, 7), (8, 10), (9, 11)):
        assert g[a, b] == g[b, a] == 1.0
        assert ANNEX_V_ROWS12[a][:2] == ANNEX_V_ROWS12[b][:2]
    assert np.count_nonzero(g) == 12 + 12


def test_noise_factors_follow_annex_v_trace_formula() -> None:
    # f = sqrt(tr(M)/3), M6 = 2 (J6'J6)^-1, M12 = (J'J)^-1 J'GJ (J'J)^-1; tolerance 1e-12.
    co = LinearCoefficients.of(0.775)
    j6, j12, g = annex_v_j6(co), annex_v_j12(co), annex_v_g12()
    m6 = np.linalg.inv(j6.T @ j6) * 2
    inv12 = np.linalg.inv(j12.T @ j12)
    m12 = inv12 @ j12.T @ g @ j12 @ inv12
    assert noise_factor(j6, 2 * np.eye(6)) == pytest.approx(math.sqrt(np.trace(m6) / 3), abs=1e-12)
    assert noise_factor(j12, g) == pytest.approx(math.sqrt(np.trace(m12) / 3), abs=1e-12)
