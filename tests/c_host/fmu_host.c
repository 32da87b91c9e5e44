/* A minimal FMI 2.0 co-simulation host in C, for testing our FMUs outside Python.
 *
 * usage: fmu_host BINARY.so MODEL_IDENTIFIER_UNUSED GUID RESOURCES_URI STEPS STEP_SIZE VR...
 * Loads the FMU's shared library with dlopen, runs instantiate, setup, init, STEPS doSteps and
 * prints "vr value" for each requested value reference (%.17g), then terminates and frees.
 * Exit status: 0 on success, 2 on a non-OK status (printed), 3 on a loading problem.
 * Declares the few FMI 2.0 types it needs itself (fmi2FunctionTypes.h is not on this machine).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef int fmi2Status;
typedef const char *fmi2String;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, int, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                      fmi2Boolean, fmi2Real);
typedef fmi2Status (*Simple)(fmi2Component);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef void (*FreeInstance)(fmi2Component);
typedef void (*Finalize)(void);

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s status %d] ", name, status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(3);
    }
    return f;
}

#define CHECK(call, what)                                        \
    do {                                                         \
        fmi2Status s_ = (call);                                  \
        if (s_ != 0) {                                           \
            fprintf(stderr, "%s returned status %d\n", what, s_); \
            return 2;                                            \
        }                                                        \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s BINARY MODEL GUID RESOURCES_URI STEPS STEP VR...\n", argv[0]);
        return 3;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 3;
    }
    int steps = atoi(argv[5]);
    double h = atof(argv[6]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

    fmi2Component c = ((Instantiate)sym(lib, "fmi2Instantiate"))("host", 1, argv[3], argv[4],
                                                                  &cb, 0, 1);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate returned NULL\n");
        return 2;
    }
    CHECK(((SetupExperiment)sym(lib, "fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0),
          "fmi2SetupExperiment");
    CHECK(((Simple)sym(lib, "fmi2EnterInitializationMode"))(c), "fmi2EnterInitializationMode");
    CHECK(((Simple)sym(lib, "fmi2ExitInitializationMode"))(c), "fmi2ExitInitializationMode");
    DoStep do_step = (DoStep)sym(lib, "fmi2DoStep");
    for (int k = 0; k < steps; ++k) CHECK(do_step(c, k * h, h, 1), "fmi2DoStep");

    int n = argc - 7;
    fmi2ValueReference *vrs = calloc(n, sizeof *vrs);
    fmi2Real *values = calloc(n, sizeof *values);
    for (int i = 0; i < n; ++i) vrs[i] = (fmi2ValueReference)strtoul(argv[7 + i], NULL, 10);
    CHECK(((GetReal)sym(lib, "fmi2GetReal"))(c, vrs, n, values), "fmi2GetReal");
    for (int i = 0; i < n; ++i) printf("%u %.17g\n", vrs[i], values[i]);

    CHECK(((Simple)sym(lib, "fmi2Terminate"))(c), "fmi2Terminate");
    ((FreeInstance)sym(lib, "fmi2FreeInstance"))(c);
    /* pythonfmu 0.7.0 can abort at exit() in a non-Python host unless the embedded interpreter
       is finalised first (docs/layout.md#f5). */
    Finalize fin = (Finalize)dlsym(lib, "finalizePythonInterpreter");
    if (fin) fin();
    free(vrs);
    free(values);
    fflush(stdout);
    return 0;
}
