/* kinematics.c - geometric and kinematic models of the Orthoglide. */
#include "kinematics.h"

#include <stddef.h>

/* Relative threshold under which a pivot, a determinant or a discriminant counts as zero. */
#define OG_KIN_SINGULAR_EPS (OG_R(1024.0) * OG_REAL_EPS)

/* Slack on the transmission-factor bounds: the cube's corners reach them exactly. */
#define OG_KIN_TRANSMISSION_TOL (OG_R(256.0) * OG_REAL_EPS)

int og_kin_mgi(const og_machine *m, const og_real p_m[3], og_real q_m[3])
{
    const og_real l2 = m->leg_length_m * m->leg_length_m;
    og_real r[3];

    if (!og_all_finite(p_m, 3)) {
        return OG_EINVAL;
    }
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3, k = (i + 2) % 3;
        r[i] = l2 - p_m[j] * p_m[j] - p_m[k] * p_m[k];
        if (r[i] < 0) {
            return OG_EUNREACHABLE;
        }
    }
    for (int i = 0; i < 3; i++) {
        q_m[i] = p_m[i] + og_sqrt(r[i]);
    }
    return OG_OK;
}

/* Solve the 3x3 system a x = b by Cramer's rule; fails when det is (relatively) zero. */
static int solve3(const og_real a[3][3], const og_real b[3], og_real x[3])
{
    og_real c0 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    og_real c1 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    og_real c2 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    og_real det = a[0][0] * c0 + a[0][1] * c1 + a[0][2] * c2;
    og_real scale = 0;

    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            scale = og_fmax(scale, og_fabs(a[i][j]));
        }
    }
    if (!(og_fabs(det) > OG_KIN_SINGULAR_EPS * scale * scale * scale)) {
        return OG_ESINGULAR;
    }
    for (int col = 0; col < 3; col++) {
        og_real t[3][3];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                t[i][j] = (j == col) ? b[i] : a[i][j];
            }
        }
        x[col] = (t[0][0] * (t[1][1] * t[2][2] - t[1][2] * t[2][1]) +
                  t[0][1] * (t[1][2] * t[2][0] - t[1][0] * t[2][2]) +
                  t[0][2] * (t[1][0] * t[2][1] - t[1][1] * t[2][0])) /
                 det;
    }
    return OG_OK;
}

int og_kin_mgd(const og_machine *m, const og_real q_m[3], og_real p_m[3])
{
    const og_real l = m->leg_length_m;
    og_real a[3], b[3];
    og_real qa = 0, qb = 0, qc = 0;

    if (!og_all_finite(q_m, 3)) {
        return OG_EINVAL;
    }
    for (int i = 0; i < 3; i++) {
        if (!(q_m[i] > 0)) {
            return OG_EINVAL;
        }
    }

    /* Subtracting the sphere equations gives p_i = a_i s + b_i with s = |p|^2; substituting into
     * s = sum p_i^2 leaves qa s^2 + qb s + qc = 0. */
    for (int i = 0; i < 3; i++) {
        a[i] = OG_R(0.5) / q_m[i];
        b[i] = (q_m[i] - l) * (q_m[i] + l) * a[i];
        qa += a[i] * a[i];
        qb += OG_R(2.0) * a[i] * b[i];
        qc += b[i] * b[i];
    }
    qb -= OG_R(1.0);

    /* A discriminant within rounding of zero is the merge of both branches, not a miss. */
    og_real disc = qb * qb - OG_R(4.0) * qa * qc;
    og_real disc_tol = OG_KIN_SINGULAR_EPS * qb * qb;
    if (disc < -disc_tol) {
        return OG_EUNREACHABLE;
    }
    if (!(disc > disc_tol)) {
        return OG_ESINGULAR;
    }

    /* sum p_i / q_i grows with s, so the working branch (origin side of the carriages' plane) is
     * the smaller root; the product form avoids cancellation. */
    og_real t = -OG_R(0.5) * (qb + og_copysign(og_sqrt(disc), qb));
    og_real s1 = t / qa, s2 = qc / t;
    og_real s = og_fmin(s1, s2);
    for (int i = 0; i < 3; i++) {
        p_m[i] = a[i] * s + b[i];
    }

    /* One Newton step on f_i = |p - q_i e_i|^2 - L^2 removes the rounding of the closed form. */
    og_real u[3][3], rhs[3], dp[3];
    for (int i = 0; i < 3; i++) {
        og_real f = -l * l;
        for (int k = 0; k < 3; k++) {
            u[i][k] = p_m[k] - (k == i ? q_m[i] : 0);
            f += u[i][k] * u[i][k];
        }
        rhs[i] = -OG_R(0.5) * f;
    }
    if (solve3(u, rhs, dp) != OG_OK) {
        return OG_ESINGULAR;
    }
    for (int i = 0; i < 3; i++) {
        p_m[i] += dp[i];
    }
    return OG_OK;
}

