/* One control step's J, A, row values and velocity boxes, in one pass (sns_pin.constraints._assembly).
 *
 * The Python side (assembly.py) gives Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobians and world positions
 * of the frames a step needs, and the controller's plan: where each task row and constraint row comes from
 * (block.py's JointForm and FrameForm rows, in block order) and the (7, c) limits. bounds_into is
 * equations (5)-(7) with the braking term and the recovery policy (docs/errata.md E16), the same operations
 * in the same order as bounds.py's numpy velocity_bounds, so both give the same bits; at the acceleration level,
 * acceleration_bounds_into is bounds.py's acceleration_bounds in the same way.
 */
#define PY_SSIZE_T_CLEAN
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <Python.h>
#include <math.h>
#include <numpy/arrayobject.h>
#include <stdint.h>

/* The array when it is an aligned, C-contiguous, native array of this type, ndim and size, else NULL. */
static PyArrayObject *plain(PyObject *object, int type, int ndim, npy_intp size) {
    if (!PyArray_Check(object))
        return NULL;
    PyArrayObject *array = (PyArrayObject *)object;
    if (PyArray_NDIM(array) != ndim || PyArray_TYPE(array) != type || !PyArray_ISCARRAY_RO(array))
        return NULL;
    if (size >= 0 && PyArray_SIZE(array) != size)
        return NULL;
    return array;
}

static inline double lesser(double a, double b) { return b < a ? b : a; }
static inline double greater(double a, double b) { return b > a ? b : a; }

/* Velocity box of row h for the next period T (s): eqs. (5)-(7), the braking term, the recovery policy. */
static void bounds_into(const double *position, const double *limits, int64_t c, double T, double *b_min,
                        double *b_max) {
    const double *p_min = limits, *p_max = limits + c, *v_min = limits + 2 * c, *v_max = limits + 3 * c;
    const double *a_min = limits + 4 * c, *a_max = limits + 5 * c, *margin = limits + 6 * c;
    for (int64_t h = 0; h < c; h++) {
        double room_up = p_max[h] - margin[h] - position[h];
        double room_down = position[h] - p_min[h] - margin[h];
        double upper = lesser(room_up / T, v_max[h]);
        double lower = greater(-room_down / T, v_min[h]);
        if (isfinite(a_min[h])) /* E16: brake so as to stop at the limit */
            upper = lesser(upper, sqrt(2.0 * -a_min[h] * greater(room_up, 0.0)));
        if (isfinite(a_max[h]))
            lower = greater(lower, -sqrt(2.0 * a_max[h] * greater(room_down, 0.0)));
        /* Recovery: in the margin, stand still or move back; beyond the limit itself, move back at the speed
         * that returns the row to it in one period, at most the velocity limit (bounds.py). */
        upper = greater(upper, lesser(0.0, greater((p_max[h] - position[h]) / T, v_min[h])));
        lower = lesser(lower, greater(0.0, lesser((p_min[h] - position[h]) / T, v_max[h])));
        if (position[h] > p_max[h])
            lower = lesser(lower, upper);
        if (position[h] < p_min[h])
            upper = greater(upper, lower);
        b_min[h] = lower;
        b_max[h] = upper;
    }
}

/* The largest command after which a row `room` before its limit, moving towards it at v, can still stop there
 * braking at a > 0 in whole periods: bounds.py's _viable, the same operations in the same order; or INFINITY
 * where that command is at least (speed - v) / T, the velocity limit's term (speed: the velocity limit towards
 * the position limit, >= 0), which the box's minimum then takes: the same box, to the bit.
 *
 * The shortcut: the largest viable v+ = a T y satisfies rho = (k + 1)(k / 2 + f) <= (y + 1)^2 / 2, so
 * y >= sqrt(2 rho) - 1, and v+ >= speed once 2 a (room - T v / 2) >= (speed + a T)^2; a relative margin of 1e-6
 * covers the rounding of both sides, where neither overflows nor underflows. Rows far from their position limits
 * skip the root and the divisions. */
