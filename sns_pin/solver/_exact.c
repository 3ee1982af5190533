/* The exact solve: sns_pin/solver/exact.py and active_set.py (the numpy specification), in C.
 *
 * Same phases, same decisions, same answers (to rounding) as the specification, but for exact._Exact._certified,
 * which the kernel makes from its own factors (prove in _kernel.c, asked for by the entry): the SVD of J, then in the
 * coordinates (s, w) of dq = s d0 + N w the scale phase min (s - 1)^2 warm-started at the greedy answer,
 * the norm phase min |w|^2 with s fixed, phase 0 (the elastic problem) where no start is known, and the
 * RELAXED and INFEASIBLE answers. What changes is the linear algebra:
 *
 *  - J (m <= n) is first factored as J^T = Q R (Householder). Where 1 / |R^{-1}|_F > rank_tol |J|_F
 *    (so sigma_min > rank_tol sigma_max: rank m for certain) the solve works with J = R^T Q_1^T, where
 *    exact.py has U diag(sigma) V^T: J^# = Q_1 R^{-T}, N = Q_2, and the RELAXED phase's error
 *    coordinates are R^T Q_1^T dq instead of diag(sigma) V^T dq (the same |J dq - xdot|). Otherwise a
 *    one-sided Jacobi SVD of R^T (or of J's rows, m > n or rank lost) decides the rank as exact.py, with
 *    singular values sorted as LAPACK's, and N completes V by the reflectors of its QR;
 *  - the active-set method (minimise) factors its working rows by a Householder QR with column pivoting
 *    (rank: |R_jj| > RANK max(1, |R_00|), where active_set.py takes singular values): the step is the
 *    projection of the gradient on the face's null space, applied by the reflectors; the multipliers are
 *    R^{-1} Q^T of the gradient. A blocking row is appended to the factors of the step before (qr_appended)
 *    unless it is longer than R_00; a row that leaves has them made afresh. Where the working rows lose
 *    rank, or the penalised coordinates are neither all nor one, the minimum-norm least squares (min_norm)
 *    take a Householder QR where the system is well posed, else a Jacobi SVD, as active_set.least_squares;
 *  - exact._at_bounds's rank test (singular values above INDEPENDENT) is certified from the triangle of
 *    a QR where it can be, else taken from a Jacobi SVD.
 *
 * The functions are named after the specification's: svd_of_j (svd_by_qr) and setup (_Exact.__init__), scale_rows,
 * phase_zero (with _elastic's rows), run, start_of (_start), inside (_inside), at_bounds, multipliers,
 * relaxed, infeasible and result (_result); _least_norm is inline in run; minimise is active_set.minimise. Work arrays:
 * one block of doubles and one of int64s, on the stack up to STACK_DOUBLES and STACK_INTS, else from
 * malloc, carved once per call.
 */
#include "_exact.h"
#include "_dense.h"
#include "_stack.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define EPS SNS_EPS
#define MAX_SWEEPS 60
#define FEASIBLE SNS_EXACT_FEASIBLE /* a phase-0 distance below this is none */
#define RESOLVED (2.0 * STEP)       /* exact.RESOLVED: nor one below this max(1, |(z, t)|) that leaves rows in their slacks */
#define SPREAD SNS_EXACT_SPREAD     /* rows' lengths spread wider: phase 0 first measures per unit row */
#define RANK SNS_ACTIVE_RANK        /* a singular value below this (relative, at least 1) is rank lost */
#define WELL 1e-8                   /* min_norm solves by QR where every singular value is this far (relative) from 0 */
#define STEP SNS_ACTIVE_STEP        /* a shorter step (relative to max(1, |z|)) is none */
#define SIGN SNS_ACTIVE_SIGN        /* a multiplier below -SIGN |gradient| is negative */
#define FACE SNS_ACTIVE_FACE        /* one penalised coordinate: its projection below FACE cond(W) is rounding */
#define TRUSTED SNS_ACTIVE_TRUSTED  /* a projection above this is a direction, untested */
#define INDEPENDENT SNS_EXACT_INDEPENDENT /* _at_bounds: a row adds to the rank when its singular value passes this */
#define FULL SNS_EXACT_FULL         /* a scale within this of 1 is 1 */
#define UNREACHABLE SNS_EXACT_UNREACHABLE /* a bound this far from 0 (in units of kappa) is beyond reach */


enum { STACK_DOUBLES = 4096, STACK_INTS = 512 }; /* work arrays on the stack up to 32 KB and 4 KB, else malloc */


/* One-sided Jacobi SVD of the rows G[:a, :k] (stride ld), in place: G_in = V G_out with V (a x a,
 * orthogonal; not kept when NULL) and the rows of G_out mutually orthogonal, row j being sigma_j u_j^T. */
static void jacobi(double *G, idx a, idx ld, idx k, double *V, double *sigma) {
    double big = 0.0;
    for (idx i = 0; i < a; i++) {
        if (V != NULL)
            for (idx j = 0; j < a; j++)
                V[i * a + j] = i == j ? 1.0 : 0.0;
        for (idx r = 0; r < k; r++)
            big = pmax(big, fabs(G[i * ld + r]));
    }
    if (!(big > 0.0 && big < INFINITY)) {
        for (idx j = 0; j < a; j++)
            sigma[j] = big == 0.0 ? 0.0 : length(G + j * ld, k);
        return;
    }
    double negligible = 0.0;
    for (idx i = 0; i < a; i++)
        for (idx r = 0; r < k; r++) {
            G[i * ld + r] /= big;
            negligible += G[i * ld + r] * G[i * ld + r];
        }
    negligible *= EPS * EPS;
    for (int sweep = 0; sweep < MAX_SWEEPS; sweep++) {
        int rotated = 0;
        for (idx i = 0; i < a - 1; i++)
            for (idx j = i + 1; j < a; j++) {
                double *gi = G + i * ld, *gj = G + j * ld;
                double alpha = 0.0, beta = 0.0, gamma = 0.0;
                for (idx r = 0; r < k; r++) {
                    alpha += gi[r] * gi[r];
                    beta += gj[r] * gj[r];
                    gamma += gi[r] * gj[r];
                }
                if (alpha <= negligible || beta <= negligible || gamma * gamma <= EPS * EPS * alpha * beta)
                    continue;
                rotated = 1;
                double zeta = (beta - alpha) / (2.0 * gamma), t;
                if (fabs(zeta) > 1e150)
                    t = 0.5 / zeta;
                else
                    t = copysign(1.0, zeta) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double cs = 1.0 / sqrt(1.0 + t * t), sn = cs * t;
                for (idx r = 0; r < k; r++) {
                    double x = gi[r], z = gj[r];
                    gi[r] = cs * x - sn * z;
                    gj[r] = sn * x + cs * z;
                }
                if (V != NULL)
                    for (idx r = 0; r < a; r++) {
                        double x = V[r * a + i], z = V[r * a + j];
                        V[r * a + i] = cs * x - sn * z;
                        V[r * a + j] = sn * x + cs * z;
                    }
            }
        if (!rotated)
            break;
    }
    for (idx j = 0; j < a; j++) {
        for (idx r = 0; r < k; r++)
            G[j * ld + r] *= big;
        sigma[j] = sqrt(dot(G + j * ld, G + j * ld, k));
    }
}

void sns_jacobi(double *G, int64_t a, int64_t ld, int64_t k, double *V, double *sigma) { jacobi(G, a, ld, k, V, sigma); }

/* Scratch of the small dense algebra, sized for the largest problem of a solve: K coordinates, R rows. */
typedef struct {
    double *T;           /* R x K: the rows being factored (qr) */
    double *beta, *diag; /* K: the reflectors' scales and R's diagonal */
    idx *perm;           /* R: the pivoting */
    double *copy;        /* K x R: min_norm's matrix */
    double *W;           /* K x K: min_norm's rotations; the basis of a face (minimise) */
    double *sigma;       /* R */
    double *x, *y;       /* R: solutions */
} algebra;

/* Householder step j of qr on column j of a.T (already reflected by steps 0..j-1), of norm size: R_jj, the
 * reflector, and the columns after it (j + 1 .. w - 1) reflected. */
static void householder_step(algebra *a, idx k, idx j, idx w, double size) {
    double *v = a->T + j * k + j, head = v[0];
    a->diag[j] = -copysign(size, head);
    v[0] = head - a->diag[j];
    a->beta[j] = 2.0 / dot(v, v, k - j);
    for (idx i = j + 1; i < w; i++) {
        double *u = a->T + i * k + j;
        double along = a->beta[j] * dot(v, u, k - j);
        for (idx r = 0; r < k - j; r++)
            u[r] -= along * v[r];
    }
}

/* Householder QR of M = G_W^T (k x w: column i is row rows[i] of G, stride ld; rows NULL: the first w rows),
 * with column pivoting: M P = Q R, Q = H_0 ... H_{rank-1}. Stops at the first |R_jj| <= RANK max(1, |R_00|).
 * Column i of M is a.T[i * k:], reflector j is T[j * k + j:] with a.beta[j]; R_ji (j < i) is T[i * k + j],
 * R_jj is a.diag[j]. Returns the rank. */
