/* A test-only FMI 1.0 Model Exchange FMU, `Decay`: one state x with x' = -k x, x(0) = 1, so
 * x(t) = exp(-k t). fmiGetDerivatives returns fmiError (logging why) once the time it is
 * asked at reaches the parameter fail_at, so a host's error can be checked for the call and
 * the time; compiled with -DLEAVE_OUT_EVENT_UPDATE it does not export fmiEventUpdate, so a
 * host's refusal of a missing function can be checked. Calls out of FMI 1.0's order are
 * refused with fmiError. */

#include <stddef.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmiComponent;
typedef unsigned int fmiValueReference;
typedef double fmiReal;
typedef int fmiInteger;
typedef char fmiBoolean;
typedef const char *fmiString;
typedef enum { fmiOK, fmiWarning, fmiDiscard, fmiError, fmiFatal } fmiStatus;

typedef void (*fmiCallbackLogger)(fmiComponent c, fmiString instanceName, fmiStatus status,
                                  fmiString category, fmiString message, ...);
typedef struct {
    fmiCallbackLogger logger;
    void *(*allocateMemory)(size_t nobj, size_t size);
    void (*freeMemory)(void *obj);
} fmiCallbackFunctions;

typedef struct {
    fmiBoolean iterationConverged;
    fmiBoolean stateValueReferencesChanged;
    fmiBoolean stateValuesChanged;
    fmiBoolean terminateSimulation;
    fmiBoolean upcomingTimeEvent;
    fmiReal nextEventTime;
} fmiEventInfo;

#define EXPORT __attribute__((visibility("default")))
#define F(name) Decay_##name

enum { VR_X, VR_DER_X, VR_K, VR_FAIL_AT };

typedef struct {
    fmiCallbackFunctions cb;
    char name[64];
    int initialized;
    fmiReal time, x, k, fail_at;
} Model;

static fmiStatus refuse(Model *m, const char *why) {
    m->cb.logger(m, m->name, fmiError, "error", "%s", why);
    return fmiError;
}

EXPORT const char *F(fmiGetModelTypesPlatform)(void) { return "standard32"; }
EXPORT const char *F(fmiGetVersion)(void) { return "1.0"; }

EXPORT fmiComponent F(fmiInstantiateModel)(fmiString instanceName, fmiString GUID,
                                           fmiCallbackFunctions functions, fmiBoolean loggingOn) {
    (void)loggingOn;
    if (strcmp(GUID, "{decay-fmi1-me}") != 0) return NULL;
    Model *m = functions.allocateMemory(1, sizeof(Model));
    if (!m) return NULL;
    m->cb = functions;
    strncpy(m->name, instanceName, sizeof m->name - 1);
    m->x = 1.0;
    m->k = 1.0;
    m->fail_at = 1e300;
    return m;
}

EXPORT void F(fmiFreeModelInstance)(fmiComponent c) {
    Model *m = c;
    m->cb.freeMemory(m);
}

EXPORT fmiStatus F(fmiSetDebugLogging)(fmiComponent c, fmiBoolean on) { (void)c; (void)on; return fmiOK; }

EXPORT fmiStatus F(fmiSetTime)(fmiComponent c, fmiReal time) {
    ((Model *)c)->time = time;
    return fmiOK;
}

EXPORT fmiStatus F(fmiSetContinuousStates)(fmiComponent c, const fmiReal x[], size_t nx) {
    Model *m = c;
    if (nx != 1) return refuse(m, "fmiSetContinuousStates: nx is not 1");
    m->x = x[0];
    return fmiOK;
}

EXPORT fmiStatus F(fmiCompletedIntegratorStep)(fmiComponent c, fmiBoolean *callEventUpdate) {
    Model *m = c;
    if (!m->initialized) return refuse(m, "fmiCompletedIntegratorStep before fmiInitialize");
    *callEventUpdate = 0;
    return fmiOK;
}

EXPORT fmiStatus F(fmiSetReal)(fmiComponent c, const fmiValueReference vr[], size_t nvr,
                               const fmiReal value[]) {
    Model *m = c;
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_K:
            if (m->initialized) return refuse(m, "k set after fmiInitialize");
            m->k = value[i];
            break;
        case VR_FAIL_AT: m->fail_at = value[i]; break;
        case VR_X: m->x = value[i]; break;
        default: return refuse(m, "fmiSetReal: no such variable");
        }
    }
    return fmiOK;
}

EXPORT fmiStatus F(fmiSetInteger)(fmiComponent c, const fmiValueReference vr[], size_t nvr,
                                  const fmiInteger value[]) {
    (void)vr; (void)value;
    return nvr ? refuse(c, "fmiSetInteger: no integers") : fmiOK;
}

