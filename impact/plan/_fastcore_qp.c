/* Compiled core, part 3 (see _fastcore.c): the secondary QP of the lexicographic step by Goldfarb & Idnani's
 * dual active-set method, and its KKT certificate. */
#include <math.h>
#include <string.h>

#include "_fastcore.h"

#define JX(i, j) J[(size_t)(j) * n + (i)]
/* Add the active row whose d = J^T n_p is given: Givens rotations of d_2 (applied to the columns q..n-1 of J)
 * leave (|d_2|, 0, ..., 0); R's column q becomes d_0..d_q. Returns |R_qq| (the caller refuses a dependent row). */
static inline double add_factors(double *J, double *R, double *d, int q, int n) {
    for (int j = n - 1; j > q; j--) {
        if (d[j] == 0.0) continue;
        double rho = sqrt(d[j - 1] * d[j - 1] + d[j] * d[j]), c = d[j - 1] / rho, sn = d[j] / rho;
        for (int i = 0; i < n; i++) {
            double a1 = JX(i, j - 1), a2 = JX(i, j);
            JX(i, j - 1) = c * a1 + sn * a2;
            JX(i, j) = -sn * a1 + c * a2;
        }
        d[j - 1] = rho; d[j] = 0.0;
    }
    for (int i = 0; i <= q; i++) R[(size_t)i * n + q] = d[i];
    return fabs(d[q]);
}

/* Drop active position k of q (the rows after it move up; R made triangular again by Givens rotations, applied
 * to J's columns too); ext (may be NULL) is shifted with act and u. Returns q - 1. */
static inline int drop_factors(double *J, double *R, double *act, double *u, double *ext, int k, int q, int n) {
    for (int a = k; a < q - 1; a++) {
        act[a] = act[a + 1]; u[a] = u[a + 1];
        if (ext) ext[a] = ext[a + 1];
        for (int i = 0; i <= a + 1; i++) R[(size_t)i * n + a] = R[(size_t)i * n + a + 1];
    }
    q--;
    for (int a = k; a < q; a++) { /* zero R[a+1][a] */
        double x1 = R[(size_t)a * n + a], x2 = R[(size_t)(a + 1) * n + a];
        if (x2 == 0.0) continue;
        double rho = sqrt(x1 * x1 + x2 * x2), c = x1 / rho, sn = x2 / rho;
        for (int j = a; j < q; j++) {
            double r1 = R[(size_t)a * n + j], r2 = R[(size_t)(a + 1) * n + j];
            R[(size_t)a * n + j] = c * r1 + sn * r2;
            R[(size_t)(a + 1) * n + j] = -sn * r1 + c * r2;
        }
        R[(size_t)(a + 1) * n + a] = 0.0;
        for (int i = 0; i < n; i++) {
            double a1 = JX(i, a), a2 = JX(i, a + 1);
            JX(i, a) = c * a1 + sn * a2;
            JX(i, a + 1) = -sn * a1 + c * a2;
        }
    }
    return q;
}

/* The equality-constrained minimum on the active set from the unconstrained one x0: with N^T J_1 = R^T,
 * x = x0 + J_1 w, R^T w = b - N^T x0 (res), and the multipliers R u = w (w in r, the result in x). */
static inline void eqp(const double *J, const double *R, const double *res, const double *x0, int q, int n, double *w,
                double *x, double *u) {
    for (int i = 0; i < q; i++) {
        double s2 = res[i];
        for (int k = 0; k < i; k++) s2 -= R[(size_t)k * n + i] * w[k];
        w[i] = s2 / R[(size_t)i * n + i];
    }
    for (int i = q - 1; i >= 0; i--) {
        double s2 = w[i];
        for (int k = i + 1; k < q; k++) s2 -= R[(size_t)i * n + k] * u[k];
        u[i] = s2 / R[(size_t)i * n + i];
    }
    memcpy(x, x0, sizeof(double) * n);
    for (int a = 0; a < q; a++) { const double wa = w[a], *ca = &JX(0, a); for (int i = 0; i < n; i++) x[i] += wa * ca[i]; }
}
#undef JX