static idx qr(algebra *a, const double *G, idx ld, idx k, const idx *rows, idx w) {
    for (idx i = 0; i < w; i++) {
        memcpy(a->T + i * k, G + (rows != NULL ? rows[i] : i) * ld, sizeof(double) * k);
        a->perm[i] = i;
    }
    idx rank = 0, top = w < k ? w : k;
    double first = 0.0;
    for (idx j = 0; j < top; j++) {
        idx pivot = j;
        double best = -1.0;
        for (idx i = j; i < w; i++) {
            double squares = dot(a->T + i * k + j, a->T + i * k + j, k - j);
            if (squares > best) {
                best = squares;
                pivot = i;
            }
        }
        if (pivot != j) {
            for (idx r = 0; r < k; r++) {
                double swap = a->T[j * k + r];
                a->T[j * k + r] = a->T[pivot * k + r];
                a->T[pivot * k + r] = swap;
            }
            idx swap = a->perm[j];
            a->perm[j] = a->perm[pivot];
            a->perm[pivot] = swap;
        }
        double size = sqrt(best);
        if (j == 0)
            first = size;
        if (!(size > RANK * pmax(1.0, first)))
            break;
        householder_step(a, k, j, w, size);
        rank++;
    }
    return rank;
}

/* x <- Q^T x (transposed) or Q x, Q of qr's rank reflectors. */
static void reflect(const algebra *a, idx k, idx rank, double *x, int transposed) {
    for (idx step = 0; step < rank; step++) {
        idx j = transposed ? step : rank - 1 - step;
        const double *v = a->T + j * k + j;
        double along = a->beta[j] * dot(v, x + j, k - j);
        for (idx r = 0; r < k - j; r++)
            x[j + r] -= along * v[r];
    }
}

/* qr's factors of G_W^T, of full rank w, with row h of G appended as column w: the reflectors applied to it,
 * then the Householder step qr takes where the new column is the only one left (the earlier columns keep
 * their pivoting). The same factorisation in exact arithmetic, in O(k w) instead of O(k w^2). Returns the
 * rank (w where the new column lies in the span of the others, to RANK), or -1 where the new row is longer
 * than R_00: a fresh qr would pivot it first, and its rank test (relative to its first pivot) would differ. */
static idx qr_appended(algebra *a, const double *G, idx ld, idx k, idx h, idx w) {
    double *u = a->T + w * k;
    if (w > 0 && !(sqrt(dot(G + h * ld, G + h * ld, k)) <= fabs(a->diag[0])))
        return -1;
    memcpy(u, G + h * ld, sizeof(double) * k);
    a->perm[w] = w;
    if (w >= k)
        return w;
    reflect(a, k, w, u, 1);
    double size = sqrt(dot(u + w, u + w, k - w));
    if (!(size > RANK * pmax(1.0, w == 0 ? size : fabs(a->diag[0]))))
        return w;
    householder_step(a, k, w, w + 1, size);
    return w + 1;
}

/* min_norm where M (p x d, p <= d, stride ld) has full rank p with 1 / |R^{-1}|_F above WELL max(1, |R|_F), so
 * that every singular value is kept (they lie between those bounds, within sqrt(p)): then x = Q [R^{-T} rhs; 0]
 * from the Householder QR M^T = Q R (qr's steps, unpivoted, on a copy in a.copy), in O(d p^2) where the Jacobi
 * SVD takes sweeps. The same x in exact arithmetic. Returns 0 where M is not that well posed (x then holds
 * scratch). a.W holds the reflectors' scales, a.sigma R's diagonal; rhs and x (d, not aliased) may be a.y and
 * a.x. */
static int well_posed(algebra *a, const double *M, idx ld, idx p, idx d, const double *rhs, double *x) {
    algebra q = *a; /* column j of M^T is q.T[j * d:] */
    q.T = a->copy;
    q.beta = a->W;
    q.diag = a->sigma;
    for (idx j = 0; j < p; j++)
        memcpy(q.T + j * d, M + j * ld, sizeof(double) * d);
    for (idx j = 0; j < p; j++) {
        double size = sqrt(dot(q.T + j * d + j, q.T + j * d + j, d - j));
        if (!(size > 0.0))
            return 0;
        householder_step(&q, d, j, p, size);
    }
    const double *diag = q.diag, *R = q.T; /* R_ij (i < j) is R[j * d + i] */
    double frobenius = 0.0, inverse = 0.0, *y = x;
    for (idx j = 0; j < p; j++) {
        frobenius += diag[j] * diag[j];
        for (idx i = 0; i < j; i++)
            frobenius += R[j * d + i] * R[j * d + i];
    }
    for (idx l = 0; l < p; l++) /* |R^{-1}|_F, column by column: R^{-1} e_l by back substitution */
        for (idx i = l; i >= 0; i--) {
            double value = i == l ? 1.0 : 0.0;
            for (idx j = i + 1; j <= l; j++)
                value -= R[j * d + i] * y[j];
            y[i] = value / diag[i];
            inverse += y[i] * y[i];
        }
    if (!(1.0 / sqrt(inverse) > WELL * pmax(1.0, sqrt(frobenius))))
        return 0;
    for (idx j = 0; j < p; j++) { /* R^T y = rhs */
        double value = rhs[j];
        for (idx i = 0; i < j; i++)
            value -= R[j * d + i] * y[i];
        y[j] = value / diag[j];
    }
    for (idx r = p; r < d; r++)
        x[r] = 0.0;
    reflect(&q, d, p, x, 0); /* x = Q [y; 0] */
    return 1;
}

/* x (d) = the minimum-norm least-squares solution of M x = rhs (M: p x d, stride ld), singular values below
 * RANK max(1, sigma_max) dropped (active_set.least_squares): by well_posed's QR where it takes M, else by a
 * Jacobi SVD of the shorter side. */
static void min_norm(algebra *a, const double *M, idx p, idx d, idx ld, const double *rhs, double *x) {
    int by_rows = p <= d; /* the Jacobi rows: M's (p of length d), else M^T's (d of length p) */
    if (by_rows && p > 0 && well_posed(a, M, ld, p, d, rhs, x))
        return;
    for (idx j = 0; j < d; j++)
        x[j] = 0.0;
    if (p == 0 || d == 0)
        return;
    idx rows = by_rows ? p : d, width = by_rows ? d : p;
    for (idx i = 0; i < p; i++)
        for (idx j = 0; j < d; j++) {
            if (by_rows)
                a->copy[i * d + j] = M[i * ld + j];
            else
                a->copy[j * p + i] = M[i * ld + j];
        }
    jacobi(a->copy, rows, width, width, a->W, a->sigma);
    double big = 0.0;
    for (idx j = 0; j < rows; j++)
        big = pmax(big, a->sigma[j]);
    double cut = RANK * pmax(1.0, big);
    for (idx j = 0; j < rows; j++) {
        double sigma = a->sigma[j];
        if (!(sigma > cut))
            continue;
        const double *g = a->copy + j * width;
        if (by_rows) { /* M = W G: x += g_j (W[:, j] . rhs) / sigma_j^2 */
            double along = 0.0;
            for (idx r = 0; r < p; r++)
                along += a->W[r * p + j] * rhs[r];
            along /= sigma * sigma;
            for (idx r = 0; r < d; r++)
                x[r] += along * g[r];
        } else { /* M^T = W G: x += W[:, j] (g_j . rhs) / sigma_j^2 */
            double along = dot(g, rhs, p) / (sigma * sigma);
            for (idx r = 0; r < d; r++)
                x[r] += along * a->W[r * d + j];
        }
    }
}

/* Rows l <= G z <= u of a problem: G (r x k, stride ld). Rows pairs + h (h < pairs) repeat rows h but for
 * their last column (phase 0's elastic rows), so that minimise takes the rest of their products once. */
typedef struct {
    const double *G;
    idx ld, r, k;
    const double *lower, *upper;
    idx pairs;
} rows_t;

/* End point of minimise (active_set.Optimum): z (k), the working rows with their sides (+1 upper, -1
 * lower) and multipliers nu >= 0, count of them; converged 0 when the pass limit was reached. */
typedef struct {
    double *z, *nu;
    idx *rows, *sides;
    idx count;
    int converged;
} optimum;

/* Scratch of minimise and at_bounds, R rows and K coordinates at most. */
typedef struct {
    algebra a;
    double *step, *gradient, *rhs; /* K */
    double *rates, *norms;          /* R */
    double *heads;                  /* 2 R: the paired rows' products but for the last column, rates then values */
    idx *free_rows;                 /* R */
    idx *sides;                     /* R: at_bounds's */
} scratch;

/* active_set._face_noise: FACE times the condition number of the working rows G[rows[:w]] at unit length, of
 * their rank largest singular values (a Jacobi SVD in a->copy and a->sigma; the QR factors are kept). */
static double face_noise(algebra *a, const double *G, idx ld, idx k, const idx *rows, idx w, idx rank) {
    idx kept = 0;
    for (idx i = 0; i < w; i++) {
        const double *g = G + rows[i] * ld;
        double size = sqrt(dot(g, g, k));
        if (!(size > 0.0))
            continue;
        for (idx j = 0; j < k; j++)
            a->copy[kept * k + j] = g[j] / size;
        kept++;
    }
    if (rank <= 0 || rank > kept)
        return 0.0;
    double *sigma = a->sigma; /* free until the multipliers, which set it afresh */
    jacobi(a->copy, kept, k, k, NULL, sigma);
    for (idx i = 1; i < kept; i++) /* descending */
        for (idx j = i; j > 0 && sigma[j] > sigma[j - 1]; j--) {
            double t = sigma[j];
            sigma[j] = sigma[j - 1];
            sigma[j - 1] = t;
        }
    return sigma[rank - 1] > 0.0 ? FACE * sigma[0] / sigma[rank - 1] : 0.0;
}

/* active_set.minimise: min 1/2 sum_{penalised} (z_i - target_i)^2 over p from the feasible start and the
 * working rows (rows[:count], sides), which may be out's own arrays. */
