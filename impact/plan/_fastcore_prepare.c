/* Compiled core, part 1 (see _fastcore.c): eqs. 10, 12-13, 5 and the rows of eq. 15 for one configuration
 * and material, with the structure of the problem (one contact direction, a 2-D polygon, two states,
 * time-invariant maps) written out as plain loops. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "_fastcore.h"

/* codes of impact.plan.binding.encode: kind*1000 + 2*(joint+1) + (side > 0) */
#define CODE(kind, joint, up) ((long long)(kind) * 1000 + 2 * ((joint) + 1) + ((up) ? 1 : 0))
enum { K_PEN = 1, K_VEL = 2, K_TAU = 3, K_ACC = 4, K_FORCE = 5, K_CONTACT = 6 };

Layout fc_layout(int h) {
    Layout L;
    ptrdiff_t o = 0, n1 = h + 1, rows = 4 * (ptrdiff_t)h + (ptrdiff_t)VERT_MAX * h + 1;
    L.rows_max = rows;
    L.codes_total = rows + VERT_MAX + 2 * rows; /* codes, polygon codes, the rows' indices ia, ib */
    L.scal = o; o += S_COUNT;
    L.poly = o; o += 5 * VERT_MAX; /* vertices (e x 2), P (e x 2), p (e), packed for e edges */
    L.Z = o; o += n1 * n1;
    L.ZD = o; o += n1 * n1;
    L.ZDD = o; o += h * n1;
    L.F = o; o += h * n1;
    L.tlast = o; o += h;
    L.G = o; o += rows * h;
    L.hv = o; o += rows;
    L.H = o; o += (ptrdiff_t)h * h;
    L.g = o; o += h;
    L.resp = o; o += 2 * (4 * (ptrdiff_t)h + 2);
    L.dyn = o; o += 9;
    L.desc = o; o += 4 * rows;
    L.coef = o; o += 2 * rows; /* ca, cb of the kept rows */
    L.first = o; o += rows;    /* the rows the secondary QP adds first */
    L.y = o; o += h;
    L.lam = o; o += rows;
    L.x = o; o += h;
    L.lamq = o; o += rows;
    L.traj = o; o += 3 * n1 + 3 * (ptrdiff_t)h; /* t, z, zd (h+1 each), zdd, f, u (h each) */
    L.bind = o; o += 2 * rows;                 /* distinct binding codes, then their summed multipliers */
    L.total = o;
    L.work = 3 * (ptrdiff_t)h * h + 6 * rows + 10 * (ptrdiff_t)h + 8; /* fc_lp and fc_qp scratch */
    return L;
}

/* ---- eqs. 12-13: joint rows and the direct polygon ----------------------------------------- */
typedef struct { double a, b, g; long long c; } Row;

