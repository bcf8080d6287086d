/* Compiled core of the planner's fast path (impact/plan/fast.py): one call per plan over caller-owned
 * float64/int64 buffers (the buffer protocol only, no numpy C API), in three parts:
 *   _fastcore_prepare.c  limits (eq. 10), joint rows and the direct polygon (eqs. 12-13, the box-and-clip
 *                        construction of impact.plan.polygon.direct_polygon), the exact ZOH (eq. 5), the
 *                        Toeplitz prediction maps, the normalised rows of eq. 15 in the reduced variables y
 *                        (terminal equality solved for the last input) and the secondary objective;
 *   _fastcore_lp.c       the LP max zd_1 by a dense primal simplex whose answer is certified (primal and
 *                        dual feasibility, stationarity, duality gap) before it is returned, and the
 *                        aggregation of its multipliers by limit (the binding limit);
 *   _fastcore_qp.c       the secondary QP by Goldfarb & Idnani's dual active-set method and its KKT check.
 * solve(...) runs them all and fills the output buffer (offsets from layout()); any case this core does not
 * handle exactly like the reference, or cannot certify, returns a negative code and the caller runs the
 * reference path. lp, qp, certify, kkt and trajectory expose the parts on their own (tests, fallbacks). */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>
#include <time.h>

#include "_fastcore.h"

/* item: 8 (float64 or int64); fortran: set to 1 for a Fortran-ordered 2-D buffer (else C order required) */
static int get_buffer(PyObject *o, Py_buffer *b, int writable, Py_ssize_t need, int *fortran) {
    int flags = (fortran ? PyBUF_ANY_CONTIGUOUS | PyBUF_STRIDES : PyBUF_C_CONTIGUOUS) | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, b, flags) < 0) return 0;
    if (b->itemsize != 8 || b->len < need * 8) {
        PyBuffer_Release(b);
        PyErr_SetString(PyExc_ValueError, "_fastcore: buffer of the wrong size or item type");
        return 0;
    }
    if (fortran) *fortran = b->ndim == 2 && b->shape[0] > 1 && b->strides[0] == 8;
    return 1;
}

static void release(Py_buffer *b, int n) { for (int i = 0; i < n; i++) PyBuffer_Release(&b[i]); }

static double seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* the plan's states and inputs from x (y plus the eliminated last input): t, z, zd, zdd, f, u */
FC_WIDE static void trajectory_of(double *out, const Layout *L, int h, double dt, const double *y) {
    int n1 = h + 1;
    double xt[4 * NJ_MAX + 2048], *T = out + L->traj;
    if (n1 > (int)(sizeof xt / sizeof xt[0])) return;
    memcpy(xt, y, sizeof(double) * h);
    xt[h] = fc_dot(out + L->tlast, y, h);
    for (int i = 0; i < n1; i++) {
        T[i] = i * dt;
        T[n1 + i] = fc_dot(out + L->Z + (ptrdiff_t)i * n1, xt, n1);
        T[2 * n1 + i] = fc_dot(out + L->ZD + (ptrdiff_t)i * n1, xt, n1);
    }
    for (int i = 0; i < h; i++) {
        T[3 * n1 + i] = fc_dot(out + L->ZDD + (ptrdiff_t)i * n1, xt, n1);
        T[3 * n1 + h + i] = fc_dot(out + L->F + (ptrdiff_t)i * n1, xt, n1);
        T[3 * n1 + 2 * h + i] = xt[i + 1] / dt;
    }
}

/* the LP, certified with rows kept to LP_FEAS_TOL (or feas_tol if smaller): by steepest edge (fewer steps),
 * else along Dantzig's path; iterations or the negative code of the last attempt */
static double lp_tolerance(double feas_tol) { return LP_FEAS_TOL < feas_tol ? LP_FEAS_TOL : feas_tol; }

static int certified_lp(const double *G, const double *hv, int m, int n, const Structure *S, double feas_tol,
                        double *y, double *lam, double *W, ptrdiff_t wlen) {
    double tol = lp_tolerance(feas_tol);
    int it = fc_lp(G, hv, m, n, S, 1, tol, y, lam, W, wlen);
    return it >= 0 ? it : fc_lp(G, hv, m, n, S, 0, tol, y, lam, W, wlen);
}