int og_kin_jac_inv(const og_machine *m, const og_real p_m[3], const og_real q_m[3],
                   og_real jinv[3][3])
{
    for (int i = 0; i < 3; i++) {
        og_real d = p_m[i] - q_m[i];
        if (!(og_fabs(d) > OG_KIN_SINGULAR_EPS * m->leg_length_m)) {
            return OG_ESINGULAR;
        }
        for (int k = 0; k < 3; k++) {
            jinv[i][k] = (k == i) ? OG_R(1.0) : p_m[k] / d;
        }
    }
    return OG_OK;
}

int og_kin_jac(const og_machine *m, const og_real p_m[3], const og_real q_m[3], og_real j[3][3])
{
    og_real ji[3][3];
    int err = og_kin_jac_inv(m, p_m, q_m, ji);
    if (err != OG_OK) {
        return err;
    }

    /* J = (J^-1)^-1 by the adjugate. */
    og_real adj[3][3];
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            int r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
            adj[r][c] = ji[r1][c1] * ji[r2][c2] - ji[r1][c2] * ji[r2][c1];
        }
    }
    og_real det = ji[0][0] * adj[0][0] + ji[0][1] * adj[1][0] + ji[0][2] * adj[2][0];
    if (!(og_fabs(det) > OG_KIN_SINGULAR_EPS)) {
        return OG_ESINGULAR;
    }
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) {
            j[r][c] = adj[r][c] / det;
        }
    }
    return OG_OK;
}

int og_kin_accel_bias(const og_real p_m[3], const og_real q_m[3], const og_real pd_m_s[3],
                      const og_real qd_m_s[3], og_real c_m_s2[3])
{
    for (int i = 0; i < 3; i++) {
        og_real d = q_m[i] - p_m[i];
        if (!(og_fabs(d) > OG_KIN_SINGULAR_EPS * q_m[i])) {
            return OG_ESINGULAR;
        }
        og_real n2 = 0;
        for (int k = 0; k < 3; k++) {
            og_real w = pd_m_s[k] - (k == i ? qd_m_s[i] : 0);
            n2 += w * w;
        }
        c_m_s2[i] = n2 / d;
    }
    return OG_OK;
}

int og_kin_jdot_qdot(const og_real j[3][3], const og_real p_m[3], const og_real q_m[3],
                     const og_real pd_m_s[3], const og_real qd_m_s[3], og_real out_m_s2[3])
{
    og_real c[3];
    int err = og_kin_accel_bias(p_m, q_m, pd_m_s, qd_m_s, c);
    if (err != OG_OK) {
        return err;
    }
    for (int r = 0; r < 3; r++) {
        out_m_s2[r] = j[r][0] * c[0] + j[r][1] * c[1] + j[r][2] * c[2];
    }
    return OG_OK;
}