static double viable(double room, double v, double a, double T, double speed) {
    if (isinf(room) || isinf(a))
        return INFINITY;
    double ahead = room - T * v / 2.0, reach = speed + a * T;
    double have = 2.0 * a * ahead, need = reach * reach * (1.0 + 1e-6);
    if (isnormal(need) && isfinite(have) && have >= need) /* not where either side overflows or underflows */
        return INFINITY;
    double rho = ahead / (a * T * T);
    double k = floor((sqrt(1.0 + 8.0 * greater(rho, 0.0)) - 1.0) / 2.0);
    if ((k + 1.0) * (k + 2.0) / 2.0 <= rho) /* the root's rounding, either way */
        k = k + 1.0;
    if (k * (k + 1.0) / 2.0 > rho)
        k = greater(k - 1.0, 0.0);
    double f = (rho - k * (k + 1.0) / 2.0) / (k + 1.0);
    f = f < 0.0 ? 0.0 : (f > 1.0 ? 1.0 : f);
    double top = rho >= 0.0 ? a * T * (k + f) : 0.0;
    return (top - v) / T;
}

/* Acceleration box of row h for the next period T (s): bounds.py's acceleration_bounds (its docstring), the same
 * operations in the same order, so both give the same bits. */
static void acceleration_bounds_into(const double *position, const double *velocity, const double *limits,
                                     int64_t c, double T, double *u_min, double *u_max) {
    const double *p_min = limits, *p_max = limits + c, *v_min = limits + 2 * c, *v_max = limits + 3 * c;
    const double *a_min = limits + 4 * c, *a_max = limits + 5 * c;
    for (int64_t h = 0; h < c; h++) {
        double p = position[h], v = velocity[h];
        double upper = lesser(lesser(a_max[h], (v_max[h] - v) / T),
                              lesser(2.0 * (p_max[h] - p - T * v) / (T * T), viable(p_max[h] - p, v, -a_min[h], T,
                                                                                        v_max[h])));
        double lower =
            greater(greater(a_min[h], (v_min[h] - v) / T),
                    greater(2.0 * (p_min[h] - p - T * v) / (T * T), -viable(p - p_min[h], -v, a_max[h], T,
                                                                                          -v_min[h])));
        /* Recovery: brake (never accelerate further out); where the sides still cross, the one moved towards wins. */
        upper = greater(upper, a_min[h]);
        lower = lesser(lower, a_max[h]);
        if (v > 0.0)
            lower = lesser(lower, upper);
        else
            upper = greater(upper, lower);
        u_min[h] = lower;
        u_max[h] = upper;
    }
}

/* sum_k n_k v[k * stride] over the nonzero n_k, from the first of them (so e_z . v is v_z exactly). */
static inline double combination(const double *n, const double *v, npy_intp stride) {
    double total = 0.0;
    int first = 1;
    for (int k = 0; k < 3; k++)
        if (n[k] != 0.0) {
            double term = n[k] * v[k * stride];
            total = first ? term : total + term;
            first = 0;
        }
    return total;
}

enum { ARGUMENTS = 13, ACCELERATION_ARGUMENTS = 18, DAMPED_ARGUMENTS = 20 };

static PyObject *fail(const char *message) {
    PyErr_SetString(PyExc_ValueError, message);
    return NULL;
}

/* Reads list `matrices` of `count` float64 (6, nv) arrays into `out`; -1 (an error set) when it is not one. A
 * one-joint model's 6 x 1 matrices come from eigenpy as (6,) vectors. */
static int matrices_into(PyObject *matrices, Py_ssize_t count, npy_intp nv, const double **out, const char *what) {
    if (!PyList_Check(matrices) || PyList_GET_SIZE(matrices) != count) {
        PyErr_Format(PyExc_ValueError, "assemble: a list of %zd arrays, one %s per frame", count, what);
        return -1;
    }
    for (Py_ssize_t f = 0; f < count; f++) {
        PyArrayObject *matrix = plain(PyList_GET_ITEM(matrices, f), NPY_DOUBLE, 2, 6 * nv);
        if (matrix != NULL && PyArray_DIM(matrix, 0) != 6)
            matrix = NULL; /* (nv, 6) or any other shape of 6 nv entries */
        if (matrix == NULL && nv == 1)
            matrix = plain(PyList_GET_ITEM(matrices, f), NPY_DOUBLE, 1, 6);
        if (matrix == NULL) {
            PyErr_Format(PyExc_ValueError, "assemble: every %s must be a C-contiguous float64 array of shape "
                         "(6, nv)", what);
            return -1;
        }
        out[f] = PyArray_DATA(matrix);
    }
    return 0;
}

