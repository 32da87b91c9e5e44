/* A minimal FMI 2.0 co-simulation host in C, for testing our FMUs outside Python.
 *
 * usage: fmu_host STEPS STEP_SIZE BINARY GUID RESOURCES_URI VRS [BINARY GUID RESOURCES_URI VRS]...
 * Each group of four arguments is one instance (the same BINARY twice: two instances of one
 * FMU); VRS is a comma-separated list of value references. Loads each binary with dlopen,
 * instantiates every instance, runs setup and initialisation on each, then STEPS doSteps of
 * all instances in turn, prints "instance vr value" for each requested value reference (%.17g),
 * terminates and frees every instance and dlcloses the libraries, as a host does.
 * Exit status: 0 on success, 2 on a non-OK status or a NULL instance (printed), 3 on a loading
 * problem. Nothing else is called: the FMU itself must see to a clean exit.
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

#define MAX_INSTANCES 8
#define MAX_VRS 256

typedef struct {
    void *lib;
    fmi2Component c;
    fmi2ValueReference vrs[MAX_VRS];
    int n;
} Instance;

int main(int argc, char **argv) {
    if (argc < 7 || (argc - 3) % 4 != 0 || (argc - 3) / 4 > MAX_INSTANCES) {
        fprintf(stderr, "usage: %s STEPS STEP BINARY GUID RESOURCES_URI VRS [...]\n", argv[0]);
        return 3;
    }
    int steps = atoi(argv[1]);
    double h = atof(argv[2]);
    int count = (argc - 3) / 4;
    Instance inst[MAX_INSTANCES] = {0};
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

    for (int i = 0; i < count; ++i) {
        char **a = argv + 3 + 4 * i, name[32];
        inst[i].lib = dlopen(a[0], RTLD_NOW | RTLD_LOCAL);
        if (!inst[i].lib) {
            fprintf(stderr, "dlopen failed: %s\n", dlerror());
            return 3;
        }
        for (char *p = a[3]; *p && inst[i].n < MAX_VRS; ++inst[i].n) {
            inst[i].vrs[inst[i].n] = (fmi2ValueReference)strtoul(p, &p, 10);
            if (*p == ',') ++p;
        }
        snprintf(name, sizeof name, "instance%d", i);
        inst[i].c = ((Instantiate)sym(inst[i].lib, "fmi2Instantiate"))(name, 1, a[1], a[2], &cb,
                                                                        0, 1);
        if (!inst[i].c) {
            fprintf(stderr, "fmi2Instantiate returned NULL\n");
            return 2;
        }
    }
    for (int i = 0; i < count; ++i) {
        void *lib = inst[i].lib;
        CHECK(((SetupExperiment)sym(lib, "fmi2SetupExperiment"))(inst[i].c, 0, 0.0, 0.0, 0, 0.0),
              "fmi2SetupExperiment");
        CHECK(((Simple)sym(lib, "fmi2EnterInitializationMode"))(inst[i].c),
              "fmi2EnterInitializationMode");
        CHECK(((Simple)sym(lib, "fmi2ExitInitializationMode"))(inst[i].c),
              "fmi2ExitInitializationMode");
    }
    for (int k = 0; k < steps; ++k)
        for (int i = 0; i < count; ++i)
            CHECK(((DoStep)sym(inst[i].lib, "fmi2DoStep"))(inst[i].c, k * h, h, 1), "fmi2DoStep");
    for (int i = 0; i < count; ++i) {
        fmi2Real values[MAX_VRS];
        CHECK(((GetReal)sym(inst[i].lib, "fmi2GetReal"))(inst[i].c, inst[i].vrs, inst[i].n,
                                                          values),
              "fmi2GetReal");
        for (int j = 0; j < inst[i].n; ++j) printf("%d %u %.17g\n", i, inst[i].vrs[j], values[j]);
    }
    for (int i = 0; i < count; ++i) {
        CHECK(((Simple)sym(inst[i].lib, "fmi2Terminate"))(inst[i].c), "fmi2Terminate");
        ((FreeInstance)sym(inst[i].lib, "fmi2FreeInstance"))(inst[i].c);
    }
    for (int i = 0; i < count; ++i) dlclose(inst[i].lib);
    fflush(stdout);
    return 0;
}
