/* A stack of tasks: the linear algebra of stack.py's _lower_level, _shifted_boxes and _holds, in C.
 *
 * Level k works in the orthonormal basis Z (n x r) of what the levels above leave. Its range is the Householder
 * QR of (J_k Z)^T where that proves full row rank (householder, full_row_rank), else the thin SVD by the
 * one-sided Jacobi of _exact.c on its shorter side (thin_svd), whose singular values are not sorted: the rank
 * keeps those above rank_tol |J_k|_F, wherever they are. The basis left below is the complement of the QR's
 * (complement). The same decisions as stack.py, to rounding (numpy's SVD is LAPACK's), in another basis of the
 * same null space.
 */
#include "_stack.h"
#include "_dense.h"

#include <math.h>
#include <string.h>

int64_t sns_level_work(int64_t m, int64_t r) {
    int64_t p = m < r ? m : r;
    return r * m + p * p + p * m + 2 * p * r + 3 * p + 5 * m + 2 * r + r * r;
}

void sns_product(const double *M, const double *N, int64_t a, int64_t k, int64_t b, double *out) {
    for (idx i = 0; i < a; i++)
        for (idx j = 0; j < b; j++) {
            double total = 0.0;
            for (idx t = 0; t < k; t++)
                total += M[i * k + t] * N[t * b + j];
            out[i * b + j] = total;
        }
}

/* The part of y (m) outside the span of the first `rows` rows of U (orthonormal, rows x m), into out. */
static void outside(const double *y, const double *U, idx rows, idx m, double *out) {
    memcpy(out, y, sizeof(double) * m);
    for (idx j = 0; j < rows; j++) {
        double along = dot(U + j * m, y, m);
        for (idx i = 0; i < m; i++)
            out[i] -= along * U[j * m + i];
    }
}

/* The range of J Z as sns_level_prepare holds it: where `whole` (full row rank), the Householder QR of (J Z)^T
 * (reflectors K, beta; R's diagonal diag, R_jl = K[l, j]); else the kept singular triplets as U (rank x m: u_j)
 * and F (rank x r: sigma_j v_j). */
typedef struct {
    int whole;
    idx m, r, rank;
    const double *K, *beta, *diag, *U, *F;
} range_t;

/* u (r) = (J Z)^# y (y: m; z: m doubles of work): Q_1 R^-T y where whole (backward stable), else
 * sum_j v_j (u_j . y) / sigma_j. */
static void pinv_apply(const range_t *range, const double *y, double *z, double *u) {
    idx m = range->m, r = range->r;
    for (idx t = 0; t < r; t++)
        u[t] = 0.0;
    if (range->whole) {
        for (idx i = 0; i < m; i++) { /* R^T z = y, forward substitution */
            double total = y[i];
            for (idx l = 0; l < i; l++)
                total -= range->K[i * r + l] * z[l];
            z[i] = total / range->diag[i];
        }
        memcpy(u, z, sizeof(double) * m); /* u = Q [z; 0] = H_0 (... H_(m-1) [z; 0]) */
        for (idx j = m - 1; j >= 0; j--) {
            const double *h = range->K + j * r + j;
            double along = range->beta[j] * dot(h, u + j, r - j);
            for (idx t = 0; t < r - j; t++)
                u[j + t] -= along * h[t];
        }
        return;
    }
    for (idx j = 0; j < range->rank; j++) {
        const double *F = range->F + j * r;
        double along = dot(range->U + j * m, y, m) / dot(F, F, r);
        for (idx t = 0; t < r; t++)
            u[t] += along * F[t];
    }
}

/* The thin SVD J Z = sum_j sigma_j u_j v_j^T (m x r, p = min(m, r) terms) by the one-sided Jacobi of _exact.c on
 * the shorter side: the rows of (J Z)^T where r <= m, the rows of J Z where r > m (orthogonalising more rows than
 * they have coordinates costs sweeps that only drive the extra rows to 0). Writes u_j as row j of U (p x m) and
 * v_j as row j of W (p x r), 0 where sigma_j is. */
