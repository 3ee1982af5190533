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
 *    when it ends below scale 1, largest scale first (best_candidate); the reference checks each in its pass.
 *
 * E-numbers refer to ERRATA.md, as in the reference. Sums are taken in a fixed order (dot: in order below
 * 8 terms, else in four interleaved partial sums) and built with -ffp-contract=off: the rounding does not
 * depend on the compiler's choices. Work arrays: doubles and int64s, on the stack up to STACK_DOUBLES and
 * STACK_INTS, else in one block from malloc. max and min are Python's (the first argument unless the second
 * compares greater, or smaller), as in the reference.
 */
#include "_kernel.h"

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
 * The semi-normal equations' rounding grows with the square of M's condition: on arms whose joints saturate one
 * by one (tests/test_kernel_downdate.py) the velocities came out up to 2e-8 (relative) from those of fresh
 * factors with a bound of 1e4, 2e-11 with 1e3 and 7e-12 with 3e2; at 1e8 some broke the final check. Else the
 * pass factors M^T afresh. */
#define DOWNDATE_CONDITION 3e2
/* tests/test_kernel_downdate.py builds a copy with -DDOWNDATE_LEAST=2 (never downdated), whose answers the
 * downdates must give. Never set in a build. */
#ifndef DOWNDATE_LEAST
#define DOWNDATE_LEAST 1e-3
#endif

/* Rows of the work arrays: of size m, of size n, of size c (floats) and of size c (ints). */
enum { SIGMA, BETAS, RHS, TASK, T_TASK, T_RHS, COSINE, SINE, FOLDED, VM_ROWS };
enum { Y, U, D_TASK, D_NULL, DQ_NULL, DQ, REFLECT, W, VN_ROWS };
enum { ALPHA, BETA, NORM, LOWER, UPPER, TOL, LO, HI, EXCESS, VC_ROWS };
enum { FREE, UNIT, VIOLATED, SCREEN, VI_ROWS };
enum { STACK_DOUBLES = 4096, STACK_INTS = 512 }; /* 36 KB: n = 30, c = 70 fits */

typedef int64_t idx;

/* The two functions of _kernel.h are named through SNS_NAME: this file builds them as sns_solve_portable and
 * sns_inside_portable, and _kernel_x86_64_v3.c builds the whole file again for x86-64-v3 (AVX2), which
 * sns_solve and sns_inside (at the end) call on a CPU that has it. */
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

static inline double pmax(double a, double b) { return b > a ? b : a; }
static inline double pmin(double a, double b) { return b < a ? b : a; }

/* How many entries are NaN, infinite or beyond LARGEST in size (one pass, no branch). */
static idx irregular(const double *v, idx size) {
    idx count = 0;
    for (idx i = 0; i < size; i++)
        count += !(fabs(v[i]) <= LARGEST);
    return count;
}

/* How many boxes are not b_min <= b_max with ends in {-inf} U [-LARGEST, LARGEST] and
 * [-LARGEST, LARGEST] U {+inf} (NaN counts). */
static idx bad_boxes(const double *lo, const double *hi, idx c) {
    idx count = 0;
    for (idx h = 0; h < c; h++) {
        double low = lo[h], high = hi[h];
        count += !((low <= high) & (low <= LARGEST) & (high >= -LARGEST) & ((low >= -LARGEST) | (low == -INFINITY)) &
                   ((high <= LARGEST) | (high == INFINITY)));
    }
    return count;
}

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
    if (irregular(J, m * n) + irregular(xdot, m) + irregular(A, c * n) + bad_boxes(b_min, b_max, c) == 0)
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

/* Sums of products a . b: of fewer than LANES_FROM terms in order; of more in four interleaved partial sums,
 * term r into part r mod 4 (the tail after the last full four in order, after the parts were added as
 * (p0 + p1) + (p2 + p3)). GCC and Clang run the four parts as one vector (two in the portable build), other
 * compilers as four scalars: the same operations on every lane, so the same rounding. */