/* Returns the number of vertices (>= 3), 0 for "let the reference decide" (empty, degenerate). */
static int direct_polygon(const Row *rows, int m, double *V, long long *Lc, double *P, double *p,
                          double *scale) {
    double lo = -INFINITY, hi = INFINITY, f_lo = -INFINITY;
    long long lo_code = 0, hi_code = 0, f_lo_code = 0;
    Row others[ROWS_MAX];
    int no = 0;
    for (int i = 0; i < m; i++) {
        double a = rows[i].a, b = rows[i].b, g = rows[i].g;
        if (b == 0.0) {
            if (a > 0.0 && g / a < hi) { hi = g / a; hi_code = rows[i].c; }
            else if (a < 0.0 && g / a > lo) { lo = g / a; lo_code = rows[i].c; }
            else if (a == 0.0 && g < 0.0) return 0;
        } else if (a == 0.0 && b < 0.0 && g / b > f_lo) {
            f_lo = g / b; f_lo_code = rows[i].c;
        } else {
            others[no++] = rows[i];
        }
    }
    if (!(isfinite(lo) && isfinite(hi) && isfinite(f_lo)) || lo > hi) return 0;
    double width = fmax(fmax(fabs(lo), fabs(hi)), 1e-12);
    double f_top = INFINITY;
    for (int i = 0; i < no; i++)
        if (others[i].b > 0.0) f_top = fmin(f_top, (others[i].g + fabs(others[i].a) * width) / others[i].b);
    if (!isfinite(f_top) || f_top < f_lo) return 0;
    f_top = f_top + 0.5 * (f_top - f_lo) + 1.0;
    double X[VERT_MAX], Y[VERT_MAX], NX[VERT_MAX], NY[VERT_MAX];
    long long C[VERT_MAX], NC[VERT_MAX];
    int k = 4;
    X[0] = lo; Y[0] = f_lo; X[1] = hi; Y[1] = f_lo; X[2] = hi; Y[2] = f_top; X[3] = lo; Y[3] = f_top;
    C[0] = f_lo_code; C[1] = hi_code; C[2] = 0; C[3] = lo_code;
    for (int r = 0; r < no; r++) {
        double a = others[r].a, b = others[r].b, g = others[r].g;
        long long ci = others[r].c;
        /* the cheap box test of _cutting_box */
        if (fmax(a * lo, a * hi) + fmax(b * f_lo, b * f_top) - g <= 0.5e-12 * (fabs(g) + fabs(a) * width + fabs(b) * f_top))
            continue;
        double tol = 1e-12 * (fabs(g) + fabs(a) * width + fabs(b) * f_top);
        double d[VERT_MAX], dmax = -INFINITY;
        for (int i = 0; i < k; i++) { d[i] = a * X[i] + b * Y[i] - g; if (d[i] > dmax) dmax = d[i]; }
        if (dmax <= tol) continue;
        int nk = 0;
        for (int i = 0; i < k; i++) {
            int j = (i + 1) % k;
            double di = d[i], dj = d[j];
            if (nk + 2 > VERT_MAX) return 0;
            if (di <= tol) {
                NX[nk] = X[i]; NY[nk] = Y[i]; NC[nk] = C[i]; nk++;
                if (dj > tol && di < -tol) {
                    double t = di / (di - dj);
                    NX[nk] = X[i] + t * (X[j] - X[i]); NY[nk] = Y[i] + t * (Y[j] - Y[i]); NC[nk] = ci; nk++;
                } else if (dj > tol) {
                    NC[nk - 1] = ci;
                }
            } else if (dj < -tol) {
                double t = di / (di - dj);
                NX[nk] = X[i] + t * (X[j] - X[i]); NY[nk] = Y[i] + t * (Y[j] - Y[i]); NC[nk] = C[i]; nk++;
            }
        }
        k = nk;
        memcpy(X, NX, sizeof(double) * k); memcpy(Y, NY, sizeof(double) * k); memcpy(C, NC, sizeof(long long) * k);
        if (k < 3) return 0;
    }
    double ymax = -INFINITY;
    for (int i = 0; i < k; i++) ymax = fmax(ymax, Y[i]);
    scale[0] = fmax(hi - lo, 1e-9);
    scale[1] = fmax(ymax - f_lo, 1e-9);
    /* drop zero-length edges (normal (dy, -dx) of V[i] -> V[i+1], measured on scaled axes) */
    int keep[VERT_MAX], nkeep = 0;
    for (int i = 0; i < k; i++) {
        int j = (i + 1) % k;
        double pa = Y[j] - Y[i], pb = -(X[j] - X[i]);
        keep[i] = hypot(pa / scale[1], pb / scale[0]) > 1e-12;
        nkeep += keep[i];
    }
    if (nkeep < k) {
        int w = 0;
        for (int i = 0; i < k; i++)
            if (keep[i]) { X[w] = X[i]; Y[w] = Y[i]; C[w] = C[i]; w++; }
        k = w;
        if (k < 3) return 0;
    }
    for (int i = 0; i < k; i++) {
        int j = (i + 1) % k;
        V[2 * i] = X[i]; V[2 * i + 1] = Y[i]; Lc[i] = C[i];
        P[2 * i] = Y[j] - Y[i]; P[2 * i + 1] = -(X[j] - X[i]);
        p[i] = P[2 * i] * X[i] + P[2 * i + 1] * Y[i];
    }
    return k;
}