static void thin_svd(const double *JZ, idx m, idx r, double *G, double *V, double *sigma, double *U, double *W) {
    int columns = r <= m;
    idx p = columns ? r : m, k = columns ? m : r;
    for (idx j = 0; j < p; j++)
        for (idx t = 0; t < k; t++)
            G[j * k + t] = columns ? JZ[t * r + j] : JZ[j * r + t];
    sns_jacobi(G, p, k, k, V, sigma);
    for (idx j = 0; j < p; j++) {
        double inverse = sigma[j] > 0.0 ? 1.0 / sigma[j] : 0.0;
        for (idx i = 0; i < m; i++) /* (J Z)^T = V G: row j of G is sigma_j u_j; J Z = V G: u_j = V e_j */
            U[j * m + i] = columns ? G[j * m + i] * inverse : V[i * p + j];
        for (idx t = 0; t < r; t++)
            W[j * r + t] = columns ? V[t * p + j] : G[j * r + t] * inverse;
    }
}

/* The Householder QR of K^T (K: rank x r, row j a column of K^T; overwritten with the reflectors, reflector j
 * in K[j, j:] with beta[j]): Q = H_0 ... H_{rank-1}, R_jj = diag[j], R_jl = K[l, j] (j < l). */
static void householder(double *K, idx r, idx rank, double *beta, double *diag) {
    for (idx j = 0; j < rank; j++) {
        double *h = K + j * r + j, size = length(h, r - j);
        double alpha = h[0] >= 0.0 ? -size : size;
        h[0] -= alpha;
        diag[j] = alpha;
        double squares = dot(h, h, r - j);
        beta[j] = squares > 0.0 ? 2.0 / squares : 0.0;
        for (idx l = j + 1; l < rank; l++) {
            double *column = K + l * r + j, along = beta[j] * dot(h, column, r - j);
            for (idx t = 0; t < r - j; t++)
                column[t] -= along * h[t];
        }
    }
}

/* below (n x (r - rank)) = Z N, N (r x (r - rank), into N) the last r - rank columns of the Q of householder(): an
 * orthonormal basis of the complement of K's rows; Z NULL: the identity (n = r), below = N. */
static void complement(const double *Z, idx n, idx r, const double *K, idx rank, const double *beta, double *N,
                       double *below) {
    idx left = r - rank;
    double *columns = Z == NULL ? below : N;
    for (idx i = 0; i < r * left; i++)
        columns[i] = 0.0;
    for (idx c = 0; c < left; c++) { /* Q e_(rank + c) = H_0 (H_1 (... H_(rank-1) e_(rank + c))) */
        columns[(rank + c) * left + c] = 1.0;
        for (idx j = rank - 1; j >= 0; j--) {
            const double *h = K + j * r + j;
            double along = 0.0;
            for (idx t = 0; t < r - j; t++)
                along += h[t] * columns[(j + t) * left + c];
            along *= beta[j];
            for (idx t = 0; t < r - j; t++)
                columns[(j + t) * left + c] -= along * h[t];
        }
    }
    if (Z != NULL)
        sns_product(Z, N, n, r, left, below);
}

/* Whether the R of householder() (rank = m rows) proves J Z of full row rank far from the rank threshold:
 * sigma_min(R) >= 1 / |R^-1|_F > 2 threshold, so that the SVD, to rounding, keeps every singular value too.
 * Writes R^-1 (m x m, upper) into inverse. */
static int full_row_rank(const double *K, const double *diag, idx r, idx m, double threshold, double *inverse) {
    double squares = 0.0;
    for (idx j = m - 1; j >= 0; j--) { /* column j of R^-1: R x = e_j, back substitution */
        if (!(fabs(diag[j]) > 0.0))
            return 0;
        for (idx i = m - 1; i >= 0; i--) {
            double total = i == j ? 1.0 : 0.0;
            for (idx l = i + 1; l <= j; l++)
                total -= K[l * r + i] * inverse[l * m + j];
            inverse[i * m + j] = i > j ? 0.0 : total / diag[i];
            squares += inverse[i * m + j] * inverse[i * m + j];
        }
    }
    return isfinite(squares) && 2.0 * threshold * sqrt(squares) < 1.0;
}

/* stack._only_scale: the one s in (0, 1] with s ox = od to tol (1 within SNS_RANGE_TOL of it), or 0 where there
 * is none. */
