/* c_host: a minimal non-Python FMI 2.0 co-simulation host, for loading the project's pythonfmu
 * FMUs (or any ocean probe) from plain C.
 *
 *   c_host LIBPYTHON UNZIPDIR MODEL_ID GUID STEP NSTEPS VR_X VR_Z VR_FX VR_FZ X Z [VR=VALUE ...]
 *
 * LIBPYTHON: path of libpython3.X.so, dlopen()ed with RTLD_GLOBAL *before* the FMU so that the
 *            FMU's unresolved Py* symbols (pythonfmu binaries do not link libpython) resolve;
 *            "-" skips it (then the FMU's dlopen fails unless libpython is already global, e.g.
 *            through LD_PRELOAD).
 * UNZIPDIR:  the extracted FMU; binaries/linux64/MODEL_ID.so is loaded, resources/ is passed as
 *            fmuResourceLocation (file:// URI).
 * VR=VALUE:  Real parameters set in initialization mode.
 *
 * Runs: instantiate, setupExperiment(0), enter init, set parameters and X, Z, exit init, then
 * NSTEPS times doStep(t, STEP); after each step sets X, Z again and prints
 *   "t fx fz" with %.17g, one line per communication point, starting with t = 0.
 * Exit status: 0 success, 2 usage, 3 dlopen/dlsym failure, 4 an FMI call failed.
 * C_HOST_SKIP_FINALIZE=1 in the environment: exit without the finalizePythonInterpreter
 * work-around below, as a host that knows nothing of pythonfmu does.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_minimal.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s (status %d): ", category ? category : "", name ? name : "", (int)status);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

#define LOAD(var, type, name)                                                  \
    type var = (type)dlsym(fmu, name);                                         \
    if (!var) {                                                                \
        fprintf(stderr, "c_host: dlsym(%s): %s\n", name, dlerror());           \
        return 3;                                                              \
    }

/* on Discard/Error the instance is freed (allowed by FMI 2.0); after Fatal it is never called again */
#define CALL(expr, what)                                                       \
    do {                                                                       \
        fmi2Status st_ = (expr);                                               \
        if (st_ > fmi2Warning) {                                               \
            fprintf(stderr, "c_host: %s returned status %d\n", what, (int)st_); \
            if (st_ != fmi2Fatal) free_instance(c);                            \
            return 4;                                                          \
        }                                                                      \
    } while (0)

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef void (*FreeInstance)(fmi2Component);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Simple)(fmi2Component);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

int main(int argc, char **argv) {
    char path[4096], uri[4096];
    void *fmu;
    fmi2ValueReference in_vr[2], out_vr[2];
    fmi2Real in[2], out[2], step, t = 0.0;
    long nsteps;
    if (argc < 13) {
        fprintf(stderr, "usage: %s LIBPYTHON UNZIPDIR MODEL_ID GUID STEP NSTEPS VR_X VR_Z VR_FX VR_FZ X Z [VR=VALUE ...]\n",
                argv[0]);
        return 2;
    }
    if (strcmp(argv[1], "-") != 0 && !dlopen(argv[1], RTLD_NOW | RTLD_GLOBAL)) {
        fprintf(stderr, "c_host: dlopen(%s): %s\n", argv[1], dlerror());
        return 3;
    }
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[2], argv[3]);
    fmu = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!fmu) {
        fprintf(stderr, "c_host: dlopen(%s): %s\n", path, dlerror());
        return 3;
    }
    snprintf(uri, sizeof uri, "file://%s/resources", argv[2]);
    step = strtod(argv[5], NULL);
    nsteps = strtol(argv[6], NULL, 10);
    in_vr[0] = (fmi2ValueReference)strtoul(argv[7], NULL, 10);
    in_vr[1] = (fmi2ValueReference)strtoul(argv[8], NULL, 10);
    out_vr[0] = (fmi2ValueReference)strtoul(argv[9], NULL, 10);
    out_vr[1] = (fmi2ValueReference)strtoul(argv[10], NULL, 10);
    in[0] = strtod(argv[11], NULL);
    in[1] = strtod(argv[12], NULL);

    LOAD(instantiate, Instantiate, "fmi2Instantiate");
    LOAD(free_instance, FreeInstance, "fmi2FreeInstance");
    LOAD(setup, SetupExperiment, "fmi2SetupExperiment");
    LOAD(enter_init, Simple, "fmi2EnterInitializationMode");
    LOAD(exit_init, Simple, "fmi2ExitInitializationMode");
    LOAD(terminate, Simple, "fmi2Terminate");
    LOAD(set_real, SetReal, "fmi2SetReal");
    LOAD(get_real, GetReal, "fmi2GetReal");
    LOAD(do_step, DoStep, "fmi2DoStep");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", fmi2CoSimulation, argv[4], uri, &cb, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "c_host: fmi2Instantiate returned NULL\n");
        return 4;
    }
    CALL(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    CALL(enter_init(c), "fmi2EnterInitializationMode");
    for (int i = 13; i < argc; ++i) {
        char *eq = strchr(argv[i], '=');
        fmi2ValueReference vr;
        fmi2Real value;
        if (!eq) {
            fprintf(stderr, "c_host: parameter %s is not VR=VALUE\n", argv[i]);
            return 2;
        }
        vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        value = strtod(eq + 1, NULL);
        CALL(set_real(c, &vr, 1, &value), "fmi2SetReal (parameter)");
    }
    CALL(set_real(c, in_vr, 2, in), "fmi2SetReal (inputs)");
    CALL(exit_init(c), "fmi2ExitInitializationMode");
    for (long n = 0;; ++n) {
        CALL(set_real(c, in_vr, 2, in), "fmi2SetReal");
        CALL(get_real(c, out_vr, 2, out), "fmi2GetReal");
        printf("%.17g %.17g %.17g\n", t, out[0], out[1]);
        if (n == nsteps) break;
        CALL(do_step(c, t, step, fmi2True), "fmi2DoStep");
        t = (double)(n + 1) * step;
    }
    fflush(stdout);
    CALL(terminate(c), "fmi2Terminate");
    free_instance(c);
    /* pythonfmu 0.7's library keeps its interpreter state in a static shared_ptr that two exit
       handlers release: the second one touches freed memory (docs/foreign_fmus.md). Releasing it
       here, once, through the library's own exported finalizePythonInterpreter, leaves both
       handlers nothing to do. Absent in FMUs not made by pythonfmu. */
    const char *skip = getenv("C_HOST_SKIP_FINALIZE");
    void (*finalize)(void) = (void (*)(void))dlsym(fmu, "finalizePythonInterpreter");
    if (finalize && !(skip && strcmp(skip, "1") == 0))
        finalize();
    return 0;
}
