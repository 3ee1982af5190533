/* The C entry of sns_pin.solve: Python objects in, SNSResult out, around the compiled kernel.
 *
 * numba's dispatcher costs about 2-3 us a call (typing and unboxing of eight
 * arguments, boxing of a ten-item tuple), more than the kernel's own work on a
 * 6-7 DoF problem. This module does that part in C: it checks that the five
 * arguments are aligned, C-contiguous float64 arrays of matching shapes, calls
 * the kernel's C function (sns_pin.solver.kernel.solve_entry, a numba cfunc
 * whose address is handed over once by bind()) with the GIL released, and
 * builds the SNSResult itself.
 *
 * Anything else (lists, strided views, other dtypes, wrong shapes, values
 * the kernel rejects) returns None, and sns_pin.solve takes its general path,
 * which converts the arguments or raises the InputError that names them.
 * C-contiguous views, read-only arrays and ndarray subclasses are taken.
 */
#define PY_SSIZE_T_CLEAN
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <Python.h>
#include <numpy/arrayobject.h>
#include <stdint.h>

/* The layout of the kernel's report; bind() checks it against the kernel's constants. */
enum { STATUS, ITERATIONS, TASK_RANK, COUNT, FAULT, FAULT_ARGUMENT, FAULT_INDEX, HEADER };
enum { SCALE, MAX_VIOLATION, TASK_RESIDUAL, FLOATS };
enum { RESULT_FIELDS = 8 };
enum { SMALL = 128 }; /* report entries kept on the stack */

typedef void (*entry_fn)(const double *J, const double *xdot, const double *A, const double *b_min,
                         const double *b_max, int64_t m, int64_t n, int64_t c, double bound_tol, double rank_tol,
                         double dependence_tol, double *dq, int64_t *ints, double *floats);

static entry_fn entry = NULL;
static PyTypeObject *result_type = NULL; /* SNSResult */
static PyObject *statuses = NULL;        /* tuple(SNSStatus), indexed by the kernel's status codes */

static PyObject *bind(PyObject *self, PyObject *args) {
    unsigned long long address;
    PyObject *type, *members;
    int header, floats;
    if (!PyArg_ParseTuple(args, "KO!O!ii", &address, &PyType_Type, &type, &PyTuple_Type, &members, &header,
                          &floats))
        return NULL;
    if (address == 0 || header != HEADER || floats != FLOATS) {
        PyErr_SetString(PyExc_ValueError, "bind: the kernel's report layout does not match this module");
        return NULL;
    }
    if (!PyType_IsSubtype((PyTypeObject *)type, &PyTuple_Type)) {
        PyErr_SetString(PyExc_TypeError, "bind: the result type must be a tuple subclass");
        return NULL;
    }
    Py_INCREF(type);
    Py_INCREF(members);
    Py_XDECREF(result_type);
    Py_XDECREF(statuses);
    result_type = (PyTypeObject *)type;
    statuses = members;
    entry = (entry_fn)(uintptr_t)address;
    Py_RETURN_NONE;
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

static PyObject *solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "solve takes (J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol)");
        return NULL;
    }
    if (entry == NULL) {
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
    for (int i = 0; i < 3; i++) {
        tolerances[i] = PyFloat_AsDouble(args[5 + i]);
        if (tolerances[i] == -1.0 && PyErr_Occurred())
            return NULL;
    }

    PyObject *dq = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (dq == NULL)
        return NULL;
    int64_t small[SMALL];
    int64_t *ints = small;
    if (HEADER + c > SMALL) {
        ints = PyMem_Malloc(sizeof(int64_t) * (HEADER + c));
        if (ints == NULL) {
            Py_DECREF(dq);
            return PyErr_NoMemory();
        }
    }
    double floats[FLOATS];
    /* Stays -1 if the kernel stops early: an allocation failed, which numba's cfunc reports as an
     * "Exception ignored" MemoryError on stderr; the general path then raises the MemoryError. */
    ints[STATUS] = -1;
    Py_BEGIN_ALLOW_THREADS;
    entry(PyArray_DATA(J), PyArray_DATA(xdot), PyArray_DATA(A), PyArray_DATA(b_min), PyArray_DATA(b_max), m, n, c,
          tolerances[0], tolerances[1], tolerances[2], PyArray_DATA((PyArrayObject *)dq), ints, floats);
    Py_END_ALLOW_THREADS;

    PyObject *result = NULL, *active = NULL;
    int64_t status = ints[STATUS];
    if (ints[FAULT] != 0 || status < 0 || status >= PyTuple_GET_SIZE(statuses)) {
        Py_INCREF(Py_None); /* a value fault: the general path names it */
        result = Py_None;
        goto done;
    }
    PyArray_CLEARFLAGS((PyArrayObject *)dq, NPY_ARRAY_WRITEABLE);
    active = PyTuple_New(ints[COUNT]);
    if (active == NULL)
        goto done;
    for (int64_t j = 0; j < ints[COUNT]; j++) {
        PyObject *row = PyLong_FromLongLong(ints[HEADER + j]);
        if (row == NULL)
            goto done;
        PyTuple_SET_ITEM(active, j, row);
    }
    PyObject *fields[RESULT_FIELDS] = {dq, NULL, PyTuple_GET_ITEM(statuses, status), active};
    Py_INCREF(fields[2]);
    dq = active = NULL; /* owned by fields now */
    /* one at a time: none is made once one has failed (an exception is then set) */
    if ((fields[1] = PyFloat_FromDouble(floats[SCALE])) && (fields[4] = PyLong_FromLongLong(ints[ITERATIONS])) &&
        (fields[5] = PyLong_FromLongLong(ints[TASK_RANK])) && (fields[6] = PyFloat_FromDouble(floats[MAX_VIOLATION])) &&
        (fields[7] = PyFloat_FromDouble(floats[TASK_RESIDUAL])))
        result = result_type->tp_alloc(result_type, RESULT_FIELDS);
    if (result == NULL) {
        for (int i = 0; i < RESULT_FIELDS; i++)
            Py_XDECREF(fields[i]);
        goto done;
    }
    for (int i = 0; i < RESULT_FIELDS; i++)
        PyTuple_SET_ITEM(result, i, fields[i]);

done:
    if (ints != small)
        PyMem_Free(ints);
    Py_XDECREF(dq);
    Py_XDECREF(active);
    return result;
}

static PyMethodDef methods[] = {
    {"bind", bind, METH_VARARGS,
     "bind(address, result_type, statuses, header, floats): the kernel's C function and the result's types."},
    {"solve", (PyCFunction)(void (*)(void))solve, METH_FASTCALL,
     "solve(J, xdot, A, b_min, b_max, bound_tol, rank_tol, dependence_tol) -> SNSResult, or None for the "
     "general path."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_entry", "The C entry of sns_pin.solve.", -1, methods};

PyMODINIT_FUNC PyInit__entry(void) {
    import_array();
    return PyModule_Create(&module);
}
