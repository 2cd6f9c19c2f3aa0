/*
 * The fmiCallbackLogger the master hands to every FMI 1.0 instance.
 *
 * FMI 1.0's logger has no environment pointer: its first argument is the fmiComponent the
 * FMU's fmiInstantiateSlave returned (or will return, for messages logged during it). So
 * this shim passes that component on, and the Rust side (importer/fmi1/logger.rs) finds the
 * instance's sink by it, or by the instance name. It formats as the FMI 2.0 shim in
 * logger.c does: short messages on the stack, longer ones measured and formatted on the
 * heap, truncated (ending in TRUNCATED_MARKER) only if that allocation fails; a NULL
 * message is passed on as NULL without touching the variadic arguments.
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define STACK_BUFFER_SIZE 512
#define TRUNCATED_MARKER "... [truncated]"

/* Defined in Rust (importer/fmi1/logger.rs). */
void cosim_fmi1_deliver_log(void *component, const char *instance_name, int status,
                            const char *category, const char *message);

void cosim_fmi1_logger(void *component, const char *instance_name, int status,
                       const char *category, const char *message, ...) {
    char stack_buffer[STACK_BUFFER_SIZE];
    va_list args;
    int needed;
    size_t size;
    char *heap_buffer;

    if (message == NULL) {
        cosim_fmi1_deliver_log(component, instance_name, status, category, NULL);
        return;
    }

    va_start(args, message);
    needed = vsnprintf(stack_buffer, sizeof stack_buffer, message, args);
    va_end(args);
    if (needed < 0) {
        /* An encoding error: the raw format string still says something. */
        cosim_fmi1_deliver_log(component, instance_name, status, category, message);
        return;
    }
    if ((size_t)needed < sizeof stack_buffer) {
        cosim_fmi1_deliver_log(component, instance_name, status, category, stack_buffer);
        return;
    }

    size = (size_t)needed + 1;
    heap_buffer = malloc(size);
    if (heap_buffer == NULL) {
        size_t marker = sizeof TRUNCATED_MARKER; /* includes the NUL */
        memcpy(stack_buffer + sizeof stack_buffer - marker, TRUNCATED_MARKER, marker);
        cosim_fmi1_deliver_log(component, instance_name, status, category, stack_buffer);
        return;
    }
    va_start(args, message);
    vsnprintf(heap_buffer, size, message, args);
    va_end(args);
    cosim_fmi1_deliver_log(component, instance_name, status, category, heap_buffer);
    free(heap_buffer);
}
