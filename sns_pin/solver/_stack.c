/* A stack of tasks: the linear algebra of stack.py's _lower_level, _shifted_boxes and _holds, in C.
 *
 * Level k works in the orthonormal basis Z (n x r) of what the levels above leave. The thin SVD of J_k Z is the
 * one-sided Jacobi of _exact.c on its shorter side (thin_svd), the basis left below the Householder complement
 * of the kept right singular vectors (complement). The singular values are not sorted: the rank keeps those
 * above rank_tol |J_k|_F, wherever they are. The same decisions as stack.py, to rounding (numpy's SVD is
 * LAPACK's), in another basis of the same null space.
 */
#include "_stack.h"
#include "_dense.h"

#include <math.h>
#include <string.h>

int64_t sns_level_work(int64_t m, int64_t r) {
    int64_t p = m < r ? m : r;
    return r * m + p * p + p * m + 2 * p * r + 3 * p + 4 * m + 3 * r;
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

/* The part of y (m) outside the span of the kept rows of U (p x m, orthonormal), into out. */
static void outside(const double *y, const double *U, const double *keep, idx p, idx m, double *out) {
    memcpy(out, y, sizeof(double) * m);
    for (idx j = 0; j < p; j++) {
        if (keep[j] == 0.0)
            continue;
        double along = dot(U + j * m, y, m);
        for (idx i = 0; i < m; i++)
            out[i] -= along * U[j * m + i];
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

/* below (n x (r - rank)) = Z N, N an orthonormal basis of the complement of the rank rows of K (rank x r,
 * orthonormal; overwritten): the last r - rank columns of Q = H_0 ... H_{rank-1}, the Householder QR of K^T,
 * applied to each row of Z (row: r doubles of work, beta: rank). */
static void complement(const double *Z, idx n, idx r, double *K, idx rank, double *beta, double *row, double *below) {
    for (idx j = 0; j < rank; j++) {
        double *h = K + j * r + j, size = length(h, r - j);
        double alpha = h[0] >= 0.0 ? -size : size;
        h[0] -= alpha;
        double squares = dot(h, h, r - j);
        beta[j] = squares > 0.0 ? 2.0 / squares : 0.0;
        for (idx l = j + 1; l < rank; l++) {
            double *column = K + l * r + j, along = beta[j] * dot(h, column, r - j);
            for (idx t = 0; t < r - j; t++)
                column[t] -= along * h[t];
        }
    }
    for (idx i = 0; i < n; i++) {
        memcpy(row, Z + i * r, sizeof(double) * r);
        for (idx j = 0; j < rank; j++) { /* row H_j */
            const double *h = K + j * r + j;
            double along = beta[j] * dot(row + j, h, r - j);
            for (idx t = 0; t < r - j; t++)
                row[j + t] -= along * h[t];
        }
        memcpy(below + i * (r - rank), row + rank, sizeof(double) * (r - rank));
    }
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
                       double *below, double *work, sns_level *level) {
    idx p = m < r ? m : r;
    double *G = work, *V = G + r * m, *sigma = V + p * p, *U = sigma + p, *W = U + p * m, *K = W + p * r;
    double *keep = K + p * r, *beta = keep + p, *drift = beta + p, *ox = drift + m, *od = ox + m, *rhs = od + m;
    double *offset = rhs + m, *coefficient = offset + r, *row = coefficient + r;
    sns_product(J, Z, m, n, r, JZ);
    if (p > 0)
        thin_svd(JZ, m, r, G, V, sigma, U, W);
    double threshold = rank_tol * length(J, m * n);
    idx rank = 0;
    for (idx j = 0; j < p; j++) {
        keep[j] = sigma[j] > threshold ? 1.0 : 0.0;
        if (keep[j] != 0.0)
            memcpy(K + rank++ * r, W + j * r, sizeof(double) * r);
    }
    for (idx i = 0; i < m; i++)
        drift[i] = dot(J + i * n, dq, n); /* what the levels above give this level */
    outside(xdot, U, keep, p, m, ox);
    outside(drift, U, keep, p, m, od);
    double tol = SNS_RANGE_TOL * pmax(pmax(length(xdot, m), length(drift, m)), 2.2250738585072014e-308);
    double outside_x = length(ox, m), outside_d = length(od, m), fixed = 0.0;
    if (outside_d > tol || outside_x > tol)
        fixed = only_scale(ox, od, m, tol);
    for (idx i = 0; i < m; i++) {
        target[i] = fixed > 0.0 ? 0.0 : xdot[i];
        rhs[i] = fixed > 0.0 ? fixed * xdot[i] - drift[i] : -drift[i];
    }
    /* offset = (J Z)^# rhs = sum_j v_j (u_j . rhs) / sigma_j, base = dq + Z offset */
    for (idx t = 0; t < r; t++)
        offset[t] = 0.0;
    for (idx j = 0; j < p; j++) {
        if (keep[j] == 0.0)
            continue;
        double along = dot(U + j * m, rhs, m) / sigma[j];
        for (idx t = 0; t < r; t++)
            offset[t] += along * W[j * r + t];
    }
    for (idx i = 0; i < n; i++)
        base[i] = dq[i] + dot(Z + i * r, offset, r);
    /* the level's task in the coordinates of the range of J Z: J Z u = s target, for u in the span of the kept
     * v_j, is sigma_j v_j . u = s u_j . target; what target has outside that range no u reaches (SINGULAR) */
    double asked = length(target, m);
    level->singular = fixed == 0.0 && length(ox, m) > rank_tol * pmax(asked, 1e-300);
    if (rank > 0) {
        for (idx j = 0, i = 0; j < p; j++) {
            if (keep[j] == 0.0)
                continue;
            rhs[i] = dot(U + j * m, target, m);
            for (idx t = 0; t < r; t++)
                JZ[i * r + t] = sigma[j] * W[j * r + t];
            i++;
        }
        memcpy(target, rhs, sizeof(double) * rank);
    } else /* nothing of J is left in Z: J Z = 0 exactly */
        memset(JZ, 0, sizeof(double) * m * r);
    level->rows = rank > 0 ? rank : m;
    idx left = r - rank;
    complement(Z, n, r, K, rank, beta, row, below); /* the basis left below */
    if (rest != NULL && left > 0) { /* the motion every level leaves free: that of rest */
        for (idx j = 0; j < left; j++) {
            double total = 0.0;
            for (idx i = 0; i < n; i++)
                total += below[i * left + j] * (rest[i] - base[i]);
            coefficient[j] = total;
        }
        for (idx i = 0; i < n; i++)
            base[i] += dot(below + i * left, coefficient, left);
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

void sns_level_free(const double *JZ, const double *target, int64_t rows, int64_t r, const double *Z, int64_t n,
                    const double *base, double *u, double *candidate) {
    for (idx t = 0; t < r; t++)
        u[t] = 0.0;
    for (idx i = 0; i < rows; i++) { /* the rows are orthogonal: (J')^# t' = sum_i J'_i t'_i / |J'_i|^2 */
        double squares = dot(JZ + i * r, JZ + i * r, r), along = squares > 0.0 ? target[i] / squares : 0.0;
        for (idx t = 0; t < r; t++)
            u[t] += along * JZ[i * r + t];
    }
    for (idx i = 0; i < n; i++)
        candidate[i] = base[i] + dot(Z + i * r, u, r);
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
