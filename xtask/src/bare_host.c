/* The floor of hosting the paper's two FMUs (issue 26): per step exactly the calls a
 * Gauss-Seidel master must make, nothing recorded, nothing checked beyond the status. The
 * bench (xtask/src/bench.rs) compiles it with `cc` and passes everything it needs, read from
 * the FMUs' descriptions and the SSP's parameter set, so nothing here is typed twice:
 *
 *   bare_host STEPS STEP STOP PLANT_LIB PLANT_GUID PLANT_URI CTRL_LIB CTRL_GUID CTRL_URI
 *             PLANT_OUT(6) PLANT_IN(2) CTRL_IN(4) CTRL_OUT(10) [r:VR=VALUE | i:VR=VALUE]...
 *
 * (value references comma-separated). It prints the final q1 with 17 significant digits. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The few FMI 2.0 types the calls need, declared from the standard's text. */
typedef void *Comp;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*release)(void *);
    void (*step_finished)(void *, int);
    void *environment;
} Callbacks;
typedef Comp (*InstantiateFn)(const char *, int, const char *, const char *, const Callbacks *,
                              int, int);
typedef int (*SetupFn)(Comp, int, double, double, int, double);
typedef int (*ModeFn)(Comp);
typedef int (*RealsFn)(Comp, const unsigned *, size_t, double *);
typedef int (*IntsFn)(Comp, const unsigned *, size_t, const int *);
typedef int (*StepFn)(Comp, double, double, int);

static void quiet(void *env, const char *name, int status, const char *cat, const char *msg, ...) {
    (void)env, (void)name, (void)status, (void)cat, (void)msg;
}

static void fail(const char *what, const char *detail) {
    fprintf(stderr, "bare_host: %s: %s\n", what, detail);
    exit(1);
}

struct Fmu {
    Comp c;
    RealsFn get, set;
    IntsFn set_int;
    StepFn step;
    ModeFn enter, exit_init;
};

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) fail("missing symbol", name);
    return f;
}

static struct Fmu load(const char *lib_path, const char *name, const char *guid, const char *uri,
                       double stop) {
    static const Callbacks callbacks = {quiet, calloc, free, NULL, NULL};
    void *lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) fail("cannot load", dlerror());
    struct Fmu f;
    f.c = ((InstantiateFn)sym(lib, "fmi2Instantiate"))(name, 1, guid, uri, &callbacks, 0, 0);
    if (!f.c) fail("fmi2Instantiate failed", name);
    f.get = (RealsFn)sym(lib, "fmi2GetReal");
    f.set = (RealsFn)sym(lib, "fmi2SetReal");
    f.set_int = (IntsFn)sym(lib, "fmi2SetInteger");
    f.step = (StepFn)sym(lib, "fmi2DoStep");
    f.enter = (ModeFn)sym(lib, "fmi2EnterInitializationMode");
    f.exit_init = (ModeFn)sym(lib, "fmi2ExitInitializationMode");
    if (((SetupFn)sym(lib, "fmi2SetupExperiment"))(f.c, 0, 0.0, 0.0, 1, stop) > 1)
        fail("fmi2SetupExperiment failed", name);
    return f;
}

/* Exactly `n` comma-separated value references. */
static void vrs(const char *text, unsigned *out, size_t n) {
    char *end;
    for (size_t i = 0; i < n; i++) {
        out[i] = (unsigned)strtoul(text, &end, 10);
        if (end == text || (i + 1 < n ? *end != ',' : *end != '\0')) fail("bad value references", text);
        text = end + 1;
    }
}

static void check(int status, const char *call) {
    if (status > 1) fail(call, "returned an error");
}

int main(int argc, char **argv) {
    if (argc < 14) fail("usage", "see the head of bare_host.c");
    long long steps = atoll(argv[1]);
    double step = strtod(argv[2], NULL), stop = strtod(argv[3], NULL);
    struct Fmu plant = load(argv[4], "plant", argv[5], argv[6], stop);
    struct Fmu ctrl = load(argv[7], "controller", argv[8], argv[9], stop);
    unsigned p_out[6], p_in[2], c_in[4], c_out[10];
    vrs(argv[10], p_out, 6), vrs(argv[11], p_in, 2), vrs(argv[12], c_in, 4), vrs(argv[13], c_out, 10);
    for (int i = 14; i < argc; i++) {
        char kind, *end;
        unsigned vr = (unsigned)strtoul(argv[i] + 2, &end, 10);
        if (strlen(argv[i]) < 4 || argv[i][1] != ':' || *end != '=') fail("bad parameter", argv[i]);
        kind = argv[i][0];
        if (kind == 'r') {
            double x = strtod(end + 1, NULL);
            check(ctrl.set(ctrl.c, &vr, 1, &x), "fmi2SetReal of a parameter");
        } else if (kind == 'i') {
            int k = atoi(end + 1);
            check(ctrl.set_int(ctrl.c, &vr, 1, &k), "fmi2SetInteger of a parameter");
        } else {
            fail("bad parameter", argv[i]);
        }
    }
    double y[6], u[10];
    check(plant.enter(plant.c), "plant fmi2EnterInitializationMode");
    check(ctrl.enter(ctrl.c), "controller fmi2EnterInitializationMode");
    check(plant.get(plant.c, p_out, 4, y), "plant fmi2GetReal");
    check(ctrl.set(ctrl.c, c_in, 4, y), "controller fmi2SetReal");
    check(plant.exit_init(plant.c), "plant fmi2ExitInitializationMode");
    check(ctrl.exit_init(ctrl.c), "controller fmi2ExitInitializationMode");
    for (long long k = 0; k < steps; k++) {
        /* The master's grid: t_k = k h, the last point the stop time itself. */
        double t = (double)k * step;
        double h = (k + 1 == steps ? stop : (double)(k + 1) * step) - t;
        check(plant.get(plant.c, p_out, 6, y), "plant fmi2GetReal");
        check(ctrl.set(ctrl.c, c_in, 4, y), "controller fmi2SetReal");
        check(ctrl.get(ctrl.c, c_out, 10, u), "controller fmi2GetReal");
        check(plant.set(plant.c, p_in, 2, u), "plant fmi2SetReal");
        check(plant.step(plant.c, t, h, 1), "plant fmi2DoStep");
        check(ctrl.step(ctrl.c, t, h, 1), "controller fmi2DoStep");
    }
    check(plant.get(plant.c, p_out, 1, y), "plant fmi2GetReal");
    printf("%.17g\n", y[0]);
    return 0;
}
