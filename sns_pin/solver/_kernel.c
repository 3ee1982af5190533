/* The SNS kernel: the algorithm of sns_pin/solver/reference.py (the numpy specification), in C.
 *
 * Same passes, same decisions, same answers (to rounding) as the reference; what changes is how the
 * pseudo-inverse of M = J Z is applied (Z: orthonormal basis of the null space of the saturated rows):
 *
 *  - Z and M are updated with the Householder reflection of each saturation instead of being
 *    recomputed; Z is kept explicitly up to 7 joints (O(n k) a pass), as its reflectors from 8 on
 *    (O(n first), see in_basis);
 *  - each pass factors M^T = Q R (Householder QR, O(k m^2)) and applies M^# r = Q R^{-T} r. This is
 *    exact when M has full row rank, which is certified by 1 / |R^{-1}|_F <= sigma_min(M): when the
 *    bound clears rank_tol |J|_F (at least the reference's threshold rank_tol sigma_max(J)) no
 *    singular value can fall below it. A pass after a certified one downdates R instead (O(m^2),
 *    downdated) and applies M^# r = M^T R^{-1} R^{-T} r, while M stays well conditioned;
 *  - otherwise (rank in doubt) the pass takes a one-sided Jacobi SVD of M and decides the rank as the
 *    reference does, with rank_tol sigma_max(J);
 *  - the passes' candidate velocities (E9, E10) are checked against the boxes after the loop, and only
 *    when it ends below scale 1, largest scale first (best_candidate); the reference checks each in its pass;
 *  - asked for a proof (SNSOptions(optimal=True)), each candidate keeps what its pass's factors give the
 *    multipliers (keep_proof), and prove() finishes those of the answer: exact._Exact._certified, which
 *    takes an SVD where this takes the loop's own factors.
 *
 * solve() runs the reference's _Solve.run, and its steps are named after the reference's: pinv (_pinv),
 * achievable_task, row_tolerances, scale_intervals (with _exact_scale), most_critical, crossed_bound,
 * saturate (_saturate), result (_result) and prove (exact._Exact._certified); the kernel's own steps are
 * velocities (d_task, d_null and the rows' alpha, beta), row_in_null (A_h Z), store_candidate and keep_proof.
 *
 * E-numbers refer to docs/errata.md, as in the reference. Sums are taken in a fixed order (dot: in order
 * below 8 terms, else in four interleaved partial sums) and built with -ffp-contract=off: the rounding does
 * not depend on the compiler's choices. Work arrays (sns_work): doubles and int64s, on the stack up to
 * STACK_DOUBLES and STACK_INTS, else in one block from malloc. max and min are Python's (the first argument
 * unless the second compares greater, or smaller), as in the reference.
 */
#include "_dense.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define MAX_SWEEPS 60
#define EPS SNS_EPS
#define LARGEST SNS_LARGEST
#define TIE SNS_TIE
#define NOISE SNS_NOISE
#define ROUNDING SNS_ROUNDING
#define FEW_SQUARES SNS_FEW_SQUARES
/* The QR of M^T is downdated from pass to pass (downdated) while 1 - |R^{-T} g|^2 stays above
 * DOWNDATE_LEAST and M stays well conditioned: 1 / |R^{-1}|_F > |J|_F / DOWNDATE_CONDITION (|J|_F >= |M|_F).
 * The semi-normal equations' rounding grows with the square of M's condition, so the bound is kept low: on
 * arms whose joints saturate one by one (tests/test_kernel_downdate.py) larger bounds moved the velocities
 * away from those of fresh factors, and much larger ones let some break the final check. Else the pass
 * factors M^T afresh. */
#define DOWNDATE_CONDITION 3e2
/* tests/test_kernel_downdate.py builds a copy with -DDOWNDATE_LEAST=2 (never downdated), whose answers the
 * downdates must give. Never set in a build. */
#ifndef DOWNDATE_LEAST
#define DOWNDATE_LEAST 1e-3
#endif

enum { STACK_DOUBLES = 6144, STACK_INTS = 512 }; /* 52 KB: n = 30, c = 70 fits */


/* The work arrays of a solve, carved once from a block of doubles and one of int64s (work_carved): each in
 * an array of its own type, so that no double is read through an int64 lvalue or the converse (strict
 * aliasing). solve and its steps take it as `w`; the numerical helpers under them take the arrays they work
 * on, as restrict parameters. */
typedef struct {
    double *B;         /* n x n: the basis Z of null(A_S), explicit or in product form (in_basis) */
    double *M;         /* m x n: columns first..n-1 are J Z */
    double *G;         /* m x n, first k columns: the pass's factors of M^T (the QR's reflectors, or the SVD's rows) */
    double *V;         /* m x m: the SVD's left factor */
    double *R, *R_inv; /* m x m: the QR's triangle and its inverse */
    /* of size m */
    double *sigma;          /* the SVD's singular values */
    double *betas;          /* the QR's reflector scales */
    double *rhs;            /* J dq_N, the second right-hand side of M^# */
    double *task;           /* the achievable task (achievable_task), the first */
    double *t_task, *t_rhs; /* their R^{-1} R^{-T} (the semi-normal equations) */
    double *rotations;      /* 3 m: downdated's cosines, sines and folded squares */
    /* of size n */
    double *y, *u;           /* M^# task, M^# rhs (k entries); y is Z^T A_h for the entering row */
    double *d_task, *d_null; /* the pass's velocity at scale s: s d_task + d_null */
    double *dq_null;         /* dq_N = A_S^# a_S, which holds the saturated rows at their bounds */
    double *dq;              /* the answer */
    double *reflect;         /* product form: the reflectors' scales r_i (in_basis) */
    double *scratch;         /* product form: Q^T A_h, and Q e_first */
    /* of size c; alpha, beta, norm, lower and upper one after the other (screened) */
    double *alpha, *beta;  /* the rows' velocities A d_task and A d_null */
    double *norm;          /* |A_h| */
    double *lower, *upper; /* the loop's boxes, b_min - tol / 2 and b_max + tol / 2 */
    double *tol;           /* the rows' tolerances (E17) */
    double *lo, *hi;       /* the rows' scale intervals (of the rows screened in) */
    double *excess;        /* most_critical's excess at scale 1 per unit norm */
    int64_t *free_rows;    /* 1 for a row not saturated, else 0 */
    int64_t *unit;         /* j when the row is exactly e_j (a joint row), else -1 */
    int64_t *violated;     /* the free rows with hi < 1, by index (the first scale_intervals counted) */
    int64_t *screen;       /* 1 for the free rows whose scales the pass computes (screened) */
    /* the passes' candidates (E9, E10), at most n + 1 */
    double *scales, *dqs;   /* the scale of each, and its velocity (n each) */
    int64_t *held, *counts; /* whether each holds (-1: not checked yet); its saturated rows, active[:counts[i]] */
    int64_t *limits;        /* the row whose exact bound gives each candidate's scale (-1: none) */
    /* the proof of each candidate, and of the pass that reaches scale 1 (keep_proof, prove), when asked */
    int64_t *provable;         /* n + 1: its M = J Z had rank m (by the QR or the SVD) */
    double *proof_factor;      /* (n + 1) x m x m: F with F F^T = (M M^T)^{-1} at the pass (keep_proof) */
    double *proof_rhs, *proof_row; /* (n + 1) x m: J dq_N, and M Z^T A_k */
    double *T;                            /* n x n: the saturated rows in the basis of their directions */
    double *g, *along;                    /* n each: prove's residual and its part along the saturated rows */
} sns_work;

/* How many vectors sns_work holds of size m, n and c (doubles), and c (int64s); rotations counts as 3. */
enum { VM_ROWS = 9, VN_ROWS = 10, VC_ROWS = 9, VI_ROWS = 4 };

/* The three functions of _kernel.h are named through SNS_NAME: this file builds them as sns_solve_portable,
 * sns_warm_portable and sns_inside_portable, and _kernel_x86_64_v3.c builds the whole file again for x86-64-v3
 * (AVX2), which sns_solve, sns_warm and sns_inside (at the end) call on a CPU that has it. */
#ifndef SNS_NAME
#define SNS_NAME(name) name##_portable
#endif

/* Fault injection for tests/test_kernel_faults.py only, which builds its own copy of this file with
 * -DSNS_TEST_ALPHA_FACTOR=0.1: the row velocities of every pass are under-reported, so that the loop
 * accepts a velocity that breaks the boxes and the final check must refuse it. Never set in a build. */
#ifndef SNS_TEST_ALPHA_FACTOR
#define SNS_TEST_ALPHA_FACTOR 1.0
#endif
/* For tests/test_kernel_candidates.py only: best_candidate always runs the loop's rule in pass order, the
 * answer its shortcut must give. Never set in a build. */
#ifndef SNS_TEST_CANDIDATES_IN_ORDER
#define SNS_TEST_CANDIDATES_IN_ORDER 0
#endif

/* For the helpers of every pass, which GCC stops inlining once sns_solve holds three bodies. */
#if defined(__GNUC__)
#define ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define ALWAYS_INLINE inline
#endif


typedef struct {
    idx code, argument, index;
} fault_t;

/* First NaN, else first entry beyond LARGEST (else, if finite_only, first infinity); code 0: none. */
static fault_t scan(const double *v, idx size, idx array_id, int finite_only) {
    fault_t none = {0, 0, 0};
    idx suspect = -1;
    for (idx i = 0; i < size; i++)
        if (!(fabs(v[i]) <= LARGEST)) {
            suspect = i;
            break;
        }
    if (suspect < 0)
        return none;
    for (idx i = suspect; i < size; i++)
        if (isnan(v[i]))
            return (fault_t){SNS_NAN, array_id, i};
    for (idx i = suspect; i < size; i++)
        if (isfinite(v[i]) && fabs(v[i]) > LARGEST)
            return (fault_t){SNS_TOO_LARGE, array_id, i};
    if (finite_only)
        return (fault_t){SNS_INFINITE, array_id, suspect};
    return none;
}

/* First fault of the arguments, in numerics.value_fault's order: shapes; NaN, then entries beyond
 * LARGEST, argument by argument (with infinities in J, xdot, A); +inf in b_min; -inf in b_max;
 * b_min > b_max. The common case (no fault) takes one pass over the values. */
