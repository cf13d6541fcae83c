/* The master's schedule made by one C function: FMI 2.0 and FMI 3.0 calls in order, and the
 * checks between them that decide whether Python has work to do.
 *
 * The master (orchestrator/master.py) calls run_calls once per phase, or run_ops once per part
 * of a step, through a ctypes.PyDLL, so the GIL stays held exactly as when it calls each FMI
 * function through ctypes itself; the FMUs see the same calls with the same arguments in the
 * same order.  A call is a get or set (vr not NULL: fn(component, vr, n, values), and for FMI
 * 3.0 nValues after the values) or a doStep (fn(component, *t, *h, flag), and for FMI 3.0 the
 * four outputs after the flag: the communication point and step size read when the call is
 * made).  A Python exception a call leaves set (PyDLL raises it after each call) ends the run
 * there as well.  Stable ABI; no libpython linked: the master's process has it.  The FMI 3.0
 * function types are fmpy's headers' (fmpy/c-code/, on the include path).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

typedef int (*values_fn)(void *component, const unsigned *vr, size_t n, void *values);
typedef int (*step_fn)(void *component, double t, double h, int no_set_prior);
typedef int (*status_fn)(void *component, int kind, double *value);
/* a set differs from a get only in its values' const: one type makes both */
typedef fmi3GetFloat64TYPE *values3_fn;
typedef fmi3DoStepTYPE *step3_fn;

typedef struct {
    void *fn;
    void *component;
    const unsigned *vr; /* NULL: a doStep */
    size_t n;
    void *values;
    const double *t, *h;
    int flag;
    int fmi3;          /* an FMI 3.0 call */
    size_t n_values;   /* FMI 3.0 get or set: nValues */
    /* FMI 3.0 doStep: eventHandlingNeeded, terminateSimulation, earlyReturn (fmi3Boolean *),
     * lastSuccessfulTime (fmi3Float64 *), written by the FMU for the master to read */
    void *outputs[4];
} Call;

static int call(const Call *c)
{
    if (c->fmi3)
        return c->vr ? (int)((values3_fn)c->fn)(c->component, c->vr, c->n, c->values,
                                                 c->n_values)
                     : (int)((step3_fn)c->fn)(c->component, *c->t, *c->h, c->flag != 0,
                                               c->outputs[0], c->outputs[1], c->outputs[2],
                                               c->outputs[3]);
    return c->vr ? ((values_fn)c->fn)(c->component, c->vr, c->n, c->values)
                 : ((step_fn)c->fn)(c->component, *c->t, *c->h, c->flag);
}

/* Makes calls[0], calls[1], ... while each answers OK or Warning (0 and 1 in both versions);
 * returns how many did, and writes the index of the call being made into *at before making it
 * and the status of one that answered worse (or left an exception set) into *status. */
__attribute__((visibility("default"))) long run_calls(const Call *calls, long n, long *at,
                                                      int *status)
{
    for (long i = 0; i < n; ++i) {
        *at = i;
        int st = call(&calls[i]);
        if (st > 1 || PyErr_Occurred()) {
            *status = st;
            return i;
        }
    }
    return n;
}

/* What an Op does (phase_calls.py names the same numbers). */
enum { CALL = 0, GATHER = 1, FINITE = 2, CHANGED = 3, EPOCH = 4, STOP = 5, CLOCK = 6 };

typedef struct {
    long kind;
    Call call;                  /* CALL; CLOCK: fn(component, flag, values) of time *t (fn
                                 * NULL: *values is the time, as fmi3DoStep reported it) */
    double *buffer;             /* GATHER, FINITE, CHANGED: the master's value buffer */
    long n;                     /* GATHER: pairs; FINITE: slots; CHANGED: slots */
    const intptr_t *dst, *src;  /* GATHER: buffer[dst[k]] = buffer[src[k]]; CHANGED: src */
    const double *last;         /* CHANGED: the values last seen (bytes compared) */
    const int64_t *seen, *now;  /* CHANGED: *seen != 0 once primed; EPOCH: *seen != *now */
} Op;

/* Runs ops[from], ops[from + 1], ... and returns the index of the first that needs Python
 * (n if none did): a call that answered worse than Warning (its status into *status) or
 * left an exception set, a non-finite value among the FINITE op's slots, a CHANGED op's slots
 * differing from their last values (or never seen), an EPOCH op's epoch moved, a STOP, a CLOCK
 * whose fmi2GetRealStatus answered fmi2OK (fn NULL: whose fmi3DoStep's lastSuccessfulTime) with a
 * time more than 1e-9 (relative, or absolute below 1 s) from the master's.  *at holds the
 * index of the op being run. */
__attribute__((visibility("default"))) long run_ops(const Op *ops, long from, long n, long *at,
                                                    int *status)
{
    for (long i = from; i < n; ++i) {
        const Op *o = &ops[i];
        *at = i;
        switch (o->kind) {
        case CALL: {
            int st = call(&o->call);
            if (st > 1 || PyErr_Occurred()) {
                *status = st;
                return i;
            }
            break;
        }
        case GATHER:
            for (long k = 0; k < o->n; ++k)
                o->buffer[o->dst[k]] = o->buffer[o->src[k]];
            break;
        case FINITE:
            for (long k = 0; k < o->n; ++k)
                if (!isfinite(o->buffer[k]))
                    return i;
            break;
        case CHANGED:
            if (!*o->seen)
                return i;
            for (long k = 0; k < o->n; ++k)
                if (memcmp(&o->buffer[o->src[k]], &o->last[k], sizeof(double)))
                    return i;
            break;
        case CLOCK: {
            const Call *c = &o->call;
            double *reported = c->values;
            int st = c->fn ? ((status_fn)c->fn)(c->component, c->flag, reported) : 0;
            if (PyErr_Occurred() || (st == 0 && fabs(*reported - *c->t) > 1e-9 * fmax(1.0, fabs(*c->t))))
                return i;
            break;
        }
        case EPOCH:
            if (*o->seen != *o->now)
                return i;
            break;
        default:
            return i;
        }
    }
    return n;
}

/* Runs communication steps *k, *k + 1, ..., k_end of a whole step's ops (``ops[0:n]``, t = k
 * step written into *t before each step's first op): step *k from ops[from] on, the steps
 * after it from ops[0], step k_end up to ops[end_at] (not included).  Returns n once that is
 * done, else the index of the op that needs Python (as run_ops) with *k its step. */
__attribute__((visibility("default"))) long run_steps(const Op *ops, long from, long n,
                                                      long end_at, long *k, long k_end,
                                                      double *t, double step, long *at,
                                                      int *status)
{
    for (;;) {
        long last = *k == k_end;
        long stop = last ? end_at : n;
        long done = run_ops(ops, from, stop, at, status);
        if (done < stop)
            return done;
        if (last)
            return n;
        *k += 1;
        *t = (double)*k * step;
        from = 0;
    }
}
