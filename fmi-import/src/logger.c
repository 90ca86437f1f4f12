/* The FMI 2.0 logger callback of hevsim's FMU import.
 *
 * fmi2CallbackLogger is a C variadic function, which stable Rust cannot define. This formats the message with
 * vsnprintf and hands the text to the Rust sink whose address is the first field of the component environment.
 * Only libc is used. */
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void (*hevsim_sink_fn)(void *env, const char *instance, int status, const char *category,
                               const char *message, size_t len);

/* Layout shared with `LogEnv` in instance.rs (#[repr(C)], sink first). */
typedef struct {
    hevsim_sink_fn sink;
} hevsim_log_env;

void hevsim_fmi2_logger(void *env, const char *instance, int status, const char *category,
                        const char *message, ...) {
    char stack[1024];
    char *heap = NULL;
    const char *text = stack;
    size_t len;
    int n;
    va_list ap;

    if (message == NULL) {
        message = "";
    }
    va_start(ap, message);
    n = vsnprintf(stack, sizeof stack, message, ap);
    va_end(ap);
    if (n < 0) {
        /* Formatting failed: pass the format itself. */
        text = message;
        len = strlen(message);
    } else if ((size_t)n < sizeof stack) {
        len = (size_t)n;
    } else {
        heap = (char *)malloc((size_t)n + 1);
        if (heap != NULL) {
            va_start(ap, message);
            vsnprintf(heap, (size_t)n + 1, message, ap);
            va_end(ap);
            text = heap;
            len = (size_t)n;
        } else {
            len = sizeof stack - 1; /* truncated */
        }
    }
    if (env != NULL && ((hevsim_log_env *)env)->sink != NULL) {
        ((hevsim_log_env *)env)->sink(env, instance, status, category, text, len);
    } else {
        /* An FMU that loses its componentEnvironment still gets heard. */
        fprintf(stderr, "[%s] %s: %.*s\n", instance ? instance : "?", category ? category : "",
                (int)len, text);
    }
    free(heap);
}