static fault_t value_fault(const double *J, const double *xdot, const double *A, const double *b_min,
                           const double *b_max, idx m, idx n, idx c) {
    fault_t none = {0, 0, 0};
    if (m == 0 || n == 0)
        return (fault_t){SNS_SHAPE, 0, 0};
    if (regular(J, xdot, A, b_min, b_max, m, n, c))
        return none;
    fault_t faults[3] = {scan(J, m * n, 0, 1), scan(xdot, m, 1, 1), scan(A, c * n, 2, 1)};
    for (int i = 0; i < 3; i++)
        if (faults[i].code && faults[i].code != SNS_INFINITE)
            return faults[i];
    fault_t f = scan(b_min, c, 3, 0);
    if (f.code)
        return f;
    f = scan(b_max, c, 4, 0);
    if (f.code)
        return f;
    for (int i = 0; i < 3; i++)
        if (faults[i].code)
            return faults[i];
    for (idx h = 0; h < c; h++)
        if (b_min[h] == INFINITY)
            return (fault_t){SNS_POSINF_MIN, 3, h};
    for (idx h = 0; h < c; h++)
        if (b_max[h] == -INFINITY)
            return (fault_t){SNS_NEGINF_MAX, 4, h};
    for (idx h = 0; h < c; h++)
        if (b_min[h] > b_max[h])
            return (fault_t){SNS_EMPTY_BOX, 3, h};
    return none;
}

/* One-sided Jacobi SVD of G[:, :k] (m rows of stride ld), in place; singular values in sigma (m).
 * On return G_in = V G_out with V (m x m) orthogonal and the rows of G_out mutually orthogonal: row j
 * is sigma_j u_j^T, so G_in = V diag(sigma) U^T. Singular values have high relative accuracy. */
static void jacobi_svd(double *G, idx m, idx ld, idx k, double *V, double *sigma) {
    double big = 0.0;
    for (idx i = 0; i < m; i++) {
        for (idx j = 0; j < m; j++)
            V[i * m + j] = i == j ? 1.0 : 0.0;
        for (idx r = 0; r < k; r++)
            big = pmax(big, fabs(G[i * ld + r]));
    }
    if (big == 0.0) {
        for (idx j = 0; j < m; j++)
            sigma[j] = 0.0;
        return;
    }
    double negligible = 0.0;
    for (idx i = 0; i < m; i++)
        for (idx r = 0; r < k; r++) {
            G[i * ld + r] /= big;
            negligible += G[i * ld + r] * G[i * ld + r];
        }
    negligible *= EPS * EPS;
    for (int sweep = 0; sweep < MAX_SWEEPS; sweep++) {
        int rotated = 0;
        for (idx i = 0; i < m - 1; i++)
            for (idx j = i + 1; j < m; j++) {
                double alpha = 0.0, beta = 0.0, gamma = 0.0;
                double *gi = G + i * ld, *gj = G + j * ld;
                for (idx r = 0; r < k; r++) {
                    alpha += gi[r] * gi[r];
                    beta += gj[r] * gj[r];
                    gamma += gi[r] * gj[r];
                }
                if (alpha <= negligible || beta <= negligible || fabs(gamma) <= EPS * sqrt(alpha) * sqrt(beta))
                    continue;
                rotated = 1;
                double zeta = (beta - alpha) / (2.0 * gamma), t;
                if (fabs(zeta) > 1e150)
                    t = 0.5 / zeta;
                else
                    t = copysign(1.0, zeta) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double cs = 1.0 / sqrt(1.0 + t * t), sn = cs * t;
                for (idx r = 0; r < k; r++) {
                    double a = gi[r], b = gj[r];
                    gi[r] = cs * a - sn * b;
                    gj[r] = sn * a + cs * b;
                }
                for (idx r = 0; r < m; r++) {
                    double a = V[r * m + i], b = V[r * m + j];
                    V[r * m + i] = cs * a - sn * b;
                    V[r * m + j] = sn * a + cs * b;
                }
            }
        if (!rotated)
            break;
    }
    for (idx j = 0; j < m; j++) {
        double total = 0.0;
        for (idx r = 0; r < k; r++) {
            total += G[j * ld + r] * G[j * ld + r];
            G[j * ld + r] *= big;
        }
        sigma[j] = sqrt(total) * big;
    }
}

/* Householder QR of M^T from its rows G[:, :k] (m rows of stride ld), k >= m, in place: R (m x m, upper
 * triangle) with R^T R = M M^T. Returns 0 (for the SVD to decide) when a column's squares underflow.
 * Reflector j stays in G[j, j:k], of unit length, with betas[j] = 2. */
static ALWAYS_INLINE int householder(double *restrict G, idx m, idx ld, idx k, double *restrict R,
                                     double *restrict betas) {
    for (idx j = 0; j < m; j++) {
        double *gj = G + j * ld;
        double squares = dot(gj + j, gj + j, k - j);
        if (!(squares >= FEW_SQUARES))
            return 0;
        double head = gj[j];
        R[j * m + j] = -copysign(sqrt(squares), head);
        gj[j] = head - R[j * m + j];
        double vv = dot(gj + j, gj + j, k - j);
        double inverse = 1.0 / sqrt(vv);
        for (idx r = j; r < k; r++)
            gj[r] *= inverse;
        betas[j] = 2.0;
        for (idx row = j + 1; row < m; row++) {
            double *restrict g = G + row * ld; /* row > j: apart from gj */
            double along = dot(gj + j, g + j, k - j) * betas[j];
            for (idx r = j; r < k; r++)
                g[r] -= along * gj[r];
            R[j * m + row] = g[j];
        }
    }
    return 1;
}

/* R_inv = R^{-1} (upper triangular, m x m); returns whether rank m is certified: 1 / |R^{-1}|_F > threshold,
 * a lower bound of sigma_min(R). */
static ALWAYS_INLINE int certified_inverse(const double *restrict R, idx m, double *restrict R_inv,
                                           double threshold) {
    double total = 0.0;
    for (idx col = 0; col < m; col++) {
        for (idx row = col; row >= 0; row--) {
            double value = row == col ? 1.0 : 0.0;
            for (idx inner = row + 1; inner < col + 1; inner++)
                value -= R[row * m + inner] * R_inv[inner * m + col];
            R_inv[row * m + col] = value / R[row * m + row];
            total += R_inv[row * m + col] * R_inv[row * m + col];
        }
        for (idx row = col + 1; row < m; row++)
            R_inv[row * m + col] = 0.0;
    }
    return 0.0 < total && total < INFINITY && 1.0 / sqrt(total) > threshold;
}

/* R <- R' with R'^T R' = R^T R - g g^T, for g (m, stride ld) and R_inv = R^{-1} (LINPACK's dchdd): with
 * a = R^{-T} g and alpha = sqrt(1 - |a|^2), the rotations that fold a into alpha, from the last entry up,
 * turn [R; 0] into [R'; g^T]. Returns 0, R unchanged, when 1 - |a|^2 < DOWNDATE_LEAST: R' would be near
 * singular and its rounding amplified by 1 / (1 - |a|^2), so the pass factors afresh. rotations: scratch of 3 m,
 * the rotations' cosines, sines and folded squares. */
static int downdated(double *restrict R, const double *restrict R_inv, idx m, const double *restrict g, idx ld,
                     double *restrict rotations) {
    double *restrict cosine = rotations, *restrict sine = rotations + m;
    double squares = 0.0;
    for (idx i = 0; i < m; i++) {
        double value = 0.0;
        for (idx j = 0; j < i + 1; j++)
            value += R_inv[j * m + i] * g[j * ld];
        sine[i] = value;
        squares += value * value;
    }
    if (!(1.0 - squares >= DOWNDATE_LEAST))
        return 0;
    /* rotation i folds a_i into alpha_{i+1}: folded[i] = alpha_i^2 = alpha_{i+1}^2 + a_i^2 (all at most 1, no
     * overflow; alpha_m^2 = 1 - |a|^2), summed first so that the square roots and divisions do not wait on each
     * other */
    double *restrict folded = rotations + 2 * m;
    double alpha2 = 1.0 - squares;
    for (idx i = m - 1; i >= 0; i--) {
        alpha2 += sine[i] * sine[i];
        folded[i] = alpha2;
    }
    for (idx i = 0; i < m; i++) {
        double hypot = sqrt(folded[i]);
        cosine[i] = sqrt(i + 1 < m ? folded[i + 1] : 1.0 - squares) / hypot;
        sine[i] = sine[i] / hypot;
    }
    for (idx col = 0; col < m; col++) {
        double carry = 0.0;
        for (idx row = col; row >= 0; row--) {
            double entry = R[row * m + col];
            R[row * m + col] = cosine[row] * entry - sine[row] * carry;
            carry = cosine[row] * carry + sine[row] * entry;
        }
    }
    return 1;
}

/* How a pass applies M^#: by the QR's reflectors and R^{-1}; by M itself and R^{-1} alone (the semi-normal
 * equations M^# r = M^T R^{-1} R^{-T} r, for an R downdated from the last pass, whose reflectors are gone);
 * by the SVD. */
enum { BY_REFLECTORS, BY_NORMAL_EQUATIONS, BY_SVD };

/* w <- H_0 ... H_last w and x <- the same of x, in one sweep (the two vectors' chains of dependent sums overlap;
 * the same operations on each, so the same bits): H_i = I - scales[i] v_i v_i^T with v_i = V[i * ld + i : size],
 * acting on entries i..size-1. */
static void reflected_two(double *restrict w, double *restrict x, const double *restrict V, idx ld,
                          const double *restrict scales, idx last, idx size) {
    for (idx i = last; i >= 0; i--) {
        const double *v = V + i * ld;
        double along_w, along_x;
        dot2(v + i, w + i, x + i, size - i, &along_w, &along_x);
        along_w *= scales[i];
        along_x *= scales[i];
        for (idx j = i; j < size; j++) {
            w[j] -= along_w * v[j];
            x[j] -= along_x * v[j];
        }
    }
}

/* y[:k] = M^# task_r and u[:k] = M^# rhs_r, from the pass's factors (`by`): G holds the QR's reflectors (scales
 * betas), M itself, or the SVD's rows (m rows of stride ld), R_inv = R^{-1}, and V the SVD's left factor with
 * singular values sigma_r (those above threshold count). normal_task, normal_rhs: scratch of m for the normal
 * equations. Both right-hand sides go through the factors together. */