static void minimise(scratch *s, const rows_t *p, const unsigned char *penalised, const double *target,
                     const double *start, const idx *rows, const idx *sides, idx count, optimum *out) {
    idx r = p->r, k = p->k, ld = p->ld;
    const double *G = p->G;
    algebra *a = &s->a;
    memmove(out->z, start, sizeof(double) * k);
    if (count > 0) {
        memmove(out->rows, rows, sizeof(idx) * count);
        memmove(out->sides, sides, sizeof(idx) * count);
    }
    out->count = count;
    double *z = out->z, *step = s->step, *gradient = s->gradient;
    idx marked = 0, single = -1;
    for (idx i = 0; i < k; i++)
        if (penalised[i]) {
            marked++;
            single = i;
        }
    for (idx h = 0; h < r; h++) {
        s->free_rows[h] = 1;
        s->norms[h] = sqrt(dot(G + h * ld, G + h * ld, k));
    }
    for (idx i = 0; i < count; i++)
        s->free_rows[out->rows[i]] = 0;
    idx limit = 50 + 10 * (r + k);
    idx factored = -1; /* the working rows a's factors hold at full rank (-1: none): a blocking row appends */
    for (idx pass = 0; pass < limit; pass++) {
        idx w = out->count, rank = -1;
        if (factored == w)
            rank = w; /* a full step: the same working rows */
        else if (factored >= 0 && factored + 1 == w)
            rank = qr_appended(a, G, ld, k, out->rows[factored], factored);
        if (rank < 0)
            rank = qr(a, G, ld, k, out->rows, w);
        factored = rank == w ? w : -1;
        for (idx i = 0; i < k; i++)
            step[i] = 0.0;
        if (rank < k && marked == k) { /* the projection of target - z on the face */
            for (idx i = 0; i < k; i++)
                step[i] = target[i] - z[i];
            reflect(a, k, rank, step, 1);
            for (idx i = 0; i < rank; i++)
                step[i] = 0.0;
            reflect(a, k, rank, step, 0);
        } else if (rank < k && marked == 1) { /* along the projection b of e_single: b (f - z) / |b|^2 */
            step[single] = 1.0;
            reflect(a, k, rank, step, 1);
            for (idx i = 0; i < rank; i++)
                step[i] = 0.0;
            double squares = dot(step + rank, step + rank, k - rank), size = sqrt(squares);
            int elastic = p->pairs > 0; /* phase 0's rows meet every z: the face test is not made */
            if (size > RANK * pmax(1.0, size) &&
                (elastic || size > TRUSTED || size > face_noise(a, G, ld, k, out->rows, w, rank))) {
                reflect(a, k, rank, step, 0);
                double along = (target[single] - z[single]) / squares;
                for (idx i = 0; i < k; i++)
                    step[i] *= along;
            } else
                for (idx i = 0; i < k; i++)
                    step[i] = 0.0;
        } else if (rank < k && marked > 0) { /* the basis of the face, its penalised rows' least squares */
            idx d = k - rank;
            double *basis = a->W + k * k; /* d x k: basis[j] = Q e_{rank + j} */
            for (idx j = 0; j < d; j++) {
                double *b = basis + j * k;
                for (idx i = 0; i < k; i++)
                    b[i] = i == rank + j ? 1.0 : 0.0;
                reflect(a, k, rank, b, 0);
            }
            idx q = 0;
            for (idx i = 0; i < k; i++)
                if (penalised[i]) {
                    for (idx j = 0; j < d; j++)
                        s->rhs[q * d + j] = basis[j * k + i]; /* basis[penalised] (q x d) */
                    a->y[q] = target[i] - z[i];
                    q++;
                }
            min_norm(a, s->rhs, q, d, d, a->y, a->x);
            for (idx j = 0; j < d; j++)
                for (idx i = 0; i < k; i++)
                    step[i] += basis[j * k + i] * a->x[j];
        }
        double size = sqrt(dot(step, step, k));
        if (size <= STEP * pmax(1.0, sqrt(dot(z, z, k)))) {
            for (idx i = 0; i < k; i++)
                gradient[i] = penalised[i] ? z[i] - target[i] : 0.0;
            if (w == 0) {
                out->converged = 1;
                return;
            }
            double *signed_nu = a->x;
            if (rank == w) { /* M P = Q R: nu = P R^{-1} (Q^T (-gradient))[:w] */
                for (idx i = 0; i < k; i++)
                    a->y[i] = -gradient[i];
                reflect(a, k, rank, a->y, 1);
                for (idx i = w - 1; i >= 0; i--) {
                    double value = a->y[i];
                    for (idx l = i + 1; l < w; l++)
                        value -= a->T[l * k + i] * a->sigma[l];
                    a->sigma[i] = value / a->diag[i];
                }
                for (idx i = 0; i < w; i++)
                    signed_nu[a->perm[i]] = a->sigma[i];
            } else { /* rank lost: the SVD's minimum-norm least squares of G_W^T nu = -gradient */
                double *Mt = s->rhs; /* G_W^T: k x w */
                for (idx i = 0; i < w; i++)
                    for (idx j = 0; j < k; j++)
                        Mt[j * w + i] = G[out->rows[i] * ld + j];
                for (idx i = 0; i < k; i++)
                    a->y[i] = -gradient[i];
                double *solution = a->x + w; /* past signed_nu's w entries */
                min_norm(a, Mt, k, w, w, a->y, solution);
                memmove(signed_nu, solution, sizeof(double) * w);
            }
            idx worst = 0;
            for (idx i = 0; i < w; i++) {
                out->nu[i] = signed_nu[i] * (double)out->sides[i];
                if (out->nu[i] < out->nu[worst])
                    worst = i;
            }
            if (out->nu[worst] >= -SIGN * pmax(sqrt(dot(gradient, gradient, k)), 1e-300)) {
                for (idx i = 0; i < w; i++)
                    out->nu[i] = pmax(out->nu[i], 0.0);
                out->converged = 1;
                return;
            }
            s->free_rows[out->rows[worst]] = 1; /* and, with one row fewer, qr factors afresh */
            for (idx i = worst; i + 1 < w; i++) {
                out->rows[i] = out->rows[i + 1];
                out->sides[i] = out->sides[i + 1];
            }
            out->count--;
            continue;
        }
        idx blocking = -1;
        double nearest = INFINITY, tiny = 1e-13 * size;
        idx pairs = p->pairs, last = k - 1;
        for (idx h = 0; h < r; h++) {
            const double *g = G + h * ld;
            double rate, value, reach = INFINITY;
            if (h < 2 * pairs) { /* a pair's shared columns once, then each row's last one */
                double *heads = s->heads + (h < pairs ? h : h - pairs);
                if (h < pairs)
                    dot2(g, step, z, last, heads, heads + r);
                rate = heads[0] + g[last] * step[last];
                value = heads[r] + g[last] * z[last];
            } else
                dot2(g, step, z, k, &rate, &value);
            s->rates[h] = rate;
            if (s->free_rows[h] && fabs(rate) > tiny * pmax(s->norms[h], 1.0)) {
                reach = rate > 0.0 ? (p->upper[h] - value) / rate : (p->lower[h] - value) / rate;
                reach = reach < 0.0 ? 0.0 : reach; /* NaN stays NaN */
            }
            if (isnan(reach)) { /* numpy's argmin: the first NaN */
                blocking = h;
                nearest = reach;
                break;
            }
            if (blocking < 0 || reach < nearest) {
                blocking = h;
                nearest = reach;
            }
        }
        if (blocking < 0 || !(nearest < 1.0)) {
            for (idx i = 0; i < k; i++)
                z[i] += step[i];
            continue;
        }
        for (idx i = 0; i < k; i++)
            z[i] += nearest * step[i];
        out->rows[out->count] = blocking;
        out->sides[out->count] = s->rates[blocking] > 0.0 ? 1 : -1;
        out->count++;
        s->free_rows[blocking] = 0;
    }
    for (idx i = 0; i < out->count; i++)
        out->nu[i] = 0.0;
    out->converged = 0;
}

/* Whether the rows G[rows[:count]] and G[h] (k long) have count + 1 singular values above INDEPENDENT
 * (numpy's matrix_rank with that tol), from a Jacobi SVD. */
static int independent(scratch *s, const double *G, idx ld, idx k, const idx *rows, idx count, idx h) {
    idx a = count + 1;
    if (a > k)
        return 0;
    double *copy = s->a.copy;
    for (idx i = 0; i < count; i++)
        memcpy(copy + i * k, G + rows[i] * ld, sizeof(double) * k);
    memcpy(copy + count * k, G + h * ld, sizeof(double) * k);
    jacobi(copy, a, k, k, NULL, s->a.sigma);
    idx rank = 0;
    for (idx i = 0; i < a; i++)
        rank += s->a.sigma[i] > INDEPENDENT;
    return rank == a;
}

/* exact._at_bounds: of candidates[:total] (rows of p, repeats skipped), those at a bound at z (within 1e-12
 * (1 + |G_h z|)) and independent of the ones chosen before, into rows and sides; returns their count.
 *
 * The chosen rows are kept as a Householder QR (columns of M = G_C^T, M = Q R) with R^{-1}: a candidate's
 * R' = [R, u; 0, rho] (u, rho from Q^T G_h) has sigma_min <= |rho| and sigma_min >= 1 / |R'^{-1}|_F, which
 * decide the rank test but where INDEPENDENT lies between them (then a Jacobi SVD does). */
