/* The C entry of sns_pin.solve: Python objects in, SNSResult out, around the C kernel (_kernel.c).
 *
 * sns_pin.solve is this module's public solve (made by bind(), with the docstring sns.py gives), so that a
 * control step calls no Python function on its way to the kernel. It takes the five arguments by position
 * or keyword and options by keyword, as a Python def would. When they are aligned, C-contiguous, native
 * float64 arrays of matching shapes it calls sns_solve (with the GIL released when J and A hold more than
 * 500 entries together, numpy's threshold for its own loops) and builds the SNSResult itself (a read-only
 * dq that owns its memory, Python ints in active, the SNSStatus member). C-contiguous views, read-only
 * arrays and ndarray subclasses are taken.
 *
 * With SNSOptions(optimal=True) the kernel is asked for the multipliers that prove its answer optimal; where
 * it has them (most problems) its answer is the result, with them. Otherwise, and when the greedy answer is
 * INFEASIBLE or breaks the direction promise, the exact solve (sns_exact, _exact.c) takes over from the
 * kernel's answer, and the SNSResult carries its status (RELAXED too) and, for OK and SCALED, its Multipliers.
 *
 * Anything else (lists, strided views, other dtypes, wrong shapes), and any value the kernel rejects (NaN,
 * an infinity where none is allowed, b_min > b_max...), goes to sns.py's handler: it converts the
 * arguments and solves again, or raises the InputError that names them. solve_arrays is the same solve on
 * the arrays and tolerances alone: it returns None for arguments to convert and the kernel's fault, a tuple
 * (code, argument index, flat index), for a value it rejects; given optimal, the exact solve runs as above.
 */
#define PY_SSIZE_T_CLEAN
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <Python.h>
#include <numpy/arrayobject.h>

#include <math.h>

#include "_dense.h"
#include "_exact.h"
#include "_stack.h"

enum { RESULT_FIELDS = 11, MULTIPLIER_FIELDS = 2, STACK_FIELDS = 7 };
enum { SMALL = 128 }; /* active and limiting rows kept on the stack, 64 each */

enum { GIL_FROM = 500 };  /* entries of J and A beyond which the solve releases the GIL (numpy's threshold) */

static PyTypeObject *result_type = NULL;  /* SNSResult */
static PyTypeObject *multipliers_type = NULL; /* Multipliers */
static PyTypeObject *stack_type = NULL;       /* StackResult */
static PyObject *stack_handler = NULL;        /* stack.py's solve_stack for what the C stack does not answer */
static PyObject *statuses = NULL;         /* tuple(SNSStatus), indexed by the kernel's status codes */
static PyTypeObject *options_type = NULL; /* SNSOptions */
static PyObject *default_options = NULL;  /* DEFAULT_OPTIONS, whose tolerances are kept in defaults */
/* SETTINGS doubles of an SNSOptions: bound_tol, rank_tol, dependence_tol, then damping. */
enum { SETTINGS = 4, DAMPING = 3 };
static double defaults[SETTINGS];
static PyObject *refused_handler = NULL; /* sns.py's handler of arguments the kernel refuses */
static int default_optimal = 0;          /* DEFAULT_OPTIONS.optimal */
/* The last non-default SNSOptions a call gave, with its values: a control loop passes the same one every
 * step, and reading its attributes each call would cost a large part of a greedy solve. */
static PyObject *last_options = NULL;
static double last_tolerances[SETTINGS];
static int last_optimal = 0;

/* The names of the settings, "optimal" and "damping", interned once by bind(): a lookup by C string makes a new
 * string per call, the largest cost of reading an SNSOptions. */
static const char *const ATTRIBUTES[5] = {"bound_tol", "rank_tol", "dependence_tol", "optimal", "damping"};
static PyObject *attribute_names[5] = {NULL};
/* How an error names them: from options, or given by sns.py's handler (from options too). */
static const char *const NAMED[3] = {"solve(): options.bound_tol", "solve(): options.rank_tol",
                                     "solve(): options.dependence_tol"};

/* *tolerance = value, a number in (0, 1) (SNSOptions' rule); else -1 with the error, naming it `what`. */
static int tolerance_of(PyObject *value, const char *what, double *tolerance) {
    *tolerance = PyFloat_AsDouble(value);
    if (*tolerance == -1.0 && PyErr_Occurred())
        return -1;
    if (!(*tolerance > 0.0 && *tolerance < 1.0)) {
        PyErr_Format(PyExc_ValueError, "%s must be a number in (0, 1), got %R", what, value);
        return -1;
    }
    return 0;
}

/* *damping = value, a number in [0, 1) (SNSOptions' rule); else -1 with the error. */
static int damping_of(PyObject *value, double *damping) {
    *damping = PyFloat_AsDouble(value);
    if (*damping == -1.0 && PyErr_Occurred())
        return -1;
    if (!(*damping >= 0.0 && *damping < 1.0)) {
        PyErr_Format(PyExc_ValueError, "solve(): options.damping must be a number in [0, 1), got %R", value);
        return -1;
    }
    return 0;
}

/* The tolerances and the damping of an SNSOptions, checked again (a subclass, or an attribute set past the
 * frozen dataclass, could hold anything). */
static int tolerances_from(PyObject *options, double *tolerances) {
    for (int i = 0; i < SETTINGS; i++) {
        PyObject *value = PyObject_GetAttr(options, attribute_names[i < 3 ? i : 4]);
        if (value == NULL)
            return -1;
        int refused = i < 3 ? tolerance_of(value, NAMED[i], tolerances + i) : damping_of(value, tolerances + i);
        Py_DECREF(value);
        if (refused < 0)
            return -1;
    }
    return 0;
}

/* The error of options that ask for both the optimal scale and damping (SNSOptions refuses them too). */
static PyObject *refuse_damped_optimal(void) {
    PyErr_SetString(PyExc_ValueError, "solve(): options.damping departs from the optimal scale's direction; "
                                      "not with optimal=True");
    return NULL;
}

/* options.optimal as 0 or 1, or -1 with the error. */
static int optimal_of(PyObject *options) {
    PyObject *value = PyObject_GetAttr(options, attribute_names[3]);
    if (value == NULL)
        return -1;
    int optimal = PyObject_IsTrue(value);
    Py_DECREF(value);
    return optimal;
}

static PyObject *public_solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames);

typedef PyObject *(*fast_function)(PyObject *, PyObject *const *, Py_ssize_t, PyObject *);

/* A new function of module `module` that runs impl (METH_FASTCALL | METH_KEYWORDS), with doc; NULL with the
 * error. Its definition and doc live as long as the function: never freed. */
static PyObject *function_of(const char *name, fast_function impl, const char *doc, const char *module) {
    PyMethodDef *definition = PyMem_Malloc(sizeof(PyMethodDef));
    char *text = PyMem_Malloc(strlen(doc) + 1);
    PyObject *owner = PyUnicode_FromString(module);
    if (definition == NULL || text == NULL || owner == NULL) {
        PyMem_Free(definition);
        PyMem_Free(text);
        Py_XDECREF(owner);
        return PyErr_NoMemory();
    }
    strcpy(text, doc);
    *definition = (PyMethodDef){name, (PyCFunction)(void (*)(void))impl, METH_FASTCALL | METH_KEYWORDS, text};
    PyObject *function = PyCFunction_NewEx(definition, NULL, owner);
    Py_DECREF(owner);
    if (function == NULL) {
        PyMem_Free(definition);
        PyMem_Free(text);
    }
    return function;
}

/* bind(SNSResult, Multipliers, tuple(SNSStatus), SNSOptions, DEFAULT_OPTIONS, handler, doc) -> the public solve.
 * doc starts with the signature line that inspect reads ("solve(...)\n--\n\n"). The types, defaults and handler
 * are the module's state: a second bind (a reload of sns.py) makes a new function and rebinds the state of every
 * function made before. */