/* The slack hv_i - G_i x of row i by the structure from the states s of x (fc_states); the last row is the
 * floor -zd_1 <= -v_floor, whose product is -x_0. */
static inline double slack_at(const Structure *S, const double *s, const double *hv, const double *x, int i, int m) {
    return hv[i] - (i == m - 1 ? -x[0] : fc_row_at(S, s, i));
}

/* fc_qp -> iterations (>= 0) or a negative code (-20 H not positive definite,
 * -21 infeasible, -22 iteration limit, -23 work buffer too small).
 * min 1/2 x'Hx + g'x s.t. G x <= hv by the dual active-set method of Goldfarb & Idnani (1983): from the
 * unconstrained minimum, a violated row is added in turn (partial steps drop rows whose multiplier
 * would turn negative), with J = L^-T Q and the upper-triangular R of the active normals updated by Givens
 * rotations (H = L L^T). lam (m) receives the multipliers (0 off the active set).
 * With the structure S (the planner's QP) the method starts from many rows at once: the rows violated at the
 * unconstrained minimum taken in together (no step between them), then those of negative multiplier dropped
 * until the active set's minimum is dual feasible, which is a state the dual method may start from (any
 * active set whose equality-constrained minimum has multipliers >= 0). On bench/plan.py's cases this cut
 * the steps from a mean of 47 to 6. At the end, x and the multipliers are the final active set's minimum
 * computed afresh from the unconstrained one, without the round-off the steps summed. */