static idx at_bounds(scratch *s, const rows_t *p, const double *z, const idx *candidates, idx total, idx *rows,
                     idx *sides) {
    algebra *a = &s->a;
    idx chosen = 0, k = p->k;
    double inverse_squares = 0.0; /* |R^{-1}|_F^2 */
    double *R_inv = a->W, *x = a->x; /* k x k, stride k */
    for (idx i = 0; i < total; i++) {
        idx h = candidates[i];
        int repeated = 0;
        for (idx j = 0; j < i && !repeated; j++)
            repeated = candidates[j] == h;
        if (repeated || chosen >= k)
            continue;
        const double *g = p->G + h * p->ld;
        double value = dot(g, z, k), near = 1e-12 * (1.0 + fabs(value));
        idx side = fabs(value - p->upper[h]) <= near ? 1 : fabs(value - p->lower[h]) <= near ? -1 : 0;
        if (side == 0)
            continue;
        double *u = a->T + chosen * k;
        memcpy(u, g, sizeof(double) * k);
        reflect(a, k, chosen, u, 1);
        double squares = dot(u + chosen, u + chosen, k - chosen), rho = sqrt(squares);
        if (!(rho > INDEPENDENT))
            continue;
        double along = 0.0;
        for (idx l = 0; l < chosen; l++) { /* x = R^{-1} u[:chosen] */
            double value_l = 0.0;
            for (idx j = l; j < chosen; j++)
                value_l += R_inv[l * k + j] * u[j];
            x[l] = value_l;
            along += value_l * value_l;
        }
        double inverse = inverse_squares + (along + 1.0) / squares;
        if (!(1.0 / sqrt(inverse) > INDEPENDENT) && !independent(s, p->G, p->ld, k, rows, chosen, h))
            continue;
        double head = u[chosen];
        a->diag[chosen] = -copysign(rho, head);
        u[chosen] = head - a->diag[chosen];
        a->beta[chosen] = 2.0 / dot(u + chosen, u + chosen, k - chosen);
        for (idx l = 0; l < chosen; l++)
            R_inv[l * k + chosen] = -x[l] / a->diag[chosen];
        R_inv[chosen * k + chosen] = 1.0 / a->diag[chosen];
        inverse_squares = inverse;
        rows[chosen] = h;
        sides[chosen] = side;
        chosen++;
    }
    return chosen;
}

/* One exact solve (exact._Exact), in coordinates normalised by the problem's size kappa. */
typedef struct {
    const double *J, *xdot, *A, *b_min, *b_max;
    idx m, n, c;
    idx rank, d, r; /* rank(J), d = n - rank columns of N, r rows of nonzero length */
    int singular;
    double kappa, weight; /* weight: the median |A_h| of the rows (exact._weights) */
    int units;            /* phase 0's violation in the rows' own units (1) or per unit row (exact.own_units) */
    double *Ut, *sigma, *Vt, *Nt; /* rank x m, rank, rank x n, d x n: U^T, sigma, V^T, N^T */
    double *Rm;                   /* m x m: R of J^T = Q R where the middle factor is R^T (triangular) */
    int triangular;               /* J = U M V^T with M = R^T, U = I (1), or M = diag(sigma) (0) */
    double *task, *d0;            /* m, n */
    double *norms, *tol;          /* c: |A_h|, the rows' tolerances */
    idx *rows;                    /* r: the rows of nonzero length */
    double *hat;                  /* r x n: A[rows] / norms */
    double *lower, *upper, *slack; /* r + 1: the rows' exact bounds and half tolerances, over norms kappa */
    double *Gs;                    /* (r + 1) x (1 + d): the scale phase's rows (scale_rows) */
    double *lo, *hi;               /* r + 1: its bounds (lower, upper and 0 <= s <= 1) */
    double *Ge, *elo, *ehi;        /* (2 (r + 1) + 1) x (n + 2): phase 0's elastic rows */
    double *Gr;                    /* r x n: the relaxed rows */
    double *columns;               /* n x (1 + d): scale_rows's [d0 / kappa, N] */
    double *shifted_lo, *shifted_hi, *shift; /* r: bounds shifted by a fixed part of dq */
    double *zs, *vec, *vec2;                 /* n + 2, n + 2, max(m, n, c) */
    unsigned char *penalised;                /* n + 2 */
    idx *candidates, *wrows, *wsides;        /* R */
    idx *order;                              /* m: J's singular values by size */
    optimum first, second, zero;             /* the phases' ends (scale or error; norm; phase 0) */
    scratch s;
} exact_t;

/* The work arrays' sizes, in doubles and int64s, for m, n, c (as sns_exact carves them). */
static void sizes_of(idx m, idx n, idx c, idx R, idx K, idx big, double *doubles, double *ints) {
    double M = (double)m, N = (double)n, C = (double)c, Rd = (double)R, Kd = (double)K;
    *doubles = 2 * M * M + 3 * M + 2 * M * N + N * N + N + 2 * C + C * N + 5 * (C + 1) + (C + 1) * (N + 1) +
               Rd * Kd + 2 * Rd + C * N + 3 * C + 2 * Kd + (double)big + 3 * (Kd + Rd) + Rd * Kd + 2 * Kd +
               Kd * Rd + 2 * Kd * Kd + Rd + 2 * Rd + Kd + Rd + 2 * Kd + Kd * Rd + 4 * Rd + N * (N + 1) + M * M +
               M * N + M;
    *ints = 6 * Rd + 3 * Rd + C + 3 * Rd + M + (Kd + 8) / 8 + 1;
}

static inline double *carve(double **next, idx size) {
    double *start = *next;
    *next += size;
    return start;
}

static inline idx *carve_ints(idx **next, idx size) {
    idx *start = *next;
    *next += size;
    return start;
}

/* The order of sig[:count] by decreasing value (insertion sort, stable) into order, and the rank: the count
 * above rank_tol times the largest (0 when that is 0). */
static idx ranked(const double *sig, idx count, idx *order, double rank_tol) {
    for (idx i = 0; i < count; i++) {
        idx j = i;
        while (j > 0 && sig[order[j - 1]] < sig[i]) {
            order[j] = order[j - 1];
            j--;
        }
        order[j] = i;
    }
    double top = count > 0 ? sig[order[0]] : 0.0;
    idx rank = 0;
    if (top > 0.0)
        for (idx i = 0; i < count; i++)
            rank += sig[order[i]] > rank_tol * top;
    return rank;
}

/* The SVD of J by its QR first, for m <= n: J^T = Q R (Householder, no pivoting), then the Jacobi SVD of
 * R^T (m x m): R^T = W diag(sigma) X^T gives J = W diag(sigma) (Q X)^T, and N = Q [0; I]. Returns 0 (for
 * svd_of_j's direct SVD) when the rank is below m. */
static int svd_by_qr(exact_t *e, double rank_tol, double *Jw, double *Um, double *sig) {
    idx m = e->m, n = e->n;
    algebra *a = &e->s.a;
    memcpy(a->T, e->J, sizeof(double) * m * n); /* column j of J^T is row j of J */
    for (idx j = 0; j < m; j++) {
        double *v = a->T + j * n + j, squares = dot(v, v, n - j), head = v[0];
        if (!(squares > 0.0 && squares < INFINITY))
            return 0;
        a->diag[j] = -copysign(sqrt(squares), head);
        v[0] = head - a->diag[j];
        a->beta[j] = 2.0 / dot(v, v, n - j);
        for (idx i = j + 1; i < m; i++) {
            double *u = a->T + i * n + j, along = a->beta[j] * dot(v, u, n - j);
            for (idx r = 0; r < n - j; r++)
                u[r] -= along * v[r];
        }
    }
    for (idx i = 0; i < m; i++) /* R, upper triangular */
        for (idx j = 0; j < m; j++)
            e->Rm[i * m + j] = j > i ? a->T[j * n + i] : j == i ? a->diag[i] : 0.0;
    /* rank m is certain when 1 / |R^{-1}|_F (<= sigma_min) passes rank_tol |J|_F (>= sigma_max): J's
     * factors are then Q and R (J^# = Q R^{-T}), with no SVD */
    double inverse = 0.0, frobenius;
    for (idx col = 0; col < m; col++) { /* R^{-1}, column by column, in Jw */
        for (idx row = col; row >= 0; row--) {
            double value = row == col ? 1.0 : 0.0;
            for (idx inner = row + 1; inner <= col; inner++)
                value -= e->Rm[row * m + inner] * Jw[inner * m + col];
            Jw[row * m + col] = value / e->Rm[row * m + row];
            inverse += Jw[row * m + col] * Jw[row * m + col];
        }
    }
    frobenius = dot(e->J, e->J, m * n);
    if (inverse > 0.0 && inverse < INFINITY && frobenius < INFINITY &&
        1.0 / sqrt(inverse) > rank_tol * sqrt(frobenius)) {
        e->triangular = 1;
        e->rank = m;
        e->d = n - m;
        for (idx i = 0; i < m; i++)
            for (idx j = 0; j < m; j++)
                e->Ut[i * m + j] = i == j ? 1.0 : 0.0;
        for (idx i = 0; i < n; i++) { /* V^T: Q's first m columns; N^T: the rest */
            double *b = i < m ? e->Vt + i * n : e->Nt + (i - m) * n;
            for (idx j = 0; j < n; j++)
                b[j] = i == j ? 1.0 : 0.0;
            reflect(a, n, m, b, 0);
        }
        return 1;
    }
    for (idx i = 0; i < m; i++) /* row i of R^T: R[0..i][i] */
        for (idx j = 0; j < m; j++)
            Jw[i * m + j] = e->Rm[j * m + i];
    jacobi(Jw, m, m, m, Um, sig);
    idx rank = ranked(sig, m, e->order, rank_tol);
    if (rank < m)
        return 0;
    e->rank = rank;
    e->d = n - rank;
    for (idx i = 0; i < rank; i++) {
        idx j = e->order[i];
        e->sigma[i] = sig[j];
        for (idx b = 0; b < m; b++)
            e->Ut[i * m + b] = Um[b * m + j];
        double *v = e->Vt + i * n;
        for (idx b = 0; b < n; b++)
            v[b] = b < m ? Jw[j * m + b] / sig[j] : 0.0;
        reflect(a, n, m, v, 0);
    }
    for (idx j = 0; j < e->d; j++) {
        double *b = e->Nt + j * n;
        for (idx i = 0; i < n; i++)
            b[i] = i == m + j ? 1.0 : 0.0;
        reflect(a, n, m, b, 0);
    }
    return 1;
}