/* ---- exact ZOH of the damped oscillator (impact.plan.discretize.zoh, closed-form branch) ---- */
static int zoh(double k, double d, double m, double t, double A[4], double B[2]) {
    double w2 = k / m, c = d / m;
    if (w2 * t * t < 1e-4) return 0; /* the reference uses the augmented exponential there */
    double a = -0.5 * c, disc = 0.25 * c * c - w2, x = disc * t * t, C, S;
    if (fabs(x) < 1e-6) { C = 1.0 + x / 2.0 + x * x / 24.0; S = t * (1.0 + x / 6.0 + x * x / 120.0); }
    else if (disc > 0) { double r = sqrt(disc); C = cosh(r * t); S = sinh(r * t) / r; }
    else { double r = sqrt(-disc); C = cos(r * t); S = sin(r * t) / r; }
    double e = exp(a * t);
    A[0] = e * (C - a * S); A[1] = e * S; A[2] = -w2 * e * S; A[3] = e * (C + a * S); /* row-major */
    B[0] = (1.0 - A[0]) / w2; B[1] = A[1];
    return 1;
}

/* effective mass (J M^-1 J^T)^-1 by Cholesky of M (CRBA's upper triangle, C or Fortran order): 0 if singular */
static double effective_mass(const double *J, const double *M, int fortran, int n) {
#define MU(a, b) (fortran ? M[(ptrdiff_t)((a) > (b) ? (a) : (b)) * n + ((a) < (b) ? (a) : (b))] \
                          : M[(ptrdiff_t)((a) < (b) ? (a) : (b)) * n + ((a) > (b) ? (a) : (b))])
    double Lm[NJ_MAX * NJ_MAX], w[NJ_MAX], JJ = 0.0, jmj = 0.0;
    for (int i = 0; i < n; i++) JJ += J[i] * J[i];
    for (int j = 0; j < n; j++) {
        for (int i = j; i < n; i++) {
            double s = MU(j, i);
            for (int l = 0; l < j; l++) s -= Lm[i * n + l] * Lm[j * n + l];
            if (i == j) { if (s <= 0.0) return 0.0; Lm[j * n + j] = sqrt(s); }
            else Lm[i * n + j] = s / Lm[j * n + j];
        }
    }
    for (int i = 0; i < n; i++) { /* w = L^-1 J, J M^-1 J^T = |w|^2 */
        double s = J[i];
        for (int l = 0; l < i; l++) s -= Lm[i * n + l] * w[l];
        w[i] = s / Lm[i * n + i];
        jmj += w[i] * w[i];
    }
    if (jmj <= 1e-12 || JJ < 1e-18) return 0.0;
    return 1.0 / jmj;
}

/* eq. 12 rows in (zdd, f) with qdd = pinv(J) zdd (qdd0 = 0, Jdot qd = 0): the number of rows, or -5 when
 * holding still is infeasible */
FC_WIDE static int joint_rows(const double *J, const double *M, int fortran, const double *hvec, const double *lims, int n,
                      double f_max, Row *rows) {
    const double *qdd_max = lims + 3 * n, *tau_max = lims + 4 * n;
    double c[NJ_MAX], Mc[NJ_MAX], JJ = 0.0;
    int m = 0;
    for (int i = 0; i < n; i++) JJ += J[i] * J[i];
    for (int j = 0; j < n; j++) c[j] = J[j] / JJ;
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int j = 0; j < n; j++) s += MU(i, j) * c[j];
        Mc[i] = s;
    }
#undef MU
    for (int j = 0; j < n; j++) rows[m++] = (Row){c[j], 0.0, qdd_max[j], CODE(K_ACC, j, 1)};
    for (int j = 0; j < n; j++) rows[m++] = (Row){-c[j], 0.0, qdd_max[j], CODE(K_ACC, j, 0)};
    for (int j = 0; j < n; j++) rows[m++] = (Row){Mc[j], J[j], tau_max[j] - hvec[j], CODE(K_TAU, j, 1)};
    for (int j = 0; j < n; j++) rows[m++] = (Row){-Mc[j], -J[j], tau_max[j] + hvec[j], CODE(K_TAU, j, 0)};
    rows[m++] = (Row){0.0, -1.0, 0.0, CODE(K_CONTACT, -1, 0)};
    if (!isnan(f_max)) rows[m++] = (Row){0.0, 1.0, f_max, CODE(K_FORCE, -1, 1)};
    double nmax = 0.0, nmin = INFINITY;
    for (int i = 0; i < m; i++) { double s = fabs(rows[i].a) + fabs(rows[i].b); nmax = fmax(nmax, s); nmin = fmin(nmin, s); }
    if (nmin <= 1e-12 * nmax) { /* a joint that moves with neither zdd nor f: 0 <= g, dropped when it holds */
        int w = 0;
        for (int i = 0; i < m; i++) {
            if (fabs(rows[i].a) + fabs(rows[i].b) > 1e-12 * nmax) rows[w++] = rows[i];
            else if (rows[i].g < 0.0) return -5;
        }
        m = w;
    }
    for (int i = 0; i < m; i++) if (rows[i].g < 0.0) return -5; /* holding still infeasible */
    return m;
}