static PyObject *bind(PyObject *self, PyObject *args) {
    PyObject *type, *multipliers, *members, *options, *defaults_object, *handler;
    const char *doc;
    if (!PyArg_ParseTuple(args, "O!O!O!O!OOs", &PyType_Type, &type, &PyType_Type, &multipliers, &PyTuple_Type,
                          &members, &PyType_Type, &options, &defaults_object, &handler, &doc))
        return NULL;
    if (!PyType_IsSubtype((PyTypeObject *)type, &PyTuple_Type) ||
        !PyType_IsSubtype((PyTypeObject *)multipliers, &PyTuple_Type)) {
        PyErr_SetString(PyExc_TypeError, "bind: the result and multiplier types must be tuple subclasses");
        return NULL;
    }
    if (PyTuple_GET_SIZE(members) < SNS_RELAXED + 1) {
        PyErr_SetString(PyExc_ValueError, "bind: expected a status member for every status code");
        return NULL;
    }
    if (!PyObject_TypeCheck(defaults_object, (PyTypeObject *)options) || !PyCallable_Check(handler)) {
        PyErr_SetString(PyExc_TypeError, "bind: expected the default options and a callable handler");
        return NULL;
    }
    for (int i = 0; i < 5 && attribute_names[i] == NULL; i++)
        if ((attribute_names[i] = PyUnicode_InternFromString(ATTRIBUTES[i])) == NULL)
            return NULL;
    double tolerances[SETTINGS];
    int optimal;
    if (tolerances_from(defaults_object, tolerances) < 0 || (optimal = optimal_of(defaults_object)) < 0)
        return NULL;
    PyObject *function = function_of("solve", public_solve, doc, "sns_pin.solver.sns");
    if (function == NULL)
        return NULL;
    for (int i = 0; i < SETTINGS; i++)
        defaults[i] = tolerances[i];
    default_optimal = optimal;
    Py_CLEAR(last_options);
    Py_INCREF(multipliers);
    Py_XSETREF(multipliers_type, (PyTypeObject *)multipliers);
    Py_INCREF(type);
    Py_INCREF(members);
    Py_INCREF(options);
    Py_INCREF(defaults_object);
    Py_INCREF(handler);
    Py_XSETREF(result_type, (PyTypeObject *)type);
    Py_XSETREF(statuses, members);
    Py_XSETREF(options_type, (PyTypeObject *)options);
    Py_XSETREF(default_options, defaults_object);
    Py_XSETREF(refused_handler, handler);
    return function;
}

static PyObject *public_stack(PyObject *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames);

/* bind_stack(StackResult, handler, doc) -> the public solve_stack: StackResult the type of its answers (a tuple
 * subclass of STACK_FIELDS fields), handler stack.py's function for what the C stack does not answer. */
static PyObject *bind_stack(PyObject *self, PyObject *args) {
    PyObject *type, *handler;
    const char *doc;
    if (!PyArg_ParseTuple(args, "O!Os", &PyType_Type, &type, &handler, &doc))
        return NULL;
    if (!PyType_IsSubtype((PyTypeObject *)type, &PyTuple_Type) || !PyCallable_Check(handler)) {
        PyErr_SetString(PyExc_TypeError, "bind_stack: expected a tuple subclass and a callable handler");
        return NULL;
    }
    PyObject *function = function_of("solve_stack", public_stack, doc, "sns_pin.solver.stack");
    if (function == NULL)
        return NULL;
    Py_INCREF(type);
    Py_INCREF(handler);
    Py_XSETREF(stack_type, (PyTypeObject *)type);
    Py_XSETREF(stack_handler, handler);
    return function;
}

static PyObject *build(PyObject *self, PyObject *unused) { return PyUnicode_FromString(sns_build()); }

/* The C side's tolerances, by their Python names: numerics.py's bare, the others as module.NAME. */
static PyObject *constants(PyObject *self, PyObject *unused) {
    static const struct {
        const char *name;
        double value;
    } named[] = {
        {"LARGEST", SNS_LARGEST},
        {"TIE", SNS_TIE},
        {"NOISE", SNS_NOISE},
        {"ROUNDING", SNS_ROUNDING},
        {"FEW_SQUARES", SNS_FEW_SQUARES},
        {"TASK_TOL", SNS_TASK_TOL},
        {"CERTIFIED", SNS_CERTIFIED},
        {"CERTIFIED_RANK", SNS_CERTIFIED_RANK},
        {"exact.FEASIBLE", SNS_EXACT_FEASIBLE},
        {"exact.SPREAD", SNS_EXACT_SPREAD},
        {"exact.INDEPENDENT", SNS_EXACT_INDEPENDENT},
        {"exact.FULL", SNS_EXACT_FULL},
        {"exact.UNREACHABLE", SNS_EXACT_UNREACHABLE},
        {"exact.TINY_TASK", SNS_EXACT_TINY_TASK},
        {"active_set.RANK", SNS_ACTIVE_RANK},
        {"active_set.STEP", SNS_ACTIVE_STEP},
        {"active_set.SIGN", SNS_ACTIVE_SIGN},
        {"active_set.FACE", SNS_ACTIVE_FACE},
        {"active_set.TRUSTED", SNS_ACTIVE_TRUSTED},
        {"stack.RANGE_TOL", SNS_RANGE_TOL},
        {"stack.DIRECTION_TOL", SNS_DIRECTION_TOL},
        {"stack.FREE_ROW_TOL", SNS_FREE_ROW_TOL},
    };
    PyObject *dict = PyDict_New();
    for (size_t i = 0; dict != NULL && i < sizeof(named) / sizeof(named[0]); i++) {
        PyObject *value = PyFloat_FromDouble(named[i].value);
        if (value == NULL || PyDict_SetItemString(dict, named[i].name, value) < 0)
            Py_CLEAR(dict);
        Py_XDECREF(value);
    }
    return dict;
}

/* The array when it is an aligned, C-contiguous, native float64 array of ndim dimensions, else NULL. */
static PyArrayObject *plain(PyObject *object, int ndim) {
    if (!PyArray_Check(object))
        return NULL;
    PyArrayObject *array = (PyArrayObject *)object;
    if (PyArray_NDIM(array) != ndim || PyArray_TYPE(array) != NPY_DOUBLE || !PyArray_ISCARRAY_RO(array))
        return NULL;
    return array;
}

/* bound_tol, rank_tol, dependence_tol: numbers in (0, 1); damping in [0, 1), as SNSOptions requires. */
static int tolerances_of(PyObject *const *args, double *tolerances) {
    for (int i = 0; i < 3; i++)
        if (tolerance_of(args[i], NAMED[i], tolerances + i) < 0)
            return -1;
    return damping_of(args[DAMPING], tolerances + DAMPING);
}

/* Whether the answer breaks the task-direction promise of numerics.TASK_TOL (numerics.misses_direction). */
static int misses_direction(const double *J, const double *xdot, const double *dq, int64_t m, int64_t n,
                            double scale, double residual) {
    double size = scale * length(xdot, m), other = length(J, m * n) * length(dq, n) / sqrt((double)(m < n ? m : n));
    return !(residual <= SNS_TASK_TOL * (size > other ? size : other));
}

/* A tuple of Python ints from rows[:count], or NULL with the error. */
static PyObject *int_tuple(const int64_t *rows, int64_t count) {
    PyObject *tuple = PyTuple_New(count);
    if (tuple == NULL)
        return NULL;
    for (int64_t j = 0; j < count; j++) {
        PyObject *row = PyLong_FromLongLong(rows[j]);
        if (row == NULL) {
            Py_DECREF(tuple);
            return NULL;
        }
        PyTuple_SET_ITEM(tuple, j, row);
    }
    return tuple;
}

/* A new instance of the tuple subclass type from its fields, whose references it steals (all of them, also
 * on failure). A NULL field (its making failed, an exception is set) makes it fail. */
static PyObject *tuple_of(PyTypeObject *type, PyObject **fields, int count) {
    PyObject *tuple = NULL;
    int made = 1;
    for (int i = 0; i < count; i++)
        made &= fields[i] != NULL;
    if (made)
        tuple = type->tp_alloc(type, count);
    if (tuple == NULL) {
        for (int i = 0; i < count; i++)
            Py_XDECREF(fields[i]);
        return NULL;
    }
    for (int i = 0; i < count; i++)
        PyTuple_SET_ITEM(tuple, i, fields[i]);
    return tuple;
}

/* The Multipliers of flat (stolen; y (m), v (c), t, lam (m), mu (c), t written here), or NULL with the error. */
static PyObject *multipliers_of_flat(PyObject *flat, npy_intp m, npy_intp c, double t) {
    ((double *)PyArray_DATA((PyArrayObject *)flat))[m + c] = t;
    PyArray_CLEARFLAGS((PyArrayObject *)flat, NPY_ARRAY_WRITEABLE);
    PyObject *fields[MULTIPLIER_FIELDS] = {flat, PyLong_FromLongLong(m)};
    return tuple_of(multipliers_type, fields, MULTIPLIER_FIELDS);
}