/* the whole plan after the model terms (see fast.py for the arguments); returns the LP rows (> 0) or a
 * negative code: -30 q outside its limits, -31 a normal without direction, -15/-16 no certificate (-16: the
 * tampered answer of a test), and those of fc_prepare and fc_lp */
static int plan(const double *q, const double *nrm, const double *J6, const double *M, int fortran,
                const double *nle, const double *lims, int n, const double *num, int secondary, int h, double *out,
                long long *codes, double *W, ptrdiff_t wlen) {
    double k = num[0], d = num[1], z_max = num[2], dt = num[3], f_max = num[4], f_des = num[5];
    double opt_tol = num[6], feas_tol = num[7], perturb = num[8], J[NJ_MAX];
    Layout L = fc_layout(h);
    double *S = out + L.scal, t0 = seconds();
    for (int i = 0; i < n; i++) if (!(q[i] >= lims[i] && q[i] <= lims[n + i])) return -30;
    double len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    if (!(isfinite(len) && len >= 1e-12)) return -31;
    for (int i = 0; i < n; i++) J[i] = (nrm[0] / len) * J6[i] + (nrm[1] / len) * J6[n + i] + (nrm[2] / len) * J6[2 * n + i];
    int rows = fc_prepare(J, M, fortran, nle, lims, n, k, d, z_max, dt, f_max, f_des, secondary, h, out, codes);
    if (rows <= 0) return rows < 0 ? rows : -8;
    double t1 = seconds(), *G = out + L.G, *hv = out + L.hv, *y = out + L.y, *lam = out + L.lam;
    Structure st;
    fc_structure(out, codes, h, rows, &st);
    int it = certified_lp(G, hv, rows, h, &st, feas_tol, y, lam, W, wlen);
    if (it < 0) return it;
    if (perturb != 0.0) { y[0] += perturb; if (!fc_lp_certify(G, hv, rows, h, y, lam, lp_tolerance(feas_tol))) return -16; }
    S[S_LPIT] = it;
    S[S_NBIND] = fc_binding(codes, lam, rows, out + L.bind, out + L.bind + L.rows_max);
    double t2 = seconds();
    const double *y_plan = y;
    S[S_QPOK] = 1.0;
    if (secondary) { /* the lexicographic step: -zd_1 <= -(v_max - opt_tol) below the LP's rows */
        double *x = out + L.x, *lamq = out + L.lamq, *floor = G + (ptrdiff_t)rows * h;
        memset(floor, 0, sizeof(double) * h);
        floor[0] = -1.0;
        hv[rows] = -(y[0] - opt_tol);
        double *first = out + L.first; /* the LP's binding rows and the floor: most of the QP's active set */
        for (int r = 0; r < rows; r++) first[r] = lam[r];
        first[rows] = 1.0;
        int qit = fc_qp(out + L.H, out + L.g, G, hv, rows + 1, h, &st, first, x, lamq, W, wlen);
        S[S_QPIT] = qit;
        S[S_QPOK] = qit >= 0 && fc_qp_kkt(out + L.H, out + L.g, G, hv, rows + 1, h, x, lamq, feas_tol);
        y_plan = x;
    }
    if (S[S_QPOK] != 0.0) trajectory_of(out, &L, h, dt, y_plan);
    S[S_T_PREPARE] = t1 - t0; S[S_T_LP] = t2 - t1; S[S_T_QP] = seconds() - t2;
    return rows;
}

/* solve(q, normal, J6, M, nle, lims, numbers, secondary, horizon, out, codes, work) -> rows or a negative code.
 * J6: the tool's 6 x n Jacobian (LOCAL_WORLD_ALIGNED, C order); M: CRBA's upper triangle (C or Fortran order);
 * lims: q_min, q_max, qd_max, qdd_max, tau_max; numbers: k, d, z_max, dt, f_max (NaN: none), f_des,
 * optimum tolerance, feasibility tolerance, perturbation of zd_1 before the certificate (tests; else 0). */