/* eq. 5 and the prediction maps: the state responses to zd_1 (R0) and to x_1 = dt u_1 (R1), and the four
 * maps laid out (entry (i, j) = R0[i] for j = 0, R1[i - j + 1] for 1 <= j <= i + 1, else 0): Toeplitz */
FC_WIDE static void prediction(const double A[4], const double Bv[2], double k, double d, double dt, int h, double *R0,
                       double *R1, double *Zm, double *ZDm, double *ZDDm, double *Fm) {
    int n1 = h + 1;
    double z0 = 0.0, v0 = 1.0, z1 = 0.0, v1 = 0.0;
    R0[0] = z0; R0[n1] = v0; R1[0] = z1; R1[n1] = v1;
    for (int i = 0; i < h; i++) {
        double u1 = (i == 0) ? 1.0 / dt : 0.0;
        double nz0 = A[0] * z0 + A[1] * v0, nv0 = A[2] * z0 + A[3] * v0;
        double nz1 = A[0] * z1 + A[1] * v1 + Bv[0] * u1, nv1 = A[2] * z1 + A[3] * v1 + Bv[1] * u1;
        R0[2 * n1 + i] = (nv0 - v0) / dt; R1[2 * n1 + i] = (nv1 - v1) / dt; /* eq. 6 */
        R0[2 * n1 + h + i] = k * z0 + d * v0; R1[2 * n1 + h + i] = k * z1 + d * v1; /* eq. 2 */
        z0 = nz0; v0 = nv0; z1 = nz1; v1 = nv1;
        R0[i + 1] = z0; R0[n1 + i + 1] = v0; R1[i + 1] = z1; R1[n1 + i + 1] = v1;
    }
    double *maps[4] = {Zm, ZDm, ZDDm, Fm};
    int offs[4] = {0, n1, 2 * n1, 2 * n1 + h}, nr[4] = {n1, n1, h, h};
    for (int b = 0; b < 4; b++)
        for (int i = 0; i < nr[b]; i++) {
            double *row = maps[b] + (ptrdiff_t)i * n1;
            const double *r1 = R1 + offs[b] + i + 1; /* row[j] = R1[offs + i - j + 1] for j <= i + 1 */
            int top = i + 1 < h ? i + 1 : h;
            row[0] = R0[offs[b] + i];
            for (int j = 1; j <= top; j++) row[j] = r1[-j];
            for (int j = top + 1; j < n1; j++) row[j] = 0.0;
        }
}

/* rows of eq. 15 in y: z_2..z_{h+1} (+,-), zd_1..zd_h (+,-), the polygon per step, each scaled to unit norm
 * (with their structure in desc); a row without direction (|r| <= 1e-12 of the largest: f_1 = d zd_1 with
 * d = 0) is dropped when it holds. Returns the rows kept, or -4 for a contradiction (left to the reference). */
