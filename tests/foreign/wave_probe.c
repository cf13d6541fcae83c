/* WaveProbe: a foreign (C, non-pythonfmu) FMI 2.0 co-simulation FMU of the internal wave (1).
 *
 *   fx = alpha pi/H cos(pi z/H) sin(k x - omega t + phi)
 *   fz = -alpha k sin(pi z/H) cos(k x - omega t + phi)          (z is height: surface 0, bottom -H)
 *
 * Same interface as the project's pythonfmu wave_field FMU: parameters H, alpha, k, omega, phi,
 * inputs x, z, outputs fx, fz.  The outputs are computed on every fmi2GetReal from the current
 * inputs and the current time (direct feedthrough); fmi2DoStep only advances the time.
 *
 * Self-contained: it shares no code with the project.  Value references are compile-time macros
 * (VR_H ... VR_FZ) so that one source serves differently named/numbered variants; the
 * modelDescription.xml is generated next to it by tests/foreign/build_fmu.py with the same numbers.
 * FMU_GUID, if defined, is checked in fmi2Instantiate.
 *
 * Defining FAULT_PROBE (see fault_probe.c, which includes this file) adds an Integer parameter
 * `fault`, a Real parameter `fault_time` and the independent variable `time`, and injects the
 * selected fault once the time reaches fault_time.
 *
 * Robustness: every entry point checks its instance pointer and state; after an fmi2Error or
 * fmi2Fatal the instance stays latched and answers every further call with that status (it never
 * crashes), fmi2FreeInstance always works.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_minimal.h"

#ifndef VR_H
#define VR_H 0
#endif
#ifndef VR_ALPHA
#define VR_ALPHA 1
#endif
#ifndef VR_K
#define VR_K 2
#endif
#ifndef VR_OMEGA
#define VR_OMEGA 3
#endif
#ifndef VR_PHI
#define VR_PHI 4
#endif
#ifndef VR_X
#define VR_X 5
#endif
#ifndef VR_Z
#define VR_Z 6
#endif
#ifndef VR_FX
#define VR_FX 7
#endif
#ifndef VR_FZ
#define VR_FZ 8
#endif

/* start values: must equal the start attributes of modelDescription.xml (build_fmu.py passes both) */
#ifndef START_H
#define START_H 100.0
#endif
#ifndef START_ALPHA
#define START_ALPHA 10.0
#endif
#ifndef START_K
#define START_K 0.12566370614359174
#endif
#ifndef START_OMEGA
#define START_OMEGA 0.12566370614359174
#endif
#ifndef START_PHI
#define START_PHI 0.0
#endif
#ifndef START_X
#define START_X 0.0
#endif
#ifndef START_Z
#define START_Z -50.0
#endif

#ifdef FAULT_PROBE
#ifndef VR_FAULT
#define VR_FAULT 9 /* Integer */
#endif
#ifndef VR_FAULT_TIME
#define VR_FAULT_TIME 10
#endif
#ifndef VR_TIME
#define VR_TIME 11 /* the independent variable */
#endif
#ifndef START_FAULT
#define START_FAULT 0
#endif
#ifndef START_FAULT_TIME
#define START_FAULT_TIME 1.0
#endif
enum { FAULT_NONE, FAULT_DISCARD, FAULT_ERROR, FAULT_FATAL, FAULT_NAN, FAULT_INF, FAULT_STALL,
       FAULT_GETREAL_ERROR };
#endif

static const double PI = 3.14159265358979323846;

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR, ST_FATAL } State;

typedef struct {
    double H, alpha, k, omega, phi; /* parameters */
    double x, z;                    /* inputs */
    double time;                    /* the FMU's current time */
    State state;
    int logging;
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
#ifdef FAULT_PROBE
    int fault;
    double fault_time;
    int stalled; /* FAULT_STALL: time frozen since fault_time */
    int terminated; /* FAULT_DISCARD: fmi2Terminated reported true after the discarded step */
#endif
} Probe;