static PyObject *solve(PyObject *self, PyObject *args) {
    PyObject *o[10];
    int secondary, h;
    if (!PyArg_ParseTuple(args, "OOOOOOOiiOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &secondary, &h,
                          &o[7], &o[8], &o[9]))
        return NULL;
    if (h < 1 || h > 2000) { PyErr_SetString(PyExc_ValueError, "_fastcore.solve: horizon"); return NULL; }
    Py_buffer b[10];
    if (!get_buffer(o[0], &b[0], 0, 1, NULL)) return NULL;
    Py_ssize_t n = b[0].len / 8;
    if (n > NJ_MAX) { release(b, 1); PyErr_SetString(PyExc_ValueError, "_fastcore.solve: too many joints"); return NULL; }
    Layout L = fc_layout(h);
    Py_ssize_t need[10] = {n, 3, 6 * n, n * n, n, 5 * n, 9, L.total, L.codes_total, L.work};
    int fortran = 0, got = 1;
    for (; got < 10; got++)
        if (!get_buffer(o[got], &b[got], got >= 7, need[got], got == 3 ? &fortran : NULL)) break;
    if (got < 10) { release(b, got); return NULL; }
    int rc = plan(b[0].buf, b[1].buf, b[2].buf, b[3].buf, fortran, b[4].buf, b[5].buf, (int)n, b[6].buf, secondary,
                  h, b[7].buf, b[8].buf, b[9].buf, b[9].len / 8);
    release(b, 10);
    if (rc == -99) return PyErr_NoMemory();
    return PyLong_FromLong(rc);
}

/* parse (G, hv, m, n, ...) and acquire G (m x n) and hv (m) plus the rest: sizes[i] doubles, writable[i] */
static int matrices(PyObject **objs, int count, const Py_ssize_t *sizes, const int *writable, Py_buffer *b) {
    for (int i = 0; i < count; i++)
        if (!get_buffer(objs[i], &b[i], writable[i], sizes[i], NULL)) { release(b, i); return 0; }
    return 1;
}

/* lp(G, hv, m, n, y, lam, work, feas_tol) -> iterations or a negative code (as solve's LP, rows one by one) */
static PyObject *lp(PyObject *self, PyObject *args) {
    PyObject *o[5];
    int m, n;
    double tol;
    if (!PyArg_ParseTuple(args, "OOiiOOOd", &o[0], &o[1], &m, &n, &o[2], &o[3], &o[4], &tol)) return NULL;
    if (m < 1 || n < 1) { PyErr_SetString(PyExc_ValueError, "_fastcore.lp: sizes"); return NULL; }
    Py_buffer b[5];
    Py_ssize_t sizes[5] = {(Py_ssize_t)m * n, m, n, m, 1};
    int writable[5] = {0, 0, 1, 1, 1};
    if (!matrices(o, 5, sizes, writable, b)) return NULL;
    int rc = certified_lp(b[0].buf, b[1].buf, m, n, NULL, tol, b[2].buf, b[3].buf, b[4].buf, b[4].len / 8);
    release(b, 5);
    return PyLong_FromLong(rc);
}

/* qp(H, g, G, hv, m, n, x, lam, work) -> iterations or a negative code (fc_qp) */
static PyObject *qp(PyObject *self, PyObject *args) {
    PyObject *o[7];
    int m, n;
    if (!PyArg_ParseTuple(args, "OOOOiiOOO", &o[0], &o[1], &o[2], &o[3], &m, &n, &o[4], &o[5], &o[6])) return NULL;
    if (m < 1 || n < 1) { PyErr_SetString(PyExc_ValueError, "_fastcore.qp: sizes"); return NULL; }
    Py_buffer b[7];
    Py_ssize_t sizes[7] = {(Py_ssize_t)n * n, n, (Py_ssize_t)m * n, m, n, m, 1};
    int writable[7] = {0, 0, 0, 0, 1, 1, 1};
    if (!matrices(o, 7, sizes, writable, b)) return NULL;
    int rc = fc_qp(b[0].buf, b[1].buf, b[2].buf, b[3].buf, m, n, NULL, NULL, b[4].buf, b[5].buf, b[6].buf,
                   b[6].len / 8);
    release(b, 7);
    return PyLong_FromLong(rc);
}

/* certify(G, hv, m, n, y, lam, feas_tol) -> bool (fc_lp_certify) */
static PyObject *certify(PyObject *self, PyObject *args) {
    PyObject *o[4];
    int m, n;
    double tol;
    if (!PyArg_ParseTuple(args, "OOiiOOd", &o[0], &o[1], &m, &n, &o[2], &o[3], &tol)) return NULL;
    if (m < 1 || n < 1) { PyErr_SetString(PyExc_ValueError, "_fastcore.certify: sizes"); return NULL; }
    Py_buffer b[4];
    Py_ssize_t sizes[4] = {(Py_ssize_t)m * n, m, n, m};
    int writable[4] = {0, 0, 0, 0};
    if (!matrices(o, 4, sizes, writable, b)) return NULL;
    int ok = fc_lp_certify(b[0].buf, b[1].buf, m, n, b[2].buf, b[3].buf, tol);
    release(b, 4);
    return PyBool_FromLong(ok);
}