/* The world Jacobian's time variation dJ (6, nv) (nv: its columns, model.nvExtended), Fortran order (Pinocchio's
 * data.dJ; a one-column one may come as a (6,) vector), or NULL with the error set. */
static const double *variation_of(PyObject *object, npy_intp nv) {
    PyArrayObject *dJ = PyArray_Check(object) ? (PyArrayObject *)object : NULL;
    int two = dJ && PyArray_NDIM(dJ) == 2 && PyArray_DIM(dJ, 0) == 6 && PyArray_DIM(dJ, 1) == nv;
    int one = dJ && nv == 1 && PyArray_NDIM(dJ) == 1 && PyArray_DIM(dJ, 0) == 6;
    if (!dJ || PyArray_TYPE(dJ) != NPY_DOUBLE || !(two || one) || !PyArray_ISFARRAY_RO(dJ)) {
        PyErr_SetString(PyExc_ValueError, "assemble: dJ must be a Fortran-ordered float64 array of shape (6, "
                                          "nv_ext), nv_ext the size of the extended dq");
        return NULL;
    }
    return PyArray_DATA(dJ);
}

static inline void cross(const double *a, const double *b, double *out) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* A frame's drift (6,), its classical acceleration at zero joint acceleration: assembly.py's frame_drift (its
 * docstring), the same operations in the same order. dJ (6, ne) in Fortran order; support (ne,); extended (ne,),
 * the velocity of each of dJ's columns; J (6, nv), the frame's LOCAL_WORLD_ALIGNED Jacobian, row-major; p its world
 * position. */
static void drift_into(const double *dJ, const npy_bool *support, const double *extended, npy_intp ne,
                       const double *J, const double *p, const double *dq, npy_intp nv, double *drift) {
    double alpha[6] = {0.0}, velocity[6] = {0.0}, turn[3], carried[3];
    for (npy_intp j = 0; j < ne; j++)
        if (support[j])
            for (int k = 0; k < 6; k++)
                alpha[k] = alpha[k] + dJ[6 * j + k] * extended[j];
    for (npy_intp j = 0; j < nv; j++)
        for (int k = 0; k < 6; k++)
            velocity[k] = velocity[k] + J[k * nv + j] * dq[j];
    cross(alpha + 3, p, turn);
    cross(velocity + 3, velocity, carried);
    for (int k = 0; k < 3; k++) {
        drift[k] = alpha[k] + turn[k] + carried[k];
        drift[k + 3] = alpha[k + 3];
    }
}

/* v minus its projection on the first `rank` orthonormal rows of `basis` (n columns), twice (Gram-Schmidt). */
static void orthogonalise(double *v, const double *basis, npy_intp rank, npy_intp n) {
    for (int pass = 0; pass < 2; pass++)
        for (npy_intp k = 0; k < rank; k++) {
            double dot = 0.0;
            for (npy_intp j = 0; j < n; j++)
                dot += basis[k * n + j] * v[j];
            for (npy_intp j = 0; j < n; j++)
                v[j] -= dot * basis[k * n + j];
        }
}

/* The null-space damping's shift: x = P preferred with P the projector onto null(J) (J (m, n); its rows
 * orthonormalised by Gram-Schmidt, twice, into basis (m * n); a row within tol of the span of the rows before it,
 * relative to the longest row, adds nothing), and the boxes of A y for ddq = y + x: low = lo - A x,
 * high = hi - A x (A (c, n)). x may be preferred, and low, high may be lo, hi. */