static ALWAYS_INLINE void apply_pinv(const double *restrict task_r, const double *restrict rhs_r, idx m,
                                     const double *restrict G, idx ld, idx k, const double *restrict betas,
                                     const double *restrict R_inv, const double *restrict V,
                                     const double *restrict sigma_r, double threshold, double damping, int by,
                                     double *restrict normal_task, double *restrict normal_rhs, double *restrict y,
                                     double *restrict u) {
    for (idx row = 0; row < k; row++) {
        y[row] = 0.0;
        u[row] = 0.0;
    }
    if (by != BY_SVD) { /* R^{-T} r into y[:m] and u[:m] (reflectors) or t_task and t_rhs (normal equations) */
        double *restrict t_task = by == BY_REFLECTORS ? y : normal_task;
        double *restrict t_rhs = by == BY_REFLECTORS ? u : normal_rhs;
        for (idx i = 0; i < m; i++) {
            double task = 0.0, rhs = 0.0;
            for (idx j = 0; j < i + 1; j++) {
                task += R_inv[j * m + i] * task_r[j];
                rhs += R_inv[j * m + i] * rhs_r[j];
            }
            t_task[i] = task;
            t_rhs[i] = rhs;
        }
        if (by == BY_NORMAL_EQUATIONS) { /* R^{-1} (R^{-T} r) in place, then M^T times it */
            for (idx i = 0; i < m; i++) {
                double task = 0.0, rhs = 0.0;
                for (idx j = i; j < m; j++) {
                    task += R_inv[i * m + j] * t_task[j];
                    rhs += R_inv[i * m + j] * t_rhs[j];
                }
                t_task[i] = task;
                t_rhs[i] = rhs;
            }
            for (idx i = 0; i < m; i++) {
                const double *gi = G + i * ld;
                for (idx row = 0; row < k; row++) {
                    y[row] += t_task[i] * gi[row];
                    u[row] += t_rhs[i] * gi[row];
                }
            }
            return;
        }
        reflected_two(y, u, G, ld, betas, m - 1, k);
        return;
    }
    for (idx j = 0; j < m; j++) {
        double sigma = sigma_r[j];
        if (sigma > threshold) {
            double task = 0.0, rhs = 0.0;
            for (idx i = 0; i < m; i++) {
                task += V[i * m + j] * task_r[i];
                rhs += V[i * m + j] * rhs_r[i];
            }
            const double *gj = G + j * ld;
            if (damping > 0.0) { /* the damped inverse sigma / (sigma^2 + lambda^2), the rows gj being sigma v_j */
                double square = sigma * sigma + damping;
                for (idx row = 0; row < k; row++) {
                    y[row] += task * gj[row] / square;
                    u[row] += rhs * gj[row] / square;
                }
                continue;
            }
            task = task / sigma;
            rhs = rhs / sigma;
            for (idx row = 0; row < k; row++) {
                y[row] += task * gj[row] / sigma;
                u[row] += rhs * gj[row] / sigma;
            }
        }
    }
}

/* a . v for a row a of A; a joint row (unit >= 0: a = e_unit) reads v[unit], the products with its zeros
 * being exact zeros for finite v. */
static inline double row_times(const double *a, idx unit, const double *v, idx n) {
    return unit >= 0 ? v[unit] : dot(a, v, n);
}

/* The null-space basis Z (n x k, k = n - first) is kept in one of two forms in the n x n block B:
 *  - explicit (n < PRODUCT_FROM): B = Zt, rows first..n-1 are Z's columns, reflected at each saturation;
 *  - product (n >= PRODUCT_FROM): Z = Q[:, first:], Q = H_0 H_1 ... H_{first-1}; H_i = I - r_i v_i v_i^T
 *    acts on coordinates i..n-1, v_i in B[i, i:], r_i in reflect[i]. Applying Z costs O(first n) instead
 *    of O(k n), which pays once the arm is wider than 7 joints (few saturations against many free
 *    directions); both forms give the same Z to rounding. */
enum { PRODUCT_FROM = 8 };

/* x <- H_i x for the reflectors i of B (product form) from `from` up to `to` - 1, or down when from > to. */
static void reflected(double *restrict x, const double *restrict B, const double *restrict r, idx from, idx to, idx n) {
    for (idx i = from; i != to; i += from < to ? 1 : -1) {
        const double *v = B + i * n;
        double along = dot(v + i, x + i, n - i) * r[i];
        for (idx j = i; j < n; j++)
            x[j] -= along * v[j];
    }
}

/* dt = d_task = Z y and dn = d_null = dq_N - Z u (dqn: dq_N; reflect: the product form's scales). */
static void in_basis(const double *restrict B, int product, idx n, idx first, const double *restrict y,
                     const double *restrict u, const double *restrict dqn, const double *restrict reflect,
                     double *restrict dt, double *restrict dn) {
    if (product) {
        for (idx i = 0; i < n; i++) {
            dt[i] = i < first ? 0.0 : y[i - first];
            dn[i] = i < first ? 0.0 : u[i - first];
        }
        reflected_two(dt, dn, B, n, reflect, first - 1, n); /* Q [0; y], Q [0; u] */
        for (idx i = 0; i < n; i++)
            dn[i] = dqn[i] - dn[i];
        return;
    }
    for (idx i = 0; i < n; i++) {
        dt[i] = 0.0;
        dn[i] = dqn[i];
    }
    for (idx j = 0; j < n - first; j++) {
        double task = y[j], rhs = u[j];
        const double *z = B + (first + j) * n;
        for (idx i = 0; i < n; i++) {
            dt[i] += task * z[i];
            dn[i] -= rhs * z[i];
        }
    }
}

/* norm[h] = |A_h|; unit[h] = j when row h is exactly e_j (a joint row), else -1. The squares of e_j sum to
 * exactly 1 (1 and zeros), so a row whose squares sum to anything else is not searched. */
static void rows_into(const double *A, idx c, idx n, int64_t *unit, double *norm) {
    for (idx h = 0; h < c; h++) {
        const double *a = A + h * n;
        double squares = dot(a, a, n);
        norm[h] = squares >= FEW_SQUARES ? sqrt(squares) : length(a, n);
        unit[h] = -1;
        if (squares != 1.0)
            continue;
        idx count = 0, last = 0; /* the nonzero entries, and the last of them */
        for (idx j = 0; j < n; j++) {
            int nonzero = a[j] != 0.0;
            count += nonzero;
            last = nonzero ? j : last;
        }
        unit[h] = count == 1 && a[last] == 1.0 ? last : -1;
    }
}

/* alpha = A d_task and beta = A d_null, in one pass over A; a joint row reads the joint's entry. In the first
 * pass (null_is_zero) dq_N = 0 makes d_null exactly +0, so beta is +0 (the sum of zeros A d_null would give). */
static void row_values(const double *restrict A, idx c, idx n, const int64_t *restrict units, const double *restrict dt,
                       const double *restrict dn, double *restrict alpha, double *restrict beta, int null_is_zero) {
    if (null_is_zero) {
        for (idx h = 0; h < c; h++) {
            alpha[h] = row_times(A + h * n, units[h], dt, n);
            beta[h] = 0.0;
        }
        return;
    }
    for (idx h = 0; h < c; h++) {
        idx unit = units[h];
        if (unit >= 0) {
            alpha[h] = dt[unit];
            beta[h] = dn[unit];
            continue;
        }
        dot2(A + h * n, dt, dn, n, alpha + h, beta + h);
    }
}

/* screen[h] = 1 for the free rows whose scales (row_scales) the pass must compute, found without a division or a
 * branch (so that the loop runs in vectors, and row_scales' divisions are left to the rows that can move the
 * pass's extremes). Every other free row has lo = 0, hi = 1 and reaches no exact bound below s = 1, so it moves
 * none of the pass's extremes: with a > 0, lower - b <= 0 gives (lower - b) / a <= 0, and upper - b >= a gives
 * (upper - b) / a >= a / a = 1 (a correctly rounded division is monotone), b_max - b >= a the same for the exact
 * bound; mirrored for a < 0; with a = 0, lower <= b <= upper holds at every s. A NaN fails every test and is
 * screened in. rows: alpha, beta, norm, lower and upper (c each), one after the other as sns_work holds them, so
 * that the call's arguments all pass in registers. */
static void screened(const double *restrict rows, const double *restrict b_min, const double *restrict b_max, idx c,
                     double noise, const int64_t *restrict free_rows, int64_t *restrict screen) {
    const double *alpha = rows, *beta = rows + c, *norm = rows + 2 * c, *lower = rows + 3 * c, *upper = rows + 4 * c;
    for (idx h = 0; h < c; h++) {
        double a = alpha[h], b = beta[h], to_lower = lower[h] - b, to_upper = upper[h] - b;
        int far = !(fabs(a) > noise * norm[h]); /* reach = inf */
        int rising = (a > 0.0) & (to_lower <= 0.0) & (to_upper >= a) & (far | (b_max[h] - b >= a));
        int falling = (a < 0.0) & (to_upper >= 0.0) & (to_lower <= a) & (far | (b_min[h] - b <= a));
        int still = (a == 0.0) & (lower[h] <= b) & (b <= upper[h]); /* as row_scales tests it: no flush to zero */
        screen[h] = free_rows[h] & !(rising | falling | still);
    }
}

/* The scales of row h for the pass's alpha and beta (E4-E8, E17):
 *  - *lo, *hi: the s in [0, 1] with lower_h <= s alpha_h + beta_h <= upper_h; none: lo = inf, hi = -inf;
 *  - *reach: the s at which row h reaches its exact bound, (b_h - beta_h) / alpha_h, when |alpha_h| is above
 *    noise |A_h| (rounding, E5), else inf (E6, E17). */
static inline void row_scales(const sns_work *w, const double *restrict b_min, const double *restrict b_max, idx h,
                              double noise, double *lo_h, double *hi_h, double *reach_h) {
    double a = w->alpha[h], b = w->beta[h], lower = w->lower[h], upper = w->upper[h];
    double lo, hi;
    if (a != 0.0) {
        double to_lower = (lower - b) / a, to_upper = (upper - b) / a;
        lo = a > 0.0 ? to_lower : to_upper;
        hi = a > 0.0 ? to_upper : to_lower;
    } else {
        int holds = lower <= b && b <= upper; /* at every s */
        lo = holds ? 0.0 : INFINITY;
        hi = holds ? 1.0 : -INFINITY;
    }
    lo = pmax(lo, 0.0);
    hi = pmin(hi, 1.0);
    *lo_h = lo > hi ? INFINITY : lo;
    *hi_h = lo > hi ? -INFINITY : hi;
    *reach_h = fabs(a) > noise * w->norm[h] ? ((a > 0.0 ? b_max[h] : b_min[h]) - b) / a : INFINITY;
}

