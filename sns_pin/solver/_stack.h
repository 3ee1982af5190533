/* A stack of tasks (_stack.c): the linear algebra of each level below the first, plain C, no Python.
 * sns_pin/solver/stack.py states the algorithm; the entry (_entry.c) runs each level's single-task solve. */
#ifndef SNS_STACK_H
#define SNS_STACK_H

#include <stdint.h>

/* stack.RANGE_TOL and stack.DIRECTION_TOL. */
#define SNS_RANGE_TOL 1e-10
#define SNS_DIRECTION_TOL 1e-9
#define SNS_FREE_ROW_TOL 1e-12

/* What sns_level_prepare found of level k in the basis Z (n x r) the levels above leave. */
typedef struct {
    int64_t rank;       /* of J_k Z, singular values below rank_tol |J_k|_F counting as 0 */
    int64_t left;       /* r - rank: the columns of the basis the levels below get */
    int conflict;       /* J_k dq has a part outside the range of J_k Z and no scale matches it */
    int64_t rows;       /* of the level's task as written: m, or rank in its range's coordinates (m where 0) */
    int singular;       /* the target has a part outside the range of J_k Z (more than rank_tol of it) */
    int fixed;          /* only the scale fixed_scale keeps the direction: the level's target is then 0 */
    double fixed_scale; /* in (0, 1] */
} sns_level;

/* Doubles of work sns_level_prepare needs for m rows and a basis of r columns. */
int64_t sns_level_work(int64_t m, int64_t r);

/* Level k (J: m x n, xdot: m) from the answer so far dq (n) and the orthonormal basis Z (n x r, row-major) of
 * what the levels above leave (NULL: the identity, r = n, for level 1). Writes:
 * - the level's task J Z u = s target for its solve: level->rows x r into JZ and level->rows into target (from
 *   xdot, or 0 where only one scale fits). Where J Z has full row rank, J Z and that target themselves; else
 *   in the coordinates of its range (rows sigma_j v_j^T; J Z = 0 where its rank is 0);
 * - the base point dq + Z w0 (n; with rest (n, or NULL), the motion that the level leaves free set to rest's);
 * - the first pass of the level's solve, u (r) = (J Z)^# target and free (n) = base + Z u;
 * - the basis left below, Z V_null (n x left). */
void sns_level_prepare(const double *J, const double *xdot, int64_t m, int64_t n, const double *dq, const double *Z,
                       int64_t r, double rank_tol, const double *rest, double *JZ, double *target, double *base,
                       double *below, double *u, double *free, double *work, sns_level *level);

/* The boxes of A Z u for dq = base + Z u (stack._shifted_boxes): lower, upper and each row's snapping
 * distance near (c); returns the bound_tol that keeps the boxes' own tolerances where the shift makes their
 * bounds larger (bound_tol where none). */
double sns_shifted_boxes(const double *A, const double *b_min, const double *b_max, const double *base, int64_t n,
                         int64_t c, double bound_tol, double *lower, double *upper, double *near);

/* The rows of AZ (c x r) with |A_h Z| <= SNS_FREE_ROW_TOL |A_h| (A: c x n) set to 0 and their boxes to none:
 * a row in the span of the levels above keeps its value, and its rounding is no constraint of the level. */
void sns_out_of_reach(const double *A, double *AZ, int64_t n, int64_t r, int64_t c, double *lower, double *upper);

/* Whether A dq holds the boxes to their own tolerances (stack._holds): sns_inside, the solve's final check, with
 * the tolerances of numerics.row_tolerances for the speed |dq| (written into tol, c); *violation receives
 * max(b_min - A dq, A dq - b_max, 0). */
int sns_stack_holds(const double *A, const double *b_min, const double *b_max, const double *dq, int64_t n, int64_t c,
                    double bound_tol, double *tol, double *violation);

/* Whether b_min <= A x <= b_max (A: c x n) holds on every row with no tolerance; 0 where a value is NaN. */
int sns_strictly_inside(const double *A, const double *b_min, const double *b_max, const double *x, int64_t n,
                        int64_t c);

/* out (a x b) = M (a x k) N (k x b), row-major. */
void sns_product(const double *M, const double *N, int64_t a, int64_t k, int64_t b, double *out);

/* The one-sided Jacobi SVD of _exact.c: the rows of G (a x k, stride ld) made orthogonal, G_in = V G_out. */
void sns_jacobi(double *G, int64_t a, int64_t ld, int64_t k, double *V, double *sigma);

#endif