/* -- helpers -------------------------------------------------------------------------------- */

static void say(Probe *p, fmi2Status status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void say(Probe *p, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!p || !p->logger) return;
    if (status == fmi2OK && !p->logging) return; /* problems are always reported, chatter on demand */
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    for (char *c = buf; *c; ++c)
        if (*c == '%') *c = ' '; /* the message is passed as the logger's format string */
    p->logger(p->env, p->name ? p->name : "?", status, category, buf);
}

static fmi2Status fail(Probe *p, fmi2Status status, const char *what) {
    if (status == fmi2Error && p->state != ST_FATAL) p->state = ST_ERROR;
    if (status == fmi2Fatal) p->state = ST_FATAL;
    say(p, status, status == fmi2Fatal ? "logStatusFatal" : "logStatusError", "%s", what);
    return status;
}

/* Error for a call the state does not allow: reported, not latched (the instance stays usable). */
static fmi2Status refuse(Probe *p, const char *fn, const char *why) {
    say(p, fmi2Error, "logStatusError", "%s: %s", fn, why);
    return fmi2Error;
}

/* the latched status after Error/Fatal, or OK */
static fmi2Status latched(Probe *p, const char *fn) {
    if (p->state == ST_ERROR || p->state == ST_FATAL) {
        say(p, p->state == ST_FATAL ? fmi2Fatal : fmi2Error, "logStatusError",
            "%s called after the instance failed: ignored", fn);
        return p->state == ST_FATAL ? fmi2Fatal : fmi2Error;
    }
    return fmi2OK;
}

static void set_start_values(Probe *p) {
    p->H = START_H;
    p->alpha = START_ALPHA;
    p->k = START_K;
    p->omega = START_OMEGA;
    p->phi = START_PHI;
    p->x = START_X;
    p->z = START_Z;
    p->time = 0.0;
#ifdef FAULT_PROBE
    p->fault = START_FAULT;
    p->fault_time = START_FAULT_TIME;
    p->stalled = 0;
    p->terminated = 0;
#endif
}

/* the flow (1), evaluated in the same order as the project's Python reference */
static void flow(const Probe *p, double *fx, double *fz) {
    double th = p->k * p->x - p->omega * p->time + p->phi;
    double q = PI / p->H * p->z;
    *fx = p->alpha * PI / p->H * cos(q) * sin(th);
    *fz = -p->alpha * p->k * sin(q) * cos(th);
}

static double tolerance(double t) { return 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0); }

#ifdef FAULT_PROBE
static int fault_due(const Probe *p, double t) {
    return p->fault != FAULT_NONE && t >= p->fault_time - tolerance(p->fault_time);
}
#endif

#define CHECK_INSTANCE(c) \
    Probe *p = (Probe *)(c); \
    if (!p) return fmi2Error

#define CHECK_ARRAY(arr, n, fn) \
    if ((n) > 0 && !(arr)) return refuse(p, fn, "NULL array")

