/*
 * Minimal FMI 2.0 co-simulation master in C, used by tests/test_fmu_masters.py to show that the
 * OnboardRotor FMU runs outside any Python host process.
 *
 * Build:  gcc -O1 -o host host.c -ldl
 * Run:    LD_PRELOAD=<libpython3.11.so.1.0> PYTHONPATH=<venv>/lib/python3.11/site-packages \
 *           ./host <unzipped-fmu-dir> <modelIdentifier> <guid> <plan-file>
 *
 * Plan file (whitespace separated, numbers written with 17 significant digits so they round-trip):
 *   n_in n_out n_steps t0 h
 *   <n_in input value references> <n_out output value references>
 *   n_steps rows of n_in input values (row k is set before the step from t0 + k*h)
 * Output on stdout: one line per communication point, "<status> <t> <y_1> ... <y_nout>", the first at t0
 * after initialization (status -1). Log messages go to stderr as "LOG <status> <category> <message>".
 * The exit status is 0 when every call returned fmi2OK.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The FMI 2.0 types this host needs (ABI of fmi2TypesPlatform.h / fmi2FunctionTypes.h). */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*InstantiateT)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                      const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupT)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*ComponentT)(fmi2Component);
typedef void (*FreeT)(fmi2Component);
typedef fmi2Status (*RealsT)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetRealsT)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*DoStepT)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*FinalizeT)(void);

static int n_log_errors = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)name;
    if (status >= fmi2Error) n_log_errors++;
    fprintf(stderr, "LOG %d %s %s\n", (int)status, category ? category : "-", message ? message : "");
}

static void *sym(void *lib, const char *name)
{
    void *p = dlsym(lib, name);
    if (!p) {
        fprintf(stderr, "missing symbol %s: %s\n", name, dlerror());
        exit(2);
    }
    return p;
}

#define CHECK(call)                                                        \
    do {                                                                   \
        fmi2Status s_ = (call);                                            \
        if (s_ != fmi2OK) {                                                \
            fprintf(stderr, "%s returned status %d\n", #call, (int)s_);    \
            failures++;                                                    \
            if (s_ >= fmi2Error) goto done;                                \
        }                                                                  \
    } while (0)

int main(int argc, char **argv)
{
    if (argc != 5) {
        fprintf(stderr, "usage: %s <unzipped-fmu-dir> <modelIdentifier> <guid> <plan-file>\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);

    FILE *plan = fopen(argv[4], "r");
    int n_in, n_out, n_steps;
    double t0, h;
    if (!plan || fscanf(plan, "%d %d %d %lf %lf", &n_in, &n_out, &n_steps, &t0, &h) != 5) {
        fprintf(stderr, "cannot read plan header from %s\n", argv[4]);
        return 2;
    }
    fmi2ValueReference *vin = calloc(n_in, sizeof *vin), *vout = calloc(n_out, sizeof *vout);
    double *u = calloc((size_t)n_in * n_steps, sizeof *u), *y = calloc(n_out, sizeof *y);
    for (int i = 0; i < n_in; i++) fscanf(plan, "%u", &vin[i]);
    for (int i = 0; i < n_out; i++) fscanf(plan, "%u", &vout[i]);
    for (long i = 0; i < (long)n_in * n_steps; i++) {
        if (fscanf(plan, "%lf", &u[i]) != 1) {
            fprintf(stderr, "plan file too short\n");
            return 2;
        }
    }
    fclose(plan);

    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen %s failed: %s\n", path, dlerror());
        return 2;
    }
    InstantiateT instantiate = (InstantiateT)sym(lib, "fmi2Instantiate");
    SetupT setup = (SetupT)sym(lib, "fmi2SetupExperiment");
    ComponentT enter = (ComponentT)sym(lib, "fmi2EnterInitializationMode");
    ComponentT exit_init = (ComponentT)sym(lib, "fmi2ExitInitializationMode");
    ComponentT terminate = (ComponentT)sym(lib, "fmi2Terminate");
    FreeT free_instance = (FreeT)sym(lib, "fmi2FreeInstance");
    SetRealsT set_real = (SetRealsT)sym(lib, "fmi2SetReal");
    RealsT get_real = (RealsT)sym(lib, "fmi2GetReal");
    DoStepT do_step = (DoStepT)sym(lib, "fmi2DoStep");
    FinalizeT finalize_python = (FinalizeT)dlsym(lib, "finalizePythonInterpreter");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    int failures = 0;
    fmi2Component c = instantiate("c_host", fmi2CoSimulation, guid, uri, &cb, 0, 1);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate returned NULL\n");
        return 3;
    }
    CHECK(setup(c, 0, 0.0, t0, 0, 0.0));
    CHECK(set_real(c, vin, n_in, u)); /* inputs at t0 are known before initialization */
    CHECK(enter(c));
    CHECK(exit_init(c));
    CHECK(get_real(c, vout, n_out, y));
    printf("-1 %.17g", t0);
    for (int j = 0; j < n_out; j++) printf(" %.17g", y[j]);
    printf("\n");
    for (int k = 0; k < n_steps; k++) {
        double t = t0 + k * h; /* time from an integer step counter, as the Python reference does */
        CHECK(set_real(c, vin, n_in, u + (long)k * n_in));
        fmi2Status s = do_step(c, t, h, 1);
        if (s != fmi2OK) failures++;
        CHECK(get_real(c, vout, n_out, y));
        printf("%d %.17g", (int)s, t0 + (k + 1) * h);
        for (int j = 0; j < n_out; j++) printf(" %.17g", y[j]);
        printf("\n");
        if (s >= fmi2Discard) break;
    }
    CHECK(terminate(c));
done:
    free_instance(c);
    /* Kept for FMUs with pythonfmu's binary (its destructor could abort at exit with numpy loaded); the
       project's FMI layer exports it as a no-op and never finalizes Python. */
    if (finalize_python) finalize_python();
    fflush(stdout);
    free(vin);
    free(vout);
    free(u);
    free(y);
    return (failures || n_log_errors) ? 1 : 0;
}