/* SNSResult.at_upper: for each of the rows active[:count], whether A_h dq is nearer b_max_h than b_min_h (the
 * bound it is held at), as a tuple of bools; NULL with the error. */
static PyObject *sides_of(const double *A, const double *dq, const double *b_min, const double *b_max, npy_intp n,
                          const int64_t *active, int64_t count) {
    PyObject *tuple = PyTuple_New(count);
    if (tuple == NULL)
        return NULL;
    for (int64_t j = 0; j < count; j++) {
        int64_t h = active[j];
        double value = 0.0;
        for (npy_intp i = 0; i < n; i++)
            value += A[h * n + i] * dq[i];
        PyObject *side = fabs(value - b_max[h]) <= fabs(value - b_min[h]) ? Py_True : Py_False;
        Py_INCREF(side);
        PyTuple_SET_ITEM(tuple, j, side);
    }
    return tuple;
}

/* An SNSResult of these fields, or NULL with the error; dq and multipliers are stolen. A, b_min and b_max: the
 * problem's, for the sides of the active rows (sides_of). */
static PyObject *result_of(PyObject *dq, double scale, int64_t status, const int64_t *active, int64_t count,
                           int64_t iterations, int64_t task_rank, double max_violation, double task_residual,
                           const int64_t *limiting, int64_t limits, PyObject *multipliers, PyArrayObject *A,
                           PyArrayObject *b_min, PyArrayObject *b_max) {
    PyObject *sides = dq == NULL ? NULL
                                 : sides_of(PyArray_DATA(A), PyArray_DATA((PyArrayObject *)dq), PyArray_DATA(b_min),
                                            PyArray_DATA(b_max), PyArray_DIM(A, 1), active, count);
    PyObject *fields[RESULT_FIELDS] = {dq,
                                       PyFloat_FromDouble(scale),
                                       PyTuple_GET_ITEM(statuses, status),
                                       int_tuple(active, count),
                                       PyLong_FromLongLong(iterations),
                                       PyLong_FromLongLong(task_rank),
                                       PyFloat_FromDouble(max_violation),
                                       PyFloat_FromDouble(task_residual),
                                       int_tuple(limiting, limits),
                                       multipliers,
                                       sides};
    Py_INCREF(fields[2]);
    return tuple_of(result_type, fields, RESULT_FIELDS);
}

/* The exact solve's SNSResult, from the kernel's answer (start, whose velocity is dq's) to the plain arrays,
 * into dq (stolen): NULL with MemoryError when its work arrays or the result's could not be allocated. */
static PyObject *exact_result(PyArrayObject *J, PyArrayObject *xdot, PyArrayObject *A, PyArrayObject *b_min,
                              PyArrayObject *b_max, const double *tolerances, sns_start start, PyObject *dq) {
    npy_intp m = PyArray_DIM(J, 0), n = PyArray_DIM(J, 1), c = PyArray_DIM(A, 0);
    npy_intp size = 2 * m + 2 * c + 1; /* Multipliers.flat: y (m), v (c), t, lam (m), mu (c) */
    PyObject *flat = PyArray_SimpleNew(1, &size, NPY_DOUBLE);
    /* active and limiting (c each), then the kernel's velocity (n): dq receives the exact one */
    int64_t *rows = PyMem_Malloc(sizeof(int64_t) * (2 * c + 1) + sizeof(double) * n);
    PyObject *result = NULL;
    if (flat == NULL || rows == NULL) {
        if (rows == NULL)
            PyErr_NoMemory();
        goto done;
    }
    double *greedy = (double *)(rows + 2 * c + 1), *multipliers_of = PyArray_DATA((PyArrayObject *)flat);
    memcpy(greedy, start.dq, sizeof(double) * n);
    start.dq = greedy;
    sns_exact_report report;
    PyThreadState *released = ((double)c + m) * n > GIL_FROM ? PyEval_SaveThread() : NULL;
    int failed = sns_exact(PyArray_DATA(J), PyArray_DATA(xdot), PyArray_DATA(A), PyArray_DATA(b_min),
                           PyArray_DATA(b_max), m, n, c, tolerances[0], tolerances[1], &start,
                           PyArray_DATA((PyArrayObject *)dq), rows, rows + c, multipliers_of, multipliers_of + m,
                           multipliers_of + m + c + 1, multipliers_of + 2 * m + c + 1, &report);
    if (released != NULL)
        PyEval_RestoreThread(released);
    if (failed || report.status < 0 || report.status >= PyTuple_GET_SIZE(statuses)) {
        PyErr_NoMemory();
        goto done;
    }
    PyArray_CLEARFLAGS((PyArrayObject *)dq, NPY_ARRAY_WRITEABLE);
    PyObject *multipliers = Py_None;
    Py_INCREF(Py_None);
    if (report.multiplied) {
        Py_DECREF(Py_None);
        multipliers = multipliers_of_flat(flat, m, c, report.scale_bound);
        flat = NULL; /* stolen */
    }
    result = result_of(dq, report.scale, report.status, rows, report.count, report.iterations, report.task_rank,
                       report.max_violation, report.task_residual, rows + c, report.limits, multipliers, A, b_min,
                       b_max);
    dq = NULL; /* stolen */

done:
    PyMem_Free(rows);
    Py_XDECREF(dq);
    Py_XDECREF(flat);
    return result;
}

/* A warm start's saturation set: the rows (k of them) and whether each is at its upper bound, in `room` where
 * they fit, else in memory of PyMem_Malloc's (seed_release frees it). */
enum { SEED_ROOM = 64 };
typedef struct {
    int64_t *rows, *upper;
    int64_t k; /* -1: none */
    int64_t room[2 * SEED_ROOM];
} seed_t;

static void seed_release(seed_t *seed) {
    if (seed->rows != NULL && seed->rows != seed->room)
        PyMem_Free(seed->rows);
    seed->rows = seed->upper = NULL;
}

/* The saturation set of start (an SNSResult: its active rows, any integers, and at_upper, any truth values, as
 * sequences of one length), checked against A's c rows, into seed; None or NULL: none, and none tried either
 * unless start's status is OK. -1 with TypeError or ValueError naming `start` for anything else (or
 * MemoryError). */
static int seed_of(PyObject *start, npy_intp c, seed_t *seed) {
    seed->k = -1;
    seed->rows = seed->upper = NULL;
    if (start == NULL || start == Py_None)
        return 0;
    if (!PyObject_TypeCheck(start, result_type) || PyTuple_GET_SIZE(start) != RESULT_FIELDS) {
        PyErr_Format(PyExc_TypeError, "solve(): start must be the SNSResult of an earlier solve, or None, got %R",
                     start);
        return -1;
    }
    int whole = PyTuple_GET_ITEM(start, 2) == PyTuple_GET_ITEM(statuses, SNS_OK);
    PyObject *active = PySequence_Fast(PyTuple_GET_ITEM(start, 3), "solve(): start.active must be a sequence");
    PyObject *sides = active == NULL ? NULL
                                     : PySequence_Fast(PyTuple_GET_ITEM(start, 10),
                                                       "solve(): start.at_upper must be a sequence");
    int failed = active == NULL || sides == NULL;
    Py_ssize_t k = failed ? 0 : PySequence_Fast_GET_SIZE(active);
    if (!failed && k != PySequence_Fast_GET_SIZE(sides)) {
        PyErr_SetString(PyExc_ValueError, "solve(): start.active and start.at_upper must be of one length");
        failed = 1;
    }
    if (!failed) {
        seed->rows = k <= SEED_ROOM ? seed->room : PyMem_Malloc(sizeof(int64_t) * 2 * k);
        if (seed->rows == NULL) {
            PyErr_NoMemory();
            failed = 1;
        } else
            seed->upper = seed->rows + (k <= SEED_ROOM ? SEED_ROOM : k);
    }
    for (Py_ssize_t j = 0; !failed && j < k; j++) {
        PyObject *row = PySequence_Fast_GET_ITEM(active, j), *index = PyNumber_Index(row);
        long long h = index == NULL ? -1 : PyLong_AsLongLong(index);
        Py_XDECREF(index);
        if (h == -1 && PyErr_Occurred())
            PyErr_Clear();
        if (h < 0 || h >= c) {
            PyErr_Format(PyExc_ValueError,
                         "solve(): start.active holds %R, which is not a row of A (%zd rows): start must be an "
                         "earlier result of the same rows",
                         row, (Py_ssize_t)c);
            failed = 1;
            break;
        }
        int upper = PyObject_IsTrue(PySequence_Fast_GET_ITEM(sides, j));
        failed = upper < 0;
        seed->rows[j] = h;
        seed->upper[j] = upper;
    }
    Py_XDECREF(active);
    Py_XDECREF(sides);
    if (failed) {
        seed_release(seed);
        return -1;
    }
    seed->k = whole ? k : -1; /* only an OK answer's set: a scaled one rarely meets the whole task */
    return 0;
}