FC_WIDE int fc_qp(const double *H, const double *g, const double *G, const double *hv, int m, int n, const Structure *S,
          const double *first, double *x, double *lam, double *W, ptrdiff_t wlen) {
    int rc = 0;
    ptrdiff_t need = 3 * (ptrdiff_t)n * n + 12 * (ptrdiff_t)n + 5 * (ptrdiff_t)m + 3;
    if (wlen < need || (S && S->m != m - 1)) return -23;
    double *Lc = W, *J = Lc + (size_t)n * n, *R = J + (size_t)n * n, *d = R + (size_t)n * n, *z = d + n, *r = z + n;
    double *u = r + n, *slack = u + n, *act = slack + m; /* act: active set (row indices as doubles) */
    /* rows have unit norm, so a step t z moves every slack by at most t |z|: a row's slack is recomputed only
     * when its last exact value minus the distance moved since (moved - seen[i]) may be negative */
    double *seen = act + 2 * n, moved = 0.0, *inA = seen + m; /* inA[i] != 0: row i is active */
    /* with the structure S, every slack is taken afresh instead (G x by S) before each row is chosen */
    double *Gz = inA + m, *scratch = Gz + m;
    /* J is stored by columns (JX(i, j) = J_ij), so that its column operations run over contiguous memory */
#define JX(i, j) J[(size_t)(j) * n + (i)]
    /* H = L L^T */
    for (int j = 0; j < n; j++) {
        for (int i = j; i < n; i++) {
            double s2 = H[(size_t)i * n + j];
            for (int l = 0; l < j; l++) s2 -= Lc[(size_t)i * n + l] * Lc[(size_t)j * n + l];
            if (i == j) { if (s2 <= 0.0) { rc = -20; goto out; } Lc[(size_t)j * n + j] = sqrt(s2); }
            else Lc[(size_t)i * n + j] = s2 / Lc[(size_t)j * n + j];
        }
    }
    /* J = L^-T (upper triangular): column j of J is row j of L^-1; L^-1 by forward substitution */
    memset(J, 0, sizeof(double) * (size_t)n * n);
    for (int c = 0; c < n; c++) { /* solve L w = e_c: w = column c of L^-1 = row c of J = L^-T */
        for (int i = 0; i < n; i++) {
            double s2 = (i == c) ? 1.0 : 0.0;
            for (int l = c; l < i; l++) s2 -= Lc[(size_t)i * n + l] * JX(c, l);
            JX(c, i) = (i < c) ? 0.0 : s2 / Lc[(size_t)i * n + i];
        }
    }
    /* x = -H^-1 g = -J J^T g */
    for (int j = 0; j < n; j++) { double s2 = 0.0; for (int i = 0; i < n; i++) s2 += JX(i, j) * g[i]; d[j] = s2; }
    for (int i = 0; i < n; i++) { double s2 = 0.0; for (int j = 0; j < n; j++) s2 += JX(i, j) * d[j]; x[i] = -s2; }
    int n_marked = 0; /* with S: the rows marked first, in order (their indices as doubles, in Gz) */
    for (int i = 0; i < m; i++) {
        slack[i] = S ? 0.0 : hv[i] - fc_dot(G + (size_t)i * n, x, n); /* (with S: read row by row, below) */
        seen[i] = 0.0;
        inA[i] = 0.0;
        if (S && first && first[i] > 0.0) Gz[n_marked++] = i;
    }
    int q = 0, it = 0;
    const int max_it = 4 * (m + n);
    const double viol_tol = 1e-12;
    if (S) { /* a start with many rows at once: every row violated at the unconstrained minimum, in order (the
              * marked ones first), while independent; then the rows whose multipliers are negative dropped one
              * at a time (the most negative first) until the active set's minimum is dual feasible, the state
              * from which the dual method may go on */
        double *x0 = scratch + 4 * (ptrdiff_t)n + 3, *res = x0 + n;
        memcpy(x0, x, sizeof(double) * n);
        fc_states(S, x, scratch);
        for (int pass = 0; pass < 2; pass++)
            for (int c = 0; c < (pass == 0 ? n_marked : m) && q < n; c++) {
                int i = pass == 0 ? (int)Gz[c] : c;
                if (inA[i] != 0.0 || (pass == 1 && first && first[i] > 0.0)) continue;
                double si = slack_at(S, scratch, hv, x, i, m);
                if (!(si < -viol_tol)) continue;
                const double *gp = G + (size_t)i * n;
                for (int j = 0; j < n; j++) d[j] = -fc_dot(&JX(0, j), gp, n);
                if (add_factors(J, R, d, q, n) < 1e-10) continue; /* dependent on the rows already in */
                act[q] = i; res[q] = -si; inA[i] = 1.0; q++;
            }
        for (;;) {
            eqp(J, R, res, x0, q, n, r, x, u);
            int k = -1;
            double most = 0.0;
            for (int a = 0; a < q; a++) if (u[a] < most) { most = u[a]; k = a; }
            if (k < 0) break;
            inA[(int)act[k]] = 0.0;
            q = drop_factors(J, R, act, u, res, k, q, n);
        }
    }
    for (;;) {
        /* step 1: a violated row off the active set */
        int p = -1;
        double worst = -viol_tol;
        if (S) { /* any violated row may be added (Goldfarb & Idnani): the first violated of the rows marked
                  * first, else the first violated row (in time order; measured: fewer steps than the most
                  * violated); the states of x once, then rows in order only until one is violated (the last
                  * row, the floor -zd_1 <= -v_floor, is x_0's) */
            fc_states(S, x, scratch);
            for (int c = 0; p < 0 && c < n_marked; c++) {
                int i = (int)Gz[c];
                if (inA[i] != 0.0) continue;
                slack[i] = slack_at(S, scratch, hv, x, i, m);
                if (slack[i] < -viol_tol) p = i;
            }
            for (int i = 0; p < 0 && i < m; i++) {
                if (inA[i] != 0.0) continue;
                slack[i] = slack_at(S, scratch, hv, x, i, m);
                if (slack[i] < -viol_tol) p = i;
            }
        }
        for (int i = 0; !S && i < m; i++) {
            if (slack[i] - (moved - seen[i]) >= -viol_tol) continue; /* cannot be violated */
            if (seen[i] != moved) {
                slack[i] = hv[i] - fc_dot(G + (size_t)i * n, x, n);
                seen[i] = moved;
            }
            if (inA[i] != 0.0) continue;
            if (slack[i] < worst) { worst = slack[i]; p = i; }
        }
        if (p < 0) break;
        double up = 0.0; /* multiplier of p */
        const double *gp = G + (size_t)p * n;
        for (;;) {
            if (++it > max_it) { rc = -22; goto out; }
            /* d = J^T n_p with n_p = -G_p (GI's rows are n'x >= b) */
            for (int j = 0; j < n; j++) d[j] = -fc_dot(&JX(0, j), gp, n);
            /* z = J_2 d_2, r = R^-1 d_1 */
            double zz = 0.0;
            memset(z, 0, sizeof(double) * n);
            for (int j = q; j < n; j++) { const double dj = d[j], *cj = &JX(0, j); for (int i = 0; i < n; i++) z[i] += dj * cj[i]; }
            for (int i = 0; i < n; i++) zz -= z[i] * gp[i];
            for (int i = q - 1; i >= 0; i--)
                r[i] = (d[i] - fc_dot(R + (size_t)i * n + i + 1, r + i + 1, q - i - 1)) / R[(size_t)i * n + i];
            int k = -1;
            double t1 = INFINITY, t2 = INFINITY;
            for (int a = 0; a < q; a++) if (r[a] > 0.0 && u[a] / r[a] < t1) { t1 = u[a] / r[a]; k = a; }
            double znorm = 0.0;
            for (int i = 0; i < n; i++) { double az = fabs(z[i]); if (az > znorm) znorm = az; }
            if (znorm > 1e-14 && zz > 1e-300) t2 = -slack[p] / zz;
            double t = fmin(t1, t2);
            if (!isfinite(t)) { rc = -21; goto out; }
            if (isfinite(t2)) { /* primal and dual step */
                double zn = 0.0;
                for (int i = 0; i < n; i++) { x[i] += t * z[i]; zn += z[i] * z[i]; }
                moved += t * sqrt(zn) * (1.0 + 1e-12);
                slack[p] = hv[p] - fc_dot(gp, x, n); /* the slack of p, exact */
                seen[p] = moved;
            }
            for (int a = 0; a < q; a++) u[a] -= t * r[a];
            up += t;
            if (t == t2) { /* full step: add p */
                if (add_factors(J, R, d, q, n) < 1e-14) { rc = -24; goto out; }
                act[q] = p; u[q] = up; inA[p] = 1.0; q++;
                break;
            }
            /* partial step: drop active row k (its multiplier reached 0) */
            inA[(int)act[k]] = 0.0;
            q = drop_factors(J, R, act, u, NULL, k, q, n);
        }
    }
#undef JX
    if (S) { /* the final active set's minimum afresh from the unconstrained one (no sum of steps' round-off) */
        double *x0 = scratch + 4 * (ptrdiff_t)n + 3, *res = x0 + n;
        for (int a = 0; a < q; a++) { int i = (int)act[a]; res[a] = fc_dot(G + (size_t)i * n, x0, n) - hv[i]; }
        eqp(J, R, res, x0, q, n, r, x, u);
    }
    memset(lam, 0, sizeof(double) * m);
    for (int a = 0; a < q; a++) lam[(int)act[a]] = u[a];
    rc = it;
out:
    return rc;
}

