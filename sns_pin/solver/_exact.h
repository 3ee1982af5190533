/* The exact solve (_exact.c): plain C, no Python. Arrays are C-contiguous float64, row-major. */
#ifndef SNS_EXACT_H
#define SNS_EXACT_H

#include <stdint.h>

#include "_kernel.h"

/* The exact solve's thresholds, named as in exact.py and active_set.py (_entry.constants() returns them under
 * those names; tests/test_entry.py checks that the two sides agree). */
#define SNS_EXACT_FEASIBLE 1e-14    /* exact.FEASIBLE */
#define SNS_EXACT_SPREAD 1e6        /* exact.SPREAD */
#define SNS_EXACT_INDEPENDENT 1e-10 /* exact.INDEPENDENT */
#define SNS_EXACT_FULL 1e-12        /* exact.FULL */
#define SNS_EXACT_UNREACHABLE 1e100 /* exact.UNREACHABLE */
#define SNS_EXACT_TINY_TASK 1e-100  /* exact.TINY_TASK */
#define SNS_ACTIVE_RANK 1e-12       /* active_set.RANK */
#define SNS_ACTIVE_STEP 1e-13       /* active_set.STEP */
#define SNS_ACTIVE_SIGN 1e-10       /* active_set.SIGN */
#define SNS_ACTIVE_FACE (64.0 * SNS_EPS) /* active_set.FACE */
#define SNS_ACTIVE_TRUSTED 1e-6     /* active_set.TRUSTED */

/* The status the greedy kernel never returns: SNSStatus.RELAXED, after SNS_SINGULAR. */
enum { SNS_RELAXED = SNS_SINGULAR + 1 };

/* The greedy answer the exact solve starts from (the kernel's): its status, scale, dq (n), saturated
 * rows (active[:count]) and limiting row (-1: none). */
typedef struct {
    int64_t status;
    double scale;
    const double *dq;
    const int64_t *active;
    int64_t count, limiting;
} sns_start;

typedef struct {
    int64_t status, iterations, task_rank;
    int64_t count;      /* the rows in active[] */
    int64_t limits;     /* the rows in limiting[] */
    int64_t multiplied; /* 1: y, v, lam, mu and scale_bound hold the KKT multipliers; 0: there are none */
    double scale, max_violation, task_residual, scale_bound;
} sns_exact_report;

/* The exact solve of sns_pin/solver/exact.py: J dq = s xdot, b_min <= A dq <= b_max, 0 <= s <= 1 with the
 * largest s, then the smallest |dq|; RELAXED or INFEASIBLE answers when no s keeps the direction. The
 * arguments are those sns_solve accepted (no fault). start: the greedy answer, or NULL. Writes dq (n),
 * active (c), limiting (c), and where report->multiplied the multipliers y (m), v (c), lam (m), mu (c).
 * Returns 0, or -1 when the work arrays could not be allocated. Thread-safe, no state. */
int sns_exact(const double *J, const double *xdot, const double *A, const double *b_min, const double *b_max,
              int64_t m, int64_t n, int64_t c, double bound_tol, double rank_tol, const sns_start *start, double *dq,
              int64_t *active, int64_t *limiting, double *y, double *v, double *lam, double *mu,
              sns_exact_report *report);

#endif
