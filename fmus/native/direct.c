/* The direct call path: fmi2Set/Get and fmi2DoStep of a project slave without a frame of its
 * Python set_real, get_real, ..., do_step.
 *
 * A slave of fmus/slave_base.py keeps every Real, Integer and Boolean in a dict per value
 * reference (its tables, tuples: ``_homes``/``_int_homes``/``_bool_homes`` hold the dict,
 * ``_keys`` the key) and tracks its lazy outputs with two flags (``_stale``: outputs not
 * recomputed since an input, the time or the state changed; ``_unstarted``: parameters set
 * since start() took them).  Its class says which of those methods are the base's own
 * (``_native_direct``, a bit mask: bit 2k set_, bit 2k+1 get_ of type k; bit 6 do_step; bit 7
 * advance, which does nothing and is then not called: an ocean's step only moves its time), and
 * whether a Real set stamps an attribute with the slave's time (``input_stamp``).  For those methods the library does here,
 * in C, exactly what the Python method does:
 *
 *   set:  homes[vr][keys[vr]] = value for every value; _stale = True; _unstarted = True before
 *         initialisation ends; a Real set also stamps input_stamp = _time
 *   get:  refresh() once if _stale and a derived output (_derived) is among the references,
 *         then _stale = False; each value read from its home
 *   step: advance(t, h); _time = t + h; _stale = True (an exception of advance: the slave's
 *         _step_failed(t, exc) logs it and do_step's answer is False, fmi2Discard)
 *
 * Whatever this path does not cover is left to the Python method (the slave's answer, its
 * errors, its messages stay the same): tables not built yet (None), parameters to take
 * (_unstarted), a reference out of range or of another type, a key missing.  The checks come
 * before any value is written, so a set handed over to Python has changed nothing.  A class
 * without ``_native_direct`` (any other pythonfmu slave) always takes the Python methods.
 *
 * What a value-reference list resolves to (each reference's home dict and key) is kept with the
 * list's cache entry (slave.c's ref_entry: the list compared value by value, so a host passing
 * another list, or the same array with new contents, finds another entry), together with the
 * tables it was resolved from.  The tables are tuples the entry holds, so while the slave's
 * tables are the same objects (one dict lookup each per call) nothing resolved can have changed;
 * the slave replaces them whole when a variable is routed anew or an FMU state is restored, and
 * the next call resolves again.  Every function here runs with the GIL held.
 */
#include "fmu.h"

#include <stdlib.h>
#include <string.h>

#define DIRECT_STEP (1u << 6)
#define NO_ADVANCE (1u << 7) /* advance() is the base's, which does nothing: not called */

static struct {
    PyObject *dict_attr, *mask_attr, *stamp_attr, *homes[3], *keys, *stale, *unstarted,
        *initialised, *derived, *time, *refresh, *advance, *step_failed;
} k;

static int intern(PyObject **slot, const char *text)
{
    if (*slot == NULL)
        *slot = PyUnicode_InternFromString(text);
    return *slot != NULL ? 0 : -1;
}

static int keys_ready(void)
{
    int failed = 0;
    failed |= intern(&k.dict_attr, "__dict__");
    failed |= intern(&k.mask_attr, "_native_direct");
    failed |= intern(&k.stamp_attr, "input_stamp");
    failed |= intern(&k.homes[TYPE_REAL], "_homes");
    failed |= intern(&k.homes[TYPE_INTEGER], "_int_homes");
    failed |= intern(&k.homes[TYPE_BOOLEAN], "_bool_homes");
    failed |= intern(&k.keys, "_keys");
    failed |= intern(&k.stale, "_stale");
    failed |= intern(&k.unstarted, "_unstarted");
    failed |= intern(&k.initialised, "_initialised");
    failed |= intern(&k.derived, "_derived");
    failed |= intern(&k.time, "_time");
    failed |= intern(&k.refresh, "refresh");
    failed |= intern(&k.advance, "advance");
    failed |= intern(&k.step_failed, "_step_failed");
    return failed ? -1 : 0;
}

void direct_bind(Instance *inst)
{
    direct_release(inst);
    if (keys_ready() < 0) {
        PyErr_Clear();
        return;
    }
    PyObject *mask = PyObject_GetAttr(inst->slave, k.mask_attr);
    long bits = mask && PyLong_Check(mask) ? PyLong_AsLong(mask) : 0;
    Py_XDECREF(mask);
    PyObject *stamp = bits > 0 ? PyObject_GetAttr(inst->slave, k.stamp_attr) : NULL;
    PyObject *dict = bits > 0 ? PyObject_GetAttr(inst->slave, k.dict_attr) : NULL;
    PyErr_Clear();
    if (bits <= 0 || dict == NULL || !PyDict_Check(dict) || stamp == NULL ||
        !(stamp == Py_None || PyUnicode_Check(stamp))) {
        Py_XDECREF(stamp);
        Py_XDECREF(dict);
        return;
    }
    if (stamp == Py_None)
        Py_CLEAR(stamp);
    inst->dict = dict;
    inst->input_stamp = stamp;
    inst->direct = (unsigned)bits;
}

