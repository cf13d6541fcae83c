/* The Python side of an instance: the block's slave object and the calls made on it.
 *
 * The protocol is pythonfmu's (so a slave behaves the same under pythonfmu's own binary):
 * resources/slavemodule.txt names the module of the slave script, importable from resources/;
 * the class used is the one of that module whose method resolution order holds Fmi2Slave
 * deepest; it is built with the keywords instance_name, resources, logger, visible; the library
 * calls setup_experiment, enter/exit_initialization_mode, do_step, terminate,
 * get_/set_real|integer|boolean|string (a tuple of value references, and a list of values),
 * _get_fmu_state/_set_fmu_state and the class's _fmu_state_to_bytes/_fmu_state_from_bytes, and
 * after each call forwards what the slave appended to _get_log_queue() (LogMsg: status,
 * category, msg) to the host's logger.
 *
 * Every function here runs with the GIL held.
 */
#include "fmu.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

Names names;

static int intern(PyObject **slot, const char *text)
{
    if (*slot == NULL)
        *slot = PyUnicode_InternFromString(text);
    return *slot != NULL ? 0 : -1;
}

/* The method names as str objects, made once per loaded library. */
static int names_ready(void)
{
    static const char *const get[] = {"get_real", "get_integer", "get_boolean", "get_string"};
    static const char *const set[] = {"set_real", "set_integer", "set_boolean", "set_string"};
    int failed = 0;
    failed |= intern(&names.setup_experiment, "setup_experiment");
    failed |= intern(&names.enter_initialization_mode, "enter_initialization_mode");
    failed |= intern(&names.exit_initialization_mode, "exit_initialization_mode");
    failed |= intern(&names.terminate, "terminate");
    failed |= intern(&names.do_step, "do_step");
    for (int k = 0; k < 4; ++k) {
        failed |= intern(&names.get[k], get[k]);
        failed |= intern(&names.set[k], set[k]);
    }
    failed |= intern(&names.get_fmu_state, "_get_fmu_state");
    failed |= intern(&names.set_fmu_state, "_set_fmu_state");
    failed |= intern(&names.state_to_bytes, "_fmu_state_to_bytes");
    failed |= intern(&names.state_from_bytes, "_fmu_state_from_bytes");
    return failed ? -1 : 0;
}

/* str(obj) as UTF-8 into buf (truncated); "?" if that fails. */
static void text_of(PyObject *obj, char *buf, size_t size, int use_repr)
{
    PyObject *s = obj ? (use_repr ? PyObject_Repr(obj) : PyObject_Str(obj)) : NULL;
    const char *utf8 = s ? PyUnicode_AsUTF8AndSize(s, NULL) : NULL;
    snprintf(buf, size, "%s", utf8 ? utf8 : "?");
    if (!utf8)
        PyErr_Clear();
    Py_XDECREF(s);
}

/* " (file, line N)" of the innermost frame of a traceback, or "". */
static void where(PyObject *traceback, char *buf, size_t size)
{
    buf[0] = '\0';
    if (traceback == NULL || traceback == Py_None)
        return;
    PyObject *module = PyImport_ImportModule("traceback");
    PyObject *frames = module ? PyObject_CallMethod(module, "extract_tb", "O", traceback) : NULL;
    Py_ssize_t n = frames ? PyObject_Length(frames) : -1;
    PyObject *last = n > 0 ? PySequence_GetItem(frames, n - 1) : NULL;
    PyObject *file = last ? PyObject_GetAttrString(last, "filename") : NULL;
    PyObject *line = last ? PyObject_GetAttrString(last, "lineno") : NULL;
    if (file && line) {
        char name[512];
        text_of(file, name, sizeof name, 0);
        snprintf(buf, size, " (%s, line %ld)", name, PyLong_AsLong(line));
    }
    Py_XDECREF(line);
    Py_XDECREF(file);
    Py_XDECREF(last);
    Py_XDECREF(frames);
    Py_XDECREF(module);
    PyErr_Clear();
}

/* Logs "<what>: <the pending Python exception>" with ``status`` after the slave's own queued
 * messages, and clears the exception. */