FC_WIDE static int eq15_rows(const Layout *L, double *out, long long *codes, const long long *pcodes, int e, int jv,
                     double z_max, double zd_min, double zd_max, int h) {
    int n1 = h + 1, nrows = 4 * h + e * h, row = 0;
    const double *Zm = out + L->Z, *ZDm = out + L->ZD, *ZDDm = out + L->ZDD, *Fm = out + L->F, *tl = out + L->tlast;
    const double *P = out + L->poly + 2 * e, *p = out + L->poly + 4 * e;
    double *G = out + L->G, *hv = out + L->hv, *desc = out + L->desc, *nrm = out + L->lam, norms_max = 0.0;
    for (int grp = 0; grp < 2; grp++) {
        const double *base = grp == 0 ? Zm + n1 : ZDm; /* z_2.. rows, zd_1.. rows */
        for (int i = 0; i < h; i++) {
            const double *rx = base + (ptrdiff_t)i * n1;
            double *gp = G + (ptrdiff_t)(row + i) * h, *gm = G + (ptrdiff_t)(row + h + i) * h, s2 = 0.0;
            for (int j = 0; j < h; j++) { double v = rx[j] + rx[h] * tl[j]; gp[j] = v; gm[j] = -v; s2 += v * v; }
            nrm[row + i] = nrm[row + h + i] = sqrt(s2);
            double *dp = desc + 4 * (ptrdiff_t)(row + i), *dm = desc + 4 * (ptrdiff_t)(row + h + i);
            dp[0] = dm[0] = dp[1] = dm[1] = grp == 0 ? i + 1 : n1 + i; dp[2] = 1.0; dm[2] = -1.0; dp[3] = dm[3] = 0.0;
            if (grp == 0) { hv[row + i] = z_max; hv[row + h + i] = 0.0; codes[row + i] = CODE(K_PEN, -1, 1); codes[row + h + i] = CODE(K_CONTACT, -1, 0); }
            else { hv[row + i] = zd_max; hv[row + h + i] = -zd_min; codes[row + i] = CODE(K_VEL, jv, 1); codes[row + h + i] = CODE(K_VEL, jv, 0); }
        }
        row += 2 * h;
    }
    for (int i = 0; i < h; i++) {
        const double *rz = ZDDm + (ptrdiff_t)i * n1, *rf = Fm + (ptrdiff_t)i * n1;
        for (int q = 0; q < e; q++, row++) {
            double pa = P[2 * q], pb = P[2 * q + 1], s2 = 0.0, *gr = G + (ptrdiff_t)row * h;
            double last = pa * rz[h] + pb * rf[h], *dr = desc + 4 * (ptrdiff_t)row;
            for (int j = 0; j < h; j++) { double v = pa * rz[j] + pb * rf[j] + last * tl[j]; gr[j] = v; s2 += v * v; }
            nrm[row] = sqrt(s2);
            hv[row] = p[q];
            codes[row] = pcodes[q];
            dr[0] = 2 * n1 + i; dr[1] = 2 * n1 + h + i; dr[2] = pa; dr[3] = pb;
        }
    }
    for (int r = 0; r < nrows; r++) norms_max = fmax(norms_max, nrm[r]);
    int kept = 0;
    for (int r = 0; r < nrows; r++) {
        if (nrm[r] > 1e-12 * norms_max) {
            double *src = G + (ptrdiff_t)r * h, *dst = G + (ptrdiff_t)kept * h, inv = nrm[r];
            double *ds = desc + 4 * (ptrdiff_t)r, *dd = desc + 4 * (ptrdiff_t)kept;
            for (int j = 0; j < h; j++) dst[j] = src[j] / inv;
            hv[kept] = hv[r] / inv;
            codes[kept] = codes[r];
            dd[0] = ds[0]; dd[1] = ds[1]; dd[2] = ds[2] / inv; dd[3] = ds[3] / inv;
            kept++;
        } else if (hv[r] < -1e-12) {
            return -4;
        }
    }
    long long *ia = codes + L->rows_max + VERT_MAX, *ib = ia + L->rows_max;
    double *ca = out + L->coef, *cb = ca + L->rows_max;
    for (int r = 0; r < kept; r++) {
        const double *ds = desc + 4 * (ptrdiff_t)r;
        ia[r] = (long long)ds[0]; ib[r] = (long long)ds[1]; ca[r] = ds[2]; cb[r] = ds[3];
    }
    return kept;
}

/* secondary objective (impact.plan.mpc.secondary_objective) in y: 1 force, 2 effort; scaled to a unit
 * Hessian diagonal, with the reference's 1e-8 regularisation. Returns 0 when out of memory. */
