/* Shared declarations of the planner's compiled core (see _fastcore.c for the module and its entry points).
 * Every function here works on caller-owned buffers of doubles; none allocates beyond small scratch. */
#ifndef IMPACT_FASTCORE_H
#define IMPACT_FASTCORE_H
#include <stddef.h>
#include <string.h>

#define NJ_MAX 16
#define ROWS_MAX (4 * NJ_MAX + 2)
#define VERT_MAX (ROWS_MAX + 8)

/* the scalar slots at the head of the output buffer (layout().scal) */
enum {
    S_ZDMIN, S_ZDMAX, S_JLO, S_JHI, S_MASS, S_NEDGES, S_SCALE0, S_SCALE1, S_NROWS,
    S_T_PREPARE, S_T_LP, S_T_QP, S_NBIND, S_QPOK, S_LPIT, S_QPIT, S_COUNT = 16
};

/* float64 offsets of the output buffer for a horizon h (fc_layout) */
typedef struct {
    ptrdiff_t scal, poly, Z, ZD, ZDD, F, tlast, G, hv, H, g, resp, dyn, desc, coef, first, y, lam, x, lamq, traj, bind, total;
    ptrdiff_t rows_max, codes_total, work;
} Layout;

/* the rows of eq. 15 by their structure: row r of G times d is ca_r s[ia_r] + cb_r s[ib_r], where s is the
 * trajectory (z_1..z_{h+1}, zd_1..zd_{h+1}, zdd_1..zdd_h, f_1..f_h) of the plan x = T d: the Toeplitz maps
 * Z, ZD, ZDD, F applied to x are one run of the ZOH recursion (eq. 5) */
typedef struct {
    int h, m;
    const double *dyn;  /* A (2 x 2, row-major), B (2), k, d, dt */
    const double *tl;   /* x_h = tl . y (terminal equality) */
    const long long *ia, *ib; /* per row: where in s */
    const double *ca, *cb;    /* per row: the coefficients (scaled with the row) */
} Structure;

/* FC_WIDE: the hot loops compiled twice, for AVX2 and for the baseline x86-64, the first chosen at load time
 * where the CPU has it (GCC's target_clones: ELF ifuncs, so glibc only). Contraction into fused multiply-adds is off for the
 * whole core (setup.py: -ffp-contract=off), so both clones give the same bits: the wider vectors only run the
 * same per-element multiplications and additions side by side (bench/plan.py measures the gain). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__GLIBC__) && !defined(FC_NO_CLONES)
#define FC_WIDE __attribute__((target_clones("avx2", "default")))
#else
#define FC_WIDE
#endif

Layout fc_layout(int h);
/* a . b with four independent partial sums (one running sum waits on the latency of every addition); the
 * sums s0..s3 run as two pairs of vector lanes where the compiler has vector types (the same multiplications
 * and additions in the same order per lane: the same bits as the scalar loop) */
#if defined(__GNUC__) && !defined(FC_SCALAR_DOT)
typedef double fc_v2 __attribute__((vector_size(16)));
static inline fc_v2 fc_load2(const double *p) { fc_v2 v; memcpy(&v, p, sizeof v); return v; }
static inline double fc_dot(const double *a, const double *b, int n) {
    fc_v2 s01 = {0.0, 0.0}, s23 = {0.0, 0.0};
    int j = 0;
    for (; j + 4 <= n; j += 4) {
        s01 += fc_load2(a + j) * fc_load2(b + j);
        s23 += fc_load2(a + j + 2) * fc_load2(b + j + 2);
    }
    double s0 = s01[0];
    for (; j < n; j++) s0 += a[j] * b[j];
    return (s0 + s01[1]) + (s23[0] + s23[1]);
}
#else
static inline double fc_dot(const double *a, const double *b, int n) {
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int j = 0;
    for (; j + 4 <= n; j += 4) { s0 += a[j] * b[j]; s1 += a[j + 1] * b[j + 1]; s2 += a[j + 2] * b[j + 2]; s3 += a[j + 3] * b[j + 3]; }
    for (; j < n; j++) s0 += a[j] * b[j];
    return (s0 + s1) + (s2 + s3);
}
#endif

/* limits, polygon, ZOH, maps, rows and the secondary objective: the number of rows (> 0) or a negative code */
int fc_prepare(const double *J, const double *M, int m_fortran, const double *hvec, const double *lims, int n,
               double k, double d, double z_max, double dt, double f_max, double f_des, int secondary, int h,
               double *out, long long *codes);
void fc_structure(const double *out, const long long *codes, int h, int rows, Structure *S);
void fc_rows_times(const Structure *S, const double *d, double *Gd, double *scratch);
void fc_states(const Structure *S, const double *d, double *s);
/* row r of G times d from the states s of d (fc_states) */
static inline double fc_row_at(const Structure *S, const double *s, int r) {
    return S->ca[r] * s[S->ia[r]] + S->cb[r] * s[S->ib[r]];
}

/* max y_0 s.t. G y <= hv: iterations (>= 0) or a negative code; *certified set when the answer passed
 * fc_lp_certify (always checked before returning success) */
int fc_lp(const double *G, const double *hv, int m, int n, const Structure *S, int steepest, double feas_tol,
          double *y, double *lam, double *W, ptrdiff_t wlen);
int fc_lp_certify(const double *G, const double *hv, int m, int n, const double *y, const double *lam,
                  double feas_tol);
int fc_binding(const long long *codes, const double *lam, int m, double *bcodes, double *btotals);

/* min 1/2 x'Hx + g'x s.t. G x <= hv (Goldfarb-Idnani): iterations (>= 0) or a negative code; with S, the
 * rows but the last (the floor on zd_1) are S's; rows with first[i] > 0 are added before the others while
 * violated (first may be NULL) */
int fc_qp(const double *H, const double *g, const double *G, const double *hv, int m, int n, const Structure *S,
          const double *first, double *x, double *lam, double *W, ptrdiff_t wlen);
int fc_qp_kkt(const double *H, const double *g, const double *G, const double *hv, int m, int n, const double *x,
              const double *lam, double feas_tol);

#define CERTIFY_TOL 1e-10 /* LP: stationarity and duality gap (rows of unit norm); multipliers >= -this */
#define KKT_TOL 1e-9      /* QP: stationarity and complementarity (unit Hessian diagonal) */
#define LP_FEAS_TOL 1e-11 /* LP: rows kept to this (unit norm) at most, so that zd_1 cannot pass the optimum by more */
#endif