static fmi2Status report_exception(Instance *inst, fmi2Status status, const char *what)
{
    PyObject *type, *value, *traceback;
    PyErr_Fetch(&type, &value, &traceback);
    PyErr_NormalizeException(&type, &value, &traceback);
    char exc[2048], at[640];
    text_of(value ? value : type, exc, sizeof exc, 1);
    where(traceback, at, sizeof at);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(traceback);
    drain_log_queue(inst);
    log_message(inst, status, status == fmi2Fatal ? "logStatusFatal" : "logStatusError",
                "%s: %s%s", what, exc, at);
    return status;
}

fmi2Status python_error(Instance *inst, const char *what)
{
    return report_exception(inst, fmi2Error, what);
}

fmi2Status python_failure(Instance *inst, const char *what)
{
    inst->broken = 1; /* pythonfmu's rule: an exception in the slave is fmi2Fatal */
    return report_exception(inst, fmi2Fatal, what);
}

void drain_log_queue(Instance *inst)
{
    PyObject *queue = inst->log_queue;
    if (queue == NULL || !PyList_Check(queue))
        return;
    Py_ssize_t n = PyList_Size(queue);
    if (n <= 0)
        return;
    for (Py_ssize_t i = 0; i < n; ++i) {
        PyObject *entry = PyList_GetItem(queue, i); /* borrowed */
        PyObject *msg = PyObject_GetAttrString(entry, "msg");
        PyObject *category = PyObject_GetAttrString(entry, "category");
        PyObject *status = PyObject_GetAttrString(entry, "status");
        long code = status ? PyLong_AsLong(status) : fmi2OK;
        char text[4096], cat[128] = "";
        text_of(msg, text, sizeof text, 0);
        if (category && category != Py_None)
            text_of(category, cat, sizeof cat, 0);
        PyErr_Clear();
        if (code < fmi2OK || code > fmi2Pending)
            code = fmi2OK;
        log_message(inst, (fmi2Status)code, cat[0] ? cat : NULL, "%s", text);
        Py_XDECREF(msg);
        Py_XDECREF(category);
        Py_XDECREF(status);
    }
    if (PyList_SetSlice(queue, 0, n, NULL) < 0)
        PyErr_Clear();
}

/* How deep Fmi2Slave sits in the class's __mro__ (0: not a slave class, or Fmi2Slave itself). */
static Py_ssize_t slave_depth(PyObject *cls)
{
    PyObject *mro = PyObject_GetAttrString(cls, "__mro__");
    Py_ssize_t depth = 0, n = mro ? PyObject_Length(mro) : -1;
    for (Py_ssize_t i = 1; i < n && depth == 0; ++i) {
        PyObject *base = PySequence_GetItem(mro, i);
        PyObject *name = base ? PyObject_GetAttrString(base, "__name__") : NULL;
        if (name && PyUnicode_Check(name) && PyUnicode_CompareWithASCIIString(name, "Fmi2Slave") == 0)
            depth = i;
        Py_XDECREF(name);
        Py_XDECREF(base);
    }
    Py_XDECREF(mro);
    PyErr_Clear();
    return depth;
}

/* The module's slave class (a new reference), or NULL with a Python error set. */
static PyObject *slave_class(PyObject *module, const char *module_name)
{
    PyObject *dict = PyModule_GetDict(module), *key, *value, *best = NULL;
    Py_ssize_t pos = 0, best_depth = 0;
    while (dict && PyDict_Next(dict, &pos, &key, &value)) {
        if (!PyType_Check(value))
            continue;
        Py_ssize_t depth = slave_depth(value);
        if (depth > best_depth) {
            best = value;
            best_depth = depth;
        }
    }
    if (best == NULL) {
        PyErr_Format(PyExc_TypeError, "module %s defines no subclass of Fmi2Slave", module_name);
        return NULL;
    }
    Py_INCREF(best);
    return best;
}