static void forget_slots(RefTuple *entry)
{
    Py_CLEAR(entry->homes_of);
    Py_CLEAR(entry->keys_of);
    free(entry->slots);
    entry->slots = NULL;
    entry->slots_type = -1;
}

void direct_release(Instance *inst)
{
    for (size_t j = 0; j < inst->n_ref_tuples; ++j)
        forget_slots(&inst->ref_tuples[j]);
    Py_CLEAR(inst->dict);
    Py_CLEAR(inst->input_stamp);
    inst->direct = 0;
}

/* A flag of the slave's dict: 1 true, 0 false (or absent), -1 with a Python error. */
static int flag(Instance *inst, PyObject *key)
{
    PyObject *v = PyDict_GetItemWithError(inst->dict, key); /* borrowed */
    if (v == Py_True)
        return 1;
    if (v == Py_False || v == NULL)
        return PyErr_Occurred() ? -1 : 0;
    return PyObject_IsTrue(v);
}

/* The homes and keys tables (borrowed), or 0 when they are not built (None) or not tuples. */
static int tables(Instance *inst, int type, PyObject **homes, PyObject **keys)
{
    *homes = PyDict_GetItemWithError(inst->dict, k.homes[type]);
    *keys = *homes ? PyDict_GetItemWithError(inst->dict, k.keys) : NULL;
    if (*keys == NULL && PyErr_Occurred())
        PyErr_Clear();
    return *keys && PyTuple_CheckExact(*homes) && PyTuple_CheckExact(*keys);
}

/* Every reference's home dict and key (borrowed) into slots[2i], slots[2i + 1]: 0 if one is not
 * a plain dict entry of this type (the Python method then answers, with its error). */
static int resolve(PyObject *homes, PyObject *keys, const fmi2ValueReference *vr, size_t nvr,
                   PyObject **slots)
{
    Py_ssize_t nh = PyTuple_Size(homes), nk = PyTuple_Size(keys);
    for (size_t i = 0; i < nvr; ++i) {
        if ((Py_ssize_t)vr[i] >= nh || (Py_ssize_t)vr[i] >= nk)
            return 0;
        PyObject *home = PyTuple_GetItem(homes, (Py_ssize_t)vr[i]);
        PyObject *key = PyTuple_GetItem(keys, (Py_ssize_t)vr[i]);
        if (home == NULL || key == NULL || !PyDict_CheckExact(home) || !PyUnicode_CheckExact(key)) {
            PyErr_Clear();
            return 0;
        }
        slots[2 * i] = home;
        slots[2 * i + 1] = key;
    }
    return 1;
}

#define STACK_SLOTS 64 /* a list the cache has no room for, up to 32 references: on the stack */

/* The references' homes and keys (resolve): the entry's, when it resolved them from these very
 * tables for this type (tuples, which the entry holds: neither can have changed since), else
 * resolved now, into the entry or, without one (the cache is full), into stack (STACK_SLOTS)
 * or *scratch, which the caller frees.  NULL where resolve fails (or out of memory): the Python
 * method answers. */
static PyObject **slots_of(RefTuple *entry, int type, PyObject *homes, PyObject *keys,
                           const fmi2ValueReference *vr, size_t nvr, PyObject **stack,
                           PyObject ***scratch)
{
    *scratch = NULL;
    if (entry && entry->slots_type == type && entry->homes_of == homes && entry->keys_of == keys)
        return entry->slots;
    if (entry == NULL && 2 * nvr <= STACK_SLOTS)
        return resolve(homes, keys, vr, nvr, stack) ? stack : NULL;
    PyObject **slots = malloc((2 * nvr + 1) * sizeof *slots);
    if (slots == NULL || !resolve(homes, keys, vr, nvr, slots)) {
        free(slots);
        return NULL;
    }
    if (entry == NULL)
        return *scratch = slots;
    forget_slots(entry);
    Py_INCREF(homes);
    Py_INCREF(keys);
    entry->homes_of = homes;
    entry->keys_of = keys;
    entry->slots = slots;
    entry->slots_type = type;
    return slots;
}

