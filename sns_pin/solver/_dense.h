/* Small dense sums shared by the kernel (_kernel.c), the exact solve (_exact.c) and the entry (_entry.c):
 * static inline, so each file (and each of the kernel's two builds) gets its own copy of the same code. */
#ifndef SNS_DENSE_H
#define SNS_DENSE_H

#include <math.h>
#include <stdint.h>

#include "_kernel.h"

typedef int64_t idx;

static inline double pmax(double a, double b) { return b > a ? b : a; }
static inline double pmin(double a, double b) { return b < a ? b : a; }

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

/* |v[:count]|, rescaled when the sum of squares over- or underflows (SNS_FEW_SQUARES). */
static double length(const double *v, idx count) {
    double total = dot(v, v, count);
    if (SNS_FEW_SQUARES <= total && total < INFINITY)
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

/* How many entries are NaN, infinite or beyond SNS_LARGEST in size (one pass, no branch). */
static inline idx irregular(const double *v, idx size) {
    idx count = 0;
    for (idx i = 0; i < size; i++)
        count += !(fabs(v[i]) <= SNS_LARGEST);
    return count;
}

/* How many boxes are not b_min <= b_max with ends in {-inf} U [-SNS_LARGEST, SNS_LARGEST] and
 * [-SNS_LARGEST, SNS_LARGEST] U {+inf} (NaN counts). */
static inline idx bad_boxes(const double *lo, const double *hi, idx c) {
    idx count = 0;
    for (idx h = 0; h < c; h++) {
        double low = lo[h], high = hi[h];
        count += !((low <= high) & (low <= SNS_LARGEST) & (high >= -SNS_LARGEST) & ((low >= -SNS_LARGEST) | (low == -INFINITY)) &
                   ((high <= SNS_LARGEST) | (high == INFINITY)));
    }
    return count;
}

/* Whether the kernel's scan of solve()'s arguments finds no fault at its first pass (value_fault in
 * _kernel.c): no NaN, infinity or entry beyond SNS_LARGEST in J, xdot and A, and boxes b_min <= b_max with
 * ends in their ranges. Arguments it does not pass may still be valid (an infinity in A on a row without
 * bounds); the kernel's full scan decides those. */
static inline int regular(const double *J, const double *xdot, const double *A, const double *b_min,
                          const double *b_max, idx m, idx n, idx c) {
    return irregular(J, m * n) + irregular(xdot, m) + irregular(A, c * n) + bad_boxes(b_min, b_max, c) == 0;
}

#endif
