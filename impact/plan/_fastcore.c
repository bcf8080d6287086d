/* Compiled core of the planner's fast path (impact/plan/fast.py): eqs. 10, 12-13 and 15 for one
 * configuration and material, with the structure of the problem (one contact direction, a 2-D
 * polygon, two states, time-invariant maps) written out as plain loops.
 *
 * prepare(...) fills caller-owned float64/int64 buffers (no numpy C API: the buffer protocol only):
 *   velocity bounds (eq. 10, closed form for qd0 = 0), joint rows and the direct polygon
 *   (eqs. 12-13: the same box-and-clip construction as impact.plan.polygon.direct_polygon),
 *   the exact ZOH model, the Toeplitz prediction maps and the normalised rows of eq. 15 in the
 *   reduced variables y (terminal equality solved for the last input), the secondary objective.
 * lp(...) maximises y_0 over G y <= hv by a dense primal simplex on the inequality form
 *   (explicit basis inverse, Dantzig pricing, Bland's rule after degenerate steps) and returns
 *   the vertex and its multipliers; the Python side certifies the answer (primal feasibility,
 *   dual feasibility, duality gap) and falls back to the reference path when it cannot.
 * qp(...) solves the secondary QP by Goldfarb & Idnani's dual active-set method; the Python side
 *   checks its KKT conditions and otherwise solves the QP with DAQP, as the reference does.
 * Any case this core does not handle exactly like the reference returns a negative code:
 * the caller then runs the reference path. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#define NJ_MAX 16
#define ROWS_MAX (4 * NJ_MAX + 2)
#define VERT_MAX (ROWS_MAX + 8)

/* output layout (float64 offsets), shared with fast.py through layout() */
enum { S_ZDMIN, S_ZDMAX, S_JLO, S_JHI, S_MASS, S_NEDGES, S_SCALE0, S_SCALE1, S_NROWS, S_COUNT = 16 };

typedef struct {
    Py_ssize_t scal, verts, P, p, Z, ZD, ZDD, F, tlast, G, hv, H, g, total;
} Layout;

static Layout layout_of(int h) {
    Layout L;
    Py_ssize_t o = 0, n1 = h + 1, rows = 4 * (Py_ssize_t)h + (Py_ssize_t)VERT_MAX * h + 1;
    L.scal = o; o += S_COUNT;
    L.verts = o; o += 2 * VERT_MAX;
    L.P = o; o += 2 * VERT_MAX;
    L.p = o; o += VERT_MAX;
    L.Z = o; o += n1 * n1;
    L.ZD = o; o += n1 * n1;
    L.ZDD = o; o += h * n1;
    L.F = o; o += h * n1;
    L.tlast = o; o += h;
    L.G = o; o += rows * h;
    L.hv = o; o += rows;
    L.H = o; o += (Py_ssize_t)h * h;
    L.g = o; o += h;
    L.total = o;
    return L;
}

/* codes of impact.plan.binding.encode: kind*1000 + 2*(joint+1) + (side > 0) */
#define CODE(kind, joint, up) ((long long)(kind) * 1000 + 2 * ((joint) + 1) + ((up) ? 1 : 0))
enum { K_PEN = 1, K_VEL = 2, K_TAU = 3, K_ACC = 4, K_FORCE = 5, K_CONTACT = 6 };


/* a . b with four independent partial sums (a summation order of its own: the hot loops are dot products,
 * and one running sum waits on the latency of every addition) */