/* -- common functions ----------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    CHECK_INSTANCE(c);
    (void)n;
    (void)cats;
    p->logging = on ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Probe *p;
    (void)location;
    (void)visible;
    if (type != fmi2CoSimulation) return NULL;
#ifdef FMU_GUID
    if (!guid || strcmp(guid, FMU_GUID) != 0) {
        if (cb && cb->logger)
            cb->logger(cb->componentEnvironment, name ? name : "?", fmi2Error, "logStatusError",
                       "fmi2Instantiate: wrong GUID");
        return NULL;
    }
#else
    (void)guid;
#endif
    p = (Probe *)calloc(1, sizeof *p);
    if (!p) return NULL;
    p->name = strdup(name ? name : "");
    p->logger = cb ? cb->logger : NULL;
    p->env = cb ? cb->componentEnvironment : NULL;
    p->logging = loggingOn ? 1 : 0;
    p->state = ST_INSTANTIATED;
    set_start_values(p);
    return p;
}

void fmi2FreeInstance(fmi2Component c) {
    Probe *p = (Probe *)c;
    if (!p) return;
    free(p->name);
    free(p);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real startTime, fmi2Boolean stopDefined, fmi2Real stopTime) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2SetupExperiment");
    (void)tolDefined;
    (void)tol;
    (void)stopDefined;
    (void)stopTime;
    if (s != fmi2OK) return s;
    if (p->state != ST_INSTANTIATED) return refuse(p, "fmi2SetupExperiment", "not in instantiated state");
    p->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2EnterInitializationMode");
    if (s != fmi2OK) return s;
    if (p->state != ST_INSTANTIATED) return refuse(p, "fmi2EnterInitializationMode", "wrong state");
    p->state = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2ExitInitializationMode");
    if (s != fmi2OK) return s;
    if (p->state != ST_INIT) return refuse(p, "fmi2ExitInitializationMode", "not in initialization mode");
    if (!(p->H > 0.0)) return fail(p, fmi2Error, "fmi2ExitInitializationMode: H must be > 0");
    p->state = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2Terminate");
    if (s != fmi2OK) return s;
    p->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK_INSTANCE(c);
    if (p->state == ST_FATAL) return latched(p, "fmi2Reset");
    p->state = ST_INSTANTIATED;
    set_start_values(p);
    return fmi2OK;
}

/* -- getters and setters -------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2GetReal");
    double fx, fz;
    if (s != fmi2OK) return s;
    CHECK_ARRAY(vr, n, "fmi2GetReal");
    CHECK_ARRAY(value, n, "fmi2GetReal");
#ifdef FAULT_PROBE
    if (p->fault == FAULT_GETREAL_ERROR && fault_due(p, p->time)) {
        char msg[128];
        snprintf(msg, sizeof msg, "fmi2GetReal: injected fault 7 (Error) at t=%.17g", p->time);
        return fail(p, fmi2Error, msg);
    }
#endif
    flow(p, &fx, &fz);
#ifdef FAULT_PROBE
    if (p->fault == FAULT_NAN && fault_due(p, p->time)) fx = fz = NAN;
    if (p->fault == FAULT_INF && fault_due(p, p->time)) fx = fz = INFINITY;
#endif
    for (size_t i = 0; i < n; ++i) {
        switch (vr[i]) {
        case VR_H: value[i] = p->H; break;
        case VR_ALPHA: value[i] = p->alpha; break;
        case VR_K: value[i] = p->k; break;
        case VR_OMEGA: value[i] = p->omega; break;
        case VR_PHI: value[i] = p->phi; break;
        case VR_X: value[i] = p->x; break;
        case VR_Z: value[i] = p->z; break;
        case VR_FX: value[i] = fx; break;
        case VR_FZ: value[i] = fz; break;
#ifdef FAULT_PROBE
        case VR_FAULT_TIME: value[i] = p->fault_time; break;
        case VR_TIME: value[i] = p->time; break;
#endif
        default: return refuse(p, "fmi2GetReal", "unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2SetReal");
    int params_ok, inputs_ok;
    if (s != fmi2OK) return s;
    CHECK_ARRAY(vr, n, "fmi2SetReal");
    CHECK_ARRAY(value, n, "fmi2SetReal");
    params_ok = p->state == ST_INSTANTIATED || p->state == ST_INIT;
    inputs_ok = params_ok || p->state == ST_STEP;
    for (size_t i = 0; i < n; ++i) {
        double *target = NULL;
        int is_param = 1;
        switch (vr[i]) {
        case VR_H: target = &p->H; break;
        case VR_ALPHA: target = &p->alpha; break;
        case VR_K: target = &p->k; break;
        case VR_OMEGA: target = &p->omega; break;
        case VR_PHI: target = &p->phi; break;
#ifdef FAULT_PROBE
        case VR_FAULT_TIME: target = &p->fault_time; break;
#endif
        case VR_X: target = &p->x; is_param = 0; break;
        case VR_Z: target = &p->z; is_param = 0; break;
        default: return refuse(p, "fmi2SetReal", "value reference unknown or not settable (output?)");
        }
        if (is_param ? !params_ok : !inputs_ok)
            return refuse(p, "fmi2SetReal", is_param ? "fixed parameter set after initialization"
                                                      : "input set in the wrong state");
        *target = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2GetInteger");
    if (s != fmi2OK) return s;
    CHECK_ARRAY(vr, n, "fmi2GetInteger");
    CHECK_ARRAY(value, n, "fmi2GetInteger");
    for (size_t i = 0; i < n; ++i) {
#ifdef FAULT_PROBE
        if (vr[i] == VR_FAULT) { value[i] = p->fault; continue; }
#endif
        return refuse(p, "fmi2GetInteger", "unknown value reference");
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2SetInteger");
    if (s != fmi2OK) return s;
    CHECK_ARRAY(vr, n, "fmi2SetInteger");
    CHECK_ARRAY(value, n, "fmi2SetInteger");
    for (size_t i = 0; i < n; ++i) {
#ifdef FAULT_PROBE
        if (vr[i] == VR_FAULT) {
            if (p->state != ST_INSTANTIATED && p->state != ST_INIT)
                return refuse(p, "fmi2SetInteger", "fixed parameter set after initialization");
            if (value[i] < FAULT_NONE || value[i] > FAULT_GETREAL_ERROR)
                return refuse(p, "fmi2SetInteger", "fault must be 0..7");
            p->fault = value[i];
            continue;
        }
#endif
        return refuse(p, "fmi2SetInteger", "unknown value reference");
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    CHECK_INSTANCE(c);
    (void)vr;
    (void)value;
    return n == 0 ? latched(p, "fmi2GetBoolean") : refuse(p, "fmi2GetBoolean", "no Boolean variables");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    CHECK_INSTANCE(c);
    (void)vr;
    (void)value;
    return n == 0 ? latched(p, "fmi2SetBoolean") : refuse(p, "fmi2SetBoolean", "no Boolean variables");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    CHECK_INSTANCE(c);
    (void)vr;
    (void)value;
    return n == 0 ? latched(p, "fmi2GetString") : refuse(p, "fmi2GetString", "no String variables");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    CHECK_INSTANCE(c);
    (void)vr;
    (void)value;
    return n == 0 ? latched(p, "fmi2SetString") : refuse(p, "fmi2SetString", "no String variables");
}

/* -- unsupported optional capabilities (canGetAndSetFMUstate etc. are false) ----------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    CHECK_INSTANCE(c);
    (void)s;
    return refuse(p, "fmi2GetFMUstate", "not supported");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    CHECK_INSTANCE(c);
    (void)s;
    return refuse(p, "fmi2SetFMUstate", "not supported");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    CHECK_INSTANCE(c);
    (void)s;
    return refuse(p, "fmi2FreeFMUstate", "not supported");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    CHECK_INSTANCE(c);
    (void)s;
    (void)size;
    return refuse(p, "fmi2SerializedFMUstateSize", "not supported");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
    CHECK_INSTANCE(c);
    (void)s;
    (void)b;
    (void)size;
    return refuse(p, "fmi2SerializeFMUstate", "not supported");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) {
    CHECK_INSTANCE(c);
    (void)s;
    (void)b;
    (void)size;
    return refuse(p, "fmi2DeSerializeFMUstate", "not supported");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    CHECK_INSTANCE(c);
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return refuse(p, "fmi2GetDirectionalDerivative", "not supported");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    CHECK_INSTANCE(c);
    (void)vr; (void)n; (void)order; (void)value;
    return refuse(p, "fmi2SetRealInputDerivatives", "not supported (canInterpolateInputs=false)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    CHECK_INSTANCE(c);
    (void)vr; (void)n; (void)order; (void)value;
    return refuse(p, "fmi2GetRealOutputDerivatives", "not supported (maxOutputDerivativeOrder=0)");
}

/* -- co-simulation -------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    CHECK_INSTANCE(c);
    fmi2Status s = latched(p, "fmi2DoStep");
    (void)noSetPrior;
    if (s != fmi2OK) return s;
    if (p->state != ST_STEP) return refuse(p, "fmi2DoStep", "not in step mode (initialization not exited, or terminated)");
    if (!(h >= 0.0)) return refuse(p, "fmi2DoStep", "negative or NaN communication step size");
#ifdef FAULT_PROBE
    if (p->stalled) return fmi2OK; /* FAULT_STALL: claims success, time stays at the stall time */