/* The SVD of J (exact._Exact.__init__'s first lines): U^T, sigma, V^T of its rank, N^T of the rest. */
static void svd_of_j(exact_t *e, double rank_tol, double *Jw, double *Um, double *sig) {
    idx m = e->m, n = e->n;
    if (m <= n && svd_by_qr(e, rank_tol, Jw, Um, sig))
        return;
    memcpy(Jw, e->J, sizeof(double) * m * n);
    jacobi(Jw, m, n, n, Um, sig);
    idx rank = ranked(sig, m, e->order, rank_tol);
    rank = rank < n ? rank : n;
    e->rank = rank;
    e->d = n - rank;
    for (idx i = 0; i < rank; i++) {
        idx j = e->order[i];
        e->sigma[i] = sig[j];
        for (idx b = 0; b < m; b++)
            e->Ut[i * m + b] = Um[b * m + j];
        for (idx b = 0; b < n; b++)
            e->Vt[i * n + b] = Jw[j * n + b] / sig[j];
    }
    /* N: the reflectors of the QR of V (columns: V's) applied to e_rank, ..., e_{n-1} */
    algebra *a = &e->s.a;
    idx kept = qr(a, e->Vt, n, n, NULL, rank);
    for (idx j = 0; j < e->d; j++) {
        double *b = e->Nt + j * n;
        for (idx i = 0; i < n; i++)
            b[i] = i == kept + j ? 1.0 : 0.0;
        reflect(a, n, kept, b, 0);
    }
}

/* x (rank) <- M^{-1} x (transposed 0) or M^{-T} x (transposed 1), J = U M V^T. */
static void middle_solve(const exact_t *e, double *x, int transposed) {
    idx rank = e->rank, m = e->m;
    if (!e->triangular) {
        for (idx i = 0; i < rank; i++)
            x[i] /= e->sigma[i];
        return;
    }
    const double *R = e->Rm;
    if (!transposed) /* R^T y = x, forward */
        for (idx i = 0; i < rank; i++) {
            double value = x[i];
            for (idx j = 0; j < i; j++)
                value -= R[j * m + i] * x[j];
            x[i] = value / R[i * m + i];
        }
    else /* R y = x, backward */
        for (idx i = rank - 1; i >= 0; i--) {
            double value = x[i];
            for (idx j = i + 1; j < rank; j++)
                value -= R[i * m + j] * x[j];
            x[i] = value / R[i * m + i];
        }
}

/* out (rank) = M x. */
static void middle_times(const exact_t *e, const double *x, double *out) {
    idx rank = e->rank, m = e->m;
    for (idx i = 0; i < rank; i++) {
        double value = 0.0;
        if (!e->triangular)
            value = e->sigma[i] * x[i];
        else
            for (idx j = 0; j <= i; j++)
                value += e->Rm[j * m + i] * x[j];
        out[i] = value;
    }
}

/* x (n) -> U M^{-T} V^T x (m): (J^#)^T x (exact._pinv_t). */
static void pinv_t(const exact_t *e, const double *x, double *out, double *scratch_rank) {
    for (idx i = 0; i < e->rank; i++)
        scratch_rank[i] = dot(e->Vt + i * e->n, x, e->n);
    middle_solve(e, scratch_rank, 1);
    for (idx a = 0; a < e->m; a++) {
        double total = 0.0;
        for (idx i = 0; i < e->rank; i++)
            total += e->Ut[i * e->m + a] * scratch_rank[i];
        out[a] = total;
    }
}

/* The median of v[:count] (count > 0, reordered), as numpy's: the mean of the two middle values of an even count. */
static double median_of(double *v, idx count) {
    idx middle = count / 2, low = 0, high = count - 1;
    while (low < high) { /* quickselect: v[middle] in its sorted place, smaller ones before it */
        double pivot = v[(low + high) / 2];
        idx i = low, j = high;
        while (i <= j) {
            while (v[i] < pivot)
                i++;
            while (v[j] > pivot)
                j--;
            if (i <= j) {
                double swap = v[i];
                v[i++] = v[j];
                v[j--] = swap;
            }
        }
        if (middle <= j)
            high = j;
        else if (middle >= i)
            low = i;
        else
            break;
    }
    if (count % 2)
        return v[middle];
    double below = v[0];
    for (idx i = 1; i < middle; i++)
        below = pmax(below, v[i]);
    return (below + v[middle]) / 2.0;
}

/* exact._Exact.__init__ from the SVD on: task, d0, the rows' lengths and tolerances, kappa, the unit rows and
 * their bounds. Returns whether some row of zero length has 0 outside its box (constant_out). */
static int setup(exact_t *e, double bound_tol, double *reach) {
    idx m = e->m, n = e->n, c = e->c, rank = e->rank;
    double *coefficients = e->vec2;
    for (idx i = 0; i < rank; i++)
        coefficients[i] = dot(e->Ut + i * m, e->xdot, m);
    for (idx a = 0; a < m; a++) {
        double value = 0.0;
        for (idx i = 0; i < rank; i++)
            value += e->Ut[i * m + a] * coefficients[i];
        e->task[a] = rank < m ? value : e->xdot[a];
    }
    for (idx i = 0; i < rank; i++)
        coefficients[i] = dot(e->Ut + i * m, e->task, m);
    middle_solve(e, coefficients, 0);
    for (idx b = 0; b < n; b++) {
        double value = 0.0;
        for (idx i = 0; i < rank; i++)
            value += e->Vt[i * n + b] * coefficients[i];
        e->d0[b] = value;
    }
    double speed = length(e->d0, n);
    idx r = 0, found = 0;
    int constant_out = 0;
    for (idx h = 0; h < c; h++) {
        double norm = length(e->A + h * n, n), lo = e->b_min[h], hi = e->b_max[h];
        double magnitude = pmax(isfinite(lo) ? fabs(lo) : 0.0, isfinite(hi) ? fabs(hi) : 0.0);
        double fallback = bound_tol * norm * speed;
        fallback = fallback < INFINITY ? fallback : 0.0;
        e->norms[h] = norm;
        e->tol[h] = magnitude > 0.0 ? bound_tol * magnitude : fallback;
    }
    double kappa = speed;
    for (idx side = 0; side < 2; side++)
        for (idx h = 0; h < c; h++) {
            double value = fabs((side ? e->b_max[h] : e->b_min[h]) / e->norms[h]);
            if (isfinite(value) && value > 0.0)
                reach[found++] = value;
        }
    if (found > 0)
        kappa = pmax(kappa, median_of(reach, found));
    e->kappa = kappa > 0.0 ? kappa : 1.0;
    /* a row that cannot move is constant: a zero row, or one whose box lies beyond UNREACHABLE kappa from 0 */
    for (idx h = 0; h < c; h++) {
        double norm = e->norms[h], lo = e->b_min[h], hi = e->b_max[h];
        double beyond = pmax(pmax(lo, -hi), 0.0) / (norm * e->kappa);
        if (norm > 0.0 && beyond <= UNREACHABLE)
            e->rows[r++] = h;
        else
            constant_out |= lo - e->tol[h] > 0.0 || hi + e->tol[h] < 0.0;
    }
    e->r = r;
    double shortest = INFINITY, longest = 0.0;
    for (idx i = 0; i < r; i++) {
        reach[i] = e->norms[e->rows[i]];
        shortest = pmin(shortest, reach[i]);
        longest = pmax(longest, reach[i]);
    }
    e->units = r == 0 || longest <= SPREAD * shortest;
    e->weight = r > 0 ? median_of(reach, r) : 1.0;
    for (idx i = 0; i < r; i++) {
        idx h = e->rows[i];
        double norm = e->norms[h], scale = norm * e->kappa, inverse = 1.0 / norm;
        for (idx j = 0; j < n; j++)
            e->hat[i * n + j] = e->A[h * n + j] * inverse;
        double lower = e->b_min[h] / scale, upper = e->b_max[h] / scale;
        e->lower[i] = lower < -UNREACHABLE ? -INFINITY : lower; /* beyond reach: no bound */
        e->upper[i] = upper > UNREACHABLE ? INFINITY : upper;
        e->slack[i] = e->tol[h] / 2.0 / scale;
    }
    return constant_out;
}

/* exact._Exact._scale_rows: the rows of (s, w), the boxes then 0 <= s <= 1 (last row). */
static void scale_rows(exact_t *e) {
    idx n = e->n, r = e->r, d = e->d, k = 1 + d;
    double *C = e->columns; /* n x k: [d0 / kappa, N] */
    for (idx b = 0; b < n; b++) {
        C[b * k] = e->d0[b] / e->kappa;
        for (idx j = 0; j < d; j++)
            C[b * k + 1 + j] = e->Nt[j * n + b];
    }
    for (idx h = 0; h < r; h++) {
        const double *row = e->hat + h * n;
        double *g = e->Gs + h * k;
        for (idx j = 0; j < k; j++)
            g[j] = 0.0;
        for (idx b = 0; b < n; b++) {
            double x = row[b];
            if (x == 0.0)
                continue; /* a joint's row (a unit vector) is one row of C */
            const double *column = C + b * k;
            for (idx j = 0; j < k; j++)
                g[j] += x * column[j];
        }
        e->lo[h] = e->lower[h];
        e->hi[h] = e->upper[h];
    }
    for (idx j = 0; j < k; j++)
        e->Gs[r * k + j] = j == 0 ? 1.0 : 0.0;
    e->lo[r] = 0.0;
    e->hi[r] = 1.0;
    e->slack[r] = 0.0;
}