/* resources/ first on sys.path (once: a host making many instances does not grow it). */
static int resources_on_path(const char *resources)
{
    PyObject *path = PySys_GetObject("path"); /* borrowed */
    PyObject *entry = PyUnicode_DecodeFSDefault(resources);
    int rc = -1;
    if (path && entry && PyList_Check(path)) {
        int present = PySequence_Contains(path, entry);
        rc = present == 1 ? 0 : present == 0 ? PyList_Insert(path, 0, entry) : -1;
    } else if (entry) {
        PyErr_SetString(PyExc_RuntimeError, "sys.path is not a list");
    }
    Py_XDECREF(entry);
    return rc;
}

/* A new slave object of inst->cls, and its log queue. */
static fmi2Status construct(Instance *inst)
{
    PyObject *args = PyTuple_New(0);
    PyObject *kwargs = Py_BuildValue("{s:s,s:s,s:O,s:O}", "instance_name", inst->name,
                                     "resources", inst->resources, "logger", Py_None,
                                     "visible", inst->visible ? Py_True : Py_False);
    PyObject *slave = args && kwargs ? PyObject_Call(inst->cls, args, kwargs) : NULL;
    Py_XDECREF(args);
    Py_XDECREF(kwargs);
    if (slave == NULL)
        return report_exception(inst, fmi2Error, "fmi2Instantiate failed: the slave's __init__");
    PyObject *queue = PyObject_CallMethod(slave, "_get_log_queue", NULL);
    if (queue == NULL) {
        Py_DECREF(slave);
        return report_exception(inst, fmi2Error, "fmi2Instantiate failed: _get_log_queue()");
    }
    inst->slave = slave;
    inst->log_queue = queue;
    direct_bind(inst);
    drain_log_queue(inst);
    return fmi2OK;
}

fmi2Status slave_create(Instance *inst)
{
    char what[768];
    if (names_ready() < 0)
        return report_exception(inst, fmi2Error, "fmi2Instantiate failed: out of memory");
    if (resources_on_path(inst->resources) < 0)
        return report_exception(inst, fmi2Error, "fmi2Instantiate failed: sys.path");
    PyObject *module = PyImport_ImportModule(inst->module);
    if (module == NULL) {
        snprintf(what, sizeof what, "fmi2Instantiate failed: cannot import the slave script %s "
                 "(the host's Python must offer every module the script imports, e.g. numpy)",
                 inst->module);
        return report_exception(inst, fmi2Error, what);
    }
    inst->cls = slave_class(module, inst->module);
    Py_DECREF(module);
    if (inst->cls == NULL)
        return report_exception(inst, fmi2Error, "fmi2Instantiate failed");
    return construct(inst);
}

/* fmi2Reset: a fresh object of the same class (pythonfmu's reset). */
fmi2Status slave_reset(Instance *inst)
{
    direct_release(inst);
    Py_CLEAR(inst->slave);
    Py_CLEAR(inst->log_queue);
    fmi2Status st = construct(inst);
    if (st != fmi2OK)
        inst->broken = 1;
    return st;
}

void slave_release(Instance *inst)
{
    direct_release(inst);
    Py_CLEAR(inst->slave);
    Py_CLEAR(inst->log_queue);
    Py_CLEAR(inst->cls);
    Py_CLEAR(inst->strings);
    for (size_t k = 0; k < inst->n_ref_tuples; ++k) {
        Py_CLEAR(inst->ref_tuples[k].tuple);
        Py_CLEAR(inst->ref_tuples[k].derived);
        free(inst->ref_tuples[k].refs);
    }
    inst->n_ref_tuples = 0;
    inst->ref_hint = 0;
}

fmi2Status slave_call(Instance *inst, const char *what, PyObject *method, PyObject *a,
                      PyObject *b, PyObject *c, PyObject **result)
{
    /* the first NULL of a, b, c ends the argument list */
    PyObject *out = PyObject_CallMethodObjArgs(inst->slave, method, a, b, c, NULL);
    if (out == NULL)
        return python_failure(inst, what);
    drain_log_queue(inst);
    if (result)
        *result = out;
    else
        Py_DECREF(out);
    return fmi2OK;
}