/* How solved() finishes the kernel's answer. */
enum { GREEDY_ONLY = -1, EXACT_WHEN_NEEDED = 0, EXACT = 1 };

/* The solve of the five arguments (J, xdot, A, b_min, b_max) with these tolerances (and damping, SETTINGS): a
 * new SNSResult, None (arguments to convert), the kernel's fault tuple, or NULL with an exception set. Unless
 * finish is GREEDY_ONLY, the exact solve takes over from the kernel's answer when finish is EXACT or the answer
 * is INFEASIBLE or, undamped, breaks the direction promise (a damped answer departs from it by design). */
static PyObject *solved(PyObject *const *args, const double *tolerances, int finish, PyObject *start) {
    if (result_type == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "sns_pin.solver._entry: bind() was not called");
        return NULL;
    }
    PyArrayObject *J = plain(args[0], 2), *xdot = plain(args[1], 1), *A = plain(args[2], 2);
    PyArrayObject *b_min = plain(args[3], 1), *b_max = plain(args[4], 1);
    if (!J || !xdot || !A || !b_min || !b_max)
        Py_RETURN_NONE;
    npy_intp m = PyArray_DIM(J, 0), n = PyArray_DIM(J, 1), c = PyArray_DIM(A, 0);
    if (m == 0 || n == 0 || PyArray_DIM(xdot, 0) != m || PyArray_DIM(A, 1) != n || PyArray_DIM(b_min, 0) != c ||
        PyArray_DIM(b_max, 0) != c)
        Py_RETURN_NONE;

    seed_t seed;
    if (seed_of(start, c, &seed) < 0)
        return NULL;
    PyObject *dq = PyArray_SimpleNew(1, &n, NPY_DOUBLE), *flat = NULL;
    if (dq == NULL) {
        seed_release(&seed);
        return NULL;
    }
    int64_t small[SMALL];
    int64_t *rows = 2 * c > SMALL ? PyMem_Malloc(sizeof(int64_t) * 2 * c) : small; /* active, then limiting */
    PyObject *result = NULL;
    sns_proof proof = {NULL}, *asked = NULL; /* finish EXACT: the kernel's proof, in the result's Multipliers */
    if (rows == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    if (finish == EXACT) {
        npy_intp size = 2 * m + 2 * c + 1; /* Multipliers.flat: y (m), v (c), t, lam (m), mu (c) */
        if ((flat = PyArray_SimpleNew(1, &size, NPY_DOUBLE)) == NULL)
            goto done;
        double *parts = PyArray_DATA((PyArrayObject *)flat);
        proof = (sns_proof){parts, parts + m, parts + m + c + 1, parts + 2 * m + c + 1, rows + c, 0.0, 0, 0};
        asked = &proof;
    }
    sns_report report;
    PyThreadState *released = ((double)c + m) * n > GIL_FROM ? PyEval_SaveThread() : NULL;
    int served = seed.k > 0 && tolerances[DAMPING] == 0.0 && /* a warm answer is never damped: the loop damps */
                 sns_warm(PyArray_DATA(J), PyArray_DATA(xdot), PyArray_DATA(A), PyArray_DATA(b_min), PyArray_DATA(b_max),
                          m, n, c, tolerances[0], seed.rows, seed.upper, seed.k, PyArray_DATA((PyArrayObject *)dq), rows,
                          &report, asked) &&
                 !misses_direction(PyArray_DATA(J), PyArray_DATA(xdot), PyArray_DATA((PyArrayObject *)dq), m, n, 1.0,
                                   report.task_residual);
    if (!served)
        sns_solve(PyArray_DATA(J), PyArray_DATA(xdot), PyArray_DATA(A), PyArray_DATA(b_min), PyArray_DATA(b_max), m,
                  n, c, tolerances[0], tolerances[1], tolerances[2], tolerances[DAMPING],
                  PyArray_DATA((PyArrayObject *)dq), rows, &report, asked);
    if (released != NULL)
        PyEval_RestoreThread(released);

    if (report.fault != 0) {
        result = Py_BuildValue("(LLL)", (long long)report.fault, (long long)report.fault_argument,
                               (long long)report.fault_index);
        goto done;
    }
    if (report.status < 0 || report.status >= PyTuple_GET_SIZE(statuses)) {
        PyErr_NoMemory(); /* SNS_NO_MEMORY: the kernel's work arrays could not be allocated */
        goto done;
    }
    if (finish == EXACT ||
        (finish == EXACT_WHEN_NEEDED &&
         (report.status == SNS_INFEASIBLE ||
          (tolerances[DAMPING] == 0.0 && (report.status == SNS_OK || report.status == SNS_SCALED) &&
           misses_direction(PyArray_DATA(J), PyArray_DATA(xdot), PyArray_DATA((PyArrayObject *)dq), m, n,
                            report.scale, report.task_residual))))) {
        if (proof.certified && !misses_direction(PyArray_DATA(J), PyArray_DATA(xdot), PyArray_DATA((PyArrayObject *)dq),
                                                 m, n, report.scale, report.task_residual)) {
            /* the kernel's answer, proven optimal by its own factors */
            PyArray_CLEARFLAGS((PyArrayObject *)dq, NPY_ARRAY_WRITEABLE);
            PyObject *multipliers = multipliers_of_flat(flat, m, c, proof.t);
            flat = NULL; /* stolen */
            result = result_of(dq, report.scale, report.status, rows, report.count, report.iterations,
                               report.task_rank, report.max_violation, report.task_residual, proof.limiting,
                               proof.limits, multipliers, A, b_min, b_max);
            dq = NULL; /* stolen */
            goto done;
        }
        sns_start start = {report.status, report.scale, PyArray_DATA((PyArrayObject *)dq), rows, report.count,
                           report.limiting};
        result = exact_result(J, xdot, A, b_min, b_max, tolerances, start, dq);
        dq = NULL; /* stolen */
        goto done;
    }
    PyArray_CLEARFLAGS((PyArrayObject *)dq, NPY_ARRAY_WRITEABLE);
    Py_INCREF(Py_None);
    result = result_of(dq, report.scale, report.status, rows, report.count, report.iterations, report.task_rank,
                       report.max_violation, report.task_residual, &report.limiting, report.limiting >= 0, Py_None, A,
                       b_min, b_max);
    dq = NULL; /* stolen */

done:
    seed_release(&seed);
    if (rows != small)
        PyMem_Free(rows);
    Py_XDECREF(dq);
    Py_XDECREF(flat);
    return result;
}

/* solve_arrays(J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol, damping[, optimal[, start]]): the
 * SNSResult, None for arguments to convert, or the kernel's fault (code, argument index, flat index). Without
 * optimal: the kernel's answer alone; with it: finished as sns_pin.solve finishes it; start: solve()'s. */
static PyObject *solve_arrays(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs < 9 || nargs > 11) {
        PyErr_SetString(PyExc_TypeError, "solve_arrays takes (J, xdot, A, b_min, b_max, bound_tol, rank_tol, "
                                         "dependence_tol, damping[, optimal[, start]])");
        return NULL;
    }
    double tolerances[SETTINGS];
    if (tolerances_of(args + 5, tolerances) < 0)
        return NULL;
    int finish = GREEDY_ONLY;
    if (nargs >= 10 && (finish = PyObject_IsTrue(args[9])) < 0)
        return NULL;
    if (finish == EXACT && tolerances[DAMPING] > 0.0)
        return refuse_damped_optimal();
    return solved(args, tolerances, finish, nargs == 11 ? args[10] : NULL);
}

