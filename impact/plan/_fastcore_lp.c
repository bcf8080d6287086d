/* Compiled core, part 2 (see _fastcore.c): the LP max zd_1 of eq. 15 by a dense primal simplex, its
 * certificate, and the aggregation of its multipliers by limit (the binding limit). */
#include <math.h>
#include <string.h>

#include "_fastcore.h"

#define POS(s) ((s) > 0.0 ? (s) : 0.0) /* max(s, 0), inline */

/* B^-1 of the basis (rows: G[basis[i]] or the unit row e_k) by Gauss-Jordan with partial pivoting,
 * stored by columns in BT; then y = B^-1 b (b: hv on real rows, the current y_k on artificial ones).
 * Returns 0 for a (numerically) singular basis. scratch: 2 n^2 + n doubles. */
FC_WIDE static int refactor(const double *G, const double *hv, const double *basis, int n, double *BT, double *y,
                    double *scratch) {
    double *A = scratch, *I = scratch + (size_t)n * n, *b = I + (size_t)n * n;
    for (int i = 0; i < n; i++) {
        double *ai = A + (size_t)i * n;
        if (basis[i] >= 0.0) { memcpy(ai, G + (size_t)basis[i] * n, sizeof(double) * n); b[i] = hv[(int)basis[i]]; }
        else { int kk = (int)(-1.0 - basis[i]); memset(ai, 0, sizeof(double) * n); ai[kk] = 1.0; b[i] = y[kk]; }
        memset(I + (size_t)i * n, 0, sizeof(double) * n);
        I[(size_t)i * n + i] = 1.0;
    }
    for (int c = 0; c < n; c++) {
        int piv = c;
        for (int r = c + 1; r < n; r++) if (fabs(A[(size_t)r * n + c]) > fabs(A[(size_t)piv * n + c])) piv = r;
        if (fabs(A[(size_t)piv * n + c]) < 1e-14) return 0;
        if (piv != c) {
            for (int j = 0; j < n; j++) {
                double t = A[(size_t)c * n + j]; A[(size_t)c * n + j] = A[(size_t)piv * n + j]; A[(size_t)piv * n + j] = t;
                t = I[(size_t)c * n + j]; I[(size_t)c * n + j] = I[(size_t)piv * n + j]; I[(size_t)piv * n + j] = t;
            }
        }
        double inv = 1.0 / A[(size_t)c * n + c];
        for (int j = 0; j < n; j++) { A[(size_t)c * n + j] *= inv; I[(size_t)c * n + j] *= inv; }
        for (int r = 0; r < n; r++) {
            if (r == c) continue;
            double f = A[(size_t)r * n + c];
            if (f == 0.0) continue;
            for (int j = 0; j < n; j++) { A[(size_t)r * n + j] -= f * A[(size_t)c * n + j]; I[(size_t)r * n + j] -= f * I[(size_t)c * n + j]; }
        }
    }
    /* I now holds B^-1 (row-major): BT[j][q] = B^-1[q][j] */
    for (int q = 0; q < n; q++) {
        double s = 0.0;
        for (int j = 0; j < n; j++) { BT[(size_t)j * n + q] = I[(size_t)q * n + j]; s += I[(size_t)q * n + j] * b[j]; }
        y[q] = s;
    }
    return 1;
}

static void multipliers(const double *BT, const double *basis, int m, int n, double *lam) {
    memset(lam, 0, sizeof(double) * m);
    for (int i = 0; i < n; i++) if (basis[i] >= 0.0) lam[(int)basis[i]] = BT[(ptrdiff_t)i * n];
}

/* Basis position sel := the row whose representation in the basis rows is alpha (alpha_j = row . column j of
 * B^-1): the product-form update of B^-1's columns. */
static inline void replace_row(double *BT, const double *alpha, int sel, int n) {
    double *cs = BT + (ptrdiff_t)sel * n, piv = alpha[sel];
    for (int q = 0; q < n; q++) cs[q] /= piv;
    for (int j = 0; j < n; j++) {
        if (j == sel || alpha[j] == 0.0) continue;
        double *cj = BT + (ptrdiff_t)j * n, a = alpha[j];
        for (int q = 0; q < n; q++) cj[q] -= a * cs[q];
    }
}

/* The basis's vertex B^-1 b afresh (b: hv on real rows, the current y_k on artificial ones; no drift of the
 * steps' sums), into y via d. */