static void shift_into(const double *Jd, npy_intp m, npy_intp n, const double *Ad, npy_intp c, const double *lo,
                       const double *hi, const double *preferred, double tol, double *basis, double *x, double *low,
                       double *high) {
    double longest = 0.0;
    for (npy_intp i = 0; i < m; i++) {
        double squares = 0.0;
        for (npy_intp j = 0; j < n; j++)
            squares += Jd[i * n + j] * Jd[i * n + j];
        longest = greater(longest, sqrt(squares));
    }
    npy_intp rank = 0;
    for (npy_intp i = 0; i < m; i++) {
        double *row = basis + rank * n;
        for (npy_intp j = 0; j < n; j++)
            row[j] = Jd[i * n + j];
        orthogonalise(row, basis, rank, n);
        double squares = 0.0;
        for (npy_intp j = 0; j < n; j++)
            squares += row[j] * row[j];
        double norm = sqrt(squares);
        if (norm > tol * longest) {
            for (npy_intp j = 0; j < n; j++)
                row[j] /= norm;
            rank++;
        }
    }
    for (npy_intp j = 0; j < n; j++)
        x[j] = preferred[j];
    orthogonalise(x, basis, rank, n);
    for (npy_intp r = 0; r < c; r++) {
        double moved = 0.0;
        for (npy_intp j = 0; j < n; j++)
            moved += Ad[r * n + j] * x[j];
        low[r] = lo[r] - moved;
        high[r] = hi[r] - moved;
    }
}

/* assemble(jacobians, translations, q, T, task_slot, task_row, frame_slot, v_index, q_index, gain, offset,
 *          direction, limits) -> (J, A, values, b_min, b_max): the velocity level; or None when q is not finite.
 * assemble(..., limits, dq, extended, dJ, support, task_translations) -> (J, A, values, row_velocity, row_drift,
 *          task_drift, b_min, b_max): the acceleration level, with the velocity of each joint Jacobian column
 *          (extended, ne: dq itself, or with a mimic joint's column), the world Jacobian's time variation dJ (6, ne;
 *          Pinocchio's data.dJ), each Jacobian frame's support (frames, ne; bool) and the task frames' positions, from
 *          which drift_into gives each frame's drift; row_velocity is A dq (summed in column order), and b_min,
 *          b_max bound A ddq (the acceleration box minus the row's drift). None when q or dq is not finite.
 * assemble(..., task_translations, damping, tol) -> (..., b_min, b_max, shift): with the null-space
 *          damping of shift_into for preferred = -damping dq, b_min and b_max moved by A shift (null_shift's). */