#endif
    if (fabs(t - p->time) > tolerance(p->time)) {
        char msg[160];
        snprintf(msg, sizeof msg, "currentCommunicationPoint %.17g != FMU time %.17g", t, p->time);
        return refuse(p, "fmi2DoStep", msg);
    }
#ifdef FAULT_PROBE
    if (fault_due(p, t)) {
        char msg[160];
        switch (p->fault) {
        case FAULT_DISCARD:
            say(p, fmi2Discard, "logStatusDiscard",
                "fmi2DoStep: injected fault 1 (Discard) at t=%.17g: step not taken, "
                "the slave asks to terminate", t);
            p->terminated = 1; /* every later step would be discarded too: a retrying master
                                  (e.g. fmpy's simulate_fmu) would loop forever otherwise */
            return fmi2Discard; /* time stays at t: fmi2LastSuccessfulTime reports t */
        case FAULT_ERROR:
            snprintf(msg, sizeof msg, "fmi2DoStep: injected fault 2 (Error) at t=%.17g", t);
            return fail(p, fmi2Error, msg);
        case FAULT_FATAL:
            snprintf(msg, sizeof msg, "fmi2DoStep: injected fault 3 (Fatal) at t=%.17g", t);
            return fail(p, fmi2Fatal, msg);
        case FAULT_STALL:
            p->stalled = 1;
            say(p, fmi2OK, "logAll", "fmi2DoStep: injected fault 6 (stall) at t=%.17g", t);
            return fmi2OK; /* the lie: OK, but the time does not move */
        default: break;   /* 4, 5, 7 are output faults: the step itself succeeds */
        }
    }
