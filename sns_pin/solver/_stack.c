/* A stack of tasks: the linear algebra of stack.py's _lower_level, _shifted_boxes and _holds, in C.
 *
 * Level k works in the orthonormal basis Z (n x r) of what the levels above leave. The SVD of J_k Z is the
 * one-sided Jacobi of _exact.c on its columns (the rows of (J_k Z)^T): (J_k Z)^T = V G with the rows of G
 * orthogonal, row j being sigma_j u_j^T, so J_k Z = sum_j sigma_j u_j v_j^T with v_j column j of V. The
 * singular values are not sorted: the rank keeps those above rank_tol |J_k|_F, wherever they are. The same
 * decisions as stack.py, to rounding (numpy's SVD is LAPACK's).
 */
#include "_stack.h"
#include "_dense.h"

#include <math.h>
#include <string.h>

int64_t sns_level_work(int64_t m, int64_t r) { return r * m + r * r + 4 * r + 4 * m; }

void sns_product(const double *M, const double *N, int64_t a, int64_t k, int64_t b, double *out) {
    for (idx i = 0; i < a; i++)
        for (idx j = 0; j < b; j++) {
            double total = 0.0;
            for (idx t = 0; t < k; t++)
                total += M[i * k + t] * N[t * b + j];
            out[i * b + j] = total;
        }
}

/* The part of y (m) outside the range of the kept rows of G (row j: sigma_j u_j^T), into out. */
static void outside(const double *y, const double *G, const double *sigma, const double *keep, idx r, idx m,
                    double *out) {
    memcpy(out, y, sizeof(double) * m);
    for (idx j = 0; j < r; j++) {
        if (keep[j] == 0.0)
            continue;
        double along = dot(G + j * m, y, m) / (sigma[j] * sigma[j]);
        for (idx i = 0; i < m; i++)
            out[i] -= along * G[j * m + i];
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
    double *G = work, *V = G + r * m, *sigma = V + r * r, *keep = sigma + r, *drift = keep + r, *ox = drift + m;
    double *od = ox + m, *rhs = od + m, *offset = rhs + m, *coefficient = offset + r;
    sns_product(J, Z, m, n, r, JZ);
    for (idx j = 0; j < r; j++)
        for (idx i = 0; i < m; i++)
            G[j * m + i] = JZ[i * r + j];
    if (r > 0)
        sns_jacobi(G, r, m, m, V, sigma);
    double threshold = rank_tol * length(J, m * n);
    idx rank = 0;
    for (idx j = 0; j < r; j++) {
        keep[j] = sigma[j] > threshold ? 1.0 : 0.0;
        rank += sigma[j] > threshold;
    }
    for (idx i = 0; i < m; i++)
        drift[i] = dot(J + i * n, dq, n); /* what the levels above give this level */
    outside(xdot, G, sigma, keep, r, m, ox);
    outside(drift, G, sigma, keep, r, m, od);
    double tol = SNS_RANGE_TOL * pmax(pmax(length(xdot, m), length(drift, m)), 2.2250738585072014e-308);
    double outside_x = length(ox, m), outside_d = length(od, m), fixed = 0.0;
    if (outside_d > tol || outside_x > tol)
        fixed = only_scale(ox, od, m, tol);
    for (idx i = 0; i < m; i++) {
        target[i] = fixed > 0.0 ? 0.0 : xdot[i];
        rhs[i] = fixed > 0.0 ? fixed * xdot[i] - drift[i] : -drift[i];
    }
    /* offset = (J Z)^# rhs, base = dq + Z offset */
    for (idx t = 0; t < r; t++)
        offset[t] = 0.0;
    for (idx j = 0; j < r; j++) {
        if (keep[j] == 0.0)
            continue;
        double along = dot(G + j * m, rhs, m) / (sigma[j] * sigma[j]);
        for (idx t = 0; t < r; t++)
            offset[t] += along * V[t * r + j];
    }
    for (idx i = 0; i < n; i++)
        base[i] = dq[i] + dot(Z + i * r, offset, r);
    /* the basis left below, Z V_null, column by column in the order of V's */
    idx left = 0;
    for (idx j = 0; j < r; j++) {
        if (keep[j] != 0.0)
            continue;
        for (idx i = 0; i < n; i++) {
            double total = 0.0;
            for (idx t = 0; t < r; t++)
                total += Z[i * r + t] * V[t * r + j];
            below[i * (r - rank) + left] = total;
        }
        left++;
    }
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
    if (rank < (m < r ? m : r)) /* J Z truncated to its rank: what is left of J in Z is then exactly 0 */
        for (idx i = 0; i < m; i++)
            for (idx t = 0; t < r; t++) {
                double total = 0.0;
                for (idx j = 0; j < r; j++)
                    if (keep[j] != 0.0)
                        total += G[j * m + i] * V[t * r + j];
                JZ[i * r + t] = total;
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