static PyObject *assemble(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != ARGUMENTS && nargs != ACCELERATION_ARGUMENTS && nargs != DAMPED_ARGUMENTS)
        return fail("assemble takes (jacobians, translations, q, T, task_slot, task_row, frame_slot, v_index, "
                    "q_index, gain, offset, direction, limits[, dq, extended, dJ, support, task_translations[, "
                    "damping, tol]])");
    int second_order = nargs >= ACCELERATION_ARGUMENTS, damped = nargs == DAMPED_ARGUMENTS;
    PyObject *jacobians = args[0], *translations = args[1];
    if (!PyList_Check(jacobians) || !PyList_Check(translations))
        return fail("assemble: jacobians and translations must be lists of arrays");
    Py_ssize_t frames = PyList_GET_SIZE(jacobians), positions = PyList_GET_SIZE(translations);
    if (frames < 1 || positions > frames)
        return fail("assemble: the Jacobians of the task frames, then of the frames of the positions");
    PyArrayObject *first = (PyArrayObject *)PyList_GET_ITEM(jacobians, 0);
    if (!PyArray_Check(first) || PyArray_SIZE(first) % 6 != 0 || PyArray_SIZE(first) == 0)
        return fail("assemble: a frame Jacobian must have 6 rows");
    npy_intp nv = PyArray_SIZE(first) / 6;
    double T = PyFloat_AsDouble(args[3]);
    if (T == -1.0 && PyErr_Occurred())
        return NULL;
    double damping = damped ? PyFloat_AsDouble(args[18]) : 0.0;
    if (damping == -1.0 && PyErr_Occurred())
        return NULL;
    double tol = damped ? PyFloat_AsDouble(args[19]) : 1.0;
    if (tol == -1.0 && PyErr_Occurred())
        return NULL;
    PyArrayObject *q = plain(args[2], NPY_DOUBLE, 1, -1);
    PyArrayObject *task_slot = plain(args[4], NPY_INT64, 1, -1);
    npy_intp m = task_slot ? PyArray_SIZE(task_slot) : 0;
    PyArrayObject *task_row = plain(args[5], NPY_INT64, 1, m);
    PyArrayObject *frame_slot = plain(args[6], NPY_INT64, 1, -1);
    npy_intp c = frame_slot ? PyArray_SIZE(frame_slot) : 0;
    PyArrayObject *v_index = plain(args[7], NPY_INT64, 1, c), *q_index = plain(args[8], NPY_INT64, 1, c);
    PyArrayObject *gain = plain(args[9], NPY_DOUBLE, 1, c), *offset = plain(args[10], NPY_DOUBLE, 1, c);
    PyArrayObject *direction = plain(args[11], NPY_DOUBLE, 2, 3 * c), *limits = plain(args[12], NPY_DOUBLE, 2, 7 * c);
    PyArrayObject *dq = second_order ? plain(args[13], NPY_DOUBLE, 1, nv) : NULL;
    PyArrayObject *extended = second_order ? plain(args[14], NPY_DOUBLE, 1, -1) : NULL;
    npy_intp ne = extended ? PyArray_SIZE(extended) : 0;
    PyArrayObject *support = second_order ? plain(args[16], NPY_BOOL, 2, frames * ne) : NULL;
    if (support && (PyArray_DIM(support, 0) != frames || ne < nv))
        support = NULL;
    if (!q || !task_slot || !task_row || !frame_slot || !v_index || !q_index || !gain || !offset || !direction ||
        !limits || !(T > 0.0) || (second_order && (!dq || !extended || !support)) || !isfinite(damping) ||
        !(tol > 0.0))
        return fail("assemble: the plan's arrays (int64, float64 and bool, C-contiguous, of matching sizes), T > 0, "
                    "dq (nv,), the extended dq (ne >= nv,), the supports (frames, ne), a finite damping and tol > 0");
    const double *dJ = second_order ? variation_of(args[15], ne) : NULL;
    if (second_order && dJ == NULL)
        return NULL;

    /* per frame: its Jacobian, its position (the task frames' at the acceleration level only), its drift (6,) */
    const double *J_of[64], *p_of[64];
    double drift_of[6 * 64];
    int few = frames <= 64;
    const double **J_frame = few ? J_of : PyMem_Malloc(sizeof(double *) * frames);
    const double **p_frame = few ? p_of : PyMem_Malloc(sizeof(double *) * frames);
    double *drift = few ? drift_of : PyMem_Malloc(sizeof(double) * 6 * frames);
    double *basis = damped ? PyMem_Malloc(sizeof(double) * (m * nv + 1)) : NULL;
    PyObject *result = NULL;
    if (J_frame == NULL || p_frame == NULL || drift == NULL || (damped && basis == NULL)) {
        PyErr_NoMemory();
        goto done;
    }
    if (matrices_into(jacobians, frames, nv, J_frame, "frame Jacobian") < 0)
        goto done;
    Py_ssize_t tasks = frames - positions; /* the task frames come first, then the position frames */
    PyObject *task_translations = second_order ? args[17] : NULL;
    if (second_order && (!PyList_Check(task_translations) || PyList_GET_SIZE(task_translations) != tasks)) {
        fail("assemble: task_translations must be a list of one translation per task frame");
        goto done;
    }
    for (Py_ssize_t f = second_order ? 0 : tasks; f < frames; f++) {
        PyObject *item = f < tasks ? PyList_GET_ITEM(task_translations, f) : PyList_GET_ITEM(translations, f - tasks);
        PyArrayObject *translation = plain(item, NPY_DOUBLE, 1, 3);
        if (translation == NULL) {
            fail("assemble: every translation must be a float64 array of shape (3,)");
            goto done;
        }
        p_frame[f] = PyArray_DATA(translation);
    }
    const double *qs = PyArray_DATA(q);
    npy_intp nq = PyArray_SIZE(q);
    for (npy_intp i = 0; i < nq; i++)
        if (!isfinite(qs[i])) {
            result = Py_NewRef(Py_None); /* the caller names q in its error */
            goto done;
        }
    const double *dqs = second_order ? PyArray_DATA(dq) : NULL;
    const double *extended_dq = second_order ? PyArray_DATA(extended) : NULL;
    for (npy_intp j = 0; second_order && j < ne; j++)
        if (!isfinite(extended_dq[j]) || (j < nv && !isfinite(dqs[j]))) {
            result = Py_NewRef(Py_None); /* the caller names dq in its error */
            goto done;
        }

    const int64_t *ts = PyArray_DATA(task_slot), *tr = PyArray_DATA(task_row), *fs = PyArray_DATA(frame_slot);
    const int64_t *vi = PyArray_DATA(v_index), *qi = PyArray_DATA(q_index);
    const double *g = PyArray_DATA(gain), *o = PyArray_DATA(offset), *n = PyArray_DATA(direction);
    for (npy_intp i = 0; i < m; i++)
        if (ts[i] < 0 || ts[i] >= frames || tr[i] < 0 || tr[i] >= 6) {
            fail("assemble: a task row's frame slot or component is out of range");
            goto done;
        }
    for (npy_intp r = 0; r < c; r++)
        if (fs[r] < -1 || fs[r] >= positions || (fs[r] == -1 && (vi[r] < 0 || vi[r] >= nv || qi[r] >= nq))) {
            fail("assemble: a constraint row's frame slot or joint index is out of range");
            goto done;
        }

    npy_intp J_shape[2] = {m, nv}, A_shape[2] = {c, nv};
    PyObject *J = PyArray_SimpleNew(2, J_shape, NPY_DOUBLE), *A = PyArray_ZEROS(2, A_shape, NPY_DOUBLE, 0);
    PyObject *values = PyArray_SimpleNew(1, &c, NPY_DOUBLE);
    PyObject *b_min = PyArray_SimpleNew(1, &c, NPY_DOUBLE), *b_max = PyArray_SimpleNew(1, &c, NPY_DOUBLE);
    PyObject *row_velocity = second_order ? PyArray_SimpleNew(1, &c, NPY_DOUBLE) : NULL;
    PyObject *row_drift = second_order ? PyArray_SimpleNew(1, &c, NPY_DOUBLE) : NULL;
    PyObject *task_drift = second_order ? PyArray_SimpleNew(1, &m, NPY_DOUBLE) : NULL;
    PyObject *shift = damped ? PyArray_SimpleNew(1, &nv, NPY_DOUBLE) : NULL;
    if (J && A && values && b_min && b_max && (!second_order || (row_velocity && row_drift && task_drift)) &&
        (!damped || shift)) {
        double *Jd = PyArray_DATA((PyArrayObject *)J), *Ad = PyArray_DATA((PyArrayObject *)A);
        double *a = PyArray_DATA((PyArrayObject *)values);
        for (npy_intp i = 0; i < m; i++)
            for (npy_intp j = 0; j < nv; j++)
                Jd[i * nv + j] = J_frame[ts[i]][tr[i] * nv + j];
        for (npy_intp r = 0; r < c; r++) {
            double *row = Ad + r * nv;
            if (fs[r] < 0) { /* a joint row */
                row[vi[r]] = g[r];
                a[r] = qi[r] >= 0 ? g[r] * qs[qi[r]] + o[r] : 0.0;
            } else { /* a frame row: slot fs[r] of the positions; their Jacobians come last */
                const double *linear = J_frame[tasks + fs[r]];
                for (npy_intp j = 0; j < nv; j++)
                    row[j] = combination(n + 3 * r, linear + j, nv);
                a[r] = combination(n + 3 * r, p_frame[tasks + fs[r]], 1);
            }
        }
        double *lower = PyArray_DATA((PyArrayObject *)b_min), *upper = PyArray_DATA((PyArrayObject *)b_max);
        if (second_order) {
            double *v = PyArray_DATA((PyArrayObject *)row_velocity), *d = PyArray_DATA((PyArrayObject *)row_drift);
            double *task = PyArray_DATA((PyArrayObject *)task_drift);
            const npy_bool *moves = PyArray_DATA(support);
            for (Py_ssize_t f = 0; f < frames; f++)
                drift_into(dJ, moves + f * ne, extended_dq, ne, J_frame[f], p_frame[f], dqs, nv, drift + 6 * f);
            for (npy_intp i = 0; i < m; i++)
                task[i] = drift[6 * ts[i] + tr[i]];
            for (npy_intp r = 0; r < c; r++) { /* the position frames' drifts: the last ones, linear part first */
                double velocity = 0.0;
                for (npy_intp j = 0; j < nv; j++)
                    velocity += Ad[r * nv + j] * dqs[j];
                v[r] = velocity;
                d[r] = fs[r] < 0 ? 0.0 : combination(n + 3 * r, drift + 6 * (tasks + fs[r]), 1);
            }
            acceleration_bounds_into(a, v, PyArray_DATA(limits), c, T, lower, upper);
            for (npy_intp r = 0; r < c; r++) { /* the row's acceleration is A_r ddq + its drift */
                lower[r] = lower[r] - d[r];
                upper[r] = upper[r] - d[r];
            }
            if (damped) {
                double *x = PyArray_DATA((PyArrayObject *)shift);
                for (npy_intp j = 0; j < nv; j++)
                    x[j] = -damping * dqs[j];
                shift_into(Jd, m, nv, Ad, c, lower, upper, x, tol, basis, x, lower, upper);
                result = PyTuple_Pack(9, J, A, values, row_velocity, row_drift, task_drift, b_min, b_max, shift);
            } else
                result = PyTuple_Pack(8, J, A, values, row_velocity, row_drift, task_drift, b_min, b_max);
        } else {
            bounds_into(a, PyArray_DATA(limits), c, T, lower, upper);
            result = PyTuple_Pack(5, J, A, values, b_min, b_max);
        }
    }
    Py_XDECREF(shift);
    Py_XDECREF(row_velocity);
    Py_XDECREF(row_drift);
    Py_XDECREF(task_drift);
    Py_XDECREF(J);
    Py_XDECREF(A);
    Py_XDECREF(values);
    Py_XDECREF(b_min);
    Py_XDECREF(b_max);