/* Zt[first:] <- H Zt[first:] for H = I - scale y y^T (explicit form); u: scratch of n. */
static void reflect_rows(double *restrict Zt, idx n, idx first, idx k, const double *restrict y, double *restrict u,
                         double scale) {
    for (idx i = 0; i < n; i++)
        u[i] = 0.0;
    for (idx j = 0; j < k; j++) {
        double weight = y[j];
        const double *z = Zt + (first + j) * n;
        for (idx i = 0; i < n; i++)
            u[i] += weight * z[i];
    }
    for (idx j = 0; j < k; j++) {
        double factor = scale * y[j];
        double *z = Zt + (first + j) * n;
        for (idx i = 0; i < n; i++)
            z[i] -= factor * u[i];
    }
}

/* Reflect Z and M[:, first:] so that basis column `first` is P a / |P a|.
 * y[:k] = Z^T a (norm size > 0) for the entering row a; the Householder reflector H mapping it to
 * -sign(y_0)|y| e_0 gives Z H, whose first column is orthogonal to the saturated rows and whose other
 * columns span the new null space. Built from y / size (|v|^2 in [2, 4]: no underflow for a row of
 * 1e-160); y and u are scratch. */
static void saturate_basis(double *restrict B, int product, double *restrict M, idx m, idx n, idx first,
                           double *restrict y, double *restrict u, double *restrict reflect, double size) {
    idx k = n - first;
    for (idx j = 0; j < k; j++)
        y[j] /= size;
    y[0] += copysign(1.0, y[0]);
    double scale = 2.0 / dot(y, y, k);
    if (product) { /* H_first, in Q's coordinates first..n-1 */
        for (idx j = 0; j < k; j++)
            B[first * n + first + j] = y[j];
        reflect[first] = scale;
    } else
        reflect_rows(B, n, first, k, y, u, scale);
    for (idx row = 0; row < m; row++) {
        double *mr = M + row * n + first;
        double along = dot(mr, y, k) * scale;
        for (idx j = 0; j < k; j++)
            mr[j] -= along * y[j];
    }
}

/* G[:, :k] = M[:, first:], k = n - first. */
static void columns_into(const double *restrict M, idx m, idx n, idx first, double *restrict G) {
    for (idx i = 0; i < m; i++)
        for (idx j = first; j < n; j++)
            G[i * n + j - first] = M[i * n + j];
}

/* sigma_max(J), by the Jacobi SVD of a copy in G (V and sigma are scratch). numpy's max: NaN wins. */
static double largest_singular_value(const double *J, idx m, idx n, double *G, double *V, double *sigma) {
    memcpy(G, J, sizeof(double) * m * n);
    jacobi_svd(G, m, n, n, V, sigma);
    double best = sigma[0];
    for (idx j = 1; j < m; j++)
        best = sigma[j] > best || sigma[j] != sigma[j] ? sigma[j] : best;
    return best;
}

/* Whether dq is finite and inside the final boxes b_min - slack <= A dq <= b_max + slack (E10, E17), with
 * slack = tol + ROUNDING |A_h| |dq| (the rounding of A_h dq); *violation: the largest violation of the exact
 * bounds, max(b_min - A dq, A dq - b_max, 0), in the rows' units. */
static int inside(const double *A, idx c, idx n, const int64_t *unit, const double *norm, const double *tol,
                  const double *dq, const double *b_min, const double *b_max, double *violation) {
    int ok = 1;
    for (idx i = 0; i < n; i++)
        if (!isfinite(dq[i]))
            ok = 0;
    double size = length(dq, n), largest = 0.0;
    for (idx h = 0; h < c; h++) {
        double value = row_times(A + h * n, unit[h], dq, n);
        double slack = tol[h] + ROUNDING * norm[h] * size;
        /* Outside: NaN or inf in A dq (inf - inf), and an allowance that overflowed (|A_h| |dq| > 1e322). */
        if (!(fabs(value) < INFINITY && slack < INFINITY && b_min[h] - slack <= value && value <= b_max[h] + slack))
            ok = 0;
        largest = pmax(pmax(largest, b_min[h] - value), value - b_max[h]);
    }
    *violation = largest;
    return ok;
}

int SNS_NAME(sns_inside)(const double *A, const double *dq, const double *b_min, const double *b_max, const double *tol,
               int64_t n, int64_t c, double *violation) {
    int64_t *unit = malloc(sizeof(int64_t) * (c ? c : 1));
    double *norm = malloc(sizeof(double) * (c ? c : 1));
    int ok = -1;
    if (unit != NULL && norm != NULL) {
        rows_into(A, c, n, unit, norm);
        ok = inside(A, c, n, unit, norm, tol, dq, b_min, b_max, violation);
    }
    free(unit);
    free(norm);
    return ok;
}

/* The candidate the loop keeps (E9, E10), or -1: candidate i (in pass order) replaces the kept one when its
 * scale exceeds the kept one's by more than TIE and it holds every row. The rule is applied after the loop,
 * to the passes' candidates (scales, velocities dqs of n), so that a solve reaching scale 1 checks none.
 * held[i]: -1 (not checked yet), 0 or 1. First the largest scale that holds, j: when no other candidate
 * that holds comes within TIE of it, the rule keeps j (every one that holds before j is more than TIE
 * below it, none after it is above it); else the rule is run in pass order. */
static idx best_candidate(const double *A, idx c, idx n, const int64_t *unit, const double *norm, const double *tol,
                          const double *b_min, const double *b_max, const double *scales, const double *dqs,
                          int64_t *held, idx count) {
    double unused;
#define HOLDS(i)                                                                                                    \
    (held[i] < 0 ? (held[i] = inside(A, c, n, unit, norm, tol, dqs + (i) * n, b_min, b_max, &unused)) : held[i])
    idx j = -1;
    for (;;) {
        idx top = -1;
        for (idx i = 0; i < count; i++)
            if (held[i] < 0 && (top < 0 || scales[i] > scales[top]))
                top = i;
        if (top < 0 || HOLDS(top)) {
            j = top;
            break;
        }
    }
    if (j < 0)
        return -1;
    int near = 0;
    for (idx i = 0; i < count && !near; i++)
        near = i != j && !(scales[j] > scales[i] + TIE) && HOLDS(i);
    if (!near && !SNS_TEST_CANDIDATES_IN_ORDER)
        return j;
    j = -1;
    for (idx i = 0; i < count; i++)
        if ((j < 0 || scales[i] > scales[j] + TIE) && HOLDS(i))
            j = i;
#undef HOLDS
    return j;
}

/* The sizes of sns_work's two blocks, in doubles and in int64s (work_carved carves them in this order), counted
 * in floating point: no integer overflow, and beyond 2^40 (8 TB) no allocation can succeed. */
static inline double work_doubles(idx m, idx n, idx c) {
    return 2.0 * n * n + 2.0 * m * n + 3.0 * m * m + VM_ROWS * (double)m + VN_ROWS * (double)n + VC_ROWS * (double)c +
           (n + 1.0) * (n + 1.0) + (n + 1.0) * m * (m + 2.0);
}
static inline double work_ints(idx n, idx c) { return VI_ROWS * (double)c + 4.0 * (n + 1.0); }

static inline double *taken(double **next, idx size) {
    double *start = *next;
    *next += size;
    return start;
}
static inline int64_t *taken_ints(int64_t **next, idx size) {
    int64_t *start = *next;
    *next += size;
    return start;
}

/* sns_work's arrays, carved from `doubles` (work_doubles of them) and `ints` (work_ints). */
static ALWAYS_INLINE sns_work work_carved(double *doubles, int64_t *ints, idx m, idx n, idx c) {
    sns_work w;
    w.B = taken(&doubles, n * n);
    w.M = taken(&doubles, m * n);
    w.G = taken(&doubles, m * n);
    w.V = taken(&doubles, m * m);
    w.R = taken(&doubles, m * m);
    w.R_inv = taken(&doubles, m * m);
    w.sigma = taken(&doubles, m); /* VM_ROWS vectors of m */
    w.betas = taken(&doubles, m);
    w.rhs = taken(&doubles, m);
    w.task = taken(&doubles, m);
    w.t_task = taken(&doubles, m);
    w.t_rhs = taken(&doubles, m);
    w.rotations = taken(&doubles, 3 * m);
    w.y = taken(&doubles, n); /* VN_ROWS vectors of n */
    w.u = taken(&doubles, n);
    w.d_task = taken(&doubles, n);
    w.d_null = taken(&doubles, n);
    w.dq_null = taken(&doubles, n);
    w.dq = taken(&doubles, n);
    w.reflect = taken(&doubles, n);
    w.scratch = taken(&doubles, n);
    w.g = taken(&doubles, n);
    w.along = taken(&doubles, n);
    w.alpha = taken(&doubles, c); /* VC_ROWS vectors of c; alpha to upper in this order (screened) */
    w.beta = taken(&doubles, c);
    w.norm = taken(&doubles, c);
    w.lower = taken(&doubles, c);
    w.upper = taken(&doubles, c);
    w.tol = taken(&doubles, c);
    w.lo = taken(&doubles, c);
    w.hi = taken(&doubles, c);
    w.excess = taken(&doubles, c);
    w.scales = taken(&doubles, n + 1);
    w.dqs = taken(&doubles, (n + 1) * n);
    w.T = taken(&doubles, n * n);
    w.proof_factor = taken(&doubles, (n + 1) * m * m);
    w.proof_rhs = taken(&doubles, (n + 1) * m);
    w.proof_row = taken(&doubles, (n + 1) * m);
    w.free_rows = taken_ints(&ints, c); /* VI_ROWS vectors of c */
    w.unit = taken_ints(&ints, c);
    w.violated = taken_ints(&ints, c);
    w.screen = taken_ints(&ints, c);
    w.held = taken_ints(&ints, n + 1);
    w.counts = taken_ints(&ints, n + 1);
    w.limits = taken_ints(&ints, n + 1);
    w.provable = taken_ints(&ints, n + 1);
    return w;
}

/* The pass's pseudo-inverse of M = J Z (the reference's _pinv): how apply_pinv applies it, its rank, and the
 * threshold of its singular values (by the SVD; else 0, and the rank is m). */
typedef struct {
    int by;
    idx rank;
    double threshold;
    double damping; /* lambda^2 of SNSOptions.damping (0: none), by the SVD only */
} pinv_t;

/* Factors M^T for the pass (first saturated rows, k = n - first free directions): R downdated from the last
 * pass when it was certified there (R^T R loses the column that the saturation took from M, M[:, first - 1]),
 * and kept while M is well conditioned (and clear of twice a large rank_tol, where rounding could certify it
 * and not a fresh QR); else M^T factored afresh by QR; else, rank in doubt, by the SVD, whose rank is decided
 * as the reference decides it, with rank_tol sigma_max(J) (sigma_max < 0: not computed yet). *downdate: R and
 * R_inv hold the last pass's certified factors, on entry and on return. */
