/*
 * The FMI 2.0 logger callback for cosim's importer.
 *
 * fmi2CallbackLogger is C-variadic (printf-style), which stable Rust cannot
 * define. This shim formats the message with vsnprintf and hands the text
 * to the Rust sink whose pointer is the first field of the
 * componentEnvironment (cosim::fmi::ffi::LogSink, #[repr(C)]), so the C
 * code needs no link-time reference to a Rust symbol.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*dhn_fmi_sink)(void *env, const char *instance_name, int status,
                             const char *category, const char *message);

/* The head of cosim's LogSink: the sink function comes first. */
struct dhn_fmi_env {
    dhn_fmi_sink sink;
};

void dhn_fmi_logger(void *env, const char *instance_name, int status,
                    const char *category, const char *message, ...)
{
    struct dhn_fmi_env *e = env;
    char small[1024];
    va_list args;
    int n;

    if (e == NULL || e->sink == NULL)
        return;
    if (message == NULL) {
        e->sink(env, instance_name, status, category, "(null message)");
        return;
    }
    va_start(args, message);
    n = vsnprintf(small, sizeof small, message, args);
    va_end(args);
    if (n < 0) {
        e->sink(env, instance_name, status, category, message);
        return;
    }
    if ((size_t)n < sizeof small) {
        e->sink(env, instance_name, status, category, small);
        return;
    }
    {
        char *big = malloc((size_t)n + 1);
        if (big == NULL) {
            e->sink(env, instance_name, status, category, small);
            return;
        }
        va_start(args, message);
        vsnprintf(big, (size_t)n + 1, message, args);
        va_end(args);
        e->sink(env, instance_name, status, category, big);
        free(big);
    }
}