int og_kin_cart_to_joint(const og_machine *m, const og_real p_m[3], const og_real pd_m_s[3],
                         const og_real pdd_m_s2[3], og_real q_m[3], og_real qd_m_s[3],
                         og_real qdd_m_s2[3])
{
    og_real ji[3][3], c[3];
    int err;

    if (!og_all_finite(pd_m_s, 3) || (pdd_m_s2 != NULL && !og_all_finite(pdd_m_s2, 3))) {
        return OG_EINVAL;
    }
    if ((err = og_kin_mgi(m, p_m, q_m)) != OG_OK) {
        return err;
    }
    if ((err = og_kin_jac_inv(m, p_m, q_m, ji)) != OG_OK) {
        return err;
    }
    for (int r = 0; r < 3; r++) {
        qd_m_s[r] = ji[r][0] * pd_m_s[0] + ji[r][1] * pd_m_s[1] + ji[r][2] * pd_m_s[2];
    }
    if (pdd_m_s2 == NULL || qdd_m_s2 == NULL) {
        return OG_OK;
    }
    if ((err = og_kin_accel_bias(p_m, q_m, pd_m_s, qd_m_s, c)) != OG_OK) {
        return err;
    }
    for (int r = 0; r < 3; r++) {
        qdd_m_s2[r] =
            ji[r][0] * pdd_m_s2[0] + ji[r][1] * pdd_m_s2[1] + ji[r][2] * pdd_m_s2[2] - c[r];
    }
    return OG_OK;
}

int og_kin_singular_values(const og_real a[3][3], og_real sigma[3])
{
    og_real s[3][3];

    for (int i = 0; i < 3; i++) {
        if (!og_all_finite(a[i], 3)) {
            return OG_EINVAL;
        }
    }
    /* Eigenvalues of the symmetric a^T a by cyclic Jacobi rotations. */
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            s[i][j] = a[0][i] * a[0][j] + a[1][i] * a[1][j] + a[2][i] * a[2][j];
        }
    }
    for (int sweep = 0; sweep < 32; sweep++) {
        og_real off = og_fabs(s[0][1]) + og_fabs(s[0][2]) + og_fabs(s[1][2]);
        og_real diag = og_fabs(s[0][0]) + og_fabs(s[1][1]) + og_fabs(s[2][2]);
        if (!(off > OG_REAL_EPS * OG_REAL_EPS * diag)) {
            break;
        }
        for (int p = 0; p < 2; p++) {
            for (int q = p + 1; q < 3; q++) {
                if (s[p][q] == 0) {
                    continue;
                }
                og_real theta = (s[q][q] - s[p][p]) / (OG_R(2.0) * s[p][q]);
                og_real t = og_copysign(OG_R(1.0), theta) /
                            (og_fabs(theta) + og_sqrt(theta * theta + OG_R(1.0)));
                og_real c = OG_R(1.0) / og_sqrt(t * t + OG_R(1.0));
                og_real sn = t * c;
                for (int k = 0; k < 3; k++) {
                    og_real skp = s[k][p], skq = s[k][q];
                    s[k][p] = c * skp - sn * skq;
                    s[k][q] = sn * skp + c * skq;
                }
                for (int k = 0; k < 3; k++) {
                    og_real spk = s[p][k], sqk = s[q][k];
                    s[p][k] = c * spk - sn * sqk;
                    s[q][k] = sn * spk + c * sqk;
                }
            }
        }
    }
    for (int i = 0; i < 3; i++) {
        sigma[i] = og_sqrt(og_fmax(s[i][i], OG_R(0.0)));
    }
    /* Largest first. */
    for (int i = 0; i < 2; i++) {
        for (int j = i + 1; j < 3; j++) {
            if (sigma[j] > sigma[i]) {
                og_real t = sigma[i];
                sigma[i] = sigma[j];
                sigma[j] = t;
            }
        }
    }
    return OG_OK;
}