EXPORT fmiStatus F(fmiSetBoolean)(fmiComponent c, const fmiValueReference vr[], size_t nvr,
                                  const fmiBoolean value[]) {
    (void)vr; (void)value;
    return nvr ? refuse(c, "fmiSetBoolean: no booleans") : fmiOK;
}

EXPORT fmiStatus F(fmiSetString)(fmiComponent c, const fmiValueReference vr[], size_t nvr,
                                 const fmiString value[]) {
    (void)vr; (void)value;
    return nvr ? refuse(c, "fmiSetString: no strings") : fmiOK;
}

EXPORT fmiStatus F(fmiInitialize)(fmiComponent c, fmiBoolean toleranceControlled,
                                  fmiReal relativeTolerance, fmiEventInfo *eventInfo) {
    Model *m = c;
    (void)toleranceControlled; (void)relativeTolerance;
    if (m->initialized) return refuse(m, "fmiInitialize called twice");
    m->initialized = 1;
    memset(eventInfo, 0, sizeof *eventInfo);
    eventInfo->iterationConverged = 1;
    return fmiOK;
}

EXPORT fmiStatus F(fmiGetDerivatives)(fmiComponent c, fmiReal derivatives[], size_t nx) {
    Model *m = c;
    if (!m->initialized) return refuse(m, "fmiGetDerivatives before fmiInitialize");
    if (nx != 1) return refuse(m, "fmiGetDerivatives: nx is not 1");
    if (m->time >= m->fail_at) return refuse(m, "the decay cannot be computed past fail_at");
    derivatives[0] = -m->k * m->x;
    return fmiOK;
}

EXPORT fmiStatus F(fmiGetEventIndicators)(fmiComponent c, fmiReal eventIndicators[], size_t ni) {
    (void)eventIndicators;
    return ni ? refuse(c, "fmiGetEventIndicators: no indicators") : fmiOK;
}

EXPORT fmiStatus F(fmiGetReal)(fmiComponent c, const fmiValueReference vr[], size_t nvr,
                               fmiReal value[]) {
    Model *m = c;
    if (!m->initialized) return refuse(m, "fmiGetReal before fmiInitialize");
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_X: value[i] = m->x; break;
        case VR_DER_X: value[i] = -m->k * m->x; break;
        case VR_K: value[i] = m->k; break;
        case VR_FAIL_AT: value[i] = m->fail_at; break;
        default: return refuse(m, "fmiGetReal: no such variable");
        }
    }
    return fmiOK;
}

EXPORT fmiStatus F(fmiGetInteger)(fmiComponent c, const fmiValueReference vr[], size_t nvr,
                                  fmiInteger value[]) {
    (void)vr; (void)value;
    return nvr ? refuse(c, "fmiGetInteger: no integers") : fmiOK;
}

EXPORT fmiStatus F(fmiGetBoolean)(fmiComponent c, const fmiValueReference vr[], size_t nvr,
                                  fmiBoolean value[]) {
    (void)vr; (void)value;
    return nvr ? refuse(c, "fmiGetBoolean: no booleans") : fmiOK;
}

EXPORT fmiStatus F(fmiGetString)(fmiComponent c, const fmiValueReference vr[], size_t nvr,
                                 fmiString value[]) {
    (void)vr; (void)value;
    return nvr ? refuse(c, "fmiGetString: no strings") : fmiOK;
}

#ifndef LEAVE_OUT_EVENT_UPDATE
EXPORT fmiStatus F(fmiEventUpdate)(fmiComponent c, fmiBoolean intermediateResults,
                                   fmiEventInfo *eventInfo) {
    (void)c; (void)intermediateResults;
    memset(eventInfo, 0, sizeof *eventInfo);
    eventInfo->iterationConverged = 1;
    return fmiOK;
}
#endif

EXPORT fmiStatus F(fmiGetContinuousStates)(fmiComponent c, fmiReal states[], size_t nx) {
    Model *m = c;
    if (nx != 1) return refuse(m, "fmiGetContinuousStates: nx is not 1");
    states[0] = m->x;
    return fmiOK;
}

EXPORT fmiStatus F(fmiGetNominalContinuousStates)(fmiComponent c, fmiReal x_nominal[], size_t nx) {
    Model *m = c;
    if (nx != 1) return refuse(m, "fmiGetNominalContinuousStates: nx is not 1");
    x_nominal[0] = 1.0;
    return fmiOK;
}

EXPORT fmiStatus F(fmiGetStateValueReferences)(fmiComponent c, fmiValueReference vrx[], size_t nx) {
    (void)c;
    if (nx == 1) vrx[0] = VR_X;
    return fmiOK;
}

EXPORT fmiStatus F(fmiTerminate)(fmiComponent c) {
    Model *m = c;
    if (!m->initialized) return refuse(m, "fmiTerminate before fmiInitialize");
    return fmiOK;
}