/* kkt(H, g, G, hv, m, n, x, lam, feas_tol) -> bool (fc_qp_kkt) */
static PyObject *kkt(PyObject *self, PyObject *args) {
    PyObject *o[6];
    int m, n;
    double tol;
    if (!PyArg_ParseTuple(args, "OOOOiiOOd", &o[0], &o[1], &o[2], &o[3], &m, &n, &o[4], &o[5], &tol)) return NULL;
    if (m < 1 || n < 1) { PyErr_SetString(PyExc_ValueError, "_fastcore.kkt: sizes"); return NULL; }
    Py_buffer b[6];
    Py_ssize_t sizes[6] = {(Py_ssize_t)n * n, n, (Py_ssize_t)m * n, m, n, m};
    int writable[6] = {0, 0, 0, 0, 0, 0};
    if (!matrices(o, 6, sizes, writable, b)) return NULL;
    int ok = fc_qp_kkt(b[0].buf, b[1].buf, b[2].buf, b[3].buf, m, n, b[4].buf, b[5].buf, tol);
    release(b, 6);
    return PyBool_FromLong(ok);
}

/* trajectory(x, horizon, dt, out): the trajectory block of out from a plan x (y variables) */
static PyObject *trajectory(PyObject *self, PyObject *args) {
    PyObject *o[2];
    int h;
    double dt;
    if (!PyArg_ParseTuple(args, "OidO", &o[0], &h, &dt, &o[1])) return NULL;
    if (h < 1 || h > 2000) { PyErr_SetString(PyExc_ValueError, "_fastcore.trajectory: horizon"); return NULL; }
    Layout L = fc_layout(h);
    Py_buffer b[2];
    Py_ssize_t sizes[2] = {h, L.total};
    int writable[2] = {0, 1};
    if (!matrices(o, 2, sizes, writable, b)) return NULL;
    trajectory_of(b[1].buf, &L, h, dt, b[0].buf);
    release(b, 2);
    Py_RETURN_NONE;
}

static PyObject *layout(PyObject *self, PyObject *args) {
    int h;
    if (!PyArg_ParseTuple(args, "i", &h)) return NULL;
    Layout L = fc_layout(h);
    return Py_BuildValue("{s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n,s:n}",
                         "scal", L.scal, "poly", L.poly, "Z", L.Z, "ZD", L.ZD, "ZDD", L.ZDD, "F", L.F, "tlast", L.tlast,
                         "G", L.G, "hv", L.hv, "H", L.H, "g", L.g, "y", L.y, "lam", L.lam, "x", L.x, "lamq", L.lamq,
                         "traj", L.traj, "bind", L.bind, "total", L.total, "rows_max", L.rows_max, "codes_total",
                         L.codes_total, "work", L.work, "vert_max", (Py_ssize_t)VERT_MAX);
}

static PyMethodDef methods[] = {
    {"solve", solve, METH_VARARGS, "Limits, polygon, LP (certified), binding, secondary QP, trajectory (fast.py)."},
    {"lp", lp, METH_VARARGS, "max y_0 s.t. G y <= hv by a dense primal simplex, certified (see fast.py)."},
    {"qp", qp, METH_VARARGS, "min 1/2 x'Hx + g'x s.t. G x <= hv by Goldfarb-Idnani (see fast.py)."},
    {"certify", certify, METH_VARARGS, "Whether (y, lam) is certified optimal for max y_0 s.t. G y <= hv."},
    {"kkt", kkt, METH_VARARGS, "Whether (x, lam) satisfies the QP's KKT conditions."},
    {"trajectory", trajectory, METH_VARARGS, "The trajectory block of the output buffer from a plan."},
    {"layout", layout, METH_VARARGS, "Offsets of the output buffer for a horizon."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fastcore", NULL, -1, methods};

PyMODINIT_FUNC PyInit__fastcore(void) { return PyModule_Create(&module); }