/* The QP's optimality conditions: rows kept to feas_tol, multipliers >= -CERTIFY_TOL, stationarity
 * H x + g + G^T lam = 0 and complementarity lam . (hv - G x), both to KKT_TOL (the objective is scaled to a
 * unit Hessian diagonal, the rows to unit norm). NaN fails every test. Returns 1 when certified. */
FC_WIDE int fc_qp_kkt(const double *H, const double *g, const double *G, const double *hv, int m, int n, const double *x,
              const double *lam, double feas_tol) {
    double grad[4 * NJ_MAX + 2048], comp = 0.0;
    if (n > (int)(sizeof grad / sizeof grad[0])) return 0;
    for (int i = 0; i < n; i++) grad[i] = fc_dot(H + (ptrdiff_t)i * n, x, n) + g[i];
    for (int r = 0; r < m; r++) {
        const double *gr = G + (ptrdiff_t)r * n;
        double slack = hv[r] - fc_dot(gr, x, n);
        if (!(-slack <= feas_tol) || !(lam[r] >= -CERTIFY_TOL)) return 0;
        if (lam[r] == 0.0) continue;
        for (int j = 0; j < n; j++) grad[j] += lam[r] * gr[j];
        comp += lam[r] * slack;
    }
    for (int j = 0; j < n; j++) if (!(fabs(grad[j]) <= KKT_TOL)) return 0;
    return fabs(comp) <= KKT_TOL;
}