/* exact._Exact._weights: w_h = median |A| / |A_h| of box row h (h < e->r) in the rows' own units (e->units),
 * else 1; 1 for a row beyond them. */
static inline double weight_of(const exact_t *e, idx h) {
    return h < e->r && e->units ? e->weight / e->norms[e->rows[h]] : 1.0;
}

/* exact._Exact._phase_zero: the point z of p whose largest violation t (in the rows' own units, or per unit row:
 * weight_of) is smallest, from z = 0 (into out.z, with t at z[k]), by the elastic rows G z - w t <= upper,
 * G z + w t >= lower, t >= 0;
 * widened: of the boxes each widened by its slack (half its tolerance), as a start may lie. Returns t* >= 0. */
static double phase_zero(exact_t *e, const rows_t *p, int widened, optimum *out) {
    idx r = p->r, k = p->k, K = k + 1;
    for (idx h = 0; h < r; h++) {
        double *minus = e->Ge + h * K, *plus = e->Ge + (r + h) * K;
        for (idx j = 0; j < k; j++)
            minus[j] = plus[j] = p->G[h * p->ld + j];
        minus[k] = -weight_of(e, h);
        plus[k] = weight_of(e, h);
        double slack = widened ? e->slack[h] : 0.0;
        e->elo[h] = -INFINITY;
        e->ehi[h] = p->upper[h] + slack;
        e->elo[r + h] = p->lower[h] - slack;
        e->ehi[r + h] = INFINITY;
    }
    for (idx j = 0; j < K; j++)
        e->Ge[2 * r * K + j] = j == k ? 1.0 : 0.0;
    e->elo[2 * r] = 0.0;
    e->ehi[2 * r] = INFINITY;
    double farthest = 0.0;
    for (idx h = 0; h < r; h++)
        farthest = pmax(farthest, pmax(e->elo[r + h], -e->ehi[h]) / weight_of(e, h));
    for (idx j = 0; j < K; j++) {
        e->zs[j] = j == k ? pmax(farthest, 0.0) : 0.0;
        e->penalised[j] = j == k;
        e->vec[j] = 0.0;
    }
    rows_t elastic = {e->Ge, K, 2 * r + 1, K, e->elo, e->ehi, r};
    minimise(&e->s, &elastic, e->penalised, e->vec, e->zs, NULL, NULL, 0, out);
    return pmax(out->z[k], 0.0);
}

/* exact._Exact._widening: how far widening the boxes by their slacks can lower phase 0's distance, at most:
 * max_h slack_h / w_h (a point within t + that of the boxes is within t of the widened ones). */
static double widening(const exact_t *e) {
    double most = 0.0;
    for (idx h = 0; h < e->r; h++)
        most = pmax(most, e->slack[h] / weight_of(e, h));
    return most;
}

/* exact._Exact._none: the phase-0 distance below which there is none, phase 0 ending at out.z ((z, t), k + 1
 * long): FEASIBLE, or up to RESOLVED max(1, |(z, t)|) as long as t leaves every row within its slack (a row's
 * violation is w_h t). */
static double none_below(const exact_t *e, const optimum *out, idx k) {
    double narrowest = INFINITY;
    for (idx h = 0; h < e->r; h++)
        narrowest = pmin(narrowest, e->slack[h] / weight_of(e, h));
    return pmax(FEASIBLE, pmin(RESOLVED * pmax(1.0, length(out->z, k + 1)), narrowest));
}

/* exact._Exact._empty: whether the boxes (hat) hold no point even to their tolerance, where phase 0 over them
 * ended at distance: not at none or below, yes beyond what widening can close, else by phase 0 over the widened
 * boxes (into e->first; e->zero keeps the first run's point). */
static int empty(exact_t *e, const rows_t *hat, double distance, double none) {
    if (!(distance > none))
        return 0;
    if (distance > 2.0 * (none + widening(e)))
        return 1;
    double widened = phase_zero(e, hat, 1, &e->first);
    return widened > none_below(e, &e->first, hat->k);
}

/* exact._Exact._inside: whether Gs z lies in the boxes, each widened by half its tolerance. */
static int inside(const exact_t *e, const double *z) {
    idx k = 1 + e->d;
    for (idx h = 0; h <= e->r; h++) {
        const double *g = e->Gs + h * k;
        double value = 0.0, size = 0.0;
        for (idx j = 0; j < k; j++) {
            value += g[j] * z[j];
            size += fabs(g[j]) * fabs(z[j]);
        }
        double slack = e->slack[h] + 1e-15 * (1.0 + size);
        if (!(value >= e->lo[h] - slack && value <= e->hi[h] + slack))
            return 0;
    }
    return 1;
}

/* exact._Exact._start: the greedy answer as (s, w) with its saturated rows at their bounds (into e->zs,
 * e->wrows, e->wsides; returns their count), else 0 when z = 0 is inside, else -1 (no start). */
static idx start_of(exact_t *e, const sns_start *greedy) {
    idx n = e->n, k = 1 + e->d, r = e->r;
    rows_t p = {e->Gs, k, r + 1, k, e->lo, e->hi};
    if (greedy != NULL &&
        (greedy->status == SNS_OK || greedy->status == SNS_SCALED || greedy->status == SNS_SINGULAR)) {
        double s = e->singular ? 0.0 : greedy->scale;
        if (e->singular) {
            double along = dot(e->d0, greedy->dq, n) / pmax(dot(e->d0, e->d0, n), 1e-300);
            s = pmin(pmax(along, 0.0), 1.0);
        }
        e->zs[0] = s;
        for (idx j = 0; j < e->d; j++)
            e->zs[1 + j] = dot(e->Nt + j * n, greedy->dq, n) / e->kappa;
        if (inside(e, e->zs)) {
            idx total = 0;
            for (idx i = 0; i < greedy->count + (greedy->limiting >= 0); i++) {
                idx h = i < greedy->count ? greedy->active[i] : greedy->limiting;
                for (idx j = 0; j < r; j++) /* its position among the rows of nonzero length */
                    if (e->rows[j] == h) {
                        e->candidates[total++] = j;
                        break;
                    }
            }
            return at_bounds(&e->s, &p, e->zs, e->candidates, total, e->wrows, e->wsides);
        }
    }
    for (idx j = 0; j < k; j++)
        e->zs[j] = 0.0;
    return inside(e, e->zs) ? 0 : -1;
}

/* exact._Exact._polish: (dq, scale) moved by the least change that puts the active rows (count of them,
 * original indices), and any row beyond its box, on their nearest bounds, and keeps the rows next to a bound
 * where they are: along N (OK, SINGULAR), along d0 / |d0| and N (SCALED), anywhere (RELAXED). A change beyond
 * 1e-10 (|dq| + kappa), or one that takes the scale out of [0, 1], is not made. */
static void polish(exact_t *e, double *dq, double *scale, idx status, const int64_t *active, idx count) {
    idx n = e->n, d = e->d, p = 0;
    double speed = length(e->d0, n);
    int along_task = status == SNS_SCALED && speed > 0.0, anywhere = status == SNS_RELAXED;
    idx width = anywhere ? n : d + along_task;
    if (width == 0)
        return;
    double *M = e->Gr, *change = e->shift, *coefficients = e->vec, *correction = e->vec2;
    for (idx i = 0; i < e->r; i++) { /* the rows, in the order of e->rows (a sorted union, as numpy's) */
        idx h = e->rows[i];
        double value = dot(e->A + h * n, dq, n), near = 1e-9 * e->kappa * e->norms[h];
        if (!isfinite(value))
            return;
        int chosen = value > e->b_max[h] - near || value < e->b_min[h] + near;
        for (idx j = 0; j < count && !chosen; j++)
            chosen = active[j] == h;
        if (!chosen)
            continue;
        const double *unit = e->hat + i * n;
        double *row = M + p * width;
        for (idx j = 0; j < width; j++) {
            if (anywhere)
                row[j] = unit[j];
            else if (along_task && j == 0)
                row[j] = dot(unit, e->d0, n) / speed;
            else
                row[j] = dot(unit, e->Nt + (j - along_task) * n, n);
        }
        change[p++] = (pmin(pmax(value, e->b_min[h]), e->b_max[h]) - value) / e->norms[h];
    }
    if (p == 0)
        return;
    min_norm(&e->s.a, M, p, width, width, change, coefficients);
    for (idx j = 0; j < n; j++) {
        double value = 0.0;
        for (idx i = 0; i < width; i++) {
            double basis = anywhere ? (i == j ? 1.0 : 0.0)
                           : along_task && i == 0 ? e->d0[j] / speed
                                                  : e->Nt[(i - along_task) * n + j];
            value += basis * coefficients[i];
        }
        correction[j] = value;
    }
    double moved = along_task ? *scale + coefficients[0] / speed : *scale;
    if (!(length(correction, n) <= 1e-10 * (length(dq, n) + e->kappa) && moved >= 0.0 && moved <= 1.0))
        return;
    for (idx j = 0; j < n; j++)
        dq[j] += correction[j];
    *scale = moved;
}

/* exact._Exact._nearest_zero: min |z|^2 over the rows p from the feasible start, starting from those of
 * e->candidates[:total] that are at a bound there, into out. */