FC_WIDE static int secondary_objective(const double *Fm, const double *tl, int secondary, double f_des, double dt, int h,
                               double *H, double *g) {
    int n1 = h + 1;
    double top = 0.0;
    if (secondary == 1) { /* Fy = F T: Fy[i][j] = F[i][j] + F[i][h] t_j */
        double *Fy = malloc(sizeof(double) * (size_t)h * h);
        if (!Fy) return 0;
        for (int i = 0; i < h; i++)
            for (int j = 0; j < h; j++) Fy[i * h + j] = Fm[(ptrdiff_t)i * n1 + j] + Fm[(ptrdiff_t)i * n1 + h] * tl[j];
        memset(H, 0, sizeof(double) * (size_t)h * h);
        memset(g, 0, sizeof(double) * h);
        for (int i = 0; i < h; i++) { /* H = 2 Fy' Fy (upper triangle), g = -2 f_des Fy' 1, row by row of Fy */
            const double *restrict fi = Fy + (ptrdiff_t)i * h;
            for (int r = 0; r < h; r++) {
                const double a = fi[r];
                double *restrict hr = H + (ptrdiff_t)r * h;
                g[r] += a;
                if (a == 0.0) continue; /* F is causal: Fy has zeros above its diagonal (adding 0 changes nothing) */
                for (int c2 = r; c2 < h; c2++) hr[c2] += a * fi[c2];
            }
        }
        for (int r = 0; r < h; r++) {
            g[r] *= -2.0 * f_des;
            for (int c2 = r; c2 < h; c2++) H[c2 * h + r] = H[r * h + c2] = 2.0 * H[r * h + c2];
        }
        free(Fy);
    } else { /* sum u_i^2, u_i = x_{i+1} / dt, x = T y */
        double wgt = 2.0 / (dt * dt);
        for (int r = 0; r < h; r++) {
            g[r] = 0.0;
            for (int c2 = r; c2 < h; c2++) {
                double t = (r == c2 && r >= 1 ? wgt : 0.0) + wgt * tl[r] * tl[c2];
                H[r * h + c2] = H[c2 * h + r] = t;
            }
        }
    }
    for (int r = 0; r < h; r++) top = fmax(top, fabs(H[r * h + r]));
    if (top == 0.0) top = 1.0;
    for (int r = 0; r < h * h; r++) H[r] /= top;
    for (int r = 0; r < h; r++) { g[r] /= top; H[r * h + r] += 1e-8; }
    return 1;
}

/* Returns the number of LP rows (> 0), or a negative code: -2 singular contact Jacobian, -3 ZOH branch not
 * handled, -4 a contradiction (a row without direction that fails), -5 holding still infeasible, -6 a polygon
 * the box-and-clip leaves to the careful construction, -7 a non-finite input, -99 out of memory.
 * lims: q_min, q_max, qd_max, qdd_max, tau_max (n each). */
FC_WIDE int fc_prepare(const double *J, const double *M, int m_fortran, const double *hvec, const double *lims, int n,
               double k, double d, double z_max, double dt, double f_max, double f_des, int secondary, int h,
               double *out, long long *codes) {
    Layout L = fc_layout(h);
    double *S = out + L.scal;
    long long *pcodes = codes + L.rows_max;
    const double *qd_max = lims + 2 * n;
    if (!(isfinite(k) && isfinite(d) && isfinite(z_max) && isfinite(dt) && dt > 0.0 && !isinf(f_max))) return -7;
    for (ptrdiff_t i = 0; i < (ptrdiff_t)n * n; i++) if (!isfinite(M[i])) return -7;
    for (int i = 0; i < n; i++)
        if (!(isfinite(J[i]) && isfinite(hvec[i]) && isfinite(lims[2 * n + i]) && isfinite(lims[3 * n + i]) &&
              isfinite(lims[4 * n + i])))
            return -7;
    double mass = effective_mass(J, M, m_fortran, n), JJ = 0.0;
    if (mass == 0.0) return -2;
    for (int i = 0; i < n; i++) JJ += J[i] * J[i];
    /* eq. 10, qd0 = 0: zd_max = min_j qd_max_j JJ / |J_j| (the first smallest) */
    int jv = 0;
    double best = INFINITY;
    for (int j = 0; j < n; j++) {
        double r = qd_max[j] * JJ / fmax(fabs(J[j]), 1e-300);
        if (r < best) { best = r; jv = j; }
    }
    double zd_min = -best, zd_max = best;
    Row rows[ROWS_MAX];
    int m = joint_rows(J, M, m_fortran, hvec, lims, n, f_max, rows);
    if (m < 0) return m;
    double V[2 * VERT_MAX], P[2 * VERT_MAX], p[VERT_MAX];
    int e = direct_polygon(rows, m, V, pcodes, P, p, S + S_SCALE0);
    if (e < 3) return -6;
    double *poly = out + L.poly;
    memcpy(poly, V, sizeof(double) * 2 * e); memcpy(poly + 2 * e, P, sizeof(double) * 2 * e);
    memcpy(poly + 4 * e, p, sizeof(double) * e);
    double A[4], Bv[2];
    if (!zoh(k, d, mass, dt, A, Bv)) return -3;
    double *R0 = out + L.resp, *R1 = R0 + 4 * (ptrdiff_t)h + 2, *ZDm = out + L.ZD, *Fm = out + L.F;
    prediction(A, Bv, k, d, dt, h, R0, R1, out + L.Z, ZDm, out + L.ZDD, Fm);
    double *dyn = out + L.dyn;
    memcpy(dyn, A, sizeof A); dyn[4] = Bv[0]; dyn[5] = Bv[1]; dyn[6] = k; dyn[7] = d; dyn[8] = dt;
    /* terminal zd_{h+1} = a.x = 0 solved for the last input: x_h = t.y, t = -a[:h] / a_h */
    double *tl = out + L.tlast, *a = ZDm + (ptrdiff_t)h * (h + 1);
    if (a[h] == 0.0) return -4;
    for (int j = 0; j < h; j++) tl[j] = -a[j] / a[h];
    int nrows = eq15_rows(&L, out, codes, pcodes, e, jv, z_max, zd_min, zd_max, h);
    if (nrows < 0) return nrows;
    if (secondary && !secondary_objective(Fm, tl, secondary, f_des, dt, h, out + L.H, out + L.g)) return -99;
    S[S_ZDMIN] = zd_min; S[S_ZDMAX] = zd_max; S[S_JLO] = jv; S[S_JHI] = jv; S[S_MASS] = mass;
    S[S_NEDGES] = e; S[S_NROWS] = nrows;
    return nrows;
}