/* The parameters of a public function: its name for errors, its names in order, how many may be positional (the
 * rest are keyword only) and how many are required (the others default to NULL). */
typedef struct {
    const char *caller;
    const char *const *names;
    int count, positional, required;
} signature;

static const char *const SOLVE_NAMES[7] = {"J", "xdot", "A", "b_min", "b_max", "options", "start"};
static const signature SOLVE = {"solve()", SOLVE_NAMES, 7, 5, 5};
static const char *const STACK_NAMES[6] = {"levels", "A", "b_min", "b_max", "options", "rest"};
static const signature SOLVE_STACK = {"solve_stack()", STACK_NAMES, 6, 4, 4};

/* The arguments of a call in the order of the signature's names, NULL where not given; Python's TypeError for a
 * call a def of that signature would refuse. */
static int arguments_of(const signature *sig, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames,
                        PyObject **slots) {
    if (nargs > sig->positional) {
        PyErr_Format(PyExc_TypeError, "%s takes %d positional arguments but %zd were given", sig->caller,
                     sig->positional, nargs);
        return -1;
    }
    for (Py_ssize_t i = 0; i < sig->count; i++)
        slots[i] = i < nargs ? args[i] : NULL;
    Py_ssize_t keywords = kwnames == NULL ? 0 : PyTuple_GET_SIZE(kwnames);
    for (Py_ssize_t k = 0; k < keywords; k++) {
        PyObject *name = PyTuple_GET_ITEM(kwnames, k);
        int slot = -1; /* searched from the first name not given by position: a keyword-only one matches first */
        for (int t = 0; t < sig->count && slot < 0 && PyUnicode_Check(name); t++) {
            int i = (int)((nargs + t) % sig->count);
            if (PyUnicode_CompareWithASCIIString(name, sig->names[i]) == 0)
                slot = i;
        }
        if (slot < 0) {
            PyErr_Format(PyExc_TypeError, "%s got an unexpected keyword argument %R", sig->caller, name);
            return -1;
        }
        if (slots[slot] != NULL) {
            PyErr_Format(PyExc_TypeError, "%s got multiple values for argument '%s'", sig->caller, sig->names[slot]);
            return -1;
        }
        slots[slot] = args[nargs + k];
    }
    for (int i = 0; i < sig->required; i++)
        if (slots[i] == NULL) {
            PyErr_Format(PyExc_TypeError, "%s missing required argument: '%s'", sig->caller, sig->names[i]);
            return -1;
        }
    return 0;
}

/* The tolerances, damping and optimal flag of options (NULL or None: the defaults), an SNSOptions; -1 with the
 * error, naming `caller`, for anything else. The last options seen are kept with their values: an SNSOptions is
 * frozen, so a control loop that passes the same one pays its attribute reads once. */
static int settings_of(PyObject *options, const char *caller, double *tolerances, int *optimal) {
    options = options != NULL && options != Py_None ? options : default_options;
    for (int i = 0; i < SETTINGS; i++)
        tolerances[i] = defaults[i];
    *optimal = default_optimal;
    if (options == default_options)
        return 0;
    if (options == last_options) { /* the options of the last call (an SNSOptions itself, frozen): read then */
        for (int i = 0; i < SETTINGS; i++)
            tolerances[i] = last_tolerances[i];
        *optimal = last_optimal;
        return 0;
    }
    if (!PyObject_TypeCheck(options, options_type)) {
        PyErr_Format(PyExc_TypeError, "%s: options must be an SNSOptions or None, got %R", caller, options);
        return -1;
    }
    if (tolerances_from(options, tolerances) < 0 || (*optimal = optimal_of(options)) < 0)
        return -1;
    if (*optimal && tolerances[DAMPING] > 0.0) {
        refuse_damped_optimal();
        return -1;
    }
    if (Py_IS_TYPE(options, options_type)) { /* not a subclass, whose attributes could be computed */
        Py_INCREF(options);
        Py_XSETREF(last_options, options);
        for (int i = 0; i < SETTINGS; i++)
            last_tolerances[i] = tolerances[i];
        last_optimal = *optimal;
    }
    return 0;
}

/* sns_pin.solve: see sns.py for its documentation. */
static PyObject *public_solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames) {
    PyObject *slots[7];
    if (arguments_of(&SOLVE, args, nargs, kwnames, slots) < 0)
        return NULL;
    PyObject *options = slots[5] != NULL && slots[5] != Py_None ? slots[5] : default_options;
    double tolerances[SETTINGS]; /* a copy: the kernel reads them without the GIL */
    int optimal;
    if (settings_of(options, "solve()", tolerances, &optimal) < 0)
        return NULL;
    PyObject *start = slots[6] != NULL ? slots[6] : Py_None;
    PyObject *result = solved(slots, tolerances, optimal ? EXACT : EXACT_WHEN_NEEDED, start);
    if (result == NULL || Py_IS_TYPE(result, result_type))
        return result;
    /* None or a fault: the handler converts the arguments and solves, or raises the InputError */
    PyObject *call[8] = {result, slots[0], slots[1], slots[2], slots[3], slots[4], options, start};
    PyObject *handled = PyObject_Vectorcall(refused_handler, call, 8, NULL);
    Py_DECREF(result);
    return handled;
}

/* solve_acceleration(J, xddot, drift, A, b_min, b_max, options, shift, start) -> solve(J, xddot - drift, A, b_min,
 * b_max, options=options, start=start) with shift (n,) added to its dq (None: nothing added): the acceleration
 * level's step in one call
 * (controller.py), ddq = y + shift. None for anything solve() would convert or refuse (arrays that are not plain,
 * a value fault): the caller's Python path then converts it or names it in its error. */
static PyObject *solve_acceleration(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError,
                        "solve_acceleration takes (J, xddot, drift, A, b_min, b_max, options, shift, start)");
        return NULL;
    }
    PyArrayObject *J = plain(args[0], 2), *xddot = plain(args[1], 1), *drift = plain(args[2], 1);
    PyArrayObject *shift = args[7] == Py_None ? NULL : plain(args[7], 1);
    if (!J || !xddot || !drift || (args[7] != Py_None && !shift) || PyArray_DIM(drift, 0) != PyArray_DIM(xddot, 0) ||
        (shift && PyArray_DIM(shift, 0) != PyArray_DIM(J, 1)))
        Py_RETURN_NONE;
    double tolerances[SETTINGS];
    int optimal;
    if (settings_of(args[6], "solve()", tolerances, &optimal) < 0)
        return NULL;
    npy_intp m = PyArray_DIM(xddot, 0);
    PyObject *target = PyArray_SimpleNew(1, &m, NPY_DOUBLE);
    if (target == NULL)
        return NULL;
    const double *x = PyArray_DATA(xddot), *d = PyArray_DATA(drift);
    double *t = PyArray_DATA((PyArrayObject *)target);
    for (npy_intp i = 0; i < m; i++)
        t[i] = x[i] - d[i];
    PyObject *slots[5] = {args[0], target, args[3], args[4], args[5]};
    PyObject *result = solved(slots, tolerances, optimal ? EXACT : EXACT_WHEN_NEEDED, args[8]);
    Py_DECREF(target);
    if (result == NULL || !Py_IS_TYPE(result, result_type)) {
        Py_XDECREF(result);
        if (PyErr_Occurred())
            return NULL;
        Py_RETURN_NONE;
    }
    if (shift != NULL) { /* the result's own fresh dq (n,): written here before anyone else holds it */
        double *y = PyArray_DATA((PyArrayObject *)PyTuple_GET_ITEM(result, 0));
        const double *z = PyArray_DATA(shift);
        for (npy_intp j = 0; j < PyArray_DIM(J, 1); j++)
            y[j] = y[j] + z[j];
    }
    return result;
}

/* The kernel's status code of an SNSStatus member (its index in statuses), or -1. */
static int64_t status_code(PyObject *status) {
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(statuses); i++)
        if (PyTuple_GET_ITEM(statuses, i) == status)
            return i;
    return -1;
}

/* A plain float64 array over data (not owned: it must outlive the array), 1-D (cols < 0) or rows x cols. */
static PyObject *view_of(double *data, npy_intp rows, npy_intp cols) {
    npy_intp dims[2] = {rows, cols};
    return PyArray_SimpleNewFromData(cols < 0 ? 1 : 2, dims, NPY_DOUBLE, data);
}