done:
    if (!few) {
        PyMem_Free((void *)J_frame);
        PyMem_Free((void *)p_frame);
        PyMem_Free(drift);
    }
    PyMem_Free(basis);
    return result;
}

/* bounds(position, limits, T) -> (b_min, b_max): bounds_into on its own, for the tests;
 * bounds(position, limits, T, velocity) -> (u_min, u_max): acceleration_bounds_into, the same way. */
static PyObject *bounds(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3 && nargs != 4)
        return fail("bounds takes (position, limits, T[, velocity])");
    PyArrayObject *position = plain(args[0], NPY_DOUBLE, 1, -1);
    npy_intp c = position ? PyArray_SIZE(position) : 0;
    PyArrayObject *limits = plain(args[1], NPY_DOUBLE, 2, 7 * c);
    PyArrayObject *velocity = nargs == 4 ? plain(args[3], NPY_DOUBLE, 1, c) : NULL;
    double T = PyFloat_AsDouble(args[2]);
    if (T == -1.0 && PyErr_Occurred())
        return NULL;
    if (!position || !limits || !(T > 0.0) || (nargs == 4 && !velocity))
        return fail("bounds: position (c,), limits (7, c), velocity (c,), float64 C-contiguous, and T > 0");
    PyObject *low = PyArray_SimpleNew(1, &c, NPY_DOUBLE), *high = PyArray_SimpleNew(1, &c, NPY_DOUBLE);
    PyObject *result = NULL;
    if (low && high) {
        double *lower = PyArray_DATA((PyArrayObject *)low), *upper = PyArray_DATA((PyArrayObject *)high);
        if (velocity)
            acceleration_bounds_into(PyArray_DATA(position), PyArray_DATA(velocity), PyArray_DATA(limits), c, T,
                                     lower, upper);
        else
            bounds_into(PyArray_DATA(position), PyArray_DATA(limits), c, T, lower, upper);
        result = PyTuple_Pack(2, low, high);
    }
    Py_XDECREF(low);
    Py_XDECREF(high);
    return result;
}