/* Joint range check shared by the pose and joint checks. */
static int check_joint_range(const og_machine *m, const og_real q_m[3], og_violation *v)
{
    for (int i = 0; i < 3; i++) {
        if (q_m[i] < m->q_min_m[i]) {
            return og_violation_set(v, OG_EJOINTRANGE, OG_CONSTRAINT_JOINT_MIN, i, q_m[i],
                                    m->q_min_m[i]);
        }
        if (q_m[i] > m->q_max_m[i]) {
            return og_violation_set(v, OG_EJOINTRANGE, OG_CONSTRAINT_JOINT_MAX, i, q_m[i],
                                    m->q_max_m[i]);
        }
    }
    return OG_OK;
}

int og_kin_check_pose(const og_machine *m, const og_real p_m[3], og_violation *v)
{
    const og_real l2 = m->leg_length_m * m->leg_length_m;
    og_real q[3], j[3][3], sigma[3];
    int err;

    for (int i = 0; i < 3; i++) {
        if (!isfinite(p_m[i])) {
            return og_violation_set(v, OG_EINVAL, OG_CONSTRAINT_FINITE, i, p_m[i], 0);
        }
    }
    for (int i = 0; i < 3; i++) {
        if (p_m[i] < m->workspace_min_m[i]) {
            return og_violation_set(v, OG_EWORKSPACE, OG_CONSTRAINT_WORKSPACE_MIN, i, p_m[i],
                                    m->workspace_min_m[i]);
        }
        if (p_m[i] > m->workspace_max_m[i]) {
            return og_violation_set(v, OG_EWORKSPACE, OG_CONSTRAINT_WORKSPACE_MAX, i, p_m[i],
                                    m->workspace_max_m[i]);
        }
    }
    for (int i = 0; i < 3; i++) {
        int a = (i + 1) % 3, b = (i + 2) % 3;
        og_real r = l2 - p_m[a] * p_m[a] - p_m[b] * p_m[b];
        if (r < 0) {
            return og_violation_set(v, OG_EUNREACHABLE, OG_CONSTRAINT_REACH, i, r, 0);
        }
    }
    if ((err = og_kin_mgi(m, p_m, q)) != OG_OK) {
        return og_violation_set(v, err, OG_CONSTRAINT_ASSEMBLY, -1, 0, 0);
    }
    if ((err = check_joint_range(m, q, v)) != OG_OK) {
        return err;
    }
    if ((err = og_kin_jac(m, p_m, q, j)) != OG_OK) {
        return og_violation_set(v, err, OG_CONSTRAINT_SINGULAR, -1, 0, 0);
    }
    if ((err = og_kin_singular_values(j, sigma)) != OG_OK) {
        return og_violation_set(v, err, OG_CONSTRAINT_FINITE, -1, 0, 0);
    }
    if (sigma[0] > m->transmission_max * (OG_R(1.0) + OG_KIN_TRANSMISSION_TOL)) {
        return og_violation_set(v, OG_ETRANSMISSION, OG_CONSTRAINT_TRANSMISSION_MAX, -1,
                                sigma[0], m->transmission_max);
    }
    if (sigma[2] < m->transmission_min * (OG_R(1.0) - OG_KIN_TRANSMISSION_TOL)) {
        return og_violation_set(v, OG_ETRANSMISSION, OG_CONSTRAINT_TRANSMISSION_MIN, -1,
                                sigma[2], m->transmission_min);
    }
    return OG_OK;
}

int og_kin_check_joints(const og_machine *m, const og_real q_m[3], og_violation *v)
{
    og_real p[3];
    int err;

    for (int i = 0; i < 3; i++) {
        if (!isfinite(q_m[i])) {
            return og_violation_set(v, OG_EINVAL, OG_CONSTRAINT_FINITE, i, q_m[i], 0);
        }
    }
    if ((err = check_joint_range(m, q_m, v)) != OG_OK) {
        return err;
    }
    if ((err = og_kin_mgd(m, q_m, p)) != OG_OK) {
        return og_violation_set(v, err,
                                err == OG_ESINGULAR ? OG_CONSTRAINT_SINGULAR
                                                    : OG_CONSTRAINT_ASSEMBLY,
                                -1, 0, 0);
    }
    return og_kin_check_pose(m, p, v);
}