/* One level's single-task solve of (JZ, target, AZ, lower, upper) with these tolerances: its SNSResult, or
 * NULL with an exception; Py_None when it returned none (a fault: the level keeps the answer above). */
static PyObject *level_solve(double *JZ, double *target, double *AZ, double *lower, double *upper, npy_intp m,
                             npy_intp r, npy_intp c, const double *tolerances, int finish) {
    PyObject *arrays[5] = {view_of(JZ, m, r), view_of(target, m, -1), view_of(AZ, c, r), view_of(lower, c, -1),
                           view_of(upper, c, -1)};
    PyObject *result = NULL;
    if (arrays[0] && arrays[1] && arrays[2] && arrays[3] && arrays[4])
        result = solved(arrays, tolerances, finish, NULL);
    for (int i = 0; i < 5; i++)
        Py_XDECREF(arrays[i]);
    if (result != NULL && !Py_IS_TYPE(result, result_type)) {
        Py_DECREF(result);
        Py_RETURN_NONE;
    }
    return result;
}

/* Level 1 as solve() gives it (its values scanned there): its velocity into alone, its status, scale, passes and
 * saturated rows (a new reference); -1 where it gave no SNSResult, *output then holding NULL (an exception),
 * None (arguments to convert) or level 1's fault tuple. */
static int level_one(PyArrayObject *J, PyArrayObject *x, PyArrayObject *A, PyArrayObject *b_min, PyArrayObject *b_max,
                     const double *tolerances, int finish, double *alone, int64_t *status, double *scale,
                     int64_t *iterations, PyObject **rows, PyObject **output) {
    PyObject *first[5] = {(PyObject *)J, (PyObject *)x, (PyObject *)A, (PyObject *)b_min, (PyObject *)b_max};
    PyObject *result = solved(first, tolerances, finish, NULL);
    if (result == NULL || !Py_IS_TYPE(result, result_type)) {
        *output = result;
        return -1;
    }
    memcpy(alone, PyArray_DATA((PyArrayObject *)PyTuple_GET_ITEM(result, 0)), sizeof(double) * PyArray_DIM(J, 1));
    *status = status_code(PyTuple_GET_ITEM(result, 2));
    *scale = PyFloat_AsDouble(PyTuple_GET_ITEM(result, 1));
    *iterations = PyLong_AsLongLong(PyTuple_GET_ITEM(result, 4));
    *rows = PyTuple_GET_ITEM(result, 3);
    Py_INCREF(*rows);
    Py_DECREF(result);
    return 0;
}

/* A call's arrays on the C stack where they fit: stacks of up to FEW_LEVELS levels, FEW_WORK doubles of work. */
enum { FEW_LEVELS = 8, FEW_WORK = 2048 };

/* Memory of `bytes`: `small` (`room` bytes of the caller's) where it fits, else PyMem_Malloc's (NULL: none). */
static void *room_for(size_t bytes, void *small, size_t room) { return bytes <= room ? small : PyMem_Malloc(bytes); }

/* Frees what room_for gave unless it is `small`. */
static void release(void *memory, void *small) {
    if (memory != small)
        PyMem_Free(memory);
}

/* Whether the first pass of a level's solve, free = base + Z u as sns_level_prepare wrote it, is the answer its
 * solve gives: undamped, of a task of rank > 0 (of full row rank for level 1, whose solve decides the rank
 * itself), keeping its direction as solved() asks, and strictly inside every box (the solve's loop accepts it
 * to half its tolerance, so it would take it too). */
static int unsaturated(const sns_level *level, npy_intp k, npy_intp m, const double *JZ, const double *target,
                       npy_intp r, const double *u, const double *free, PyArrayObject *A, PyArrayObject *b_min,
                       PyArrayObject *b_max, const double *tolerances) {
    if (tolerances[DAMPING] != 0.0 || r == 0 || level->rank == 0 || (k == 0 && level->rank != m))
        return 0;
    double miss = 0.0;
    for (npy_intp i = 0; i < level->rows; i++) {
        double value = dot(JZ + i * r, u, r) - target[i];
        miss += value * value;
    }
    return !misses_direction(JZ, target, u, level->rows, r, 1.0, sqrt(miss)) &&
           sns_strictly_inside(PyArray_DATA(A), PyArray_DATA(b_min), PyArray_DATA(b_max), free, PyArray_DIM(A, 1),
                               PyArray_DIM(A, 0));
}

/* stack(levels, A, b_min, b_max, options, rest): stack.py's solve_stack for plain arrays, its levels after the
 * first in _stack.c and each level's solve by solved() where its first pass does not hold the boxes: a
 * StackResult; None for arguments to convert (or a level below the first with NaN, inf or entries beyond
 * SNS_LARGEST: stack.py names it, or a single level without rest: solve() itself answers), level 1's fault tuple. */