static ALWAYS_INLINE pinv_t pinv(const sns_work *w, const double *J, idx m, idx n, idx first, double rank_tol,
                                 double damping, double frobenius, int *downdate, double *sigma_max) {
    idx k = n - first;
    pinv_t factors = {BY_NORMAL_EQUATIONS, m, 0.0, 0.0};
    int certified = damping == 0.0 && *downdate && k >= m &&
                    downdated(w->R, w->R_inv, m, w->M + first - 1, n, w->rotations) &&
                    certified_inverse(w->R, m, w->R_inv, pmax(2.0 * rank_tol, 1.0 / DOWNDATE_CONDITION) * frobenius);
    if (!certified && damping == 0.0) { /* damping asks for the singular values: the SVD below */
        factors.by = BY_REFLECTORS;
        columns_into(w->M, m, n, first, w->G);
        certified = k >= m && householder(w->G, m, n, k, w->R, w->betas) &&
                    certified_inverse(w->R, m, w->R_inv, rank_tol * frobenius);
    }
    *downdate = certified;
    if (!certified) {
        factors.by = BY_SVD;
        if (*sigma_max < 0.0)
            *sigma_max = largest_singular_value(J, m, n, w->G, w->V, w->sigma);
        factors.threshold = rank_tol * *sigma_max;
        columns_into(w->M, m, n, first, w->G);
        jacobi_svd(w->G, m, n, k, w->V, w->sigma);
        for (idx extra = k; extra < m; extra++) { /* m > k rows: the m - k smallest are rounding, not singular values */
            idx smallest = -1;
            for (idx j = 0; j < m; j++)
                if (w->sigma[j] >= 0.0 && (smallest < 0 || w->sigma[j] < w->sigma[smallest]))
                    smallest = j;
            if (smallest >= 0)
                w->sigma[smallest] = -1.0; /* marked; 0 below */
        }
        factors.rank = 0;
        double smallest = INFINITY;
        for (idx j = 0; j < m; j++) {
            w->sigma[j] = pmax(w->sigma[j], 0.0);
            if (w->sigma[j] > factors.threshold) {
                factors.rank++;
                smallest = pmin(smallest, w->sigma[j]);
            }
        }
        double lambda_max = damping * *sigma_max; /* the reference's _damping */
        if (smallest < lambda_max) {
            double ratio = smallest / lambda_max;
            factors.damping = (1.0 - ratio * ratio) * lambda_max * lambda_max;
        }
    }
    return factors;
}

/* |M^# task| without the damping: the speed |J^# xdot| of the first pass (V, sigma: its SVD). */
static double undamped_speed(const sns_work *w, idx m, double threshold) {
    double squares = 0.0;
    for (idx j = 0; j < m; j++)
        if (w->sigma[j] > threshold) {
            double task = 0.0;
            for (idx i = 0; i < m; i++)
                task += w->V[i * m + j] * w->task[i];
            squares += (task / w->sigma[j]) * (task / w->sigma[j]);
        }
    return sqrt(squares);
}

/* task = xdot, or its projection on range(J) = span of the singular vectors V[:, j] above threshold when the
 * rank is below m (E12; V, sigma: the first pass's SVD, of M = J). Returns whether xdot leaves range(J). */
static ALWAYS_INLINE int achievable_task(const sns_work *w, const double *xdot, idx m, idx rank, double threshold,
                                         double rank_tol) {
    double *task = w->task;
    const double *V = w->V, *sigma = w->sigma;
    if (!(rank < m)) {
        for (idx i = 0; i < m; i++)
            task[i] = xdot[i];
        return 0;
    }
    for (idx i = 0; i < m; i++)
        task[i] = 0.0;
    for (idx j = 0; j < m; j++)
        if (sigma[j] > threshold) {
            double weight = 0.0;
            for (idx i = 0; i < m; i++)
                weight += V[i * m + j] * xdot[i];
            for (idx i = 0; i < m; i++)
                task[i] += weight * V[i * m + j];
        }
    double outside = 0.0, size = 0.0;
    for (idx i = 0; i < m; i++) {
        double d = xdot[i] - task[i];
        outside += d * d;
        size += xdot[i] * xdot[i];
    }
    return sqrt(outside) > rank_tol * pmax(sqrt(size), 1e-300);
}

/* The pass's velocities: d_task = (J Z)^# task and d_null = dq_N - (J Z)^# J dq_N, through the same factors,
 * and the rows' alpha = A d_task and beta = A d_null. */
static ALWAYS_INLINE void velocities(const sns_work *w, const double *J, const double *A, idx m, idx n, idx c,
                                     idx first, int product, pinv_t factors) {
    for (idx i = 0; i < m; i++)
        w->rhs[i] = dot(J + i * n, w->dq_null, n);
    const double *G = factors.by == BY_NORMAL_EQUATIONS ? w->M + first : w->G;
    apply_pinv(w->task, w->rhs, m, G, n, n - first, w->betas, w->R_inv, w->V, w->sigma, factors.threshold,
               factors.damping, factors.by, w->t_task, w->t_rhs, w->y, w->u);
    in_basis(w->B, product, n, first, w->y, w->u, w->dq_null, w->reflect, w->d_task, w->d_null);
    row_values(A, c, n, w->unit, w->d_task, w->d_null, w->alpha, w->beta, first == 0);
    if (SNS_TEST_ALPHA_FACTOR != 1.0)
        for (idx h = 0; h < c; h++)
            w->alpha[h] *= SNS_TEST_ALPHA_FACTOR;
}

/* E17: one tolerance per row, tol_h = bound_tol max(|b_min_h|, |b_max_h|) over the finite bounds, or
 * bound_tol |A_h| speed (speed = |J^# xdot|) when they are 0; and the loop's boxes, which take half of it. */
static inline double row_tolerance(double b_min, double b_max, double norm, double speed, double bound_tol) {
    double magnitude = 0.0;
    if (isfinite(b_min))
        magnitude = fabs(b_min);
    if (isfinite(b_max))
        magnitude = pmax(magnitude, fabs(b_max));
    double tol = magnitude > 0.0 ? bound_tol * magnitude : bound_tol * norm * speed;
    return tol < INFINITY ? tol : 0.0; /* no size to go by (0 inf, or beyond 1e308): exact */
}
static ALWAYS_INLINE void row_tolerances(const sns_work *w, const double *b_min, const double *b_max, idx c,
                                         double speed, double bound_tol) {
    for (idx h = 0; h < c; h++) {
        w->tol[h] = row_tolerance(b_min[h], b_max[h], w->norm[h], speed, bound_tol);
        w->lower[h] = b_min[h] - w->tol[h] / 2;
        w->upper[h] = b_max[h] + w->tol[h] / 2;
    }
}

/* What the pass's scale intervals give: the largest lo and the smallest hi, the smallest hi of the violated
 * rows, the largest s <= 1 reaching no exact bound (E17; the reference's _exact_scale, for E6's candidate), and
 * how many rows are violated (the first of w->violated). */
typedef struct {
    double lowest, highest, smallest, exact;
    idx violated, exact_row; /* exact_row: the first row whose exact bound gives `exact` (-1: none below 1) */
} intervals_t;

/* Scale intervals of the free rows (E4-E8), of those screened in (screened); saturated rows hold for every s. */
static ALWAYS_INLINE intervals_t scale_intervals(const sns_work *w, const double *b_min, const double *b_max, idx n,
                                                 idx c) {
    double noise = NOISE * length(w->d_task, n); /* times |A_h|: alpha_h below it is rounding (E5) */
    screened(w->alpha, b_min, b_max, c, noise, w->free_rows, w->screen); /* alpha to upper */
    const int64_t *screen = w->screen;
    int64_t *violated_rows = w->violated;
    double *lo = w->lo, *hi = w->hi;
    double lowest = 0.0, highest = 1.0, smallest = INFINITY, exact = 1.0;
    idx violated = 0, exact_row = -1;
    for (idx h = 0; h < c; h++) {
        if (!screen[h])
            continue;
        double reach;
        row_scales(w, b_min, b_max, h, noise, lo + h, hi + h, &reach);
        lowest = pmax(lowest, lo[h]);
        highest = pmin(highest, hi[h]);
        if (reach < exact) { /* exact = pmin(exact, reach), and the row that gives it */
            exact = reach;
            exact_row = h;
        }
        if (hi[h] < 1.0) {
            smallest = pmin(smallest, hi[h]);
            violated_rows[violated++] = h;
        }
    }
    return (intervals_t){lowest, highest, smallest, exact, violated, exact_row};
}

/* The most critical row (E8), or -1 when no free row is violated: smallest hi, then the largest excess per unit
 * norm, then the lowest index, with the reference's tie tolerance TIE. */
static ALWAYS_INLINE idx most_critical(const sns_work *w, intervals_t intervals) {
    const int64_t *violated = w->violated;
    const double *hi = w->hi;
    double *excess = w->excess;
    double smallest = intervals.smallest;
    idx critical = -1;
    double largest = -INFINITY;
    for (idx v = 0; v < intervals.violated; v++) {
        idx h = violated[v];
        if (hi[h] <= smallest + TIE) {
            double at_one = w->alpha[h] + w->beta[h];
            double row_excess = pmax(at_one - w->upper[h], w->lower[h] - at_one) / pmax(w->norm[h], 1e-300);
            excess[h] = row_excess;
            largest = pmax(largest, row_excess);
            critical = h;
        }
    }
    if (critical >= 0) {
        for (idx v = 0; v < intervals.violated; v++) {
            idx h = violated[v];
            if (hi[h] <= smallest + TIE && excess[h] >= largest - TIE * pmax(fabs(largest), 1.0)) {
                critical = h;
                break;
            }
        }
    }
    return critical;
}

/* E6: the pass's candidate, s = max(exact, lowest), kept as candidate `index` with its velocity s d_task + d_null
 * and its saturated rows (active[:first], which later passes extend); E10: checked after the loop, if the loop
 * does not reach scale 1 (best_candidate). */
static ALWAYS_INLINE void store_candidate(const sns_work *w, idx n, idx index, intervals_t intervals, idx first) {
    double candidate = pmax(intervals.exact, intervals.lowest) + 0.0; /* no -0.0 */
    w->held[index] = -1;
    w->scales[index] = candidate;
    w->counts[index] = first;
    for (idx i = 0; i < n; i++)
        w->dqs[index * n + i] = candidate * w->d_task[i] + w->d_null[i];
}

/* y = Z^T a_h for the row a_h entering (unit: as in w->unit): (Q^T a_h)[first:] in product form; explicit, the
 * test for a joint row taken once, not per basis row as row_times would. */
