/*
 * A test-only FMI 1.0 Co-Simulation slave (modelIdentifier Trace) that logs every call it
 * gets, with its arguments, through the host's logger, so that a test can read the call
 * sequence a host makes. It holds a host to FMI 1.0's order: the parameter p may only be set
 * before fmiInitializeSlave, and nothing may be read or stepped before it. y = p * u.
 * With p = 13, fmiDoStep gets only half way (fmiDiscard, fmiLastSuccessfulTime = t + h/2);
 * with p = 14 it discards and names a last successful time before the step.
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>

typedef void *fmiComponent;
typedef unsigned int fmiValueReference;
typedef double fmiReal;
typedef int fmiInteger;
typedef char fmiBoolean;
typedef const char *fmiString;
typedef enum { fmiOK, fmiWarning, fmiDiscard, fmiError, fmiFatal, fmiPending } fmiStatus;
typedef enum { fmiDoStepStatus, fmiPendingStatus, fmiLastSuccessfulTime } fmiStatusKind;
typedef struct {
    void (*logger)(fmiComponent, fmiString, fmiStatus, fmiString, fmiString, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmiComponent, fmiStatus);
} fmiCallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    fmiCallbackFunctions functions;
    char name[64];
    int initialized;
    double p, u, last_successful;
} Trace;

static fmiStatus say(Trace *t, fmiStatus status, const char *format, ...) {
    char text[512];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    t->functions.logger(t, t->name, status, "trace", "%s", text);
    return status;
}

EXPORT const char *Trace_fmiGetTypesPlatform(void) { return "standard32"; }
EXPORT const char *Trace_fmiGetVersion(void) { return "1.0"; }

EXPORT fmiComponent Trace_fmiInstantiateSlave(fmiString name, fmiString guid, fmiString location,
                                              fmiString mime, fmiReal timeout, fmiBoolean visible,
                                              fmiBoolean interactive,
                                              fmiCallbackFunctions functions,
                                              fmiBoolean loggingOn) {
    Trace *t = functions.allocateMemory(1, sizeof *t);
    if (t == NULL) return NULL;
    t->functions = functions;
    snprintf(t->name, sizeof t->name, "%s", name);
    t->p = 1;
    say(t, fmiOK, "fmiInstantiateSlave %s %s %s %s %g %d %d %d", name, guid, location, mime,
        timeout, visible, interactive, loggingOn);
    return t;
}

EXPORT fmiStatus Trace_fmiInitializeSlave(fmiComponent c, fmiReal tStart, fmiBoolean stopDefined,
                                          fmiReal tStop) {
    Trace *t = c;
    if (t->initialized) return say(t, fmiError, "fmiInitializeSlave twice");
    t->initialized = 1;
    return say(t, fmiOK, "fmiInitializeSlave %g %d %g", tStart, stopDefined, tStop);
}

EXPORT fmiStatus Trace_fmiSetReal(fmiComponent c, const fmiValueReference vr[], size_t n,
                                  const fmiReal value[]) {
    Trace *t = c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 0) {
            if (t->initialized) return say(t, fmiError, "p set after fmiInitializeSlave");
            t->p = value[i];
        } else if (vr[i] == 1) {
            t->u = value[i];
        } else {
            return say(t, fmiError, "fmiSetReal of value reference %u", vr[i]);
        }
        say(t, fmiOK, "fmiSetReal %u=%g", vr[i], value[i]);
    }
    return fmiOK;
}

EXPORT fmiStatus Trace_fmiGetReal(fmiComponent c, const fmiValueReference vr[], size_t n,
                                  fmiReal value[]) {
    Trace *t = c;
    size_t i;
    if (!t->initialized) return say(t, fmiError, "fmiGetReal before fmiInitializeSlave");
    for (i = 0; i < n; i++) {
        value[i] = vr[i] == 0 ? t->p : vr[i] == 1 ? t->u : t->p * t->u;
    }
    return say(t, fmiOK, "fmiGetReal");
}

EXPORT fmiStatus Trace_fmiDoStep(fmiComponent c, fmiReal time, fmiReal h, fmiBoolean newStep) {
    Trace *t = c;
    if (!t->initialized) return say(t, fmiError, "fmiDoStep before fmiInitializeSlave");
    say(t, fmiOK, "fmiDoStep %g %g %d", time, h, newStep);
    if (t->p == 13) {
        t->last_successful = time + h / 2;
        return say(t, fmiDiscard, "only half way");
    }
    if (t->p == 14) {
        t->last_successful = time - 1;
        return say(t, fmiDiscard, "nowhere in the step");
    }
    return fmiOK;
}

EXPORT fmiStatus Trace_fmiGetRealStatus(fmiComponent c, fmiStatusKind kind, fmiReal *value) {
    Trace *t = c;
    if (kind != fmiLastSuccessfulTime) return fmiDiscard;
    *value = t->last_successful;
    return say(t, fmiOK, "fmiGetRealStatus %d", kind);
}

EXPORT fmiStatus Trace_fmiTerminateSlave(fmiComponent c) {
    return say(c, fmiOK, "fmiTerminateSlave");
}

EXPORT fmiStatus Trace_fmiResetSlave(fmiComponent c) {
    ((Trace *)c)->initialized = 0;
    return say(c, fmiOK, "fmiResetSlave");
}

EXPORT void Trace_fmiFreeSlaveInstance(fmiComponent c) {
    Trace *t = c;
    say(t, fmiOK, "fmiFreeSlaveInstance");
    t->functions.freeMemory(t);
}

EXPORT fmiStatus Trace_fmiSetDebugLogging(fmiComponent c, fmiBoolean on) {
    (void)c;
    (void)on;
    return fmiOK;
}

#define UNUSED_ACCESSORS(type)                                                                    \
    EXPORT fmiStatus Trace_fmiGet##type(fmiComponent c, const fmiValueReference vr[], size_t n,    \
                                        void *value) {                                            \
        (void)vr;                                                                                 \
        (void)value;                                                                              \
        return n == 0 ? fmiOK : say(c, fmiError, "fmiGet" #type);                                 \
    }                                                                                             \
    EXPORT fmiStatus Trace_fmiSet##type(fmiComponent c, const fmiValueReference vr[], size_t n,    \
                                        const void *value) {                                      \
        (void)vr;                                                                                 \
        (void)value;                                                                              \
        return n == 0 ? fmiOK : say(c, fmiError, "fmiSet" #type);                                 \
    }

UNUSED_ACCESSORS(Integer)
UNUSED_ACCESSORS(Boolean)
UNUSED_ACCESSORS(String)