static double only_scale(const double *ox, const double *od, idx m, double tol) {
    double squares = dot(ox, ox, m);
    if (squares <= tol * tol)
        return 0.0;
    double scale = dot(ox, od, m) / squares;
    if (!(-SNS_RANGE_TOL <= scale && scale <= 1.0 + SNS_RANGE_TOL) || scale <= SNS_RANGE_TOL)
        return 0.0;
    scale = scale >= 1.0 - SNS_RANGE_TOL ? 1.0 : scale;
    double miss = 0.0;
    for (idx i = 0; i < m; i++)
        miss += (scale * ox[i] - od[i]) * (scale * ox[i] - od[i]);
    return sqrt(miss) <= tol ? scale : 0.0;
}

void sns_level_prepare(const double *J, const double *xdot, int64_t m, int64_t n, const double *dq, const double *Z,
                       int64_t r, double rank_tol, const double *rest, double *JZ, double *target, double *base,
                       double *below, double *u, double *free, double *work, sns_level *level) {
    idx p = m < r ? m : r;
    double *G = work, *V = G + r * m, *sigma = V + p * p, *U = sigma + p, *F = U + p * m, *K = F + p * r;
    double *beta = K + p * r, *diag = beta + p, *drift = diag + p, *ox = drift + m, *od = ox + m, *rhs = od + m;
    double *z = rhs + m, *offset = z + m, *coefficient = offset + r, *N = coefficient + r;
    double *inverse = V; /* R^-1 where J Z has full row rank (m <= r: p = m) */
    if (Z == NULL) /* the identity: level 1 */
        memcpy(JZ, J, sizeof(double) * m * n);
    else
        sns_product(J, Z, m, n, r, JZ);
    double threshold = rank_tol * length(J, m * n);
    for (idx i = 0; i < m; i++)
        drift[i] = dot(J + i * n, dq, n); /* what the levels above give this level */
    /* The range of J Z: where it has full row rank (the common case, proven by its QR) all of R^m, the level's
     * task J Z itself; else the thin SVD's kept singular values, the task in the range's coordinates
     * sigma_j v_j^T u = s u_j . target (what target has outside that range no u reaches: SINGULAR). */
    range_t range = {0, m, r, 0, K, beta, diag, U, F};
    if (m <= r && m > 0) {
        memcpy(K, JZ, sizeof(double) * m * r);
        householder(K, r, m, beta, diag);
        range.whole = full_row_rank(K, diag, r, m, threshold, inverse);
    }
    if (range.whole) {
        range.rank = m;
        for (idx i = 0; i < m; i++)
            ox[i] = od[i] = 0.0;
    } else {
        if (p > 0)
            thin_svd(JZ, m, r, G, V, sigma, U, F);
        for (idx j = 0; j < p; j++) {
            if (!(sigma[j] > threshold))
                continue;
            idx kept = range.rank++;
            memmove(U + kept * m, U + j * m, sizeof(double) * m); /* the kept ones first, in order */
            for (idx t = 0; t < r; t++)
                F[kept * r + t] = sigma[j] * F[j * r + t];
        }
        memcpy(K, F, sizeof(double) * range.rank * r);
        householder(K, r, range.rank, beta, diag);
        outside(xdot, U, range.rank, m, ox);
        outside(drift, U, range.rank, m, od);
    }
    idx rank = range.rank;
    double tol = SNS_RANGE_TOL * pmax(pmax(length(xdot, m), length(drift, m)), 2.2250738585072014e-308);
    double outside_x = length(ox, m), outside_d = length(od, m), fixed = 0.0;
    if (outside_d > tol || outside_x > tol)
        fixed = only_scale(ox, od, m, tol);
    for (idx i = 0; i < m; i++) {
        target[i] = fixed > 0.0 ? 0.0 : xdot[i];
        rhs[i] = fixed > 0.0 ? fixed * xdot[i] - drift[i] : -drift[i];
    }
    level->singular = fixed == 0.0 && outside_x > rank_tol * pmax(length(target, m), 1e-300);
    pinv_apply(&range, rhs, z, offset); /* base = dq + Z (J Z)^# rhs */
    pinv_apply(&range, target, z, u);   /* the first pass of the level's solve: free = base + Z u */
    for (idx i = 0; i < n; i++) {
        base[i] = dq[i] + (Z == NULL ? offset[i] : dot(Z + i * r, offset, r));
        free[i] = base[i] + (Z == NULL ? u[i] : dot(Z + i * r, u, r));
    }
    if (!range.whole && rank > 0) {
        for (idx i = 0; i < rank; i++)
            rhs[i] = dot(U + i * m, target, m);
        memcpy(target, rhs, sizeof(double) * rank);
        memcpy(JZ, F, sizeof(double) * rank * r);
    } else if (rank == 0) /* nothing of J is left in Z: J Z = 0 exactly */
        memset(JZ, 0, sizeof(double) * m * r);
    level->rows = rank > 0 ? rank : m;
    idx left = r - rank;
    complement(Z, n, r, K, rank, beta, N, below); /* the basis left below */
    if (rest != NULL && left > 0) { /* the motion every level leaves free: that of rest */
        for (idx j = 0; j < left; j++) {
            double total = 0.0;
            for (idx i = 0; i < n; i++)
                total += below[i * left + j] * (rest[i] - base[i]);
            coefficient[j] = total;
        }
        for (idx i = 0; i < n; i++) {
            double moved = dot(below + i * left, coefficient, left);
            base[i] += moved;
            free[i] += moved;
        }
    }
    level->rank = rank;
    level->left = left;
    level->fixed = fixed > 0.0;
    level->fixed_scale = fixed;
    level->conflict = outside_d > tol && fixed == 0.0;
}