static ALWAYS_INLINE void row_in_null(const sns_work *w, int product, const double *a_h, idx unit, idx n, idx first) {
    idx k = n - first;
    const double *B = w->B;
    double *y = w->y;
    if (product) {
        double *scratch = w->scratch;
        for (idx i = 0; i < n; i++)
            scratch[i] = unit < 0 ? a_h[i] : i == unit ? 1.0 : 0.0;
        reflected(scratch, B, w->reflect, 0, first, n);
        for (idx j = 0; j < k; j++)
            y[j] = scratch[first + j];
    } else if (unit >= 0)
        for (idx j = 0; j < k; j++)
            y[j] = B[(first + j) * n + unit];
    else
        for (idx j = 0; j < k; j++)
            y[j] = dot(B + (first + j) * n, a_h, n);
}

/* E2, E14: the bound row h crosses at scale 1; by its direction if rounding hides which. */
static ALWAYS_INLINE double crossed_bound(const sns_work *w, const double *b_min, const double *b_max, idx h) {
    double alpha = w->alpha[h], beta = w->beta[h], at_one = alpha + beta;
    if (at_one > w->upper[h])
        return b_max[h];
    if (at_one < w->lower[h])
        return b_min[h];
    if (alpha > 0.0 || (alpha == 0.0 && beta > 0.0))
        return b_max[h];
    return b_min[h];
}

/* Row a_h joins the saturated rows at `value`: the basis and M reflected (saturate_basis; y = Z^T a_h, of norm
 * size), and dq_N <- dq_N + t z with z = Z e_0 (Q e_first, or row first of Zt), the minimum-norm velocity holding
 * row h at its bound too. */
static ALWAYS_INLINE void saturate(const sns_work *w, int product, idx m, idx n, idx first, const double *a_h, idx unit,
                                   double size, double value) {
    saturate_basis(w->B, product, w->M, m, n, first, w->y, w->u, w->reflect, size);
    const double *z0 = w->B + first * n;
    if (product) {
        double *scratch = w->scratch;
        for (idx i = 0; i < n; i++)
            scratch[i] = i == first ? 1.0 : 0.0;
        reflected(scratch, w->B, w->reflect, first, -1, n);
        z0 = scratch;
    }
    double *dq_null = w->dq_null;
    double step = (value - row_times(a_h, unit, dq_null, n)) / row_times(a_h, unit, z0, n);
    for (idx i = 0; i < n; i++)
        dq_null[i] += step * z0[i];
}

/* out = F F^T x (m): (M M^T)^{-1} x for the factor F that keep_proof kept (m x m). */
static void normal_solve(const double *restrict F, idx m, const double *restrict x, double *restrict out,
                         double *restrict scratch) {
    for (idx i = 0; i < m; i++) { /* F^T x */
        double value = 0.0;
        for (idx j = 0; j < m; j++)
            value += F[j * m + i] * x[j];
        scratch[i] = value;
    }
    for (idx i = 0; i < m; i++) {
        double value = 0.0;
        for (idx j = 0; j < m; j++)
            value += F[i * m + j] * scratch[j];
        out[i] = value;
    }
}

/* With a proof asked: what the pass's factors give the proof of candidate `index` (prove, after the loop, for
 * the answer's only): F with F F^T = (M M^T)^{-1} (R^{-1} of the QR, R^T R = M M^T; or V diag(1 / sigma) of
 * the SVD M = V diag(sigma) U^T) and J dq_N, whose lam = F F^T (s task - J dq_N) is the velocity's task
 * multiplier (s d_task + d_null = dq_N + Z M^T lam), and for the row k that gives the candidate's scale
 * (k >= 0), M Z^T A_k, whose F F^T is the task part of A_k's dependency on [J; A_S]. A pass whose M lost
 * rank proves nothing. Returns whether it left row_in_null's y (and scratch) of row k. */
static ALWAYS_INLINE int keep_proof(const sns_work *w, int product, const double *A, idx m, idx n, idx first,
                                    pinv_t factors, idx index, idx k) {
    w->provable[index] = factors.rank == m && m <= n - first;
    if (!w->provable[index])
        return 0;
    double *F = w->proof_factor + index * m * m;
    if (factors.by == BY_SVD)
        for (idx i = 0; i < m; i++)
            for (idx j = 0; j < m; j++)
                F[i * m + j] = w->V[i * m + j] / w->sigma[j];
    else
        memcpy(F, w->R_inv, sizeof(double) * m * m);
    memcpy(w->proof_rhs + index * m, w->rhs, sizeof(double) * m);
    if (k < 0)
        return 0;
    idx free = n - first;
    row_in_null(w, product, A + k * n, w->unit[k], n, first); /* y = Z^T A_k */
    for (idx i = 0; i < m; i++)
        w->proof_row[index * m + i] = dot(w->M + i * n + first, w->y, free);
    return 1;
}

/* out[:S] = Q_S^T x: x along the directions q_0..q_{S-1} that the saturations took (rows of B, or the product
 * form's first S reflectors, which later ones leave unchanged). */
static void along_saturated(const sns_work *w, int product, idx n, idx S, const double *x, double *out) {
    if (!product) {
        for (idx j = 0; j < S; j++)
            out[j] = dot(w->B + j * n, x, n);
        return;
    }
    double *scratch = w->scratch;
    memcpy(scratch, x, sizeof(double) * n);
    reflected(scratch, w->B, w->reflect, 0, S, n);
    for (idx j = 0; j < S; j++)
        out[j] = scratch[j];
}

/* x (S) <- the solution of T^T x = x, T = w->T (S x S, lower triangular, stride n): A_S = T Q_S^T, so
 * A_S^T x = r for r in the saturated rows' span is T^T x = Q_S^T r. */
static void saturated_solve(const sns_work *w, idx n, idx S, double *x) {
    for (idx j = S - 1; j >= 0; j--) {
        double value = x[j];
        for (idx i = j + 1; i < S; i++)
            value -= w->T[i * n + j] * x[i];
        x[j] = value / w->T[j * n + j];
    }
}

/* g <- u - J^T z (n; u NULL: 0). */
static void less_task(const double *J, idx m, idx n, const double *u, const double *z, double *g) {
    for (idx j = 0; j < n; j++) {
        double value = u != NULL ? u[j] : 0.0;
        for (idx a = 0; a < m; a++)
            value -= J[a * n + j] * z[a];
        g[j] = value;
    }
}

/* g <- g - sum_i x_i A_{h_i} over the rows h_0..h_{count-1} (the saturated rows active[:S], then k); returns |g|. */
static double less_rows(const double *A, const int64_t *active, idx S, idx k, idx n, idx count, const double *x,
                        double *g) {
    for (idx i = 0; i < count; i++) {
        const double *row = A + (i < S ? active[i] : k) * n;
        for (idx j = 0; j < n; j++)
            g[j] -= x[i] * row[j];
    }
    return length(g, n);
}

/* The residual of u on [J; A_S] given its task part z (m): x (S) solves A_S^T x = u - J^T z along the saturated
 * rows (T^T x = Q_S^T (u - J^T z)); returns |u - J^T z - A_S^T x|. g (n) is scratch. */
static double rows_part(const sns_work *w, int product, const double *J, const double *A, const int64_t *active,
                        idx m, idx n, idx S, const double *u, const double *z, double *g, double *x) {
    less_task(J, m, n, u, z, g);
    along_saturated(w, product, n, S, g, x);
    saturated_solve(w, n, S, x);
    return less_rows(A, active, S, -1, n, S, x, g);
}

/* The proof of the answer (exact._Exact._certified; the multipliers of sns_pin.certificate), from the factors
 * of the pass that gave it (keep_proof; `index`: its candidate, or the pass that reached scale 1): the
 * saturated rows S and J are independent (the loop took each row's part outside the others, E11, and M = J Z
 * had rank m at that pass), so
 *  - the norm: dq = J^T lam + A_S^T mu with lam = F F^T (s task - J dq_N) and T^T mu = Q_S^T (dq - J^T lam),
 *    where mu_h <= 0 at an upper bound and >= 0 at a lower one (within CERTIFIED of the largest), the residual
 *    below CERTIFIED |dq|;
 *  - the scale (SCALED, k the row that gives it): A_k = J^T z_J + A_S^T z_S (z_J = F F^T M Z^T A_k, z_S by T,
 *    the residual below CERTIFIED_RANK |A_k|), scaled to -xdot^T z_J = 1: y = z_J, v_S = z_S, v_k = -1, each
 *    v_h leaning on its row's own bound (>= 0 at an upper bound, <= 0 at a lower one), t = 0; OK: y = v = 0, t = 1.
 * Multipliers zeroed for their sign (or, for v, as rounding) must leave the residuals within those tolerances.
 * Leaves proof->certified 0 where a test fails (the exact solve takes over). */