static PyObject *python_value(int type, const void *values, size_t i)
{
    switch (type) {
    case TYPE_REAL:
        return PyFloat_FromDouble(((const fmi2Real *)values)[i]);
    case TYPE_INTEGER:
        return PyLong_FromLong(((const fmi2Integer *)values)[i]);
    default:
        return PyBool_FromLong(((const fmi2Boolean *)values)[i]);
    }
}

int direct_set(Instance *inst, int type, const fmi2ValueReference *vr, size_t nvr,
               const void *values, fmi2Status *status)
{
    if (type == TYPE_STRING || !(inst->direct & (1u << (2 * type))))
        return 0;
    PyObject *homes, *keys, *stack[STACK_SLOTS], **scratch;
    if (!tables(inst, type, &homes, &keys))
        return 0;
    PyObject **slot = slots_of(ref_entry(inst, vr, nvr), type, homes, keys, vr, nvr, stack,
                               &scratch);
    if (slot == NULL)
        return 0; /* every check came before any write */
    int rc = 0;
    for (size_t i = 0; i < nvr && rc == 0; ++i) {
        PyObject *v = python_value(type, values, i);
        rc = v ? PyDict_SetItem(slot[2 * i], slot[2 * i + 1], v) : -1;
        Py_XDECREF(v);
    }
    free(scratch);
    if (rc < 0) {
        *status = python_failure(inst, type == TYPE_REAL ? "set_real" : type == TYPE_INTEGER
                                 ? "set_integer" : "set_boolean");
        return 1;
    }
    int initialised = flag(inst, k.initialised);
    rc = initialised < 0 ? -1 : PyDict_SetItem(inst->dict, k.stale, Py_True);
    if (rc == 0 && !initialised)
        rc = PyDict_SetItem(inst->dict, k.unstarted, Py_True);
    if (rc == 0 && type == TYPE_REAL && inst->input_stamp) {
        PyObject *now = PyDict_GetItemWithError(inst->dict, k.time); /* borrowed */
        rc = now ? PyDict_SetItem(inst->dict, inst->input_stamp, now) : -1;
        if (now == NULL && !PyErr_Occurred())
            PyErr_SetString(PyExc_AttributeError, "_time");
    }
    *status = rc < 0 ? python_failure(inst, "set_real") : fmi2OK;
    return 1;
}

/* Whether a derived output is among the references of entry: 1, 0, or -1 (not the base's
 * _derived set: the Python method decides).  Kept with the entry for the set it was found for
 * and that set's size (the set is only ever added to, while the slave declares its variables). */
static int touches_derived(Instance *inst, RefTuple *entry)
{
    PyObject *derived = PyDict_GetItemWithError(inst->dict, k.derived); /* borrowed */
    if (derived == NULL || !PyAnySet_Check(derived))
        return -1;
    Py_ssize_t size = PySet_Size(derived);
    if (entry->derived == derived && entry->derived_size == size)
        return entry->touches_derived;
    int hit = 0;
    Py_ssize_t n = PyTuple_Size(entry->tuple);
    for (Py_ssize_t i = 0; i < n && hit == 0; ++i)
        hit = PySet_Contains(derived, PyTuple_GetItem(entry->tuple, i));
    if (hit < 0)
        return -1;
    Py_INCREF(derived);
    Py_XDECREF(entry->derived);
    entry->derived = derived;
    entry->derived_size = size;
    entry->touches_derived = hit;
    return hit;
}

/* touches_derived for a list the cache has no room for: looked up now. */
static int touches_derived_now(Instance *inst, const fmi2ValueReference *vr, size_t nvr)
{
    PyObject *derived = PyDict_GetItemWithError(inst->dict, k.derived); /* borrowed */
    if (derived == NULL || !PyAnySet_Check(derived))
        return -1;
    int hit = 0;
    for (size_t i = 0; i < nvr && hit == 0; ++i) {
        PyObject *ref = PyLong_FromUnsignedLong(vr[i]);
        hit = ref ? PySet_Contains(derived, ref) : -1;
        Py_XDECREF(ref);
    }
    return hit;
}