/* The value references as a new tuple. */
static PyObject *new_ref_tuple(const fmi2ValueReference *vr, size_t nvr)
{
    PyObject *tuple = PyTuple_New((Py_ssize_t)nvr);
    for (size_t i = 0; tuple && i < nvr; ++i) {
        PyObject *ref = PyLong_FromUnsignedLong(vr[i]);
        if (ref == NULL || PyTuple_SetItem(tuple, (Py_ssize_t)i, ref) < 0) {
            Py_CLEAR(tuple);
        }
    }
    return tuple;
}

/* Looked for from ref_hint on: a master passes its lists in the same order at every step, so
 * the list after the one found last is mostly the one asked for. */
RefTuple *ref_entry(Instance *inst, const fmi2ValueReference *vr, size_t nvr)
{
    size_t n = inst->n_ref_tuples, k = inst->ref_hint < n ? inst->ref_hint : 0;
    for (size_t j = 0; j < n; ++j, k = k + 1 < n ? k + 1 : 0) {
        RefTuple *t = &inst->ref_tuples[k];
        if (t->count == nvr && (nvr == 0 || t->first == vr[0]) &&
            memcmp(t->refs, vr, nvr * sizeof *vr) == 0) {
            inst->ref_hint = k + 1;
            return t;
        }
    }
    if (n == REF_TUPLES)
        return NULL;
    RefTuple *t = &inst->ref_tuples[n];
    memset(t, 0, sizeof *t);
    t->refs = malloc(nvr ? nvr * sizeof *vr : 1);
    t->tuple = t->refs ? new_ref_tuple(vr, nvr) : NULL;
    if (t->tuple == NULL) {
        free(t->refs);
        t->refs = NULL;
        PyErr_Clear();
        return NULL;
    }
    memcpy(t->refs, vr, nvr * sizeof *vr);
    t->count = nvr;
    t->first = nvr ? vr[0] : 0;
    t->slots_type = -1;
    inst->n_ref_tuples++;
    inst->ref_hint = n + 1;
    return t;
}

/* The value references as a tuple (a new reference), from the instance's cache when the list
 * was seen before (or has room there). */
static PyObject *ref_tuple(Instance *inst, const fmi2ValueReference *vr, size_t nvr)
{
    RefTuple *entry = ref_entry(inst, vr, nvr);
    if (entry == NULL)
        return new_ref_tuple(vr, nvr);
    Py_INCREF(entry->tuple);
    return entry->tuple;
}

static PyObject *to_python(int type, const void *values, size_t i)
{
    switch (type) {
    case TYPE_REAL:
        return PyFloat_FromDouble(((const fmi2Real *)values)[i]);
    case TYPE_INTEGER:
        return PyLong_FromLong(((const fmi2Integer *)values)[i]);
    case TYPE_BOOLEAN:
        return PyBool_FromLong(((const fmi2Boolean *)values)[i]);
    default: {
        const char *s = ((const fmi2String *)values)[i];
        return PyUnicode_FromString(s ? s : "");
    }
    }
}

/* Stores a Real, Integer or Boolean item into values[i]; -1 with a Python error when it is not
 * of the type (the direct path of direct.c stores its values with it too). */
int scalar_from_python(int type, PyObject *item, void *values, size_t i)
{
    switch (type) {
    case TYPE_REAL: {
        double v = PyFloat_AsDouble(item);
        if (v == -1.0 && PyErr_Occurred())
            return -1;
        ((fmi2Real *)values)[i] = v;
        return 0;
    }
    case TYPE_INTEGER: {
        long v = PyLong_AsLong(item);
        if (v == -1 && PyErr_Occurred())
            return -1;
        ((fmi2Integer *)values)[i] = (fmi2Integer)v;
        return 0;
    }
    default: {
        int v = PyObject_IsTrue(item);
        if (v < 0)
            return -1;
        ((fmi2Boolean *)values)[i] = v ? fmi2True : fmi2False;
        return 0;
    }
    }
}