static void prove(const sns_work *w, int product, const double *J, const double *xdot, const double *A,
                  const double *b_min, const double *b_max, idx m, idx n, idx c, idx index, const int64_t *active,
                  const sns_report *report, sns_proof *proof) {
    int scaled = report->status == SNS_SCALED;
    idx S = report->count, k = report->limiting, rows = S + scaled;
    proof->certified = 0;
    if (index < 0 || !w->provable[index] || (report->status != SNS_OK && !scaled) || (scaled && k < 0))
        return;
    const double *dq = w->dq;
    double size = length(dq, n), *g = w->g, *x = w->along, *lam = proof->lam, *mu = proof->mu;
    int64_t *sides = proof->limiting; /* scratch until the end */
    for (idx i = 0; i < rows; i++) { /* each row at one of its bounds */
        idx h = i < S ? active[i] : k;
        double value = row_times(A + h * n, w->unit[h], dq, n), near = SNS_CERTIFIED * (fabs(value) + w->norm[h] * size);
        int up = fabs(value - b_max[h]) <= near, down = fabs(value - b_min[h]) <= near;
        if (!(up || down))
            return;
        sides[i] = up ? 1 : -1;
    }
    for (idx i = 0; i < S; i++) { /* T: row i is A_{h_i} along q_0..q_i (the loop's, in product form) */
        if (!product) {
            along_saturated(w, product, n, i + 1, A + active[i] * n, x);
            for (idx j = 0; j < i + 1; j++)
                w->T[i * n + j] = x[j];
        }
        if (!(fabs(w->T[i * n + i]) > 0.0))
            return;
    }
    const double *F = w->proof_factor + index * m * m;
    double s = report->scale, largest = 0.0;
    for (idx a = 0; a < m; a++)
        g[a] = s * w->task[a] - w->proof_rhs[index * m + a];
    normal_solve(F, m, g, lam, w->scratch);
    for (idx a = 0; a < m; a++)
        largest = pmax(largest, fabs(lam[a]));
    if (!(rows_part(w, product, J, A, active, m, n, S, dq, lam, g, x) <= SNS_CERTIFIED * size))
        return; /* dq is not the minimum-norm velocity of its saturated rows */
    for (idx i = 0; i < S; i++)
        largest = pmax(largest, fabs(x[i]));
    for (idx i = 0; i < S; i++)
        if (x[i] * sides[i] > SNS_CERTIFIED * largest)
            return;
    int zeroed = 0; /* a multiplier of the wrong sign within the tolerance is 0, if still a proof */
    for (idx i = 0; i < S; i++)
        if (x[i] * sides[i] > 0.0) {
            x[i] = 0.0;
            zeroed = 1;
        }
    if (zeroed) { /* the residual again, without them */
        less_task(J, m, n, dq, lam, g);
        if (!(less_rows(A, active, S, k, n, S, x, g) <= SNS_CERTIFIED * size))
            return;
    }
    for (idx h = 0; h < c; h++)
        proof->v[h] = mu[h] = 0.0;
    for (idx i = 0; i < S; i++)
        mu[active[i]] = x[i];
    for (idx a = 0; a < m; a++)
        proof->y[a] = 0.0;
    proof->t = 1.0;
    proof->limits = 0;
    if (!scaled) {
        proof->certified = 1;
        return;
    }
    double *z = proof->y; /* z_J = (M M^T)^{-1} M Z^T A_k, scaled into y below */
    normal_solve(F, m, w->proof_row + index * m, z, w->scratch);
    double dependency = rows_part(w, product, J, A, active, m, n, S, A + k * n, z, g, x);
    if (!(dependency <= SNS_CERTIFIED_RANK * w->norm[k]))
        return; /* A_k is not in the span of J and the saturated rows */
    double along = -dot(xdot, z, m);
    if (!(fabs(along) > 0.0))
        return;
    double most = 1.0 / fabs(along);
    x[S] = -1.0; /* v_k, before the scaling by 1 / along */
    for (idx i = 0; i < S; i++)
        most = pmax(most, fabs(x[i] / along));
    for (idx i = 0; i < rows; i++)
        if (x[i] / along * sides[i] < -SNS_CERTIFIED * most)
            return;
    for (idx a = 0; a < m; a++)
        z[a] /= along;
    zeroed = 0;
    for (idx i = 0; i < rows; i++) { /* of the wrong sign, or rounding: 0 */
        double v = x[i] / along;
        int zero = v * sides[i] < 0.0 || fabs(v) <= SNS_CERTIFIED * most;
        zeroed |= zero;
        x[i] = zero ? 0.0 : v;
    }
    double stationarity = dependency / fabs(along); /* |J^T y + A^T v|, unless some were zeroed: */
    if (zeroed) {
        less_task(J, m, n, NULL, z, g);
        stationarity = less_rows(A, active, S, k, n, rows, x, g);
    }
    if (!(stationarity * size <= SNS_CERTIFIED_RANK))
        return; /* J^T y + A^T v = 0 is not held well enough (the dependency leaned on the zeroed rows) */
    idx limits = 0;
    for (idx i = 0; i < rows; i++) {
        idx h = i < S ? active[i] : k;
        proof->v[h] = x[i];
        if (x[i] != 0.0)
            proof->limiting[limits++] = h; /* sides[i] was read for the last time above */
    }
    proof->t = 0.0;
    proof->limits = limits;
    proof->certified = 1;
}

/* The final check (E10, E17) of w->dq at `scale` with active[:count] saturated, falling back to dq = 0 rather
 * than break a bound; then the status, the residual |J dq - scale xdot| and the report, and dq. Returns
 * whether w->dq was kept (no fallback). */
static ALWAYS_INLINE int result(const sns_work *w, const double *J, const double *xdot, const double *A,
                                 const double *b_min, const double *b_max, idx m, idx n, idx c, double scale, idx count,
                                 idx limiting, int singular, idx iterations, idx task_rank, double *dq,
                                 sns_report *report) {
    double *dq_v = w->dq;
    double max_violation;
    int ok = inside(A, c, n, w->unit, w->norm, w->tol, dq_v, b_min, b_max, &max_violation), kept = ok;
    if (!ok) { /* E10, E17: never return a broken bound */
        for (idx i = 0; i < n; i++)
            dq_v[i] = 0.0;
        scale = 0.0;
        count = 0;
        limiting = -1;
        ok = inside(A, c, n, w->unit, w->norm, w->tol, dq_v, b_min, b_max, &max_violation);
    }
    idx status;
    if (!ok)
        status = SNS_INFEASIBLE;
    else if (singular) {
        status = SNS_SINGULAR;
        scale = 0.0;
    } else
        status = scale >= 1.0 ? SNS_OK : SNS_SCALED;
    double residual = 0.0;
    for (idx i = 0; i < m; i++) {
        double value = -scale * xdot[i];
        for (idx j = 0; j < n; j++)
            value += J[i * n + j] * dq_v[j];
        residual += value * value;
    }
    for (idx i = 0; i < n; i++)
        dq[i] = dq_v[i];
    report->status = status;
    report->iterations = iterations;
    report->task_rank = task_rank;
    report->count = count;
    report->scale = scale;
    report->max_violation = max_violation;
    report->task_residual = sqrt(residual);
    report->limiting = status == SNS_SCALED ? limiting : -1;
    return kept;
}

/* sns_solve for n joints: the reference's _Solve.run. sns_solve (below) also calls it with n = 6 and n = 7
 * written as constants, so that for the common arms the compiler knows every loop's bounds over the joints and
 * unrolls them: the same operations in the same order, so the same bits. */
static ALWAYS_INLINE void solve(const double *J, const double *xdot, const double *A, const double *b_min,
                                const double *b_max, idx m, idx n, idx c, double bound_tol, double rank_tol,
                                double dependence_tol, double damping, double *dq, int64_t *active,
                                sns_report *report, sns_proof *proof) {
    fault_t fault = value_fault(J, xdot, A, b_min, b_max, m, n, c);
    report->fault = fault.code;
    report->fault_argument = fault.argument;
    report->fault_index = fault.index;
    report->status = SNS_NO_MEMORY;
    if (fault.code)
        return;
    double wanted = work_doubles(m, n, c), wanted_ints = work_ints(n, c);
    if (!(wanted + wanted_ints <= 0x1p40))
        return;
    idx doubles = (idx)wanted, ints = (idx)wanted_ints;
    /* doubles and int64s in arrays of their own type on the stack; one malloc'd block holds both */
    double stack[STACK_DOUBLES];
    int64_t stack_ints[STACK_INTS];
    int on_stack = doubles <= STACK_DOUBLES && ints <= STACK_INTS;
    double *block = on_stack ? stack : malloc(sizeof(double) * doubles + sizeof(int64_t) * ints);
    if (block == NULL)
        return;
    const sns_work w = work_carved(block, on_stack ? stack_ints : (int64_t *)(block + doubles), m, n, c);
    int product = n >= PRODUCT_FROM;
    if (!product)
        for (idx i = 0; i < n; i++)
            for (idx j = 0; j < n; j++)
                w.B[i * n + j] = i == j ? 1.0 : 0.0;
    memcpy(w.M, J, sizeof(double) * m * n);
    memset(w.dq_null, 0, sizeof(double) * n); /* the other work arrays are written before they are read */
    double squares = 0.0;
    for (idx i = 0; i < m * n; i++)
        squares += J[i] * J[i];
    double frobenius = sqrt(squares);
    for (idx h = 0; h < c; h++)
        w.free_rows[h] = 1;
    rows_into(A, c, n, w.unit, w.norm);
    double sigma_max = -1.0; /* computed only when a pass needs the SVD */
    idx first = 0, task_rank = m, candidates = 0, iterations = 0, proved = -1; /* proved: the answer's candidate */
    int singular = 0, solved = 0, downdate = 0; /* downdate: R and R_inv hold the last pass's factors */
    double scale = 0.0;
    for (;;) { /* E1: repeat while a free row is violated; E13: rows enter once */
        iterations++;
        idx k = n - first; /* free directions */
        if (iterations > 1 && k < task_rank)
            break; /* E12: rank(J Z) <= k, fewer free directions than task rows */
        pinv_t factors = pinv(&w, J, m, n, first, rank_tol, damping, frobenius, &downdate, &sigma_max);
        if (iterations == 1) {
            task_rank = factors.rank;
            singular = achievable_task(&w, xdot, m, factors.rank, factors.threshold, rank_tol);
        } else if (factors.rank < task_rank)
            break; /* E12: the saturated rows took a task direction */
        velocities(&w, J, A, m, n, c, first, product, factors);
        if (iterations == 1) { /* |y| = |J^# xdot|, or its undamped value where the first pass is damped */
            double speed = factors.damping > 0.0 ? undamped_speed(&w, m, factors.threshold) : length(w.y, k);
            row_tolerances(&w, b_min, b_max, c, speed, bound_tol);
        }
        intervals_t intervals = scale_intervals(&w, b_min, b_max, n, c);
        idx h = most_critical(&w, intervals);
        if (h < 0) {
            if (proof != NULL)
                keep_proof(&w, product, A, m, n, first, factors, proved = candidates, -1);
            for (idx i = 0; i < n; i++)
                w.dq[i] = w.d_task[i] + w.d_null[i];
            scale = 1.0;
            solved = 1;
            break;
        }
        int in_null = 0; /* y = Z^T A_h already: keep_proof's row k is h */
        if (intervals.highest >= intervals.lowest) { /* E6: a scale keeps every row inside */
            w.limits[candidates] = intervals.exact_row;
            if (proof != NULL)
                in_null = keep_proof(&w, product, A, m, n, first, factors, candidates, intervals.exact_row) &&
                          intervals.exact_row == h;
            store_candidate(&w, n, candidates++, intervals, first);
        }
        idx unit = w.unit[h];
        const double *a_h = A + h * n;
        if (!in_null)
            row_in_null(&w, product, a_h, unit, n, first);
        double size = length(w.y, k);
        if (k == 0 || !(size > dependence_tol * w.norm[h]))
            break; /* E11: row h is fixed by the saturated rows, a conflict */
        double value = crossed_bound(&w, b_min, b_max, h);
        double *saturated_row = w.T + first * n; /* prove's T row `first`, in product form */
        if (proof != NULL && product)
            memcpy(saturated_row, w.scratch, sizeof(double) * n); /* A_h along q_0.. q_{first-1}, then y */
        saturate(&w, product, m, n, first, a_h, unit, size, value);
        if (proof != NULL && product) /* along q_first: the new reflector on y, as along_saturated applies it */
            reflected(saturated_row, w.B, w.reflect, first, first + 1, n);
        active[first] = h;
        w.free_rows[h] = 0;
        first++;
    }
    idx count = first, limiting = -1;
    if (!solved) { /* E9: the best candidate that holds, else dq = 0 */
        idx best = best_candidate(A, c, n, w.unit, w.norm, w.tol, b_min, b_max, w.scales, w.dqs, w.held, candidates);
        count = best >= 0 ? w.counts[best] : 0;
        limiting = best >= 0 ? w.limits[best] : -1;
        scale = best >= 0 ? w.scales[best] : 0.0;
        proved = best;
        for (idx i = 0; i < n; i++)
            w.dq[i] = best >= 0 ? w.dqs[best * n + i] : 0.0;
    }
    int kept = result(&w, J, xdot, A, b_min, b_max, m, n, c, scale, count, limiting, singular, iterations, task_rank, dq,
                      report);
    if (proof != NULL) {
        proof->certified = 0;
        if (kept)
            prove(&w, product, J, xdot, A, b_min, b_max, m, n, c, proved, active, report, proof);
    }
    if (!on_stack)
        free(block);
}

