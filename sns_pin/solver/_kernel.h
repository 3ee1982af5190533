/* The SNS kernel (_kernel.c): plain C, no Python. Arrays are C-contiguous float64, row-major. */
#ifndef SNS_KERNEL_H
#define SNS_KERNEL_H

#include <stdint.h>

/* Shared with sns_pin/solver/numerics.py; _entry.constants() hands them over for the check at import. */
#define SNS_EPS 2.220446049250313e-16
#define SNS_LARGEST 1e100
#define SNS_TIE 1e-12
#define SNS_NOISE (64 * SNS_EPS)
#define SNS_ROUNDING (16 * SNS_EPS)
#define SNS_FEW_SQUARES 1e-280
#define SNS_TASK_TOL 1e-9
/* numerics.CERTIFIED and CERTIFIED_RANK: the proof of a greedy answer (sns_proof), by the kernel's own factors. */
#define SNS_CERTIFIED 1e-10
#define SNS_CERTIFIED_RANK 1e-9

/* Status codes, in the order of SNSStatus's members; SNS_NO_MEMORY: the work arrays could not be allocated. */
enum { SNS_OK, SNS_SCALED, SNS_INFEASIBLE, SNS_SINGULAR, SNS_NO_MEMORY = -1 };

/* Fault codes of the value scan (numerics.value_fault's). */
enum { SNS_NAN = 1, SNS_TOO_LARGE, SNS_INFINITE, SNS_POSINF_MIN, SNS_NEGINF_MAX, SNS_EMPTY_BOX, SNS_SHAPE };

/* Whether the kernel is also built for x86-64-v3 (AVX2, in _kernel_x86_64_v3.c): GCC 12 or newer on x86-64.
 * That build runs the same operations in the same order (-ffp-contract=off, no reassociation beyond the
 * kernel's own fixed partial sums), so both give the same answers to the bit; the entry points below run it
 * on a CPU that has x86-64-v3. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 12 && !defined(_WIN32)
#define SNS_X86_64_V3 1 /* not on Windows, where GCC may spill AVX registers to misaligned stack slots */
#else
#define SNS_X86_64_V3 0
#endif

typedef struct {
    int64_t fault, fault_argument, fault_index; /* fault 0: none; else nothing below is meaningful */
    int64_t status, iterations, task_rank, count; /* count: the rows in active[] */
    double scale, max_violation, task_residual;
    int64_t limiting; /* the row whose exact bound gives the returned scale (SCALED only), -1: none */
} sns_report;

/* The multipliers that prove the kernel's answer optimal (exact._Exact._certified), asked for by
 * SNSOptions(optimal=True): arrays of the caller, y (m), v (c), lam (m), mu (c) and limiting (c), as
 * Multipliers orders them, with t; certified 0 when the kernel could not prove it (the exact solve decides). */
typedef struct {
    double *y, *v, *lam, *mu;
    int64_t *limiting;
    double t;
    int64_t limits; /* the rows in limiting[]: those whose scale multiplier v is not 0 */
    int certified;
} sns_proof;

/* The kernel's three functions (sns_solve, sns_warm, sns_inside), declared for the entry points (no suffix) and for each build (_portable,
 * _x86_64_v3), so that every definition is checked against one declaration.
 *
 * sns_solve: SNS solve of J dq = s xdot, b_min <= A dq <= b_max, 0 <= s <= 1 (see sns_pin.solve).
 * J: m x n, xdot: m, A: c x n, b_min, b_max: c; damping: SNSOptions.damping (0: none). Writes dq (n), active
 * (c: the saturated rows, in the
 * order they entered; the first report->count are meaningful) and the report; proof (NULL: not asked) the
 * multipliers that prove an OK or SCALED answer optimal where the loop's factors show it. Thread-safe, no state.
 *
 * sns_warm: the warm start of sns_solve from a previous saturation set: rows (k, of A) held at their upper
 * (upper[j] != 0) or lower bounds with the whole task. Returns 1 when the set still serves, with dq, active
 * and the report written as sns_solve writes them (status OK, scale 1, iterations 0) and, asked, the proof;
 * else 0 (a fault, an infinite bound, more rows than joints, a rank in doubt, a row outside its box or a
 * saturated row whose multiplier says releasing it shortens dq): sns_solve decides.
 *
 * sns_inside: the solve's final check of a velocity dq (n) against rows A (c x n) with boxes
 * [b_min - tol, b_max + tol] (tol: c, in the rows' units), widened by the rounding of A_h dq. Returns
 * whether dq is finite and inside; *violation receives max(b_min - A dq, A dq - b_max, 0). Returns -1
 * when out of memory. */
#define SNS_DECLARE(suffix)                                                                                  \
    void sns_solve##suffix(const double *J, const double *xdot, const double *A, const double *b_min,      \
                           const double *b_max, int64_t m, int64_t n, int64_t c, double bound_tol,          \
                           double rank_tol, double dependence_tol, double damping, double *dq,              \
                           int64_t *active, sns_report *report, sns_proof *proof);                         \
    int sns_warm##suffix(const double *J, const double *xdot, const double *A, const double *b_min,         \
                         const double *b_max, int64_t m, int64_t n, int64_t c, double bound_tol,             \
                         const int64_t *rows, const int64_t *upper, int64_t k, double *dq, int64_t *active,  \
                         sns_report *report, sns_proof *proof);                                             \
    int sns_inside##suffix(const double *A, const double *dq, const double *b_min, const double *b_max,    \
                           const double *tol, int64_t n, int64_t c, double *violation);
SNS_DECLARE()
SNS_DECLARE(_portable)
SNS_DECLARE(_x86_64_v3)

/* The build the entry points run: "x86-64-v3" or "portable". */
const char *sns_build(void);

#endif