enum { LANES_FROM = 8 };

#if defined(__GNUC__)
typedef double lanes __attribute__((vector_size(4 * sizeof(double))));
#define LOAD(v, p) __builtin_memcpy(&(v), (p), sizeof(v))
#endif

static inline double dot(const double *restrict a, const double *restrict b, idx count) {
    double total = 0.0;
    if (count < LANES_FROM) {
        for (idx r = 0; r < count; r++)
            total += a[r] * b[r];
        return total;
    }
    idx r = 0;
    {
#if defined(__GNUC__)
        lanes part = {0.0, 0.0, 0.0, 0.0}, x, y;
        for (; r + 4 <= count; r += 4) {
            LOAD(x, a + r);
            LOAD(y, b + r);
            part += x * y;
        }
#else
        double part[4] = {0.0, 0.0, 0.0, 0.0};
        for (; r + 4 <= count; r += 4)
            for (int l = 0; l < 4; l++)
                part[l] += a[r + l] * b[r + l];
#endif
        total = (part[0] + part[1]) + (part[2] + part[3]);
    }
    for (; r < count; r++)
        total += a[r] * b[r];
    return total;
}

/* *first = a . b and *second = a . d, each summed as dot sums it, in one pass over a. */
static inline void dot2(const double *restrict a, const double *restrict b, const double *restrict d, idx count,
                        double *first, double *second) {
    double one = 0.0, two = 0.0;
    if (count < LANES_FROM) {
        for (idx r = 0; r < count; r++) {
            one += a[r] * b[r];
            two += a[r] * d[r];
        }
        *first = one;
        *second = two;
        return;
    }
    idx r = 0;
    {
#if defined(__GNUC__)
        lanes part = {0.0, 0.0, 0.0, 0.0}, other = part, x, y, z;
        for (; r + 4 <= count; r += 4) {
            LOAD(x, a + r);
            LOAD(y, b + r);
            LOAD(z, d + r);
            part += x * y;
            other += x * z;
        }
#else
        double part[4] = {0.0, 0.0, 0.0, 0.0}, other[4] = {0.0, 0.0, 0.0, 0.0};
        for (; r + 4 <= count; r += 4)
            for (int l = 0; l < 4; l++) {
                part[l] += a[r + l] * b[r + l];
                other[l] += a[r + l] * d[r + l];
            }
#endif
        one = (part[0] + part[1]) + (part[2] + part[3]);
        two = (other[0] + other[1]) + (other[2] + other[3]);
    }
    for (; r < count; r++) {
        one += a[r] * b[r];
        two += a[r] * d[r];
    }
    *first = one;
    *second = two;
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
 * singular and its rounding amplified by 1 / (1 - |a|^2), so the pass factors afresh. vm: COSINE, SINE, FOLDED. */
static int downdated(double *restrict R, const double *restrict R_inv, idx m, const double *restrict g, idx ld,
                     double *restrict vm) {
    double *restrict cosine = vm + COSINE * m, *restrict sine = vm + SINE * m;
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
    double *restrict folded = vm + FOLDED * m;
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

/* vn[Y, :k] = M^# vm[TASK] and vn[U, :k] = M^# vm[RHS], from the pass's factors (`by`): G holds the QR's
 * reflectors, M itself, or the SVD's rows (m rows of stride ld), R_inv = R^{-1}, and V the SVD's left factor
 * (singular values above threshold count). Both right-hand sides go through the factors together. */
static ALWAYS_INLINE void apply_pinv(double *restrict vm, idx m, const double *restrict G, idx ld, idx k,
                                     const double *restrict R_inv, const double *restrict V, double threshold,
                                     int by, double *restrict vn, idx n) {
    double *restrict y = vn + Y * n, *restrict u = vn + U * n;
    const double *task_r = vm + TASK * m, *rhs_r = vm + RHS * m, *betas = vm + BETAS * m, *sigma_r = vm + SIGMA * m;
    for (idx row = 0; row < k; row++) {
        y[row] = 0.0;
        u[row] = 0.0;
    }
    if (by != BY_SVD) { /* R^{-T} r into y[:m] (reflectors) or vm[T_TASK], vm[T_RHS] (normal equations) */
        double *restrict t_task = by == BY_REFLECTORS ? y : vm + T_TASK * m;
        double *restrict t_rhs = by == BY_REFLECTORS ? u : vm + T_RHS * m;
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
            task = task / sigma;
            rhs = rhs / sigma;
            const double *gj = G + j * ld;
            for (idx row = 0; row < k; row++) {
                y[row] += task * gj[row] / sigma;
                u[row] += rhs * gj[row] / sigma;
            }
        }
    }
}

/* |v[:count]|, rescaled when the sum of squares over- or underflows (FEW_SQUARES). */
static double length(const double *v, idx count) {
    double total = dot(v, v, count);
    if (FEW_SQUARES <= total && total < INFINITY)
        return sqrt(total);
    double big = 0.0;
    for (idx i = 0; i < count; i++)
        big = pmax(big, fabs(v[i]));
    if (big == 0.0 || !(big < INFINITY))
        return big;
    total = 0.0;
    for (idx i = 0; i < count; i++) {
        double x = v[i] / big;
        total += x * x;
    }
    return big * sqrt(total);
}

/* a . v for a row a of A; a joint row (unit >= 0: a = e_unit) reads v[unit], the products with its zeros
 * being exact zeros for finite v. */
static inline double row_times(const double *a, idx unit, const double *v, idx n) {
    return unit >= 0 ? v[unit] : dot(a, v, n);
}

/* The null-space basis Z (n x k, k = n - first) is kept in one of two forms in the n x n block B:
 *  - explicit (n < PRODUCT_FROM): B = Zt, rows first..n-1 are Z's columns, reflected at each saturation;
 *  - product (n >= PRODUCT_FROM): Z = Q[:, first:], Q = H_0 H_1 ... H_{first-1}; H_i = I - r_i v_i v_i^T
 *    acts on coordinates i..n-1, v_i in B[i, i:], r_i in vn[REFLECT, i]. Applying Z costs O(first n) instead
 *    of O(k n), which pays once the arm is wider than 7 joints (few saturations against many free
 *    directions); both forms give the same Z to rounding. */
enum { PRODUCT_FROM = 8 };

/* w <- H_i w for the reflectors i of B (product form) from `from` up to `to` - 1, or down when from > to. */
static void reflected(double *restrict w, const double *restrict B, const double *restrict r, idx from, idx to,
                      idx n) {
    for (idx i = from; i != to; i += from < to ? 1 : -1) {
        const double *v = B + i * n;
        double along = dot(v + i, w + i, n - i) * r[i];
        for (idx j = i; j < n; j++)
            w[j] -= along * v[j];
    }
}

/* d_task = Z vn[Y] and d_null = dq_N - Z vn[U]. */
static void in_basis(const double *restrict B, int product, idx n, idx first, double *restrict vn) {
    double *restrict dt = vn + D_TASK * n, *restrict dn = vn + D_NULL * n;
    const double *y = vn + Y * n, *u = vn + U * n, *dqn = vn + DQ_NULL * n;
    if (product) {
        for (idx i = 0; i < n; i++) {
            dt[i] = i < first ? 0.0 : y[i - first];
            dn[i] = i < first ? 0.0 : u[i - first];
        }
        reflected_two(dt, dn, B, n, vn + REFLECT * n, first - 1, n); /* Q [0; y], Q [0; u] */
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
static void row_values(const double *restrict A, idx c, idx n, const int64_t *restrict vi, const double *restrict vn,
                       double *restrict vc, int null_is_zero) {
    const double *dt = vn + D_TASK * n, *dn = vn + D_NULL * n;
    if (null_is_zero) {
        for (idx h = 0; h < c; h++) {
            vc[ALPHA * c + h] = row_times(A + h * n, vi[UNIT * c + h], dt, n);
            vc[BETA * c + h] = 0.0;
        }
        return;
    }
    for (idx h = 0; h < c; h++) {
        idx unit = vi[UNIT * c + h];
        if (unit >= 0) {
            vc[ALPHA * c + h] = dt[unit];
            vc[BETA * c + h] = dn[unit];
            continue;
        }
        dot2(A + h * n, dt, dn, n, vc + ALPHA * c + h, vc + BETA * c + h);
    }
}

/* screen[h] = 1 for the free rows whose scales (row_scales) the pass must compute, found without a division or a
 * branch (so that the loop runs in vectors; at n = 30 about 7% of the rows, 25-30% at n = 7). Every other free row
 * has lo = 0, hi = 1 and reaches no exact bound below s = 1, so it moves none of the pass's extremes: with a > 0,
 * lower - b <= 0 gives (lower - b) / a <= 0, and upper - b >= a gives (upper - b) / a >= a / a = 1 (a correctly
 * rounded division is monotone), b_max - b >= a the same for the exact bound; mirrored for a < 0; with a = 0,
 * lower <= b <= upper holds at every s. A NaN fails every test and is screened in. */
static void screened(const double *restrict vc, const double *restrict b_min, const double *restrict b_max, idx c,
                     double noise, const int64_t *restrict free_rows, int64_t *restrict screen) {
    const double *alpha = vc + ALPHA * c, *beta = vc + BETA * c, *norm = vc + NORM * c;
    const double *lower = vc + LOWER * c, *upper = vc + UPPER * c;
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
static inline void row_scales(const double *restrict vc, const double *restrict b_min, const double *restrict b_max,
                              idx c, idx h, double noise, double *lo_h, double *hi_h, double *reach_h) {
    double a = vc[ALPHA * c + h], b = vc[BETA * c + h], lower = vc[LOWER * c + h], upper = vc[UPPER * c + h];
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
    *reach_h = fabs(a) > noise * vc[NORM * c + h] ? ((a > 0.0 ? b_max[h] : b_min[h]) - b) / a : INFINITY;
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
 * vn[Y, :k] = Z^T a (norm size > 0) for the entering row a; the Householder reflector H mapping it to
 * -sign(y_0)|y| e_0 gives Z H, whose first column is orthogonal to the saturated rows and whose other
 * columns span the new null space. Built from y / size (|v|^2 in [2, 4]: no underflow for a row of
 * 1e-160); vn[Y] and vn[U] are scratch. */
static void saturate_basis(double *restrict B, int product, double *restrict M, idx m, idx n, idx first,
                           double *restrict vn, double size) {
    idx k = n - first;
    double *restrict y = vn + Y * n, *restrict u = vn + U * n;
    for (idx j = 0; j < k; j++)
        y[j] /= size;
    y[0] += copysign(1.0, y[0]);
    double scale = 2.0 / dot(y, y, k);
    if (product) { /* H_first, in Q's coordinates first..n-1 */
        for (idx j = 0; j < k; j++)
            B[first * n + first + j] = y[j];
        vn[REFLECT * n + first] = scale;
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

/* sns_solve for n joints. sns_solve (below) also calls it with n = 6 and n = 7 written as constants, so that
 * for the common arms the compiler knows every loop's bounds over the joints and unrolls them: the same
 * operations in the same order, so the same bits, 10-25% faster. */
static ALWAYS_INLINE void solve(const double *J, const double *xdot, const double *A, const double *b_min,
                                const double *b_max, idx m, idx n, idx c, double bound_tol, double rank_tol,
                                double dependence_tol, double *dq, int64_t *active_v, sns_report *report) {
    fault_t fault = value_fault(J, xdot, A, b_min, b_max, m, n, c);
    report->fault = fault.code;
    report->fault_argument = fault.argument;
    report->fault_index = fault.index;
    report->status = SNS_NO_MEMORY;
    if (fault.code)
        return;
    /* The work arrays' size in doubles, counted in floating point: no integer overflow, and beyond 2^40
     * (8 TB) no allocation can succeed. */
    double wanted = (double)n * n + 2.0 * m * n + 3.0 * m * m + VM_ROWS * (double)m + VN_ROWS * (double)n +
                    VC_ROWS * (double)c + (n + 1.0) * (n + 1.0);
    double wanted_ints = VI_ROWS * (double)c + 2.0 * (n + 1.0);
    if (!(wanted + wanted_ints <= 0x1p40))
        return;
    idx doubles = (idx)wanted, ints = (idx)wanted_ints;
    /* doubles and int64s in arrays of their own type on the stack; one malloc'd block holds both */
    double stack[STACK_DOUBLES];
    int64_t stack_ints[STACK_INTS];
    int on_stack = doubles <= STACK_DOUBLES && ints <= STACK_INTS;
    double *work = on_stack ? stack : malloc(sizeof(double) * doubles + sizeof(int64_t) * ints);
    if (work == NULL)
        return;
    /* B: the basis Z of null(A_S), explicit or in product form (in_basis); M: columns first..n-1 are J Z;
     * G: the pass's factors of M^T (QR or SVD), first k columns; V: the SVD's left factor; R, R_inv: the QR's
     * triangle and its inverse; vm, vn, vc, vi: vectors of size m, n, c, c. */
    int product = n >= PRODUCT_FROM;
    double *B = work, *M = B + n * n, *G = M + m * n, *V = G + m * n, *R = V + m * m, *R_inv = R + m * m;
    double *vm = R_inv + m * m;
    double *vn = vm + VM_ROWS * m, *vc = vn + VN_ROWS * n;
    int64_t *vi = on_stack ? stack_ints : (int64_t *)(work + doubles);
    /* The passes' candidates (at most n + 1): whether each holds (-1: not checked), scale, velocity (n). */
    int64_t *held = vi + VI_ROWS * c, *counts = held + n + 1;
    double *scales = vc + VC_ROWS * c, *dqs = scales + n + 1;
    if (!product)
        for (idx i = 0; i < n; i++)
            for (idx j = 0; j < n; j++)
                B[i * n + j] = i == j ? 1.0 : 0.0;
    memcpy(M, J, sizeof(double) * m * n);
    memset(vn + DQ_NULL * n, 0, sizeof(double) * n); /* the other work vectors are written before they are read */
    double *sigma_v = vm + SIGMA * m, *task_v = vm + TASK * m, *rhs_v = vm + RHS * m;
    for (idx i = 0; i < m; i++)
        task_v[i] = xdot[i];
    double squares = 0.0;
    for (idx i = 0; i < m * n; i++)
        squares += J[i] * J[i];
    double frobenius = sqrt(squares);
    int64_t *free_v = vi + FREE * c, *unit_v = vi + UNIT * c, *violated_v = vi + VIOLATED * c,
            *screen_v = vi + SCREEN * c;
    double *alpha_v = vc + ALPHA * c, *beta_v = vc + BETA * c, *norm_v = vc + NORM * c, *lower_v = vc + LOWER * c,
           *upper_v = vc + UPPER * c, *tol_v = vc + TOL * c, *lo_v = vc + LO * c, *hi_v = vc + HI * c,
           *excess_v = vc + EXCESS * c;
    double *y = vn + Y * n, *d_task = vn + D_TASK * n, *d_null = vn + D_NULL * n, *dq_null = vn + DQ_NULL * n,
           *dq_v = vn + DQ * n;
    for (idx h = 0; h < c; h++)
        free_v[h] = 1;
    rows_into(A, c, n, unit_v, norm_v);
    double sigma_max = -1.0; /* computed only when a pass needs the SVD */
    idx first = 0, task_rank = m, candidates = 0, iterations = 0;
    int singular = 0, solved = 0, downdate = 0; /* downdate: R and R_inv hold the last pass's factors */
    double scale = 0.0;
    for (;;) { /* E1: repeat while a free row is violated; E13: rows enter once */
        iterations++;
        idx k = n - first; /* free directions */
        if (iterations > 1 && k < task_rank)
            break; /* E12: rank(J Z) <= k, fewer free directions than task rows */
        /* R is downdated from the last pass when it was certified there (R^T R loses the
         * column that the saturation took from M, M[:, first - 1]), and kept while M is well conditioned (and
         * clear of twice a large rank_tol, where rounding could certify it and not a fresh QR); else M^T is
         * factored afresh. */
        int certified = downdate && k >= m && downdated(R, R_inv, m, M + first - 1, n, vm) &&
                        certified_inverse(R, m, R_inv, pmax(2.0 * rank_tol, 1.0 / DOWNDATE_CONDITION) * frobenius);
        int by = BY_NORMAL_EQUATIONS;
        if (!certified) {
            by = BY_REFLECTORS;
            columns_into(M, m, n, first, G);
            certified = k >= m && householder(G, m, n, k, R, vm + BETAS * m) &&
                        certified_inverse(R, m, R_inv, rank_tol * frobenius);
        }
        downdate = certified;
        double threshold = 0.0;
        idx rank = m;
        if (!certified) {
            by = BY_SVD;
            if (sigma_max < 0.0)
                sigma_max = largest_singular_value(J, m, n, G, V, sigma_v);
            threshold = rank_tol * sigma_max;
            columns_into(M, m, n, first, G);
            jacobi_svd(G, m, n, k, V, sigma_v);
            rank = 0;
            for (idx j = 0; j < m; j++)
                if (sigma_v[j] > threshold)
                    rank++;
        }
        if (iterations == 1) {
            task_rank = rank;
            if (rank < m) { /* E12: the achievable part of xdot, in range(J) = span of V's columns */
                for (idx i = 0; i < m; i++)
                    task_v[i] = 0.0;
                for (idx j = 0; j < m; j++)
                    if (sigma_v[j] > threshold) {
                        double weight = 0.0;
                        for (idx i = 0; i < m; i++)
                            weight += V[i * m + j] * xdot[i];
                        for (idx i = 0; i < m; i++)
                            task_v[i] += weight * V[i * m + j];
                    }
                double outside = 0.0, size = 0.0;
                for (idx i = 0; i < m; i++) {
                    double d = xdot[i] - task_v[i];
                    outside += d * d;
                    size += xdot[i] * xdot[i];
                }
                singular = sqrt(outside) > rank_tol * pmax(sqrt(size), 1e-300);
            }
        } else if (rank < task_rank)
            break; /* E12: the saturated rows took a task direction */

        /* d_task = (J Z)^# xdot and d_null = dq_N - (J Z)^# J dq_N, through the same factors */
        for (idx i = 0; i < m; i++)
            rhs_v[i] = dot(J + i * n, dq_null, n);
        apply_pinv(vm, m, by == BY_NORMAL_EQUATIONS ? M + first : G, n, k, R_inv, V, threshold, by, vn, n);
        in_basis(B, product, n, first, vn);
        row_values(A, c, n, vi, vn, vc, first == 0);
        if (SNS_TEST_ALPHA_FACTOR != 1.0)
            for (idx h = 0; h < c; h++)
                alpha_v[h] *= SNS_TEST_ALPHA_FACTOR;
        if (iterations == 1) { /* E17: one tolerance per row, from |J^# xdot| */
            double speed = length(y, k);
            for (idx h = 0; h < c; h++) {
                double magnitude = 0.0;
                if (isfinite(b_min[h]))
                    magnitude = fabs(b_min[h]);
                if (isfinite(b_max[h]))
                    magnitude = pmax(magnitude, fabs(b_max[h]));
                double tol = magnitude > 0.0 ? bound_tol * magnitude : bound_tol * norm_v[h] * speed;
                tol_v[h] = tol < INFINITY ? tol : 0.0; /* no size to go by (0 inf, or beyond 1e308): exact */
                lower_v[h] = b_min[h] - tol_v[h] / 2;
                upper_v[h] = b_max[h] + tol_v[h] / 2;
            }
        }
        /* Scale intervals of the free rows (E4-E8), of those screened in; saturated rows hold for every s. */
        double noise = NOISE * length(d_task, n); /* times |A_h|: alpha_h below it is rounding (E5) */
        screened(vc, b_min, b_max, c, noise, free_v, screen_v);
        double lowest = 0.0, highest = 1.0, smallest = INFINITY; /* smallest: of the hi of violated rows */
        double exact = 1.0;       /* the largest s <= 1 reaching no exact bound (E17), for E6's candidate */
        idx violated = 0;         /* violated_v[:violated]: the free rows with hi < 1, by index */
        for (idx h = 0; h < c; h++) {
            if (!screen_v[h])
                continue;
            double reach;
            row_scales(vc, b_min, b_max, c, h, noise, lo_v + h, hi_v + h, &reach);
            lowest = pmax(lowest, lo_v[h]);
            highest = pmin(highest, hi_v[h]);
            exact = pmin(exact, reach);
            if (hi_v[h] < 1.0) {
                smallest = pmin(smallest, hi_v[h]);
                violated_v[violated++] = h;
            }
        }
        /* Most critical (E8): smallest hi, then the largest excess per unit norm, then the lowest index,
         * with the reference's tie tolerance TIE. */
        idx critical = -1;
        double largest = -INFINITY;
        for (idx v = 0; v < violated; v++) {
            idx h = violated_v[v];
            if (hi_v[h] <= smallest + TIE) {
                double at_one = alpha_v[h] + beta_v[h];
                double excess = pmax(at_one - upper_v[h], lower_v[h] - at_one) / pmax(norm_v[h], 1e-300);
                excess_v[h] = excess;
                largest = pmax(largest, excess);
                critical = h;
            }
        }
        if (critical >= 0) {
            for (idx v = 0; v < violated; v++) {
                idx h = violated_v[v];
                if (hi_v[h] <= smallest + TIE && excess_v[h] >= largest - TIE * pmax(fabs(largest), 1.0)) {
                    critical = h;
                    break;
                }
            }
        }
        if (critical < 0) {
            for (idx i = 0; i < n; i++)
                dq_v[i] = d_task[i] + d_null[i];
            scale = 1.0;
            solved = 1;
            break;
        }
        if (highest >= lowest) { /* E6: a scale keeps every row inside */
            double candidate = pmax(exact, lowest) + 0.0; /* no -0.0 */
            held[candidates] = -1; /* E10: checked after the loop, if the loop does not reach scale 1 */
            scales[candidates] = candidate;
            counts[candidates] = first; /* its saturated rows: active_v[:first], which later passes extend */
            for (idx i = 0; i < n; i++)
                dqs[candidates * n + i] = candidate * d_task[i] + d_null[i];
            candidates++;
        }
        idx h = critical, unit = unit_v[h];
        const double *a_h = A + h * n;
        /* y = Z^T A_h: (Q^T A_h)[first:] in product form; explicit, the test for a joint row taken once,
         * not per basis row as row_times would */
        double *w = vn + W * n;
        if (product) {
            for (idx i = 0; i < n; i++)
                w[i] = unit < 0 ? a_h[i] : i == unit ? 1.0 : 0.0;
            reflected(w, B, vn + REFLECT * n, 0, first, n);
            for (idx j = 0; j < k; j++)
                y[j] = w[first + j];
        } else if (unit >= 0)
            for (idx j = 0; j < k; j++)
                y[j] = B[(first + j) * n + unit];
        else
            for (idx j = 0; j < k; j++)
                y[j] = dot(B + (first + j) * n, a_h, n);
        double size = length(y, k);
        if (k == 0 || !(size > dependence_tol * norm_v[h]))
            break; /* E11: row h is fixed by the saturated rows, a conflict */
        double at_one = alpha_v[h] + beta_v[h], value; /* E2, E14: the bound row h crosses */
        if (at_one > upper_v[h])
            value = b_max[h];
        else if (at_one < lower_v[h])
            value = b_min[h];
        else if (alpha_v[h] > 0.0 || (alpha_v[h] == 0.0 && beta_v[h] > 0.0))
            value = b_max[h];
        else
            value = b_min[h];
        saturate_basis(B, product, M, m, n, first, vn, size);
        /* dq_N + t z with z = Z e_0 (Q e_first, or row first of Zt): the minimum-norm velocity holding row h
         * at its bound too */
        const double *z0 = B + first * n;
        if (product) {
            for (idx i = 0; i < n; i++)
                w[i] = i == first ? 1.0 : 0.0;
            reflected(w, B, vn + REFLECT * n, first, -1, n);
            z0 = w;
        }
        double step = (value - row_times(a_h, unit, dq_null, n)) / row_times(a_h, unit, z0, n);
        for (idx i = 0; i < n; i++)
            dq_null[i] += step * z0[i];
        active_v[first] = h;
        free_v[h] = 0;
        first++;
    }
    idx count = first;
    if (!solved) {
        idx best = best_candidate(A, c, n, unit_v, norm_v, tol_v, b_min, b_max, scales, dqs, held, candidates);
        count = best >= 0 ? counts[best] : 0;
        scale = best >= 0 ? scales[best] : 0.0;
        for (idx i = 0; i < n; i++)
            dq_v[i] = best >= 0 ? dqs[best * n + i] : 0.0;
    }
    double max_violation;
    int ok = inside(A, c, n, unit_v, norm_v, tol_v, dq_v, b_min, b_max, &max_violation);
    if (!ok) { /* E10, E17: never return a broken bound */
        for (idx i = 0; i < n; i++)
            dq_v[i] = 0.0;
        scale = 0.0;
        count = 0;
        ok = inside(A, c, n, unit_v, norm_v, tol_v, dq_v, b_min, b_max, &max_violation);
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
    if (!on_stack)
        free(work);
}

void SNS_NAME(sns_solve)(const double *J, const double *xdot, const double *A, const double *b_min, const double *b_max,
                         int64_t m, int64_t n, int64_t c, double bound_tol, double rank_tol, double dependence_tol,
                         double *dq, int64_t *active, sns_report *report) {
    if (n == 7)
        solve(J, xdot, A, b_min, b_max, m, 7, c, bound_tol, rank_tol, dependence_tol, dq, active, report);
    else if (n == 6)
        solve(J, xdot, A, b_min, b_max, m, 6, c, bound_tol, rank_tol, dependence_tol, dq, active, report);
    else
        solve(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rank_tol, dependence_tol, dq, active, report);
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
               int64_t m, int64_t n, int64_t c, double bound_tol, double rank_tol, double dependence_tol, double *dq,
               int64_t *active, sns_report *report) {
#if SNS_X86_64_V3
    if (has_x86_64_v3()) {
        sns_solve_x86_64_v3(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rank_tol, dependence_tol, dq, active,
                            report);
        return;
    }
#endif
    sns_solve_portable(J, xdot, A, b_min, b_max, m, n, c, bound_tol, rank_tol, dependence_tol, dq, active, report);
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