static inline void vertex(const double *BT, const double *basis, const double *hv, int n, double *y, double *d) {
    for (int q = 0; q < n; q++) {
        double s2 = 0.0;
        for (int j = 0; j < n; j++)
            s2 += BT[(ptrdiff_t)j * n + q] * (basis[j] >= 0.0 ? hv[(int)basis[j]] : y[(int)(-1.0 - basis[j])]);
        d[q] = s2;
    }
    memcpy(y, d, sizeof(double) * n);
}

/* Clean-up of an optimal basis whose vertex passes a row by more than feas_tol (the Harris ratio test lets a
 * row be passed by its tolerance, and degenerate steps can add up): dual simplex steps, each taking the most
 * violated row into the basis in place of the basic row whose multiplier reaches 0 first (a free variable's
 * unit row first: its multiplier must stay 0), which keeps the multipliers >= 0. At most 2 n steps; y and lam
 * are the last basis's. Returns 1 when no row is passed by more than feas_tol. */
static int dual_cleanup(const double *G, const double *hv, int m, int n, double feas_tol, double *BT, double *basis,
                        double *inb, double *y, double *lam, double *alpha, double *d) {
    for (int k = 0; k < 2 * n; k++) {
        int r = -1;
        double worst = feas_tol;
        for (int i = 0; i < m; i++) {
            if (inb[i] != 0.0) continue;
            double v = fc_dot(G + (ptrdiff_t)i * n, y, n) - hv[i];
            if (v > worst) { worst = v; r = i; }
        }
        if (r < 0) return 1;
        const double *gr = G + (ptrdiff_t)r * n;
        for (int j = 0; j < n; j++) alpha[j] = fc_dot(gr, BT + (ptrdiff_t)j * n, n);
        int sel = -1;
        double best = INFINITY, size = 0.0;
        for (int j = 0; j < n; j++) {
            if (basis[j] < 0.0) { if (fabs(alpha[j]) > 1e-9) { sel = j; break; } continue; }
            if (!(alpha[j] > 1e-9)) continue;
            double ratio = POS(BT[(ptrdiff_t)j * n]) / alpha[j];
            if (ratio < best - 1e-15 || (ratio <= best + 1e-15 && alpha[j] > size)) { best = ratio; size = alpha[j]; sel = j; }
        }
        if (sel < 0) return 0;
        replace_row(BT, alpha, sel, n);
        if (basis[sel] >= 0.0) inb[(int)basis[sel]] = 0.0;
        basis[sel] = r;
        inb[r] = sel + 1.0;
        vertex(BT, basis, hv, n, y, d);
        multipliers(BT, basis, m, n, lam);
    }
    return 0;
}

/* Primal feasibility (every row to feas_tol), dual feasibility (multipliers >= -CERTIFY_TOL), stationarity
 * G^T lam = e_0 and the duality gap hv . lam - y_0, both to CERTIFY_TOL: together they prove that y_0 is the
 * optimum of max y_0 s.t. G y <= hv. NaN fails every test. Returns 1 when certified. */
FC_WIDE int fc_lp_certify(const double *G, const double *hv, int m, int n, const double *y, const double *lam,
                  double feas_tol) {
    double r[4 * NJ_MAX + 2048], gap = -y[0];
    if (n > (int)(sizeof r / sizeof r[0])) return 0;
    memset(r, 0, sizeof(double) * n);
    r[0] = -1.0;
    for (int i = 0; i < m; i++) {
        const double *gi = G + (ptrdiff_t)i * n;
        if (!(fc_dot(gi, y, n) - hv[i] <= feas_tol) || !(lam[i] >= -CERTIFY_TOL)) return 0;
        if (lam[i] == 0.0) continue;
        for (int j = 0; j < n; j++) r[j] += lam[i] * gi[j];
        gap += hv[i] * lam[i];
    }
    for (int j = 0; j < n; j++) if (!(fabs(r[j]) <= CERTIFY_TOL)) return 0;
    return fabs(gap) <= CERTIFY_TOL * fmax(1.0, fabs(y[0]));
}