#endif
    p->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK_INSTANCE(c);
    return refuse(p, "fmi2CancelStep", "no asynchronous steps");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Status *value) {
    CHECK_INSTANCE(c);
    (void)kind;
    (void)value;
    return refuse(p, "fmi2GetStatus", "no asynchronous steps (fmi2DoStep never returns fmi2Pending)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value) {
    CHECK_INSTANCE(c);
    if (!value) return refuse(p, "fmi2GetRealStatus", "NULL value");
    if (kind != fmi2LastSuccessfulTime) return refuse(p, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime");
    *value = p->time; /* allowed in every state, also after Error/Fatal */
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value) {
    CHECK_INSTANCE(c);
    (void)kind;
    (void)value;
    return refuse(p, "fmi2GetIntegerStatus", "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value) {
    CHECK_INSTANCE(c);
    if (!value) return refuse(p, "fmi2GetBooleanStatus", "NULL value");
    if (kind != fmi2Terminated) return refuse(p, "fmi2GetBooleanStatus", "only fmi2Terminated");
#ifdef FAULT_PROBE
    *value = p->terminated ? fmi2True : fmi2False;
#else
    *value = fmi2False; /* the slave never asks to end the simulation */
#endif
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind, fmi2String *value) {
    CHECK_INSTANCE(c);
    (void)kind;
    (void)value;
    return refuse(p, "fmi2GetStringStatus", "no string status");
}