static void nearest_zero(exact_t *e, const rows_t *p, const double *start, idx total, optimum *out) {
    idx count = at_bounds(&e->s, p, start, e->candidates, total, e->wrows, e->wsides);
    for (idx j = 0; j < p->k; j++) {
        e->penalised[j] = 1;
        e->vec[j] = 0.0;
    }
    minimise(&e->s, p, e->penalised, e->vec, start, e->wrows, e->wsides, count, out);
}

/* exact._Exact._result: dq polished (but INFEASIBLE) and checked against the boxes, the report's figures;
 * status may become INFEASIBLE. active: the count rows of the last phase's working set (original indices). */
static void result(exact_t *e, double *dq, double scale, idx status, const optimum *first, const optimum *second,
                   const int64_t *active, idx count, sns_exact_report *report) {
    idx m = e->m, n = e->n, c = e->c;
    report->iterations = 1 + first->count + second->count;
    if (status != SNS_INFEASIBLE)
        polish(e, dq, &scale, status, active, count);
    int finite = 1;
    for (idx j = 0; j < n; j++)
        finite &= isfinite(dq[j]) != 0;
    double size = length(dq, n), violation = 0.0;
    int held = finite;
    for (int pass = 0; pass < 2; pass++) {
        violation = 0.0;
        for (idx h = 0; h < c; h++) {
            double value = dot(e->A + h * n, dq, n);
            double excess = pmax(e->b_min[h] - value, value - e->b_max[h]);
            if (pass == 0 && !(excess <= e->tol[h] + 16 * EPS * e->norms[h] * size))
                held = 0;
            violation = pmax(violation, excess);
        }
        if (finite)
            break;
        for (idx j = 0; j < n; j++)
            dq[j] = 0.0;
        finite = 1;
    }
    if (status != SNS_INFEASIBLE && !held) {
        status = SNS_INFEASIBLE;
        scale = 0.0;
        report->multiplied = 0;
        report->limits = 0;
    }
    double squares = 0.0;
    for (idx a = 0; a < m; a++) {
        double value = dot(e->J + a * n, dq, n) - (status == SNS_RELAXED ? e->xdot[a] : scale * e->xdot[a]);
        if (status == SNS_SINGULAR)
            value = dot(e->J + a * n, dq, n);
        squares += value * value;
    }
    if (status == SNS_SINGULAR)
        scale = 0.0;
    report->status = status;
    report->scale = scale;
    report->task_rank = e->rank;
    report->max_violation = pmax(violation, 0.0);
    report->task_residual = sqrt(squares);
    if (status != SNS_SCALED)
        report->limits = 0;
    if (status != SNS_OK && status != SNS_SCALED)
        report->multiplied = 0;
}

/* exact._Exact._infeasible: dq minimises the largest violation t (in the rows' units), then |dq|, from phase 0
 * over the boxes (distance; its point in e->zero), which the caller ran. */
static void infeasible(exact_t *e, double *dq, sns_exact_report *report, double distance) {
    idx n = e->n, r = e->r;
    const optimum *zero = &e->zero;
    for (idx h = 0; h < r; h++) {
        e->shifted_lo[h] = e->lower[h] - distance * weight_of(e, h);
        e->shifted_hi[h] = e->upper[h] + distance * weight_of(e, h);
        e->candidates[h] = h;
    }
    rows_t widened = {e->hat, n, r, n, e->shifted_lo, e->shifted_hi};
    nearest_zero(e, &widened, zero->z, r, &e->first);
    for (idx j = 0; j < n; j++)
        dq[j] = e->kappa * e->first.z[j];
    report->count = report->limits = 0;
    report->multiplied = 0;
    result(e, dq, 0.0, SNS_INFEASIBLE, &e->first, &e->first, NULL, 0, report);
}

/* exact._Exact._relaxed: the boxes hold some dq (kappa e->zero.z, phase 0's) but no (s, w) keeps the direction:
 * dq minimises |J dq - xdot|, then |dq|. */
static void relaxed(exact_t *e, double *dq, int64_t *active, sns_exact_report *report) {
    idx n = e->n, r = e->r, rank = e->rank, d = e->d;
    /* dq / kappa = V M^{-1} err + d0 / kappa + N w; J dq - task = kappa U err */
    double *scaled = e->vec2;
    for (idx j = 0; j < n; j++)
        scaled[j] = e->d0[j] / e->kappa;
    for (idx h = 0; h < r; h++) {
        const double *row = e->hat + h * n;
        double *g = e->Gr + h * n;
        for (idx i = 0; i < rank; i++)
            g[i] = dot(row, e->Vt + i * n, n);
        middle_solve(e, g, 1); /* hat V M^{-1} */
        for (idx j = 0; j < d; j++)
            g[rank + j] = dot(row, e->Nt + j * n, n);
        e->shift[h] = dot(row, scaled, n);
        e->shifted_lo[h] = e->lower[h] - e->shift[h];
        e->shifted_hi[h] = e->upper[h] - e->shift[h];
    }
    const double *z = e->zero.z;
    for (idx i = 0; i < rank; i++)
        e->vec[i] = dot(e->Vt + i * n, z, n);
    middle_times(e, e->vec, e->zs);
    for (idx i = 0; i < rank; i++)
        e->zs[i] -= dot(e->Ut + i * e->m, e->task, e->m) / e->kappa;
    for (idx j = 0; j < d; j++)
        e->zs[rank + j] = dot(e->Nt + j * n, z, n);
    for (idx j = 0; j < n; j++) {
        e->penalised[j] = j < rank;
        e->vec[j] = 0.0;
    }
    rows_t error_rows = {e->Gr, n, r, n, e->shifted_lo, e->shifted_hi};
    minimise(&e->s, &error_rows, e->penalised, e->vec, e->zs, NULL, NULL, 0, &e->first);
    const double *err = e->first.z;
    memcpy(e->vec, err, sizeof(double) * rank);
    middle_solve(e, e->vec, 0);
    for (idx j = 0; j < n; j++) { /* columns @ err: V M^{-1} err */
        double value = 0.0;
        for (idx i = 0; i < rank; i++)
            value += e->Vt[i * n + j] * e->vec[i];
        e->vec2[j] = value;
    }
    for (idx h = 0; h < r; h++) {
        double moved = e->shift[h] + dot(e->hat + h * n, e->vec2, n);
        e->shifted_lo[h] = e->lower[h] - moved;
        e->shifted_hi[h] = e->upper[h] - moved;
    }
    rows_t norm_rows = {e->Gr + rank, n, r, d, e->shifted_lo, e->shifted_hi};
    for (idx i = 0; i < e->first.count; i++)
        e->candidates[i] = e->first.rows[i];
    nearest_zero(e, &norm_rows, err + rank, e->first.count, &e->second);
    for (idx j = 0; j < n; j++) {
        double value = 0.0;
        for (idx i = 0; i < d; i++)
            value += e->Nt[i * n + j] * e->second.z[i];
        dq[j] = e->kappa * (e->vec2[j] + e->d0[j] / e->kappa + value);
    }
    for (idx i = 0; i < e->second.count; i++)
        active[i] = e->rows[e->second.rows[i]];
    report->count = e->second.count;
    report->limits = 0;
    report->multiplied = 0;
    result(e, dq, 0.0, SNS_RELAXED, &e->first, &e->second, active, e->second.count, report);
}

/* exact._Exact._multipliers: the KKT multipliers in the problem's units. */
static void multipliers(exact_t *e, double s, const double *dq, double *y, double *v, double *lam, double *mu,
                        sns_exact_report *report) {
    idx n = e->n, c = e->c;
    double *x = e->vec, *coefficients = e->vec2;
    for (idx h = 0; h < c; h++)
        v[h] = mu[h] = 0.0;
    if (s < 1.0)
        for (idx i = 0; i < e->first.count; i++) {
            idx h = e->first.rows[i];
            if (h < e->r) {
                idx row = e->rows[h];
                v[row] = (double)e->first.sides[i] * e->first.nu[i] / (e->norms[row] * e->kappa * (1.0 - s));
            }
        }
    for (idx j = 0; j < n; j++)
        x[j] = 0.0;
    for (idx h = 0; h < c; h++)
        if (v[h] != 0.0)
            for (idx j = 0; j < n; j++)
                x[j] += e->A[h * n + j] * v[h];
    pinv_t(e, x, y, coefficients);
    for (idx a = 0; a < e->m; a++)
        y[a] = -y[a];
    for (idx i = 0; i < e->second.count; i++) {
        idx row = e->rows[e->second.rows[i]];
        mu[row] = -(double)e->second.sides[i] * e->second.nu[i] * e->kappa / e->norms[row];
    }
    for (idx j = 0; j < n; j++)
        x[j] = dq[j];
    for (idx h = 0; h < c; h++)
        if (mu[h] != 0.0)
            for (idx j = 0; j < n; j++)
                x[j] -= e->A[h * n + j] * mu[h];
    pinv_t(e, x, lam, coefficients);
    report->scale_bound = s < 1.0 ? 0.0 : 1.0;
    report->multiplied = 1;
}