/* max(|b_min_h|, |b_max_h|) over the finite ends (0 where none is). */
static double own_size(double low, double high) {
    return pmax(isfinite(low) ? fabs(low) : 0.0, isfinite(high) ? fabs(high) : 0.0);
}

double sns_shifted_boxes(const double *A, const double *b_min, const double *b_max, const double *base, int64_t n,
                         int64_t c, double bound_tol, double *lower, double *upper, double *near) {
    double speed = length(base, n), ratio = 1.0;
    int larger = 0;
    for (idx h = 0; h < c; h++) {
        double moved = dot(A + h * n, base, n), own = own_size(b_min[h], b_max[h]);
        near[h] = pmax(bound_tol * own, SNS_ROUNDING * length(A + h * n, n) * speed);
        lower[h] = b_min[h] - moved;
        upper[h] = b_max[h] - moved;
        if (fabs(lower[h]) <= near[h])
            lower[h] = 0.0;
        if (fabs(upper[h]) <= near[h])
            upper[h] = 0.0;
        double shifted = own_size(lower[h], upper[h]);
        if (shifted > own && own > 0.0) {
            ratio = larger ? pmin(ratio, own / shifted) : own / shifted;
            larger = 1;
        }
    }
    return larger ? pmax(bound_tol * ratio, 4 * SNS_EPS) : bound_tol;
}

void sns_out_of_reach(const double *A, double *AZ, int64_t n, int64_t r, int64_t c, double *lower, double *upper) {
    for (idx h = 0; h < c; h++)
        if (length(AZ + h * r, r) <= SNS_FREE_ROW_TOL * length(A + h * n, n)) {
            for (idx t = 0; t < r; t++)
                AZ[h * r + t] = 0.0;
            lower[h] = -INFINITY;
            upper[h] = INFINITY;
        }
}

int sns_stack_holds(const double *A, const double *b_min, const double *b_max, const double *dq, int64_t n, int64_t c,
                    double bound_tol, double *tol, double *violation) {
    double speed = length(dq, n);
    for (idx h = 0; h < c; h++) { /* numerics.row_tolerances of the speed |dq| */
        double own = own_size(b_min[h], b_max[h]);
        double value = own > 0.0 ? bound_tol * own : bound_tol * length(A + h * n, n) * speed;
        tol[h] = value < INFINITY ? value : 0.0;
    }
    return sns_inside(A, dq, b_min, b_max, tol, n, c, violation) == 1; /* out of memory (-1): not shown to hold */
}

int sns_strictly_inside(const double *A, const double *b_min, const double *b_max, const double *x, int64_t n,
                        int64_t c) {
    for (idx h = 0; h < c; h++) {
        double row = dot(A + h * n, x, n);
        if (!(b_min[h] <= row && row <= b_max[h])) /* NaN: not inside */
            return 0;
    }
    return 1;
}
