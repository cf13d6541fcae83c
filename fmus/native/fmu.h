/* The project's FMI 2.0 co-simulation export library: what its four files share.
 *
 * Every block FMU's binaries/linux64/<id>.so is this library.  It embeds (or joins) CPython and
 * hosts the block's pythonfmu slave class (an Fmi2Slave subclass) found in the FMU's resources:
 *
 *   interpreter.c  one interpreter per process, the GIL taken on every entry
 *   slave.c        the Python side: find the class, create the object, call its methods
 *   fmi2.c         the FMI 2.0 entry points and their status rules
 *   fmu_state.c    fmi2Get/Set/Free/(De)SerializeFMUstate
 *   direct.c       set, get and step of a project slave without its Python methods
 *
 * The library links no libpython: the host provides the Py* symbols (a Python host has them; a
 * C host makes libpython global first, docs/foreign_fmus.md).  It uses the stable ABI only, so
 * one build serves every Python >= 3.10.
 */
#ifndef DRIFTERS_FMU_H
#define DRIFTERS_FMU_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stddef.h>

#include "fmi2Functions.h"

/* Marks a live instance (a host that passes a freed or foreign pointer gets fmi2Error, mostly). */
#define INSTANCE_MAGIC 0x46d2f0a1u

/* A value-reference list as a Python tuple, kept per instance: a master passes the same few
 * lists at every step, so each is converted once. */
typedef struct {
    size_t count;
    fmi2ValueReference first;   /* refs[0] (0 for an empty list): most misses end here */
    fmi2ValueReference *refs;
    PyObject *tuple;
    /* direct.c: whether a derived output is among them, for this _derived set of this size */
    PyObject *derived;
    Py_ssize_t derived_size;
    int touches_derived;
    /* direct.c: each reference's home dict and key (slots[2i], slots[2i + 1]; borrowed from
     * the tables homes_of and keys_of, tuples held here), for the type slots_type */
    PyObject *homes_of, *keys_of;
    PyObject **slots;
    int slots_type;
} RefTuple;

#define REF_TUPLES 32

typedef struct Instance {
    unsigned magic;
    char *name;                 /* instanceName, owned */
    char *resources;            /* the resources folder as a file system path, owned */
    char *module;               /* the slave script's module name (resources/slavemodule.txt) */
    fmi2CallbackFunctions callbacks;
    int logging_on;
    char **categories;          /* fmi2SetDebugLogging's filter; NULL: every category */
    size_t n_categories;
    int visible;

    int broken;                 /* after fmi2Fatal: nothing but fmi2FreeInstance touches it */
    int wants_to_terminate;     /* do_step returned False (fmi2Discard) */
    double last_successful_time;

    PyObject *cls;              /* the Fmi2Slave subclass */
    PyObject *slave;            /* its instance */
    PyObject *log_queue;        /* slave._get_log_queue(): LogMsg objects the slave appended */
    PyObject *strings;          /* bytes kept alive for the last fmi2GetString's pointers */

    /* direct.c: the slave's __dict__, its _native_direct mask and input_stamp (NULL: none) */
    PyObject *dict;
    PyObject *input_stamp;
    unsigned direct;

    size_t n_ref_tuples;
    size_t ref_hint;            /* where ref_entry looks first: after the list found last */
    RefTuple ref_tuples[REF_TUPLES]; /* last: the fields every call reads share cache lines */
} Instance;

/* interpreter.c */
int interpreter_join(char *why, size_t why_size);   /* 0 ok; else why holds the reason */
int interpreter_alive(void);                         /* false once the host finalised Python */
void interpreter_flush(void);                        /* sys.stdout/stderr, where we started it */

/* fmi2.c: messages to the host's logger (status >= fmi2Error always, others when logging is on
 * and the category passes the filter); printf-style: a message is escaped before it is sent */
void log_message(Instance *inst, fmi2Status status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* slave.c, every function with the GIL held.  Those returning fmi2Status log what went wrong;
 * a Python exception is fmi2Fatal (as pythonfmu's own binary has it). */
fmi2Status slave_create(Instance *inst);
fmi2Status slave_reset(Instance *inst);
void slave_release(Instance *inst);
fmi2Status slave_call(Instance *inst, const char *what, PyObject *method, PyObject *a,
                      PyObject *b, PyObject *c, PyObject **result);
fmi2Status slave_set(Instance *inst, int type, const fmi2ValueReference *vr, size_t nvr,
                     const void *values);
fmi2Status slave_get(Instance *inst, int type, const fmi2ValueReference *vr, size_t nvr,
                     void *values);
fmi2Status slave_step(Instance *inst, double t, double h, int *accepted);
fmi2Status python_failure(Instance *inst, const char *what);  /* fmi2Fatal, instance broken */
/* the cached entry of a list (made if there is room), or NULL: the cache is full or out of
 * memory (no Python error is left set) */
RefTuple *ref_entry(Instance *inst, const fmi2ValueReference *vr, size_t nvr);
fmi2Status python_error(Instance *inst, const char *what);    /* fmi2Error, instance intact */
void drain_log_queue(Instance *inst);

/* direct.c, with the GIL held: bind to a new slave object, let go of it; the calls answer 1
 * (*status set) when they did the work, 0 when the slave's Python method must */
void direct_bind(Instance *inst);
void direct_release(Instance *inst);
int direct_set(Instance *inst, int type, const fmi2ValueReference *vr, size_t nvr,
               const void *values, fmi2Status *status);
int direct_get(Instance *inst, int type, const fmi2ValueReference *vr, size_t nvr,
               void *values, fmi2Status *status);
int direct_step(Instance *inst, double t, double h, int *accepted, fmi2Status *status);

/* slave.c: a Real, Integer or Boolean Python value into values[i] (-1 with a Python error) */
int scalar_from_python(int type, PyObject *item, void *values, size_t i);

/* fmi2.c: the instance behind c if it may be used (live, not broken, Python alive), else NULL */
Instance *instance_usable(fmi2Component c, const char *function);

/* the Python methods the library calls, interned once (slave.c) */
enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN, TYPE_STRING };
typedef struct {
    PyObject *setup_experiment, *enter_initialization_mode, *exit_initialization_mode,
        *terminate, *do_step, *get[4], *set[4], *get_fmu_state, *set_fmu_state,
        *state_to_bytes, *state_from_bytes;
} Names;
extern Names names;

#endif