/* exact._Exact.run. */
static void run(exact_t *e, const sns_start *greedy, double *dq, int64_t *active, int64_t *limiting, double *y,
                double *v, double *lam, double *mu, int constant_out, sns_exact_report *report) {
    idx n = e->n, r = e->r, d = e->d, k = 1 + d;
    report->count = report->limits = report->multiplied = 0;
    report->scale_bound = 0.0;
    rows_t hat = {e->hat, n, r, n, e->lower, e->upper};
    if (constant_out) {
        e->units = 1;
        infeasible(e, dq, report, phase_zero(e, &hat, 0, &e->zero));
        return;
    }
    scale_rows(e);
    rows_t scale = {e->Gs, k, r + 1, k, e->lo, e->hi};
    idx working = start_of(e, greedy);
    if (working < 0) { /* the boxes first: where they hold no dq at all, no (s, w) needs looking for */
        double distance = phase_zero(e, &hat, 0, &e->zero), none = none_below(e, &e->zero, n);
        int apart = empty(e, &hat, distance, none); /* even to the promised tolerance */
        if (apart && !e->units) { /* again in the rows' own units (SPREAD) */
            e->units = 1;
            distance = phase_zero(e, &hat, 0, &e->zero);
            none = none_below(e, &e->zero, n);
            apart = empty(e, &hat, distance, none);
            e->units = apart; /* they meet after all: the later phases per unit row, as without a rerun */
        }
        if (apart) {
            infeasible(e, dq, report, distance); /* from e->zero's point */
            return;
        }
        distance = phase_zero(e, &scale, 0, &e->first);
        if (distance > none_below(e, &e->first, k)) {
            relaxed(e, dq, active, report);
            return;
        }
        memcpy(e->zs, e->first.z, sizeof(double) * k);
        e->zs[0] = pmin(pmax(e->zs[0], 0.0), 1.0);
        working = 0;
    }
    for (idx j = 0; j < k; j++) {
        e->penalised[j] = j == 0;
        e->vec[j] = j == 0 ? 1.0 : 0.0;
    }
    minimise(&e->s, &scale, e->penalised, e->vec, e->zs, e->wrows, e->wsides, working, &e->first);
    double s = pmin(pmax(e->first.z[0], 0.0), 1.0);
    if (s > 1.0 - FULL)
        s = 1.0;
    /* least_norm: min |w|^2 with s fixed, from the scale phase's end */
    double *fixed = e->vec2;
    for (idx j = 0; j < n; j++)
        fixed[j] = s * e->d0[j] / e->kappa;
    for (idx h = 0; h < r; h++) {
        double shift = dot(e->hat + h * n, fixed, n);
        e->shifted_lo[h] = e->lower[h] - shift;
        e->shifted_hi[h] = e->upper[h] - shift;
    }
    rows_t norm_rows = {e->Gs + 1, k, r, d, e->shifted_lo, e->shifted_hi};
    idx total = 0;
    for (idx i = 0; i < e->first.count; i++)
        if (e->first.rows[i] < r)
            e->candidates[total++] = e->first.rows[i];
    nearest_zero(e, &norm_rows, e->first.z + 1, total, &e->second);
    for (idx j = 0; j < n; j++) {
        double value = 0.0;
        for (idx i = 0; i < d; i++)
            value += e->Nt[i * n + j] * e->second.z[i];
        dq[j] = e->kappa * (s * e->d0[j] / e->kappa + value);
    }
    if (e->first.converged)
        multipliers(e, s, dq, y, v, lam, mu, report);
    report->limits = 0;
    if (s < 1.0)
        for (idx i = 0; i < e->first.count; i++)
            if (e->first.rows[i] < r && e->first.nu[i] > 0.0)
                limiting[report->limits++] = e->rows[e->first.rows[i]];
    for (idx i = 0; i < e->second.count; i++)
        active[i] = e->rows[e->second.rows[i]];
    report->count = e->second.count;
    idx status = e->singular ? SNS_SINGULAR : s == 1.0 ? SNS_OK : SNS_SCALED;
    result(e, dq, s, status, &e->first, &e->second, active, e->second.count, report);
}

int sns_exact(const double *J, const double *xdot, const double *A, const double *b_min, const double *b_max,
              int64_t m, int64_t n, int64_t c, double bound_tol, double rank_tol, const sns_start *start, double *dq,
              int64_t *active, int64_t *limiting, double *y, double *v, double *lam, double *mu,
              sns_exact_report *report) {
    idx K = n + 2, R = 2 * (c + 1) + 1, big = m > n ? m : n;
    R = R > m ? R : m;
    R = R > K ? R : K;
    big = big > c ? big : c;
    double doubles, ints;
    sizes_of(m, n, c, R, K, big, &doubles, &ints);
    if (!(doubles < 1e15 && ints < 1e15))
        return -1;
    double stack[STACK_DOUBLES];
    idx stack_ints[STACK_INTS];
    double *block = doubles <= STACK_DOUBLES ? stack : malloc(sizeof(double) * (size_t)doubles);
    idx *int_block = ints <= STACK_INTS ? stack_ints : malloc(sizeof(idx) * (size_t)ints);
    if (block == NULL || int_block == NULL) {
        if (block != stack)
            free(block);
        if (int_block != stack_ints)
            free(int_block);
        return -1;
    }
    exact_t e = {.J = J, .xdot = xdot, .A = A, .b_min = b_min, .b_max = b_max, .m = m, .n = n, .c = c};
    double *next = block, *Jw, *Um, *sig;
    idx *next_int = int_block;
    Um = carve(&next, m * m);
    sig = carve(&next, m);
    Jw = carve(&next, m * n);
    e.Ut = carve(&next, m * m);
    e.Rm = carve(&next, m * m);
    e.sigma = carve(&next, m);
    e.Vt = carve(&next, m * n);
    e.Nt = carve(&next, n * n);
    e.task = carve(&next, m);
    e.d0 = carve(&next, n);
    e.norms = carve(&next, c);
    e.tol = carve(&next, c);
    e.hat = carve(&next, c * n);
    e.lower = carve(&next, c + 1);
    e.upper = carve(&next, c + 1);
    e.slack = carve(&next, c + 1);
    e.Gs = carve(&next, (c + 1) * (n + 1));
    e.lo = carve(&next, c + 1);
    e.hi = carve(&next, c + 1);
    e.Ge = carve(&next, R * K);
    e.elo = carve(&next, R);
    e.ehi = carve(&next, R);
    e.Gr = carve(&next, c * n);
    e.columns = carve(&next, n * (n + 1));
    e.shifted_lo = carve(&next, c);
    e.shifted_hi = carve(&next, c);
    e.shift = carve(&next, c);
    e.zs = carve(&next, K);
    e.vec = carve(&next, K);
    e.vec2 = carve(&next, big);
    optimum *ends[3] = {&e.first, &e.second, &e.zero};
    for (int i = 0; i < 3; i++) {
        ends[i]->z = carve(&next, K);
        ends[i]->nu = carve(&next, R);
        ends[i]->rows = carve_ints(&next_int, R);
        ends[i]->sides = carve_ints(&next_int, R);
        ends[i]->count = 0;
        ends[i]->converged = 1;
    }
    scratch *s = &e.s;
    s->a.T = carve(&next, R * K);
    s->a.beta = carve(&next, K);
    s->a.diag = carve(&next, K);
    s->a.copy = carve(&next, K * R);
    s->a.W = carve(&next, 2 * K * K);
    s->a.sigma = carve(&next, R);
    s->a.x = carve(&next, 2 * R);
    s->a.y = carve(&next, K + R);
    s->step = carve(&next, K);
    s->gradient = carve(&next, K);
    s->rhs = carve(&next, K * R);
    s->rates = carve(&next, R);
    s->heads = carve(&next, 2 * R);
    s->norms = carve(&next, R);
    s->a.perm = carve_ints(&next_int, R);
    s->free_rows = carve_ints(&next_int, R);
    s->sides = carve_ints(&next_int, R);
    e.rows = carve_ints(&next_int, c);
    e.candidates = carve_ints(&next_int, R);
    e.wrows = carve_ints(&next_int, R);
    e.wsides = carve_ints(&next_int, R);
    e.order = carve_ints(&next_int, m);
    e.penalised = (unsigned char *)next_int;
    double *reach = e.Ge; /* setup's median: 2 c entries, before phase 0 needs the elastic rows */
    /* J and xdot by a power of two (exact) when J's entries are so small that their squares underflow:
     * J dq = s xdot is the same equation; the task multipliers and residual are scaled back below. */
    double *Js = carve(&next, m * n), *xs = carve(&next, m), largest = 0.0, unit = 1.0;
    for (idx i = 0; i < m * n; i++)
        largest = pmax(largest, fabs(J[i]));
    if (largest > 0.0 && largest < SNS_EXACT_TINY_TASK) {
        int exponent;
        frexp(largest, &exponent);
        unit = ldexp(1.0, exponent); /* J / unit has entries in [0.5, 1) */
        for (idx i = 0; i < m * n; i++)
            Js[i] = J[i] / unit;
        for (idx a = 0; a < m; a++)
            xs[a] = xdot[a] / unit;
        e.J = Js;
        e.xdot = xs;
        xdot = xs;
    }

    svd_of_j(&e, rank_tol, Jw, Um, sig);
    e.kappa = 0.0;
    int constant_out = setup(&e, bound_tol, reach);
    {   /* singular: xdot has a part outside range(J) beyond rank_tol |xdot| */
        double outside = 0.0, total = 0.0;
        for (idx a = 0; a < m; a++) {
            double value = 0.0;
            for (idx i = 0; i < e.rank; i++)
                value += e.Ut[i * m + a] * dot(e.Ut + i * m, xdot, m);
            outside += (xdot[a] - value) * (xdot[a] - value);
            total += xdot[a] * xdot[a];
        }
        e.singular = e.rank < m && sqrt(outside) > rank_tol * pmax(sqrt(total), 1e-300);
    }
    run(&e, start, dq, active, limiting, y, v, lam, mu, constant_out, report);
    if (unit != 1.0) { /* back to the units of J: J^T y = (J / unit)^T (y unit), so y = y' / unit */
        report->task_residual *= unit;
        for (idx a = 0; a < m; a++) {
            y[a] /= unit;
            lam[a] /= unit;
        }
    }
    if (block != stack)
        free(block);
    if (int_block != stack_ints)
        free(int_block);
    return 0;
}