/* lp: iterations (>= 0) or a negative code (-10 unbounded, -11 iteration limit, -12 the origin is not
 * feasible, -13 work buffer too small, -14 singular basis, -15 no certificate).
 * max y_0 s.t. G y <= hv (G: m x n, row-major). Primal simplex on the inequality form from y = 0: the
 * basis holds n rows, real rows of G or "artificial" unit rows e_k (free multipliers, which leave first);
 * BT stores the basis inverse by columns (BT[j] = column j of B^-1), so that the multipliers of the
 * objective e_0 are BT[i][0]. Dantzig or steepest-edge pricing (the gain per unit length of the edge: the
 * edges are the columns of B^-1, at hand), Harris's two-pass ratio test, Bland's rule after degenerate steps. The ratio test's products G d run by the structure S when given (else row by row). A success is
 * returned only for an answer that passed fc_lp_certify: at the first optimal basis (product-form factors),
 * else after refactoring it afresh. lam (m) receives the multipliers (0 off the basis). */
FC_WIDE int fc_lp(const double *G, const double *hv, int m, int n, const Structure *S, int steepest, double feas_tol,
          double *y, double *lam, double *W, ptrdiff_t wlen) {
    ptrdiff_t need = 3 * (ptrdiff_t)n * n + 4 * (ptrdiff_t)m + 9 * (ptrdiff_t)n + 3;
    if (wlen < need) return -13;
    double *BT = W, *slack = BT + (ptrdiff_t)n * n, *Gd = slack + m, *d = Gd + m, *alpha = d + n;
    double *inb = alpha + n; /* basis position + 1 of each real row (0: not basic), as doubles */
    double *basis = inb + m; /* >= 0: real row; < 0: artificial -1 - k */
    double *scratch = basis + n, *rscratch = scratch + 2 * (ptrdiff_t)n * n + n;
    double *cand = rscratch + 4 * (ptrdiff_t)n + 3; /* the ratio test's candidate rows (indices as doubles) */
    memset(BT, 0, sizeof(double) * (size_t)n * n);
    for (int j = 0; j < n; j++) { BT[(ptrdiff_t)j * n + j] = 1.0; basis[j] = -1.0 - j; y[j] = 0.0; }
    for (int r = 0; r < m; r++) {
        if (hv[r] < -1e-12) return -12;
        slack[r] = hv[r] > 0.0 ? hv[r] : 0.0;
        inb[r] = 0.0;
    }
    const double eps_d = 1e-11, eps_p = 1e-9, harris = 1e-9;
    int bland = 0, degenerate = 0, it, fresh = 1, since = 0, restarts = 0;
    const int max_it = 20 * (m + n);
    for (it = 0; it < max_it; it++) {
        if (since >= 32) { /* refactor: drift of the product-form updates */
            if (!refactor(G, hv, basis, n, BT, y, scratch)) return -14;
            for (int r = 0; r < m; r++) {
                double sr = hv[r] - fc_dot(G + (ptrdiff_t)r * n, y, n);
                slack[r] = inb[r] != 0.0 ? 0.0 : sr;
            }
            since = 0; fresh = 1;
        }
        /* pricing: artificial rows with a nonzero multiplier first, then real rows with a negative one */
        int sel = -1;
        double score = 0.0;
        for (int i = 0; i < n; i++) {
            double l = BT[(ptrdiff_t)i * n];
            int art = basis[i] < 0.0;
            double sc = art ? fabs(l) : -l;
            if (sc <= eps_d) continue;
            /* steepest edge: the gain of y_0 per unit length of the edge d = -/+ column i of B^-1 */
            if (steepest) sc /= sqrt(fc_dot(BT + (ptrdiff_t)i * n, BT + (ptrdiff_t)i * n, n));
            if (art) sc += 1e6; /* artificial rows leave before real ones */
            if (bland) {
                double key = art ? -1e9 + i : basis[i];
                if (sel < 0 || key < score) { sel = i; score = key; }
            } else if (sc > score) { sel = i; score = sc; }
        }
        if (sel < 0) { /* optimal on these factors: certified as they are, or confirmed on fresh ones */
            vertex(BT, basis, hv, n, y, d);
            multipliers(BT, basis, m, n, lam);
            if (fc_lp_certify(G, hv, m, n, y, lam, feas_tol)) return it;
            if (dual_cleanup(G, hv, m, n, feas_tol, BT, basis, inb, y, lam, alpha, d) &&
                fc_lp_certify(G, hv, m, n, y, lam, feas_tol)) return it;
            if (fresh || restarts > 3) return -15;
            since = 32; restarts++; it--;
            continue;
        }
        double l = BT[(ptrdiff_t)sel * n];
        double sigma = basis[sel] < 0.0 ? (l > 0.0 ? 1.0 : -1.0) : -1.0;
        const double *col = BT + (ptrdiff_t)sel * n;
        for (int j = 0; j < n; j++) d[j] = sigma * col[j];
        /* Harris's two-pass ratio test over the rows off the basis: the largest step allowed when each row
         * may be passed by the tolerance, then among the rows that block within it the largest pivot */
        if (S) fc_rows_times(S, d, Gd, rscratch);
        else for (int r = 0; r < m; r++) Gd[r] = fc_dot(G + (ptrdiff_t)r * n, d, n);
        for (int i = 0; i < n; i++) if (basis[i] >= 0.0) Gd[(int)basis[i]] = 0.0; /* basic rows stay put */
        /* (written without data-dependent branches: which rows pass each test is unpredictable, and a
         * mispredicted branch per row cost more than the arithmetic) */
        int nc = 0; /* the rows the step moves towards their bound (Gd > eps_p): the later passes read only these */
        for (int r = 0; r < m; r++) { cand[nc] = r; nc += Gd[r] > eps_p; }
        double tmax = INFINITY;
        for (int c = 0; c < nc; c++) {
            int r = (int)cand[c];
            double ratio = (POS(slack[r]) + harris) / Gd[r];
            tmax = ratio < tmax ? ratio : tmax;
        }
        if (!isfinite(tmax)) return -10;
        int enter = -1;
        double smax = 0.0, tmin = INFINITY;
        for (int c = 0; !bland && c < nc; c++) { /* among the rows that block within tmax, the largest pivot */
            int r = (int)cand[c];
            int take = POS(slack[r]) <= tmax * Gd[r] && Gd[r] > smax;
            smax = take ? Gd[r] : smax;
            enter = take ? r : enter;
        }
        for (int c = 0; bland && c < nc; c++) { /* Bland: the first of the nearest */
            int r = (int)cand[c];
            if (POS(slack[r]) > tmax * Gd[r]) continue;
            double t = POS(slack[r]) / Gd[r];
            if (enter < 0 || t < tmin - 1e-15) { tmin = t; enter = r; }
        }
        if (enter < 0) return -10;
        double t = POS(slack[enter]) / Gd[enter];
        for (int j = 0; j < n; j++) y[j] += t * d[j];
        for (int r = 0; r < m; r++) slack[r] -= t * Gd[r]; /* (0 for the basic rows) */
        slack[enter] = 0.0;
        if (basis[sel] >= 0.0) { int lv = (int)basis[sel]; inb[lv] = 0.0; slack[lv] = t; }
        /* basis row sel := G[enter]: alpha_j = G_enter . (column j of B^-1) */
        const double *ge = G + (ptrdiff_t)enter * n;
        for (int j = 0; j < n; j++) alpha[j] = fc_dot(ge, BT + (ptrdiff_t)j * n, n);
        if (fabs(alpha[sel]) < 1e-12) return -11;
        replace_row(BT, alpha, sel, n);
        basis[sel] = enter;
        inb[enter] = sel + 1.0;
        fresh = 0; since++;
        if (t <= 1e-14) { if (++degenerate > 50) bland = 1; } else degenerate = 0;
    }
    return -11;
}

/* The multipliers summed by limit code in the order the codes first appear among the rows with lam > 0
 * (the same additions, in the same order, as impact.plan.planner._binding), then ranked by their sums, largest
 * first, equal sums in that order (a stable sort, as Python's sorted(..., reverse=True)): the number of
 * distinct codes. */
int fc_binding(const long long *codes, const double *lam, int m, double *bcodes, double *btotals) {
    int nb = 0;
    for (int r = 0; r < m; r++) {
        if (!(lam[r] > 0.0)) continue;
        int b = 0;
        while (b < nb && bcodes[b] != (double)codes[r]) b++;
        if (b == nb) { bcodes[nb] = (double)codes[r]; btotals[nb] = 0.0; nb++; }
        btotals[b] += lam[r];
    }
    for (int i = 1; i < nb; i++) { /* insertion sort, descending: an entry passes only strictly smaller sums */
        double c = bcodes[i], t = btotals[i];
        int j = i;
        for (; j > 0 && btotals[j - 1] < t; j--) { bcodes[j] = bcodes[j - 1]; btotals[j] = btotals[j - 1]; }
        bcodes[j] = c; btotals[j] = t;
    }
    return nb;
}
