"""The Orthoglide's dynamic model linear in its parameters (docs/model.md,
docs/identification.md): Γ = W(q, q̇, q̈) θ, vectorised over samples.

Parameters θ (PARAMS): the 13 standard ones of the controller's [dynamics] (carriage masses, leg
masses, platform mass, viscous and Coulomb friction per axis) and a constant force offset per
axis (drive offset, an unmodelled static load), which the controller has no key for.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ogtool.errors import IdentificationError
from ogtool.identify.config import IdentConfig

FloatArray = npt.NDArray[np.float64]

AXES = ("x", "y", "z")
PARAMS: tuple[str, ...] = (
    *(f"carriage_mass_{a}" for a in AXES),
    *(f"leg_mass_{a}" for a in AXES),
    "platform_mass",
    *(f"viscous_{a}" for a in AXES),
    *(f"coulomb_{a}" for a in AXES),
    *(f"offset_{a}" for a in AXES),
)
UNITS: dict[str, str] = {
    **{p: "kg" for p in PARAMS if "mass" in p},
    **{p: "N s/m" for p in PARAMS if p.startswith("viscous")},
    **{p: "N" for p in PARAMS if p.startswith(("coulomb", "offset"))},
}
N_PARAMS = len(PARAMS)
# Indices of groups in PARAMS.
I_MC = slice(0, 3)
I_ML = slice(3, 6)
I_MP = 6
I_FV = slice(7, 10)
I_FS = slice(10, 13)
I_OFF = slice(13, 16)


def theta_from_config(cfg: IdentConfig) -> FloatArray:
    """θ of a config: its [dynamics] values, offsets 0."""
    return np.concatenate(
        [
            cfg.carriage_mass_kg,
            cfg.leg_mass_kg,
            [cfg.platform_mass_kg],
            cfg.viscous_n_s_m,
            cfg.coulomb_n,
            np.zeros(3),
        ]
    ).astype(np.float64)


def mgd(q: FloatArray, leg_length_m: float) -> FloatArray:
    """Platform point p (N, 3) from joints q (N, 3): |p - q_i e_i| = L, the branch through the
    isotropic pose (p = 0 at q = (L, L, L)). Writing a = |p|² - L², p_i = (q_i² + a) / (2 q_i) and
    Σ p_i² = a + L² give (Σ 1/q_i²) a² + 2 a + Σ q_i² - 4 L² = 0, smaller root."""
    q = np.atleast_2d(q)
    if np.any(q <= 0):
        raise IdentificationError("joint position <= 0: outside the Orthoglide's branch")
    u = np.sum(1.0 / q**2, axis=1)
    c = np.sum(q**2, axis=1) - 4.0 * leg_length_m**2
    disc = 1.0 - u * c
    if np.any(disc < 0):
        raise IdentificationError("joint positions out of reach of the legs (no MGD)")
    a = (-1.0 - np.sqrt(disc)) / u
    out: FloatArray = (q**2 + a[:, None]) / (2.0 * q)
    return out


def kinematics(
    q: FloatArray, qd: FloatArray, leg_length_m: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """p (N, 3), J = dp/dq (N, 3, 3) and the bias a_c (N, 3) with p̈ = J q̈ + a_c.

    Rows r_i = p - q_i e_i: R ṗ = D q̇ with D = diag(p_i - q_i), so J = R⁻¹ D; differentiating
    again, R p̈ = D q̈ - |ṙ_i|², a_c = -R⁻¹ |ṙ_i|²."""
    p = mgd(q, leg_length_m)
    n = p.shape[0]
    eye = np.eye(3)
    r = p[:, None, :] - q[:, :, None] * eye[None, :, :]  # r[k, i] = p - q_i e_i
    d = p - q  # diagonal of D
    rinv = np.linalg.inv(r)
    jac = rinv * d[:, None, :]
    pd = np.einsum("kij,kj->ki", jac, qd)
    rdot = pd[:, None, :] - qd[:, :, None] * eye[None, :, :]
    a_c = -np.einsum("kij,kj->ki", rinv, np.sum(rdot**2, axis=2))
    assert jac.shape == (n, 3, 3)
    return p, jac, a_c


def regressor(
    q: FloatArray,
    qd: FloatArray,
    qdd: FloatArray,
    cfg: IdentConfig,
    friction_sign: FloatArray | None = None,
) -> FloatArray:
    """W (N, 3, N_PARAMS): Γ_k = W_k θ at each sample, the columns of docs/identification.md.

    Generalised force of a point mass m at velocity J_b q̇ is m J_bᵀ (a_b - g):
      carriage i (J_b = E_i):      e_i (q̈_i - g_i)
      platform (J_b = J):          Jᵀ (p̈ - g)
      leg i, m/6 at the carriage, 2m/3 at the middle ((E_i + J)/2), m/6 at the platform:
                                   e_i (q̈_i/3 + p̈_i/6 - g_i/2) + Jᵀ (p̈/3 + e_i q̈_i/6 - g/2)
      viscous, Coulomb, offset:    e_i q̇_i, e_i sign(q̇_i), e_i.
    friction_sign: the sign term to use instead of sign(q̇) (e.g. of a filtered velocity)."""
    q, qd, qdd = (np.asarray(x, dtype=np.float64) for x in (q, qd, qdd))
    _, jac, a_c = kinematics(q, qd, cfg.leg_length_m)
    g = cfg.gravity_m_s2
    pdd = np.einsum("kij,kj->ki", jac, qdd) + a_c
    jt = np.transpose(jac, (0, 2, 1))
    n = q.shape[0]
    w = np.zeros((n, 3, N_PARAMS))
    for i in range(3):
        w[:, i, i] = qdd[:, i] - g[i]
        leg_cart = np.zeros((n, 3))
        leg_cart[:, i] = qdd[:, i] / 3.0 + pdd[:, i] / 6.0 - g[i] / 2.0
        v = pdd / 3.0 - g / 2.0
        v[:, i] += qdd[:, i] / 6.0
        w[:, :, 3 + i] = leg_cart + np.einsum("kij,kj->ki", jt, v)
        w[:, i, 7 + i] = qd[:, i]
        w[:, i, 10 + i] = np.sign(qd[:, i]) if friction_sign is None else friction_sign[:, i]
        w[:, i, 13 + i] = 1.0
    w[:, :, I_MP] = np.einsum("kij,kj->ki", jt, pdd - g)
    return w


def inverse_dynamics(
    q: FloatArray, qd: FloatArray, qdd: FloatArray, cfg: IdentConfig, theta: FloatArray
) -> FloatArray:
    """Γ (N, 3) = W θ."""
    out: FloatArray = np.einsum("kip,p->ki", regressor(q, qd, qdd, cfg), theta)
    return out