void fc_structure(const double *out, const long long *codes, int h, int rows, Structure *S) {
    Layout L = fc_layout(h);
    S->ia = codes + L.rows_max + VERT_MAX; S->ib = S->ia + L.rows_max;
    S->ca = out + L.coef; S->cb = S->ca + L.rows_max;
    S->h = h; S->m = rows;
    S->dyn = out + L.dyn;
    S->tl = out + L.tlast;
}

/* the trajectory s of x = T d by the ZOH recursion (eq. 5; about 10 h operations instead of rows x h):
 * z_1..z_{h+1}, zd_1..zd_{h+1}, zdd_1..zdd_h, f_1..f_h (4 h + 2 doubles) */
FC_WIDE void fc_states(const Structure *S, const double *d, double *s) {
    int h = S->h, n1 = h + 1;
    const double *D = S->dyn, a0 = D[0], a1 = D[1], a2 = D[2], a3 = D[3], b0 = D[4], b1 = D[5];
    const double k = D[6], c = D[7], rdt = 1.0 / D[8]; /* (products by 1/dt: these sums only steer the pivots
                                                           and the QP's choice of rows; every answer is checked
                                                           on the rows of G themselves) */
    double *z = s, *v = s + n1, *acc = s + 2 * n1, *f = acc + h;
    double x_last = fc_dot(S->tl, d, h);
    z[0] = 0.0; v[0] = d[0];
    for (int i = 0; i < h; i++) {
        double u = (i + 1 < h ? d[i + 1] : x_last) * rdt;
        z[i + 1] = a0 * z[i] + a1 * v[i] + b0 * u;
        v[i + 1] = a2 * z[i] + a3 * v[i] + b1 * u;
    }
    for (int i = 0; i < h; i++) {
        acc[i] = (v[i + 1] - v[i]) * rdt; /* eq. 6 */
        f[i] = k * z[i] + c * v[i];       /* eq. 2 */
    }
}

/* Gd = G d for every row by the structure: the states of d, then two multiplications per row (fc_row_at).
 * scratch: 4 h + 3 doubles. */
FC_WIDE void fc_rows_times(const Structure *S, const double *d, double *Gd, double *scratch) {
    fc_states(S, d, scratch);
    const long long *ia = S->ia, *ib = S->ib;
    const double *ca = S->ca, *cb = S->cb, *s = scratch;
    for (int r = 0; r < S->m; r++) Gd[r] = ca[r] * s[ia[r]] + cb[r] * s[ib[r]];
}