static PyObject *stack(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "stack takes (levels, A, b_min, b_max, options, rest)");
        return NULL;
    }
    if (result_type == NULL || stack_type == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "sns_pin.solver._entry: bind() and bind_stack() were not called");
        return NULL;
    }
    double tolerances[SETTINGS];
    int optimal;
    if (settings_of(args[4], "solve_stack()", tolerances, &optimal) < 0)
        return NULL;
    int finish = optimal ? EXACT : EXACT_WHEN_NEEDED;
    PyArrayObject *A = plain(args[1], 2), *b_min = plain(args[2], 1), *b_max = plain(args[3], 1), *rest = NULL;
    if (!(PyList_Check(args[0]) || PyTuple_Check(args[0])) || !A || !b_min || !b_max)
        Py_RETURN_NONE;
    npy_intp n = PyArray_DIM(A, 1), c = PyArray_DIM(A, 0), count = PySequence_Fast_GET_SIZE(args[0]), m_max = 0;
    if (args[5] != Py_None && ((rest = plain(args[5], 1)) == NULL || PyArray_DIM(rest, 0) != n))
        Py_RETURN_NONE;
    if (count == 0 || (count == 1 && rest == NULL) || n == 0 || PyArray_DIM(b_min, 0) != c ||
        PyArray_DIM(b_max, 0) != c)
        Py_RETURN_NONE;
    for (npy_intp i = 0; rest != NULL && i < n; i++) /* stack.py names a rest with NaN or inf */
        if (!isfinite(((const double *)PyArray_DATA(rest))[i]))
            Py_RETURN_NONE;
    /* The levels' arrays, held here: the solves below may release the GIL, and another thread may change the
     * list meanwhile. levels[2 k] is J_k, levels[2 k + 1] its task. */
    PyArrayObject *few_levels[2 * FEW_LEVELS];
    PyArrayObject **levels = room_for(sizeof(PyArrayObject *) * 2 * count, few_levels, sizeof(few_levels));
    if (levels == NULL)
        return PyErr_NoMemory();
    memset(levels, 0, sizeof(PyArrayObject *) * 2 * count);
    PyObject **items = PySequence_Fast_ITEMS(args[0]);
    int usable = 1;
    for (npy_intp k = 0; k < count && usable; k++) { /* every level a pair of plain arrays of matching shapes */
        PyObject *pair = items[k];
        if (!(PyTuple_Check(pair) || PyList_Check(pair)) || PySequence_Fast_GET_SIZE(pair) != 2) {
            usable = 0;
            break;
        }
        PyArrayObject *J = plain(PySequence_Fast_GET_ITEM(pair, 0), 2), *x = plain(PySequence_Fast_GET_ITEM(pair, 1), 1);
        if (!J || !x || PyArray_DIM(J, 1) != n || PyArray_DIM(J, 0) == 0 || PyArray_DIM(x, 0) != PyArray_DIM(J, 0)) {
            usable = 0;
            break;
        }
        Py_INCREF(J);
        Py_INCREF(x);
        levels[2 * k] = J;
        levels[2 * k + 1] = x;
        npy_intp m = PyArray_DIM(J, 0);
        m_max = m > m_max ? m : m_max;
        /* the values of the levels below the first as solve() scans level 1's (NaN, inf, beyond SNS_LARGEST) */
        usable = k == 0 || irregular(PyArray_DATA(J), m * n) + irregular(PyArray_DATA(x), m) == 0;
    }
    if (!usable) {
        for (npy_intp i = 0; i < 2 * count; i++)
            Py_XDECREF(levels[i]);
        release(levels, few_levels);
        Py_RETURN_NONE;
    }
    /* work: Z, below (n x n), JZ (m_max x n), target (m_max), base, dq, answer, alone, u, free (n), AZ (c x n),
     * lower, upper, near, tol (c), then the level's (sns_level_work) */
    size_t doubles = 2 * n * n + m_max * n + m_max + 6 * n + c * n + 4 * c + sns_level_work(m_max, n);
    double few_work[FEW_WORK]; /* and each level's residual and scale (2 count) */
    int64_t few_status[FEW_LEVELS];
    double *work = room_for(sizeof(double) * (doubles + 2 * count + 1), few_work, sizeof(few_work));
    int64_t *status_of = room_for(sizeof(int64_t) * count, few_status, sizeof(few_status));
    PyObject *scales = PyTuple_New(count), *codes = PyTuple_New(count), *actives = PyTuple_New(count);
    PyObject *answer_dq = NULL, *output = NULL;
    if (work == NULL || status_of == NULL || scales == NULL || codes == NULL || actives == NULL) {
        if (work == NULL || status_of == NULL)
            PyErr_NoMemory();
        goto done;
    }
    double *residual_of = work + doubles, *scale_of = residual_of + count;
    double *Z = work, *below = Z + n * n, *JZ = below + n * n, *target = JZ + m_max * n, *base = target + m_max;
    double *dq = base + n, *answer = dq + n, *alone = answer + n, *u = alone + n, *free = u + n, *AZ = free + n;
    double *lower = AZ + c * n;
    double *upper = lower + c;
    double *near = upper + c, *tol = near + c, *level_work = tol + c, violation = 0.0;
    int64_t iterations = 0, r = n;
    for (npy_intp i = 0; i < n * n; i++)
        Z[i] = i % (n + 1) == 0 ? 1.0 : 0.0;
    for (npy_intp i = 0; i < n; i++)
        dq[i] = 0.0;
    int failed = 0, unbound = 0; /* unbound: dq is an answer that unsaturated() found strictly inside the boxes */
    PyObject *first_rows = NULL; /* level 1's saturated rows, as solve() gives them */
    int64_t first_status = SNS_OK, first_iterations = 0;
    double first_scale = 0.0;
    for (npy_intp k = 0; k < count && !failed; k++) {
        PyArrayObject *J = levels[2 * k], *x = levels[2 * k + 1];
        npy_intp m = PyArray_DIM(J, 0);
        const double *level_rest = k == count - 1 && rest != NULL ? PyArray_DATA(rest) : NULL;
        PyObject *rows = NULL;
        if (k > 0 && status_of[0] == SNS_INFEASIBLE) { /* no velocity holds the bounds: serve none below */
            status_of[k] = SNS_INFEASIBLE;
            scale_of[k] = 0.0;
            PyTuple_SET_ITEM(actives, k, PyTuple_New(0));
            continue;
        }
        sns_level level;
        if (k == 0) { /* level 1 as solve() gives it; with the rest of a single level, solve()'s answer first */
            /* its null basis, and where nothing saturates its answer (Z: the identity), for arguments that the
             * kernel's scan passes (else its solve reports their fault) */
            if (level_rest == NULL)
                sns_level_prepare(PyArray_DATA(J), PyArray_DATA(x), m, n, dq, NULL, r, tolerances[1], NULL, JZ,
                                  target, base, below, u, free, level_work, &level);
            unbound = level_rest == NULL &&
                      regular(PyArray_DATA(J), PyArray_DATA(x), PyArray_DATA(A), PyArray_DATA(b_min),
                              PyArray_DATA(b_max), m, n, c) &&
                      unsaturated(&level, k, m, JZ, target, r, u, free, A, b_min, b_max, tolerances);
            if (unbound) {
                memcpy(alone, free, sizeof(double) * n);
                first_status = SNS_OK;
                first_scale = 1.0;
                first_iterations = 1;
                first_rows = PyTuple_New(0);
            } else if (level_one(J, x, A, b_min, b_max, tolerances, finish, alone, &first_status, &first_scale,
                                 &first_iterations, &first_rows, &output) < 0) {
                failed = 1;
                break;
            }
            if (level_rest == NULL || first_status == SNS_INFEASIBLE) { /* no boxes to move rest in */
                memcpy(dq, alone, sizeof(double) * n);
                status_of[0] = first_status;
                scale_of[0] = first_scale;
                iterations += first_iterations;
                PyTuple_SET_ITEM(actives, 0, first_rows);
                first_rows = NULL;
                if (level_rest == NULL) {
                    memcpy(Z, below, sizeof(double) * n * level.left);
                    r = level.left;
                }
                continue;
            }
        }
        sns_level_prepare(PyArray_DATA(J), PyArray_DATA(x), m, n, dq, Z, r, tolerances[1], level_rest, JZ, target,
                          base, below, u, free, level_work, &level);
        PyObject *inner = NULL;
        int kept = 0, met = 0;
        int64_t inner_status = SNS_OK, inner_iterations = 0;
        double inner_scale = 1.0;
        memcpy(answer, base, sizeof(double) * n);
        int first_pass = unsaturated(&level, k, m, JZ, target, r, u, free, A, b_min, b_max, tolerances);
        if (first_pass) {
            memcpy(answer, free, sizeof(double) * n);
            met = 1;
            inner_iterations = 1;
            rows = PyTuple_New(0);
        } else if (r > 0) {
            sns_product(PyArray_DATA(A), Z, c, n, r, AZ);
            double tight = sns_shifted_boxes(PyArray_DATA(A), PyArray_DATA(b_min), PyArray_DATA(b_max), base, n, c,
                                             tolerances[0], lower, upper, near);
            sns_out_of_reach(PyArray_DATA(A), AZ, n, r, c, lower, upper);
            double attempt[SETTINGS];
            memcpy(attempt, tolerances, sizeof(attempt));
            kept = 1;
            /* the boxes with the solve's tolerance, with the one the shift needs, then with the boxes of zero
             * width widened by their tolerance (the rounding of the shift can leave them empty) */
            for (int turn = 0; turn < 3 && kept; turn++) {
                if (turn == 1 && !(tight < tolerances[0]))
                    continue;
                attempt[0] = turn == 1 ? tight : tolerances[0];
                const double *low = PyArray_DATA(b_min), *high = PyArray_DATA(b_max);
                for (npy_intp h = 0; turn == 2 && h < c; h++)
                    if (low[h] == high[h]) { /* a row pinned to a value */
                        lower[h] -= near[h];
                        upper[h] += near[h];
                    }
                Py_XDECREF(inner);
                inner = level_solve(JZ, target, AZ, lower, upper, level.rows, r, c, attempt, finish);
                if (inner == NULL) {
                    failed = 1;
                    break;
                }
                if (inner == Py_None)
                    continue;
                const double *step = PyArray_DATA((PyArrayObject *)PyTuple_GET_ITEM(inner, 0));
                for (npy_intp i = 0; i < n; i++)
                    answer[i] = base[i] + dot(Z + i * r, step, r);
                kept = status_code(PyTuple_GET_ITEM(inner, 2)) == SNS_INFEASIBLE ||
                       !sns_stack_holds(PyArray_DATA(A), PyArray_DATA(b_min), PyArray_DATA(b_max), answer, n, c,
                                        tolerances[0], tol, &violation);
            }
            if (failed)
                break;
            if (kept) /* no answer of the level's holds the boxes: the levels above's dq stays */
                memcpy(answer, k == 0 ? alone : dq, sizeof(double) * n);
            met = inner != NULL && inner != Py_None;
            if (met) {
                inner_status = status_code(PyTuple_GET_ITEM(inner, 2));
                inner_scale = PyFloat_AsDouble(PyTuple_GET_ITEM(inner, 1));
                inner_iterations = PyLong_AsLongLong(PyTuple_GET_ITEM(inner, 4));
                rows = PyTuple_GET_ITEM(inner, 3);
                Py_INCREF(rows);
            }
        }
        Py_XDECREF(inner);
        if (k == 0 && kept) { /* level 1 with rest that no answer holds: solve()'s own */
            status_of[k] = first_status;
            scale_of[k] = first_scale;
        } else if (kept || level.conflict || (level.fixed && met && inner_status != SNS_OK)) {
            status_of[k] = SNS_SINGULAR;
            scale_of[k] = 0.0;
        } else if (level.fixed) {
            status_of[k] = level.fixed_scale == 1.0 ? SNS_OK : SNS_SCALED; /* only_scale gives 1 within RANGE_TOL */
            scale_of[k] = level.fixed_scale;
        } else if (!met) { /* nothing asked and nothing left: met */
            status_of[k] = SNS_OK;
            scale_of[k] = 1.0;
        } else if (level.singular && (inner_status == SNS_OK || inner_status == SNS_SCALED)) {
            status_of[k] = SNS_SINGULAR; /* as the solve of the whole target calls it: it served the reachable part */
            scale_of[k] = 0.0;
        } else {
            status_of[k] = inner_status;
            scale_of[k] = inner_scale;
        }
        iterations += inner_iterations;
        unbound = first_pass || (r == 0 && unbound); /* with no freedom left the answer above stays */
        PyTuple_SET_ITEM(actives, k, rows != NULL ? rows : PyTuple_New(0));
        memcpy(dq, answer, sizeof(double) * n);
        memcpy(Z, below, sizeof(double) * n * level.left);
        r = level.left;
    }
    if (!failed) {
        violation = 0.0; /* strictly inside: unbound; else as the solve's final check gives it */
        if (!unbound)
            sns_stack_holds(PyArray_DATA(A), PyArray_DATA(b_min), PyArray_DATA(b_max), dq, n, c, tolerances[0], tol,
                            &violation);
        double speed = length(dq, n);
        for (npy_intp k = 0; k < count; k++) { /* never claim a direction not kept */
            PyArrayObject *J = levels[2 * k], *x = levels[2 * k + 1];
            npy_intp m = PyArray_DIM(J, 0);
            const double *data_J = PyArray_DATA(J), *data_x = PyArray_DATA(x);
            double miss = 0.0, reached = 0.0;
            for (npy_intp i = 0; i < m; i++) {
                double value = dot(data_J + i * n, dq, n);
                miss += (value - scale_of[k] * data_x[i]) * (value - scale_of[k] * data_x[i]);
                reached += value * value;
            }
            residual_of[k] = sqrt(miss);
            double size = length(data_x, m) + length(data_J, m * n) * speed;
            if (tolerances[DAMPING] == 0.0 && (status_of[k] == SNS_OK || status_of[k] == SNS_SCALED) &&
                residual_of[k] > SNS_DIRECTION_TOL * size) { /* a damped answer departs from it by design */
                status_of[k] = SNS_SINGULAR;
                scale_of[k] = 0.0;
                residual_of[k] = sqrt(reached);
            }
        }
        PyObject *residuals = PyTuple_New(count);
        answer_dq = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
        if (residuals != NULL && answer_dq != NULL) {
            memcpy(PyArray_DATA((PyArrayObject *)answer_dq), dq, sizeof(double) * n);
            PyArray_CLEARFLAGS((PyArrayObject *)answer_dq, NPY_ARRAY_WRITEABLE);
            for (npy_intp k = 0; k < count; k++) {
                PyObject *status = PyTuple_GET_ITEM(statuses, status_of[k]);
                Py_INCREF(status);
                PyTuple_SET_ITEM(codes, k, status);
                PyTuple_SET_ITEM(scales, k, PyFloat_FromDouble(scale_of[k]));
                PyTuple_SET_ITEM(residuals, k, PyFloat_FromDouble(residual_of[k]));
            }
            PyObject *fields[STACK_FIELDS] = {answer_dq, scales, codes, actives, PyLong_FromLongLong(iterations),
                                              PyFloat_FromDouble(violation), residuals};
            answer_dq = scales = codes = actives = residuals = NULL; /* stolen */
            output = tuple_of(stack_type, fields, STACK_FIELDS);
        }
        Py_XDECREF(residuals);
    }
    Py_XDECREF(first_rows);

