/* A minimal FMI 2.0 Co-Simulation FMU that calls the C math library without linking it,
 * as some exporters' binaries do: tests/libm_fmu.rs compiles it without -lm and checks
 * that cosim loads it and that its outputs are libm's values.
 *
 * Outputs at time t: y = tanh(t) (value reference 0), r = sqrt(t) (value reference 1).
 * The FMI types are spelled out (no fmi2 headers in this repository): every handle is a
 * pointer, fmi2Boolean an int, fmi2Real a double, fmi2Status an int enum. */

#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3, FATAL = 4, PENDING = 5 };
enum { MODEL_EXCHANGE = 0, CO_SIMULATION = 1 };

typedef struct {
    double time;
} Instance;

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT int fmi2SetDebugLogging(void *c, int on, size_t n, const char *const categories[]) {
    (void)on;
    (void)categories;
    return c != NULL && n == 0 ? OK : ERROR;
}

EXPORT void *fmi2Instantiate(const char *name, int kind, const char *guid,
                             const char *resources, const void *functions, int visible,
                             int logging) {
    (void)name;
    (void)resources;
    (void)functions;
    (void)visible;
    (void)logging;
    if (kind != CO_SIMULATION || guid == NULL || strcmp(guid, "{no-libm-test}") != 0) {
        return NULL;
    }
    return calloc(1, sizeof(Instance));
}

EXPORT void fmi2FreeInstance(void *c) { free(c); }

EXPORT int fmi2SetupExperiment(void *c, int tolerance_defined, double tolerance, double start,
                               int stop_defined, double stop) {
    (void)tolerance_defined;
    (void)tolerance;
    (void)stop_defined;
    (void)stop;
    if (c == NULL) {
        return ERROR;
    }
    ((Instance *)c)->time = start;
    return OK;
}

EXPORT int fmi2EnterInitializationMode(void *c) { return c != NULL ? OK : ERROR; }
EXPORT int fmi2ExitInitializationMode(void *c) { return c != NULL ? OK : ERROR; }

EXPORT int fmi2Terminate(void *c) { return c != NULL ? OK : ERROR; }

EXPORT int fmi2Reset(void *c) {
    if (c == NULL) {
        return ERROR;
    }
    memset(c, 0, sizeof(Instance));
    return OK;
}

EXPORT int fmi2GetReal(void *c, const unsigned *vr, size_t n, double *value) {
    if (c == NULL) {
        return ERROR;
    }
    double t = ((Instance *)c)->time;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0:
            value[i] = tanh(t);
            break;
        case 1:
            value[i] = sqrt(t);
            break;
        default:
            return ERROR;
        }
    }
    return OK;
}

/* The model has no variables of these types: only an empty request is valid. */
#define NONE_OF_TYPE(name, type)                                                              \
    EXPORT int name(void *c, const unsigned *vr, size_t n, type value) {                      \
        (void)vr;                                                                             \
        (void)value;                                                                          \
        return c != NULL && n == 0 ? OK : ERROR;                                              \
    }
NONE_OF_TYPE(fmi2GetInteger, int *)
NONE_OF_TYPE(fmi2GetBoolean, int *)
NONE_OF_TYPE(fmi2GetString, const char **)
NONE_OF_TYPE(fmi2SetReal, const double *)
NONE_OF_TYPE(fmi2SetInteger, const int *)
NONE_OF_TYPE(fmi2SetBoolean, const int *)
NONE_OF_TYPE(fmi2SetString, const char *const *)

EXPORT int fmi2DoStep(void *c, double t, double h, int no_prior_event) {
    (void)no_prior_event;
    if (c == NULL || h < 0.0) {
        return ERROR;
    }
    ((Instance *)c)->time = t + h;
    return OK;
}

EXPORT int fmi2GetStatus(void *c, int kind, int *value) {
    (void)kind;
    (void)value;
    return c != NULL ? DISCARD : ERROR;
}

EXPORT int fmi2GetRealStatus(void *c, int kind, double *value) {
    if (c == NULL) {
        return ERROR;
    }
    if (kind == 2 /* fmi2LastSuccessfulTime */) {
        *value = ((Instance *)c)->time;
        return OK;
    }
    return DISCARD;
}

EXPORT int fmi2GetIntegerStatus(void *c, int kind, int *value) {
    (void)kind;
    (void)value;
    return c != NULL ? DISCARD : ERROR;
}

EXPORT int fmi2GetBooleanStatus(void *c, int kind, int *value) {
    if (c == NULL) {
        return ERROR;
    }
    if (kind == 3 /* fmi2Terminated */) {
        *value = 0;
        return OK;
    }
    return DISCARD;
}

EXPORT int fmi2GetStringStatus(void *c, int kind, const char **value) {
    (void)kind;
    (void)value;
    return c != NULL ? DISCARD : ERROR;
}