int direct_get(Instance *inst, int type, const fmi2ValueReference *vr, size_t nvr,
               void *values, fmi2Status *status)
{
    static const char *const what[] = {"get_real", "get_integer", "get_boolean"};
    if (type == TYPE_STRING || !(inst->direct & (1u << (2 * type + 1))))
        return 0;
    int unstarted = flag(inst, k.unstarted), stale = flag(inst, k.stale);
    if (unstarted != 0 || stale < 0) {
        PyErr_Clear();
        return 0;
    }
    RefTuple *entry = ref_entry(inst, vr, nvr);
    if (stale) {
        int hit = entry ? touches_derived(inst, entry) : touches_derived_now(inst, vr, nvr);
        if (hit < 0) {
            PyErr_Clear();
            return 0;
        }
        if (hit) {
            PyObject *out = PyObject_CallMethodObjArgs(inst->slave, k.refresh, NULL);
            if (out == NULL) {
                *status = python_failure(inst, what[type]);
                return 1;
            }
            Py_DECREF(out);
            drain_log_queue(inst);
            if (PyDict_SetItem(inst->dict, k.stale, Py_False) < 0) {
                *status = python_failure(inst, what[type]);
                return 1;
            }
        }
    }
    /* the tables after refresh(), which may have routed a variable anew */
    PyObject *homes, *keys, *stack[STACK_SLOTS], **scratch;
    if (!tables(inst, type, &homes, &keys))
        return 0; /* the Python method builds them (refreshed already: it will not again) */
    PyObject **slot = slots_of(entry, type, homes, keys, vr, nvr, stack, &scratch);
    if (slot == NULL)
        return 0;
    int rc = 0;
    for (size_t i = 0; i < nvr && rc == 0; ++i) {
        PyObject *item = PyDict_GetItemWithError(slot[2 * i], slot[2 * i + 1]); /* borrowed */
        if (item == NULL) {
            PyErr_Clear();
            free(scratch);
            return 0; /* a missing key: Python's error */
        }
        if (type == TYPE_REAL) {
            double v = PyFloat_AsDouble(item);
            rc = v == -1.0 && PyErr_Occurred() ? -1 : 0;
            ((fmi2Real *)values)[i] = v;
        } else if (type == TYPE_INTEGER && !PyLong_Check(item)) {
            /* get_integer's int(): the model may keep a count as a float */
            PyObject *whole = PyNumber_Long(item);
            rc = whole ? scalar_from_python(type, whole, values, i) : -1;
            Py_XDECREF(whole);
        } else {
            rc = scalar_from_python(type, item, values, i);
        }
    }
    free(scratch);
    *status = rc < 0 ? python_failure(inst, what[type]) : fmi2OK;
    return 1;
}

/* do_step after advance() returned: _time = t + h (the same double sum as Python's), stale. */
static int advanced(Instance *inst, double t, double h, int *accepted, fmi2Status *status)
{
    PyObject *now = PyFloat_FromDouble(t + h);
    int rc = now ? PyDict_SetItem(inst->dict, k.time, now) : -1;
    Py_XDECREF(now);
    if (rc == 0)
        rc = PyDict_SetItem(inst->dict, k.stale, Py_True);
    if (rc < 0) {
        *status = python_failure(inst, "do_step");
        return 1;
    }
    *accepted = 1;
    *status = fmi2OK;
    return 1;
}

int direct_step(Instance *inst, double t, double h, int *accepted, fmi2Status *status)
{
    if (!(inst->direct & DIRECT_STEP))
        return 0;
    if (inst->direct & NO_ADVANCE)
        return advanced(inst, t, h, accepted, status);
    PyObject *pt = PyFloat_FromDouble(t), *ph = PyFloat_FromDouble(h);
    PyObject *out = pt && ph ? PyObject_CallMethodObjArgs(inst->slave, k.advance, pt, ph, NULL)
                             : NULL;
    Py_XDECREF(ph);
    if (out == NULL && pt && PyErr_ExceptionMatches(PyExc_Exception)) {
        /* as do_step's ``except Exception``: the slave logs it, the step is refused */
        PyObject *type, *value, *traceback;
        PyErr_Fetch(&type, &value, &traceback);
        PyErr_NormalizeException(&type, &value, &traceback);
        if (traceback != NULL && value != NULL)
            PyException_SetTraceback(value, traceback);
        PyObject *refused = value ? PyObject_CallMethodObjArgs(inst->slave, k.step_failed, pt,
                                                               value, NULL)
                                  : NULL;
        Py_XDECREF(type);
        Py_XDECREF(value);
        Py_XDECREF(traceback);
        Py_DECREF(pt);
        if (refused == NULL) {
            *status = python_failure(inst, "do_step");
            return 1;
        }
        int truth = PyObject_IsTrue(refused);
        Py_DECREF(refused);
        if (truth < 0) {
            *status = python_failure(inst, "do_step's result");
            return 1;
        }
        drain_log_queue(inst);
        *accepted = truth;
        *status = fmi2OK;
        return 1;
    }
    Py_XDECREF(pt);
    if (out == NULL) {
        *status = python_failure(inst, "do_step");
        return 1;
    }
    Py_DECREF(out);
    drain_log_queue(inst);
    return advanced(inst, t, h, accepted, status);
}