done:
    for (npy_intp i = 0; i < 2 * count; i++)
        Py_XDECREF(levels[i]);
    release(levels, few_levels);
    release(work, few_work);
    release(status_of, few_status);
    Py_XDECREF(answer_dq);
    Py_XDECREF(scales);
    Py_XDECREF(codes);
    Py_XDECREF(actives);
    return output;
}

/* sns_pin.solve_stack: see stack.py for its documentation. stack() answers plain arrays; the handler the rest
 * (a single level without rest, arrays to convert, the errors that name an argument). */
static PyObject *public_stack(PyObject *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames) {
    PyObject *slots[6];
    if (arguments_of(&SOLVE_STACK, args, nargs, kwnames, slots) < 0)
        return NULL;
    for (int i = 4; i < 6; i++) /* options and rest: None by default */
        slots[i] = slots[i] == NULL ? Py_None : slots[i];
    PyObject *answer = stack(self, slots, 6);
    if (answer == NULL || Py_IS_TYPE(answer, stack_type))
        return answer;
    Py_DECREF(answer);
    return PyObject_Vectorcall(stack_handler, slots, 6, NULL);
}

/* inside(A, dq, b_min, b_max, tol) -> (inside, violation): the solve's final check, on plain arrays. */
static PyObject *inside(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    PyArrayObject *arrays[5] = {NULL};
    static const int ndims[5] = {2, 1, 1, 1, 1};
    for (int i = 0; i < 5 && i < nargs; i++)
        arrays[i] = plain(args[i], ndims[i]);
    if (nargs != 5 || !arrays[0] || !arrays[1] || !arrays[2] || !arrays[3] || !arrays[4]) {
        PyErr_SetString(PyExc_TypeError, "inside takes C-contiguous float64 arrays (A, dq, b_min, b_max, tol)");
        return NULL;
    }
    npy_intp c = PyArray_DIM(arrays[0], 0), n = PyArray_DIM(arrays[0], 1);
    if (PyArray_DIM(arrays[1], 0) != n || PyArray_DIM(arrays[2], 0) != c || PyArray_DIM(arrays[3], 0) != c ||
        PyArray_DIM(arrays[4], 0) != c) {
        PyErr_SetString(PyExc_ValueError, "inside: A (c, n), dq (n,), b_min, b_max and tol (c,)");
        return NULL;
    }
    double violation = 0.0;
    int ok = sns_inside(PyArray_DATA(arrays[0]), PyArray_DATA(arrays[1]), PyArray_DATA(arrays[2]),
                        PyArray_DATA(arrays[3]), PyArray_DATA(arrays[4]), n, c, &violation);
    if (ok < 0)
        return PyErr_NoMemory();
    return Py_BuildValue("(Od)", ok ? Py_True : Py_False, violation);
}

static PyMethodDef methods[] = {
    {"bind", bind, METH_VARARGS,
     "bind(SNSResult, Multipliers, tuple(SNSStatus), SNSOptions, DEFAULT_OPTIONS, handler, doc) -> the public solve."},
    {"build", build, METH_NOARGS, "The kernel build that runs on this CPU: 'x86-64-v3' or 'portable'."},
    {"constants", constants, METH_NOARGS, "The kernel's tolerances and limits, by their names in numerics.py."},
    {"solve_arrays", (PyCFunction)(void (*)(void))solve_arrays, METH_FASTCALL,
     "solve_arrays(J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol, damping[, optimal[, start]]) -> "
     "SNSResult; None for arguments to convert; (code, argument, index) for a value fault. With optimal: finished "
     "as solve()."},
    {"solve_acceleration", (PyCFunction)(void (*)(void))solve_acceleration, METH_FASTCALL,
     "solve_acceleration(J, xddot, drift, A, b_min, b_max, options, shift, start) -> solve(J, xddot - drift, ..., "
     "start=start) with shift added to dq; None for what solve() would convert or refuse."},
    {"bind_stack", bind_stack, METH_VARARGS, "bind_stack(StackResult, handler, doc) -> the public solve_stack."},
    {"stack", (PyCFunction)(void (*)(void))stack, METH_FASTCALL,
     "stack(levels, A, b_min, b_max, options, rest) -> StackResult; None for arguments to convert (or a single "
     "level without rest: solve()'s), level 1's fault tuple."},
    {"inside", (PyCFunction)(void (*)(void))inside, METH_FASTCALL,
     "inside(A, dq, b_min, b_max, tol) -> (bool, violation): the solve's final check of dq."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_entry", "The C entry of sns_pin.solve.", -1, methods};

PyMODINIT_FUNC PyInit__entry(void) {
    import_array();
    return PyModule_Create(&module);
}