/* sns_warm for n joints (see _kernel.h), the reference's warm(): the previous saturation set `rows` (k, at their
 * upper bounds where upper[j]) held at this problem's bounds, with the whole task. dq = M^T nu is the
 * minimum-norm solution of M dq = [xdot; b_S], M = [J; A_S], from the Householder QR of (D M)^T, D scaling
 * M's rows to unit length (R^T R = D M M^T D, nu = D R^{-1} R^{-T} D [xdot; b_S]). It serves when M has full
 * row rank (certified on D M), every row of A is inside
 * the loop's box (half the final tolerance) and every saturated row's multiplier nu has its bound's sign (<= 0
 * at an upper bound, >= 0 at a lower one; any for b_min = b_max): dq = J^T lam + A^T mu is then the KKT point
 * of min |dq|^2 over J dq = xdot and the boxes, the
 * optimal mode's answer at scale 1. The leading m x m block of R is (D_J J)^T's own, so the first m entries of
 * R^{-T} D [xdot; b_S] have the length |J^# xdot|, the speed of the rows' tolerances (E17). */
static ALWAYS_INLINE int warm(const double *J, const double *xdot, const double *A, const double *b_min,
                              const double *b_max, idx m, idx n, idx c, double bound_tol, const int64_t *rows,
                              const int64_t *upper, idx k, double *dq, int64_t *active, sns_report *report,
                              sns_proof *proof) {
    idx p = m + k;
    if (k <= 0 || p > n || value_fault(J, xdot, A, b_min, b_max, m, n, c).code)
        return 0;
    double wanted = (double)p * n + 2.0 * p * p + 5.0 * p + 2.0 * c;
    if (!(wanted + c <= 0x1p40))
        return 0;
    double stack[STACK_DOUBLES];
    int64_t stack_ints[STACK_INTS];
    int on_stack = wanted <= STACK_DOUBLES && c <= STACK_INTS;
    double *block = on_stack ? stack : malloc(sizeof(double) * (idx)wanted + sizeof(int64_t) * c);
    if (block == NULL)
        return 0;
    double *G = block, *R = G + p * n, *R_inv = R + p * p, *betas = R_inv + p * p, *rhs = betas + p, *z = rhs + p;
    double *nu = z + p, *lengths = nu + p, *norm = lengths + p, *tol = norm + c;
    int64_t *unit = on_stack ? stack_ints : (int64_t *)(tol + c);
    int served = 0;
    memcpy(G, J, sizeof(double) * m * n);
    memcpy(rhs, xdot, sizeof(double) * m);
    for (idx j = 0; j < k; j++) {
        idx h = rows[j];
        rhs[m + j] = upper[j] ? b_max[h] : b_min[h];
        memcpy(G + (m + j) * n, A + h * n, sizeof(double) * n);
        if (!isfinite(rhs[m + j]))
            goto done;
    }
    for (idx i = 0; i < p; i++) { /* rows of unit length: the same solution, the rank judged whatever the units */
        lengths[i] = length(G + i * n, n);
        if (!(lengths[i] > 0.0 && lengths[i] < INFINITY))
            goto done;
        for (idx j = 0; j < n; j++)
            G[i * n + j] /= lengths[i];
        rhs[i] /= lengths[i];
    }
    if (!householder(G, p, n, n, R, betas) || !certified_inverse(R, p, R_inv, SNS_CERTIFIED_RANK * sqrt((double)p)))
        goto done;
    normal_solve(R_inv, p, rhs, nu, z); /* z = R^{-T} rhs, nu = R^{-1} z */
    for (idx i = 0; i < p; i++)
        nu[i] /= lengths[i]; /* the multipliers of the rows as given */
    for (idx j = 0; j < k; j++) /* a row with b_min = b_max is held either way: any sign serves */
        if (b_min[rows[j]] != b_max[rows[j]] && (upper[j] ? nu[m + j] > 0.0 : nu[m + j] < 0.0))
            goto done; /* releasing row rows[j] would shorten dq: the set no longer serves */
    for (idx i = 0; i < n; i++) {
        double value = 0.0;
        for (idx r = 0; r < m; r++)
            value += J[r * n + i] * nu[r];
        for (idx j = 0; j < k; j++)
            value += A[rows[j] * n + i] * nu[m + j];
        dq[i] = value;
    }
    rows_into(A, c, n, unit, norm);
    double speed = length(z, m), violation;
    for (idx h = 0; h < c; h++) /* the loop's boxes: half the final tolerance, as a pass is held to */
        tol[h] = row_tolerance(b_min[h], b_max[h], norm[h], speed, bound_tol) / 2;
    if (!inside(A, c, n, unit, norm, tol, dq, b_min, b_max, &violation))
        goto done;
    double residual = 0.0;
    for (idx i = 0; i < m; i++) {
        double value = -xdot[i];
        for (idx j = 0; j < n; j++)
            value += J[i * n + j] * dq[j];
        residual += value * value;
    }
    for (idx j = 0; j < k; j++)
        active[j] = rows[j];
    *report = (sns_report){0, 0, 0, SNS_OK, 0, m, k, 1.0, violation, sqrt(residual), -1};
    if (proof != NULL) { /* the scale: y = 0, v = 0, t = 1; the norm: lam = nu[:m], mu on the saturated rows */
        for (idx i = 0; i < m; i++) {
            proof->y[i] = 0.0;
            proof->lam[i] = nu[i];
        }
        for (idx h = 0; h < c; h++)
            proof->v[h] = proof->mu[h] = 0.0;
        for (idx j = 0; j < k; j++)
            proof->mu[rows[j]] = nu[m + j];
        proof->t = 1.0;
        proof->limits = 0;
        proof->certified = 1;
    }
    served = 1;
done:
    if (!on_stack)
        free(block);
    return served;
}

int SNS_NAME(sns_warm)(const double *J, const double *xdot, const double *A, const double *b_min, const double *b_max,
                       int64_t m, int64_t n, int64_t c, double bound_tol, const int64_t *rows, const int64_t *upper,
                       int64_t k, double *dq, int64_t *active, sns_report *report, sns_proof *proof) {
    if (n == 7)
        return warm(J, xdot, A, b_min, b_max, m, 7, c, bound_tol, rows, upper, k, dq, active, report, proof);
    if (n == 6)
        return warm(J, xdot, A, b_min, b_max, m, 6, c, bound_tol, rows, upper, k, dq, active, report, proof);
    return warm(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rows, upper, k, dq, active, report, proof);
}

void SNS_NAME(sns_solve)(const double *J, const double *xdot, const double *A, const double *b_min, const double *b_max,
                         int64_t m, int64_t n, int64_t c, double bound_tol, double rank_tol, double dependence_tol,
                         double damping, double *dq, int64_t *active, sns_report *report, sns_proof *proof) {
    if (n == 7)
        solve(J, xdot, A, b_min, b_max, m, 7, c, bound_tol, rank_tol, dependence_tol, damping, dq, active, report,
              proof);
    else if (n == 6)
        solve(J, xdot, A, b_min, b_max, m, 6, c, bound_tol, rank_tol, dependence_tol, damping, dq, active, report,
              proof);
    else
        solve(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rank_tol, dependence_tol, damping, dq, active, report,
              proof);
}

#ifndef SNS_VARIANT /* once, in the portable build: the entry points, which pick a build for the CPU */
#if SNS_X86_64_V3
/* libgcc's constructor has read the CPU's features by the time any code of this library runs; the init
 * call returns at once then. */
static int has_x86_64_v3(void) {
    __builtin_cpu_init();
    return __builtin_cpu_supports("x86-64-v3") > 0;
}
#endif

const char *sns_build(void) {
#if SNS_X86_64_V3
    if (has_x86_64_v3())
        return "x86-64-v3";
#endif
    return "portable";
}

void sns_solve(const double *J, const double *xdot, const double *A, const double *b_min, const double *b_max,
               int64_t m, int64_t n, int64_t c, double bound_tol, double rank_tol, double dependence_tol,
               double damping, double *dq, int64_t *active, sns_report *report, sns_proof *proof) {
#if SNS_X86_64_V3
    if (has_x86_64_v3()) {
        sns_solve_x86_64_v3(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rank_tol, dependence_tol, damping, dq,
                            active, report, proof);
        return;
    }
#endif
    sns_solve_portable(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rank_tol, dependence_tol, damping, dq, active,
                       report, proof);
}

int sns_warm(const double *J, const double *xdot, const double *A, const double *b_min, const double *b_max, int64_t m,
             int64_t n, int64_t c, double bound_tol, const int64_t *rows, const int64_t *upper, int64_t k, double *dq,
             int64_t *active, sns_report *report, sns_proof *proof) {
#if SNS_X86_64_V3
    if (has_x86_64_v3())
        return sns_warm_x86_64_v3(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rows, upper, k, dq, active, report,
                                  proof);
#endif
    return sns_warm_portable(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rows, upper, k, dq, active, report, proof);
}

int sns_inside(const double *A, const double *dq, const double *b_min, const double *b_max, const double *tol,
               int64_t n, int64_t c, double *violation) {
#if SNS_X86_64_V3
    if (has_x86_64_v3())
        return sns_inside_x86_64_v3(A, dq, b_min, b_max, tol, n, c, violation);
#endif
    return sns_inside_portable(A, dq, b_min, b_max, tol, n, c, violation);
}
#endif
