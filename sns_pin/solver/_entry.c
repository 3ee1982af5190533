/* The C entry of sns_pin.solve: Python objects in, SNSResult out, around the C kernel (_kernel.c).
 *
 * It checks that the five arguments are aligned, C-contiguous, native float64 arrays of matching
 * shapes, calls sns_solve with the GIL released, and builds the SNSResult itself (a read-only dq
 * that owns its memory, Python ints in active, the SNSStatus member). C-contiguous views, read-only
 * arrays and ndarray subclasses are taken.
 *
 * Anything else (lists, strided views, other dtypes, wrong shapes) returns None, and sns_pin.solve
 * converts the arguments or raises the InputError that names them. A value the kernel rejects (NaN,
 * an infinity where none is allowed, b_min > b_max...) returns the kernel's fault, a tuple
 * (code, argument index, flat index), which sns_pin.solve turns into that InputError.
 */
#define PY_SSIZE_T_CLEAN
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <Python.h>
#include <numpy/arrayobject.h>

#include "_kernel.h"

enum { RESULT_FIELDS = 8 };
enum { SMALL = 128 }; /* active rows kept on the stack */

static PyTypeObject *result_type = NULL; /* SNSResult */
static PyObject *statuses = NULL;        /* tuple(SNSStatus), indexed by the kernel's status codes */

static PyObject *bind(PyObject *self, PyObject *args) {
    PyObject *type, *members;
    if (!PyArg_ParseTuple(args, "O!O!", &PyType_Type, &type, &PyTuple_Type, &members))
        return NULL;
    if (!PyType_IsSubtype((PyTypeObject *)type, &PyTuple_Type)) {
        PyErr_SetString(PyExc_TypeError, "bind: the result type must be a tuple subclass");
        return NULL;
    }
    if (PyTuple_GET_SIZE(members) != SNS_SINGULAR + 1) {
        PyErr_SetString(PyExc_ValueError, "bind: expected one status member per kernel status code");
        return NULL;
    }
    Py_INCREF(type);
    Py_INCREF(members);
    Py_XSETREF(result_type, (PyTypeObject *)type);
    Py_XSETREF(statuses, members);
    Py_RETURN_NONE;
}

static PyObject *build(PyObject *self, PyObject *unused) { return PyUnicode_FromString(sns_build()); }

static PyObject *constants(PyObject *self, PyObject *unused) {
    return Py_BuildValue("{sdsdsdsdsd}", "LARGEST", SNS_LARGEST, "TIE", SNS_TIE, "NOISE", SNS_NOISE, "ROUNDING",
                         SNS_ROUNDING, "FEW_SQUARES", SNS_FEW_SQUARES);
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

/* bound_tol, rank_tol, dependence_tol: numbers in (0, 1), as SNSOptions requires. */
static int tolerances_of(PyObject *const *args, double *tolerances) {
    for (int i = 0; i < 3; i++) {
        tolerances[i] = PyFloat_AsDouble(args[i]);
        if (tolerances[i] == -1.0 && PyErr_Occurred())
            return -1;
        if (!(tolerances[i] > 0.0 && tolerances[i] < 1.0)) {
            PyErr_Format(PyExc_ValueError, "solve: tolerance %d must be a number in (0, 1), got %R", i, args[i]);
            return -1;
        }
    }
    return 0;
}

static PyObject *solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "solve takes (J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol)");
        return NULL;
    }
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
    double tolerances[3];
    if (tolerances_of(args + 5, tolerances) < 0)
        return NULL;

    PyObject *dq = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (dq == NULL)
        return NULL;
    int64_t small[SMALL];
    int64_t *rows = c > SMALL ? PyMem_Malloc(sizeof(int64_t) * c) : small;
    if (rows == NULL) {
        Py_DECREF(dq);
        return PyErr_NoMemory();
    }
    sns_report report;
    Py_BEGIN_ALLOW_THREADS;
    sns_solve(PyArray_DATA(J), PyArray_DATA(xdot), PyArray_DATA(A), PyArray_DATA(b_min), PyArray_DATA(b_max), m, n,
              c, tolerances[0], tolerances[1], tolerances[2], PyArray_DATA((PyArrayObject *)dq), rows, &report);
    Py_END_ALLOW_THREADS;

    PyObject *result = NULL, *active = NULL;
    if (report.fault != 0) {
        result = Py_BuildValue("(LLL)", (long long)report.fault, (long long)report.fault_argument,
                               (long long)report.fault_index);
        goto done;
    }
    if (report.status < 0 || report.status >= PyTuple_GET_SIZE(statuses)) {
        PyErr_NoMemory(); /* SNS_NO_MEMORY: the kernel's work arrays could not be allocated */
        goto done;
    }
    PyArray_CLEARFLAGS((PyArrayObject *)dq, NPY_ARRAY_WRITEABLE);
    active = PyTuple_New(report.count);
    if (active == NULL)
        goto done;
    for (int64_t j = 0; j < report.count; j++) {
        PyObject *row = PyLong_FromLongLong(rows[j]);
        if (row == NULL)
            goto done;
        PyTuple_SET_ITEM(active, j, row);
    }
    PyObject *fields[RESULT_FIELDS] = {dq, NULL, PyTuple_GET_ITEM(statuses, report.status), active};
    Py_INCREF(fields[2]);
    dq = active = NULL; /* owned by fields now */
    /* one at a time: none is made once one has failed (an exception is then set) */
    if ((fields[1] = PyFloat_FromDouble(report.scale)) && (fields[4] = PyLong_FromLongLong(report.iterations)) &&
        (fields[5] = PyLong_FromLongLong(report.task_rank)) && (fields[6] = PyFloat_FromDouble(report.max_violation)) &&
        (fields[7] = PyFloat_FromDouble(report.task_residual)))
        result = result_type->tp_alloc(result_type, RESULT_FIELDS);
    if (result == NULL) {
        for (int i = 0; i < RESULT_FIELDS; i++)
            Py_XDECREF(fields[i]);
        goto done;
    }
    for (int i = 0; i < RESULT_FIELDS; i++)
        PyTuple_SET_ITEM(result, i, fields[i]);

done:
    if (rows != small)
        PyMem_Free(rows);
    Py_XDECREF(dq);
    Py_XDECREF(active);
    return result;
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
    {"bind", bind, METH_VARARGS, "bind(result_type, statuses): the result's type and tuple(SNSStatus)."},
    {"build", build, METH_NOARGS, "The kernel build that runs on this CPU: 'x86-64-v3' or 'portable'."},
    {"constants", constants, METH_NOARGS, "The kernel's tolerances and limits, by their names in numerics.py."},
    {"solve", (PyCFunction)(void (*)(void))solve, METH_FASTCALL,
     "solve(J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol) -> SNSResult; None for arguments "
     "to convert; (code, argument, index) for a value fault."},
    {"inside", (PyCFunction)(void (*)(void))inside, METH_FASTCALL,
     "inside(A, dq, b_min, b_max, tol) -> (bool, violation): the solve's final check of dq."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_entry", "The C entry of sns_pin.solve.", -1, methods};

PyMODINIT_FUNC PyInit__entry(void) {
    import_array();
    return PyModule_Create(&module);
}