/* null_shift(J, A, b_min, b_max, preferred, tol) -> (shift, lower, upper): shift_into on its own. */
static PyObject *null_shift(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6)
        return fail("null_shift takes (J, A, b_min, b_max, preferred, tol)");
    PyArrayObject *J = plain(args[0], NPY_DOUBLE, 2, -1), *A = plain(args[1], NPY_DOUBLE, 2, -1);
    PyArrayObject *preferred = plain(args[4], NPY_DOUBLE, 1, -1);
    npy_intp n = preferred ? PyArray_SIZE(preferred) : 0;
    npy_intp m = J && n ? PyArray_SIZE(J) / n : 0, c = A && n ? PyArray_SIZE(A) / n : 0;
    PyArrayObject *b_min = plain(args[2], NPY_DOUBLE, 1, c), *b_max = plain(args[3], NPY_DOUBLE, 1, c);
    double tol = PyFloat_AsDouble(args[5]);
    if (tol == -1.0 && PyErr_Occurred())
        return NULL;
    if (!J || !A || !preferred || !b_min || !b_max || n == 0 || PyArray_DIM(J, 1) != n || PyArray_DIM(A, 1) != n ||
        !(tol > 0.0))
        return fail("null_shift: J (m, n), A (c, n), b_min, b_max (c,), preferred (n,), float64, and tol > 0");
    double *basis = PyMem_Malloc(sizeof(double) * (m * n + 1));
    PyObject *shift = PyArray_SimpleNew(1, &n, NPY_DOUBLE), *lower = PyArray_SimpleNew(1, &c, NPY_DOUBLE);
    PyObject *upper = PyArray_SimpleNew(1, &c, NPY_DOUBLE), *result = NULL;
    if (basis == NULL)
        PyErr_NoMemory();
    else if (shift && lower && upper) {
        shift_into(PyArray_DATA(J), m, n, PyArray_DATA(A), c, PyArray_DATA(b_min), PyArray_DATA(b_max),
                   PyArray_DATA(preferred), tol, basis, PyArray_DATA((PyArrayObject *)shift),
                   PyArray_DATA((PyArrayObject *)lower), PyArray_DATA((PyArrayObject *)upper));
        result = PyTuple_Pack(3, shift, lower, upper);
    }
    PyMem_Free(basis);
    Py_XDECREF(shift);
    Py_XDECREF(lower);
    Py_XDECREF(upper);
    return result;
}

static PyMethodDef methods[] = {
    {"assemble", (PyCFunction)(void (*)(void))assemble, METH_FASTCALL,
     "assemble(jacobians, translations, q, T, task_slot, task_row, frame_slot, v_index, q_index, gain, offset, "
     "direction, limits[, dq, extended, dJ, support, task_translations[, damping, tol]]) -> (J, A, values[, "
     "row_velocity, row_drift, task_drift], b_min, b_max[, shift]), or None when q (or dq) is not finite."},
    {"bounds", (PyCFunction)(void (*)(void))bounds, METH_FASTCALL,
     "bounds(position, limits, T[, velocity]) -> the velocity boxes of equations (5)-(7), or with velocity the "
     "acceleration boxes."},
    {"null_shift", (PyCFunction)(void (*)(void))null_shift, METH_FASTCALL,
     "null_shift(J, A, b_min, b_max, preferred, tol) -> (shift, lower, upper): the null-space damping's shift."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_assembly", "A control step's matrices, in C.", -1,
                                    methods};

PyMODINIT_FUNC PyInit__assembly(void) {
    import_array();
    return PyModule_Create(&module);
}