/* Stores item into values[i]; -1 with a Python error when it is not of the type. */
static int from_python(Instance *inst, int type, PyObject *item, void *values, size_t i)
{
    switch (type) {
    case TYPE_REAL:
    case TYPE_INTEGER:
    case TYPE_BOOLEAN:
        return scalar_from_python(type, item, values, i);
    default: {
        /* the pointers stay valid until the next fmi2GetString: inst->strings holds the str */
        const char *s = PyUnicode_Check(item) ? PyUnicode_AsUTF8AndSize(item, NULL) : NULL;
        if (s == NULL) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_TypeError, "get_string returned a value that is no str");
            return -1;
        }
        if (PyList_Append(inst->strings, item) < 0)
            return -1;
        ((fmi2String *)values)[i] = s;
        return 0;
    }
    }
}

static const char *const set_what[] = {"set_real", "set_integer", "set_boolean", "set_string"};
static const char *const get_what[] = {"get_real", "get_integer", "get_boolean", "get_string"};

fmi2Status slave_set(Instance *inst, int type, const fmi2ValueReference *vr, size_t nvr,
                     const void *values)
{
    fmi2Status direct;
    if (direct_set(inst, type, vr, nvr, values, &direct))
        return direct;
    PyObject *refs = ref_tuple(inst, vr, nvr);
    PyObject *list = refs ? PyList_New((Py_ssize_t)nvr) : NULL;
    for (size_t i = 0; list && i < nvr; ++i) {
        PyObject *v = to_python(type, values, i);
        if (v == NULL || PyList_SetItem(list, (Py_ssize_t)i, v) < 0)
            Py_CLEAR(list);
    }
    fmi2Status st = list ? slave_call(inst, set_what[type], names.set[type], refs, list, NULL, NULL)
                         : python_failure(inst, set_what[type]);
    Py_XDECREF(list);
    Py_XDECREF(refs);
    return st;
}

fmi2Status slave_get(Instance *inst, int type, const fmi2ValueReference *vr, size_t nvr,
                     void *values)
{
    fmi2Status direct;
    if (direct_get(inst, type, vr, nvr, values, &direct))
        return direct;
    PyObject *refs = ref_tuple(inst, vr, nvr), *out = NULL;
    if (refs == NULL)
        return python_failure(inst, get_what[type]);
    if (type == TYPE_STRING) {
        Py_XDECREF(inst->strings);
        inst->strings = PyList_New(0);
        if (inst->strings == NULL) {
            Py_DECREF(refs);
            return python_failure(inst, get_what[type]);
        }
    }
    fmi2Status st = slave_call(inst, get_what[type], names.get[type], refs, NULL, NULL, &out);
    Py_DECREF(refs);
    if (st != fmi2OK)
        return st;
    Py_ssize_t n = PyObject_Length(out);
    if (n != (Py_ssize_t)nvr) {
        Py_DECREF(out);
        if (n < 0)
            return python_failure(inst, get_what[type]);
        log_message(inst, fmi2Error, "logStatusError", "%s returned %zd values for %zu "
                    "value references", get_what[type], n, nvr);
        return fmi2Error;
    }
    int is_list = PyList_Check(out);
    for (size_t i = 0; i < nvr; ++i) {
        PyObject *item = is_list ? PyList_GetItem(out, (Py_ssize_t)i)
                                 : PySequence_GetItem(out, (Py_ssize_t)i);
        int rc = item ? from_python(inst, type, item, values, i) : -1;
        if (!is_list)
            Py_XDECREF(item);
        if (rc < 0) {
            Py_DECREF(out);
            return python_failure(inst, get_what[type]);
        }
    }
    Py_DECREF(out);
    return fmi2OK;
}

fmi2Status slave_step(Instance *inst, double t, double h, int *accepted)
{
    fmi2Status direct;
    if (direct_step(inst, t, h, accepted, &direct))
        return direct;
    PyObject *pt = PyFloat_FromDouble(t), *ph = PyFloat_FromDouble(h), *out = NULL;
    fmi2Status st = pt && ph ? slave_call(inst, "do_step", names.do_step, pt, ph, NULL, &out)
                             : python_failure(inst, "do_step");
    Py_XDECREF(pt);
    Py_XDECREF(ph);
    if (st != fmi2OK)
        return st;
    int truth = PyObject_IsTrue(out);
    Py_DECREF(out);
    if (truth < 0)
        return python_failure(inst, "do_step's result");
    *accepted = truth;
    return fmi2OK;
}