static inline double dot(const double *a, const double *b, int n) {
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int j = 0;
    for (; j + 4 <= n; j += 4) { s0 += a[j] * b[j]; s1 += a[j + 1] * b[j + 1]; s2 += a[j + 2] * b[j + 2]; s3 += a[j + 3] * b[j + 3]; }
    for (; j < n; j++) s0 += a[j] * b[j];
    return (s0 + s1) + (s2 + s3);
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

static int get_buffer(PyObject *o, Py_buffer *b, int writable, Py_ssize_t need, Py_ssize_t item) {
    if (PyObject_GetBuffer(o, b, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0) return 0;
    if (b->itemsize != item || b->len < need * item) {
        PyBuffer_Release(b);
        PyErr_SetString(PyExc_ValueError, "_fastcore: buffer of the wrong size or item type");
        return 0;
    }
    return 1;
}

/* prepare(J, M, hvec, qd_max, qdd_max, tau_max, k, d, z_max, dt, f_max, f_des, secondary, horizon, out, codes)
 * returns the number of LP rows (> 0), or a negative code: -1 polygon left to the reference, -2 singular
 * contact Jacobian, -3 ZOH branch not handled, -4 a contradiction (a row without direction that fails),
 * -5 holding still infeasible, -6 a polygon the box-and-clip leaves to the careful construction,
 * -7 a non-finite input. */
static PyObject *prepare(PyObject *self, PyObject *args) {
    PyObject *oJ, *oM, *oh, *oqd, *oqdd, *otau, *oout, *ocodes;
    double k, d, z_max, dt, f_max, f_des;
    int secondary, h;
    if (!PyArg_ParseTuple(args, "OOOOOOddddddiiOO", &oJ, &oM, &oh, &oqd, &oqdd, &otau, &k, &d, &z_max, &dt, &f_max,
                          &f_des, &secondary, &h, &oout, &ocodes))
        return NULL;
    Py_buffer bJ, bM, bh, bqd, bqdd, btau, bout, bcodes;
    if (!get_buffer(oJ, &bJ, 0, 1, 8)) return NULL;
    Py_ssize_t n = bJ.len / 8;
    Layout L = layout_of(h);
    int got = 0, rc = 0;
    if (n > NJ_MAX || h < 1) { PyBuffer_Release(&bJ); PyErr_SetString(PyExc_ValueError, "_fastcore: sizes"); return NULL; }
    got += get_buffer(oM, &bM, 0, n * n, 8);
    if (got == 1) got += get_buffer(oh, &bh, 0, n, 8);
    if (got == 2) got += get_buffer(oqd, &bqd, 0, n, 8);
    if (got == 3) got += get_buffer(oqdd, &bqdd, 0, n, 8);
    if (got == 4) got += get_buffer(otau, &btau, 0, n, 8);
    if (got == 5) got += get_buffer(oout, &bout, 1, L.total, 8);
    if (got == 6) got += get_buffer(ocodes, &bcodes, 1, 4 * (Py_ssize_t)h + (Py_ssize_t)VERT_MAX * h + 1 + VERT_MAX, 8);
    if (got < 7) {
        Py_buffer *all[] = {&bM, &bh, &bqd, &bqdd, &btau, &bout, &bcodes};
        for (int i = 0; i < got; i++) PyBuffer_Release(all[i]);
        PyBuffer_Release(&bJ);
        return NULL;
    }
    const double *J = bJ.buf, *M = bM.buf, *hv7 = bh.buf, *qd_max = bqd.buf, *qdd_max = bqdd.buf, *tau_max = btau.buf;
    double *out = bout.buf, *S = out + L.scal;
    long long *codes = bcodes.buf, *pcodes = codes + 4 * (Py_ssize_t)h + (Py_ssize_t)VERT_MAX * h + 1;

    if (!(isfinite(k) && isfinite(d) && isfinite(z_max) && isfinite(dt) && dt > 0.0 && !isinf(f_max))) {
        rc = -7; /* the reference words the error (or the infeasibility) */
        goto done;
    }
    for (Py_ssize_t i = 0; i < n * n; i++) if (!isfinite(M[i])) { rc = -7; goto done; }
    for (Py_ssize_t i = 0; i < n; i++)
        if (!(isfinite(J[i]) && isfinite(hv7[i]) && isfinite(qd_max[i]) && isfinite(qdd_max[i]) && isfinite(tau_max[i]))) {
            rc = -7;
            goto done;
        }
    /* effective mass (J M^-1 J^T)^-1 by Cholesky of the symmetric M (upper triangle from CRBA) */
    double Lm[NJ_MAX * NJ_MAX], w[NJ_MAX], JJ = 0.0;
    for (int i = 0; i < n; i++) JJ += J[i] * J[i];
    for (int j = 0; j < n; j++) {
        for (int i = j; i < n; i++) {
            double s = M[j * n + i]; /* M[j][i], j <= i: the upper triangle */
            for (int l = 0; l < j; l++) s -= Lm[i * n + l] * Lm[j * n + l];
            if (i == j) { if (s <= 0.0) { rc = -2; goto done; } Lm[j * n + j] = sqrt(s); }
            else Lm[i * n + j] = s / Lm[j * n + j];
        }
    }
    double jmj = 0.0;
    for (int i = 0; i < n; i++) { /* w = L^-1 J, J M^-1 J^T = |w|^2 */
        double s = J[i];
        for (int l = 0; l < i; l++) s -= Lm[i * n + l] * w[l];
        w[i] = s / Lm[i * n + i];
        jmj += w[i] * w[i];
    }
    if (jmj <= 1e-12 || JJ < 1e-18) { rc = -2; goto done; }
    double mass = 1.0 / jmj;

    /* eq. 10, qd0 = 0: zd_max = min_j qd_max_j JJ / |J_j| (the first smallest) */
    int jv = 0;
    double best = INFINITY;
    for (int j = 0; j < n; j++) {
        double r = qd_max[j] * JJ / fmax(fabs(J[j]), 1e-300);
        if (r < best) { best = r; jv = j; }
    }
    double zd_min = -best, zd_max = best;

    /* eq. 12 rows in (zdd, f) with qdd = pinv(J) zdd (qdd0 = 0, Jdot qd = 0) */
    Row rows[ROWS_MAX];
    int m = 0;
    double c[NJ_MAX], Mc[NJ_MAX];
    for (int j = 0; j < n; j++) c[j] = J[j] / JJ;
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int j = 0; j < n; j++) s += (j >= i ? M[i * n + j] : M[j * n + i]) * c[j];
        Mc[i] = s;
    }
    for (int j = 0; j < n; j++) rows[m++] = (Row){c[j], 0.0, qdd_max[j], CODE(K_ACC, j, 1)};
    for (int j = 0; j < n; j++) rows[m++] = (Row){-c[j], 0.0, qdd_max[j], CODE(K_ACC, j, 0)};
    for (int j = 0; j < n; j++) rows[m++] = (Row){Mc[j], J[j], tau_max[j] - hv7[j], CODE(K_TAU, j, 1)};
    for (int j = 0; j < n; j++) rows[m++] = (Row){-Mc[j], -J[j], tau_max[j] + hv7[j], CODE(K_TAU, j, 0)};
    rows[m++] = (Row){0.0, -1.0, 0.0, CODE(K_CONTACT, -1, 0)};
    if (!isnan(f_max)) rows[m++] = (Row){0.0, 1.0, f_max, CODE(K_FORCE, -1, 1)};
    double nmax = 0.0, nmin = INFINITY;
    for (int i = 0; i < m; i++) { double s = fabs(rows[i].a) + fabs(rows[i].b); nmax = fmax(nmax, s); nmin = fmin(nmin, s); }
    if (nmin <= 1e-12 * nmax) { /* a joint that moves with neither zdd nor f: 0 <= g, dropped when it holds */
        int w = 0;
        for (int i = 0; i < m; i++) {
            if (fabs(rows[i].a) + fabs(rows[i].b) > 1e-12 * nmax) rows[w++] = rows[i];
            else if (rows[i].g < 0.0) { rc = -5; goto done; }
        }
        m = w;
    }
    for (int i = 0; i < m; i++) if (rows[i].g < 0.0) { rc = -5; goto done; } /* holding still infeasible */

    double *V = out + L.verts, *P = out + L.P, *p = out + L.p;
    int e = direct_polygon(rows, m, V, pcodes, P, p, S + S_SCALE0);
    if (e < 3) { rc = -6; goto done; }

    /* eq. 5 and the prediction maps: responses to zd_1 and to x_1 = dt u_1, Toeplitz in the inputs */
    double A[4], Bv[2];
    if (!zoh(k, d, mass, dt, A, Bv)) { rc = -3; goto done; }
    int n1 = h + 1;
    double r0[4 * 512 + 2], r1[4 * 512 + 2];
    double *R0 = r0, *R1 = r1, *heap = NULL;
    if (h > 512) {
        heap = PyMem_Malloc(sizeof(double) * 2 * (4 * (size_t)h + 2));
        if (!heap) { rc = -99; goto done; }
        R0 = heap; R1 = heap + 4 * (size_t)h + 2;
    }
    { /* state responses: s = [z, zd] for columns (zd_1, x_1) */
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
    }
    double *Zm = out + L.Z, *ZDm = out + L.ZD, *ZDDm = out + L.ZDD, *Fm = out + L.F;
    { /* lay out the four maps: entry (i, j) = r0[i] for j = 0, r1[i - j + 1] for 1 <= j <= i + 1, else 0 */
        double *maps[4] = {Zm, ZDm, ZDDm, Fm};
        int offs[4] = {0, n1, 2 * n1, 2 * n1 + h}, nr[4] = {n1, n1, h, h};
        for (int b = 0; b < 4; b++)
            for (int i = 0; i < nr[b]; i++) {
                double *row = maps[b] + (Py_ssize_t)i * n1;
                row[0] = R0[offs[b] + i];
                for (int j = 1; j < n1; j++) row[j] = (i - (j - 1) >= 0) ? R1[offs[b] + i - (j - 1)] : 0.0;
            }
    }
    if (heap) PyMem_Free(heap);
    /* terminal zd_{h+1} = a.x = 0 solved for the last input: x_h = t.y, t = -a[:h] / a_h */
    double *tl = out + L.tlast, *a = ZDm + (Py_ssize_t)h * n1;
    if (a[h] == 0.0) { rc = -4; goto done; }
    for (int j = 0; j < h; j++) tl[j] = -a[j] / a[h];
    /* rows of eq. 15 in y: z_2..z_{h+1} (+,-), zd_1..zd_h (+,-), the polygon per step; then each row is
     * scaled to unit norm, and a row without direction (|r| <= 1e-12 of the largest: f_1 = d zd_1 with d = 0)
     * is dropped when it holds (0 <= hv) - a contradiction is left to the reference path */
    double *G = out + L.G, *hv = out + L.hv;
    int nrows = 4 * h + e * h, row = 0;
    double *nrm = PyMem_Malloc(sizeof(double) * (size_t)nrows), norms_max = 0.0;
    if (!nrm) { rc = -99; goto done; }
    for (int grp = 0; grp < 2; grp++) {
        const double *base = grp == 0 ? Zm + n1 : ZDm; /* z_2.. rows, zd_1.. rows */
        for (int i = 0; i < h; i++) {
            const double *rx = base + (Py_ssize_t)i * n1;
            double *gp = G + (Py_ssize_t)(row + i) * h, *gm = G + (Py_ssize_t)(row + h + i) * h, s2 = 0.0;
            for (int j = 0; j < h; j++) { double v = rx[j] + rx[h] * tl[j]; gp[j] = v; gm[j] = -v; s2 += v * v; }
            nrm[row + i] = nrm[row + h + i] = sqrt(s2);
            if (grp == 0) { hv[row + i] = z_max; hv[row + h + i] = 0.0; codes[row + i] = CODE(K_PEN, -1, 1); codes[row + h + i] = CODE(K_CONTACT, -1, 0); }
            else { hv[row + i] = zd_max; hv[row + h + i] = -zd_min; codes[row + i] = CODE(K_VEL, jv, 1); codes[row + h + i] = CODE(K_VEL, jv, 0); }
        }
        row += 2 * h;
    }
    for (int i = 0; i < h; i++) {
        const double *rz = ZDDm + (Py_ssize_t)i * n1, *rf = Fm + (Py_ssize_t)i * n1;
        for (int q = 0; q < e; q++, row++) {
            double pa = P[2 * q], pb = P[2 * q + 1], s2 = 0.0, *gr = G + (Py_ssize_t)row * h;
            double last = pa * rz[h] + pb * rf[h];
            for (int j = 0; j < h; j++) { double v = pa * rz[j] + pb * rf[j] + last * tl[j]; gr[j] = v; s2 += v * v; }
            nrm[row] = sqrt(s2);
            hv[row] = p[q];
            codes[row] = pcodes[q];
        }
    }
    for (int r = 0; r < nrows; r++) norms_max = fmax(norms_max, nrm[r]);
    int kept = 0;
    for (int r = 0; r < nrows; r++) {
        if (nrm[r] > 1e-12 * norms_max) {
            double *src = G + (Py_ssize_t)r * h, *dst = G + (Py_ssize_t)kept * h, inv = nrm[r];
            for (int j = 0; j < h; j++) dst[j] = src[j] / inv;
            hv[kept] = hv[r] / inv;
            codes[kept] = codes[r];
            kept++;
        } else if (hv[r] < -1e-12) {
            PyMem_Free(nrm);
            rc = -4;
            goto done;
        }
    }
    PyMem_Free(nrm);
    nrows = kept;

    /* secondary objective (impact.plan.mpc.secondary_objective) in y: 1 force, 2 effort */
    if (secondary) {
        double *H = out + L.H, *g = out + L.g, top = 0.0;
        if (secondary == 1) { /* Fy = F T: Fy[i][j] = F[i][j] + F[i][h] t_j */
            double *Fy = PyMem_Malloc(sizeof(double) * (size_t)h * h);
            if (!Fy) { rc = -99; goto done; }
            for (int i = 0; i < h; i++)
                for (int j = 0; j < h; j++) Fy[i * h + j] = Fm[(Py_ssize_t)i * n1 + j] + Fm[(Py_ssize_t)i * n1 + h] * tl[j];
            for (int r = 0; r < h; r++) {
                double s = 0.0;
                for (int i = 0; i < h; i++) s += Fy[i * h + r];
                g[r] = -2.0 * f_des * s;
                for (int c2 = r; c2 < h; c2++) {
                    double t = 0.0;
                    for (int i = 0; i < h; i++) t += Fy[i * h + r] * Fy[i * h + c2];
                    H[r * h + c2] = H[c2 * h + r] = 2.0 * t;
                }
            }
            PyMem_Free(Fy);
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
    }
    S[S_ZDMIN] = zd_min; S[S_ZDMAX] = zd_max; S[S_JLO] = jv; S[S_JHI] = jv; S[S_MASS] = mass;
    S[S_NEDGES] = e; S[S_NROWS] = nrows;
    rc = nrows;
done:
    PyBuffer_Release(&bJ); PyBuffer_Release(&bM); PyBuffer_Release(&bh); PyBuffer_Release(&bqd);
    PyBuffer_Release(&bqdd); PyBuffer_Release(&btau); PyBuffer_Release(&bout); PyBuffer_Release(&bcodes);
    if (rc == -99) return PyErr_NoMemory();
    return PyLong_FromLong(rc);
}



/* B^-1 of the basis (rows: G[basis[i]] or the unit row e_k) by Gauss-Jordan with partial pivoting,
 * stored by columns in BT; then y = B^-1 b (b: hv on real rows, the current y_k on artificial ones).
 * Returns 0 for a (numerically) singular basis. scratch: 2 n^2 + n doubles. */
static int refactor(const double *G, const double *hv, const double *basis, int n, double *BT, double *y,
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

/* lp(G, hv, m, n, y, lam, work) -> iterations (>= 0) or a negative code (-10 unbounded, -11 iteration
 * limit, -12 the origin is not feasible, -13 work buffer too small).
 * max y_0 s.t. G y <= hv (G: m x n, row-major). Primal simplex on the inequality form from y = 0: the
 * basis holds n rows, real rows of G or "artificial" unit rows e_k (free multipliers, which leave first);
 * BT stores the basis inverse by columns (BT[j] = column j of B^-1), so that the multipliers of the
 * objective e_0 are BT[i][0]. lam (m) receives the multipliers of the final basis (0 off the basis). */
static PyObject *lp(PyObject *self, PyObject *args) {
    PyObject *oG, *ohv, *oy, *olam, *owork;
    int m, n;
    if (!PyArg_ParseTuple(args, "OOiiOOO", &oG, &ohv, &m, &n, &oy, &olam, &owork)) return NULL;
    Py_buffer bG, bhv, by, blam, bw;
    if (m < 1 || n < 1) { PyErr_SetString(PyExc_ValueError, "_fastcore.lp: sizes"); return NULL; }
    if (!get_buffer(oG, &bG, 0, (Py_ssize_t)m * n, 8)) return NULL;
    if (!get_buffer(ohv, &bhv, 0, m, 8)) { PyBuffer_Release(&bG); return NULL; }
    if (!get_buffer(oy, &by, 1, n, 8)) { PyBuffer_Release(&bG); PyBuffer_Release(&bhv); return NULL; }
    if (!get_buffer(olam, &blam, 1, m, 8)) { PyBuffer_Release(&bG); PyBuffer_Release(&bhv); PyBuffer_Release(&by); return NULL; }
    if (!get_buffer(owork, &bw, 1, 1, 8)) {
        PyBuffer_Release(&bG); PyBuffer_Release(&bhv); PyBuffer_Release(&by); PyBuffer_Release(&blam); return NULL;
    }
    const double *G = bG.buf, *hv = bhv.buf;
    double *y = by.buf, *lam = blam.buf, *W = bw.buf;
    long rc = 0;
    Py_ssize_t need = 3 * (Py_ssize_t)n * n + 2 * (Py_ssize_t)m + 2 * n + (Py_ssize_t)m + 2 * n;
    if (bw.len / 8 < need) { rc = -13; goto out; }
    double *BT = W, *slack = BT + (Py_ssize_t)n * n, *Gd = slack + m, *d = Gd + m, *alpha = d + n;
    double *inb = alpha + n; /* basis position + 1 of each real row (0: not basic), as doubles */
    double *basis = inb + m;  /* >= 0: real row; < 0: artificial -1 - k */
    double *scratch = basis + n;
    memset(BT, 0, sizeof(double) * (size_t)n * n);
    for (int j = 0; j < n; j++) { BT[(Py_ssize_t)j * n + j] = 1.0; basis[j] = -1.0 - j; y[j] = 0.0; }
    for (int r = 0; r < m; r++) {
        if (hv[r] < -1e-12) { rc = -12; goto out; }
        slack[r] = hv[r] > 0.0 ? hv[r] : 0.0;
        inb[r] = 0.0;
    }
    const double eps_d = 1e-11, eps_p = 1e-9, harris = 1e-9;
    int bland = 0, degenerate = 0, it, fresh = 1, since = 0, restarts = 0;
    const int max_it = 20 * (m + n);
    for (it = 0; it < max_it; it++) {
        if (since >= 32) { /* refactor: drift of the product-form updates */
            if (!refactor(G, hv, basis, n, BT, y, scratch)) { rc = -14; goto out; }
            for (int r = 0; r < m; r++) {
                double sr = hv[r] - dot(G + (Py_ssize_t)r * n, y, n);
                slack[r] = inb[r] != 0.0 ? 0.0 : sr;
            }
            since = 0; fresh = 1;
        }
        /* pricing: artificial rows with a nonzero multiplier first, then real rows with a negative one */
        int sel = -1;
        double score = 0.0;
        for (int i = 0; i < n; i++) {
            double l = BT[(Py_ssize_t)i * n];
            int art = basis[i] < 0.0;
            double sc = art ? fabs(l) : -l;
            if (sc <= eps_d) continue;
            if (art) sc += 1e6; /* artificial rows leave before real ones */
            if (bland) {
                double key = art ? -1e9 + i : basis[i];
                if (sel < 0 || key < score) { sel = i; score = key; }
            } else if (sc > score) { sel = i; score = sc; }
        }
        if (sel < 0) { /* optimal on these factors: confirm on fresh ones */
            if (fresh || restarts > 3) break;
            since = 32; restarts++; it--;
            continue;
        }
        double l = BT[(Py_ssize_t)sel * n];
        double sigma = basis[sel] < 0.0 ? (l > 0.0 ? 1.0 : -1.0) : -1.0;
        const double *col = BT + (Py_ssize_t)sel * n;
        for (int j = 0; j < n; j++) d[j] = sigma * col[j];
        /* Harris's two-pass ratio test over the rows off the basis: the largest step allowed when each row
         * may be passed by the tolerance, then among the rows that block within it the largest pivot */
        double tmax = INFINITY;
        for (int r = 0; r < m; r++) {
            if (inb[r] != 0.0) { Gd[r] = 0.0; continue; }
            double s2 = dot(G + (Py_ssize_t)r * n, d, n);
            Gd[r] = s2;
            if (s2 > eps_p) { double t = (fmax(slack[r], 0.0) + harris) / s2; if (t < tmax) tmax = t; }
        }
        if (!isfinite(tmax)) { rc = -10; goto out; }
        int enter = -1;
        double smax = 0.0, tmin = INFINITY;
        for (int r = 0; r < m; r++) {
            if (inb[r] != 0.0 || Gd[r] <= eps_p) continue;
            double t = fmax(slack[r], 0.0) / Gd[r];
            if (t > tmax) continue;
            if (bland ? (enter < 0 || t < tmin - 1e-15) : Gd[r] > smax) { smax = Gd[r]; tmin = t; enter = r; }
        }
        if (enter < 0) { rc = -10; goto out; }
        double t = fmax(slack[enter], 0.0) / Gd[enter];
        for (int j = 0; j < n; j++) y[j] += t * d[j];
        for (int r = 0; r < m; r++) if (inb[r] == 0.0) slack[r] -= t * Gd[r];
        slack[enter] = 0.0;
        if (basis[sel] >= 0.0) { int lv = (int)basis[sel]; inb[lv] = 0.0; slack[lv] = t; }
        /* basis row sel := G[enter]: alpha_j = G_enter . (column j of B^-1) */
        const double *ge = G + (Py_ssize_t)enter * n;
        for (int j = 0; j < n; j++) alpha[j] = dot(ge, BT + (Py_ssize_t)j * n, n);
        double piv = alpha[sel];
        if (fabs(piv) < 1e-12) { rc = -11; goto out; }
        double *cs = BT + (Py_ssize_t)sel * n;
        for (int q = 0; q < n; q++) cs[q] /= piv;
        for (int j = 0; j < n; j++) {
            if (j == sel || alpha[j] == 0.0) continue;
            double *cj = BT + (Py_ssize_t)j * n, a = alpha[j];
            for (int q = 0; q < n; q++) cj[q] -= a * cs[q];
        }
        basis[sel] = enter;
        inb[enter] = sel + 1.0;
        fresh = 0; since++;
        if (t <= 1e-14) { if (++degenerate > 50) bland = 1; } else degenerate = 0;
    }
    if (it >= max_it) { rc = -11; goto out; }
    if (!fresh && !refactor(G, hv, basis, n, BT, y, scratch)) { rc = -14; goto out; } /* polish y, multipliers */
    memset(lam, 0, sizeof(double) * m);
    for (int i = 0; i < n; i++) if (basis[i] >= 0.0) lam[(int)basis[i]] = BT[(Py_ssize_t)i * n];
    rc = it;
out:
    PyBuffer_Release(&bG); PyBuffer_Release(&bhv); PyBuffer_Release(&by); PyBuffer_Release(&blam); PyBuffer_Release(&bw);
    return PyLong_FromLong(rc);
}

/* qp(H, g, G, hv, m, n, x, lam, work) -> iterations (>= 0) or a negative code (-20 H not positive definite,
 * -21 infeasible, -22 iteration limit, -23 work buffer too small).
 * min 1/2 x'Hx + g'x s.t. G x <= hv by the dual active-set method of Goldfarb & Idnani (1983): from the
 * unconstrained minimum, the most violated row is added in turn (partial steps drop rows whose multiplier
 * would turn negative), with J = L^-T Q and the upper-triangular R of the active normals updated by Givens
 * rotations (H = L L^T). lam (m) receives the multipliers (0 off the active set). */
static PyObject *qp(PyObject *self, PyObject *args) {
    PyObject *oH, *og, *oG, *ohv, *ox, *olam, *owork;
    int m, n;
    if (!PyArg_ParseTuple(args, "OOOOiiOOO", &oH, &og, &oG, &ohv, &m, &n, &ox, &olam, &owork)) return NULL;
    if (m < 1 || n < 1) { PyErr_SetString(PyExc_ValueError, "_fastcore.qp: sizes"); return NULL; }
    Py_buffer b[7];
    PyObject *objs[7] = {oH, og, oG, ohv, ox, olam, owork};
    Py_ssize_t sizes[7] = {(Py_ssize_t)n * n, n, (Py_ssize_t)m * n, m, n, m, 1};
    int writable[7] = {0, 0, 0, 0, 1, 1, 1}, got = 0;
    for (; got < 7; got++) if (!get_buffer(objs[got], &b[got], writable[got], sizes[got], 8)) break;
    if (got < 7) { for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]); return NULL; }
    const double *H = b[0].buf, *g = b[1].buf, *G = b[2].buf, *hv = b[3].buf;
    double *x = b[4].buf, *lam = b[5].buf, *W = b[6].buf;
    long rc = 0;
    Py_ssize_t need = 3 * (Py_ssize_t)n * n + 4 * (Py_ssize_t)n + 4 * (Py_ssize_t)m + 2 * n;
    if (b[6].len / 8 < need) { rc = -23; goto out; }
    double *Lc = W, *J = Lc + (size_t)n * n, *R = J + (size_t)n * n, *d = R + (size_t)n * n, *z = d + n, *r = z + n;
    double *u = r + n, *slack = u + n, *act = slack + m; /* act: active set (row indices as doubles) */
    /* rows have unit norm, so a step t z moves every slack by at most t |z|: a row's slack is recomputed only
     * when its last exact value minus the distance moved since (moved - seen[i]) may be negative */
    double *seen = act + 2 * n, moved = 0.0, *inA = seen + m; /* inA[i] != 0: row i is active */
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
    for (int i = 0; i < m; i++) {
        const double *gi = G + (size_t)i * n;
        double s2 = hv[i];
        for (int j = 0; j < n; j++) s2 -= gi[j] * x[j];
        slack[i] = s2;
        seen[i] = 0.0;
        inA[i] = 0.0;
    }
    int q = 0, it = 0;
    const int max_it = 4 * (m + n);
    const double viol_tol = 1e-12;
    for (;;) {
        /* step 1: the most violated row off the active set */
        int p = -1;
        double worst = -viol_tol;
        for (int i = 0; i < m; i++) {
            if (slack[i] - (moved - seen[i]) >= -viol_tol) continue; /* cannot be violated */
            if (seen[i] != moved) {
                slack[i] = hv[i] - dot(G + (size_t)i * n, x, n);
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
            for (int j = 0; j < n; j++) d[j] = -dot(&JX(0, j), gp, n);
            /* z = J_2 d_2, r = R^-1 d_1 */
            double zz = 0.0;
            memset(z, 0, sizeof(double) * n);
            for (int j = q; j < n; j++) { const double dj = d[j], *cj = &JX(0, j); for (int i = 0; i < n; i++) z[i] += dj * cj[i]; }
            for (int i = 0; i < n; i++) zz -= z[i] * gp[i];
            for (int i = q - 1; i >= 0; i--) {
                double s2 = d[i];
                for (int j = i + 1; j < q; j++) s2 -= R[(size_t)i * n + j] * r[j];
                r[i] = s2 / R[(size_t)i * n + i];
            }
            int k = -1;
            double t1 = INFINITY, t2 = INFINITY;
            for (int a = 0; a < q; a++) if (r[a] > 0.0 && u[a] / r[a] < t1) { t1 = u[a] / r[a]; k = a; }
            double znorm = 0.0;
            for (int i = 0; i < n; i++) znorm = fmax(znorm, fabs(z[i]));
            if (znorm > 1e-14 && zz > 1e-300) t2 = -slack[p] / zz;
            double t = fmin(t1, t2);
            if (!isfinite(t)) { rc = -21; goto out; }
            if (isfinite(t2)) { /* primal and dual step */
                double zn = 0.0;
                for (int i = 0; i < n; i++) { x[i] += t * z[i]; zn += z[i] * z[i]; }
                moved += t * sqrt(zn) * (1.0 + 1e-12);
                slack[p] = hv[p] - dot(gp, x, n); /* the slack of p, exact */
                seen[p] = moved;
            }
            for (int a = 0; a < q; a++) u[a] -= t * r[a];
            up += t;
            if (t == t2) { /* full step: add p (Givens on d_2, applied to the columns of J) */
                for (int j = n - 1; j > q; j--) {
                    if (d[j] == 0.0) continue;
                    double rho = hypot(d[j - 1], d[j]), c = d[j - 1] / rho, sn = d[j] / rho;
                    for (int i = 0; i < n; i++) {
                        double a1 = JX(i, j - 1), a2 = JX(i, j);
                        JX(i, j - 1) = c * a1 + sn * a2;
                        JX(i, j) = -sn * a1 + c * a2;
                    }
                    d[j - 1] = rho; d[j] = 0.0;
                }
                for (int i = 0; i <= q; i++) R[(size_t)i * n + q] = d[i];
                if (fabs(d[q]) < 1e-14) { rc = -24; goto out; }
                act[q] = p; u[q] = up; inA[p] = 1.0; q++;
                break;
            }
            /* partial step: drop active row k (its multiplier reached 0), restore R by Givens */
            inA[(int)act[k]] = 0.0;
            for (int a = k; a < q - 1; a++) {
                act[a] = act[a + 1]; u[a] = u[a + 1];
                for (int i = 0; i <= a + 1; i++) R[(size_t)i * n + a] = R[(size_t)i * n + a + 1];
            }
            q--;
            for (int a = k; a < q; a++) { /* zero R[a+1][a] */
                double x1 = R[(size_t)a * n + a], x2 = R[(size_t)(a + 1) * n + a];
                if (x2 == 0.0) continue;
                double rho = hypot(x1, x2), c = x1 / rho, sn = x2 / rho;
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
        }
    }
#undef JX
    memset(lam, 0, sizeof(double) * m);
    for (int a = 0; a < q; a++) lam[(int)act[a]] = u[a];
    rc = it;
out:
    for (int i = 0; i < 7; i++) PyBuffer_Release(&b[i]);
    return PyLong_FromLong(rc);
}

static PyObject *layout(PyObject *self, PyObject *args) {
    int h;
    if (!PyArg_ParseTuple(args, "i", &h)) return NULL;
    Layout L = layout_of(h);
    return Py_BuildValue("{s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:i,s:i}", "scal", L.scal, "verts",
                         L.verts, "P", L.P, "p", L.p, "Z", L.Z, "ZD", L.ZD, "ZDD", L.ZDD, "F", L.F, "tlast", L.tlast,
                         "G", L.G, "hv", L.hv, "H", L.H, "g", L.g, "total", L.total, "vert_max", VERT_MAX,
                         "codes_total", 4 * h + VERT_MAX * h + 1 + VERT_MAX);
}

static PyMethodDef methods[] = {
    {"prepare", prepare, METH_VARARGS, "Limits, polygon and the rows of eq. 15 for one solve (see fast.py)."},
    {"lp", lp, METH_VARARGS, "max y_0 s.t. G y <= hv by a dense primal simplex (see fast.py)."},
    {"qp", qp, METH_VARARGS, "min 1/2 x'Hx + g'x s.t. G x <= hv by Goldfarb-Idnani (see fast.py)."},
    {"layout", layout, METH_VARARGS, "Offsets of the output buffer for a horizon."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fastcore", NULL, -1, methods};

PyMODINIT_FUNC PyInit__fastcore(void) { return PyModule_Create(&module); }
