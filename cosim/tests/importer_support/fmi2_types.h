/*
 * The FMI 2.0 types the test FMUs need ("default" platform of
 * fmi2TypesPlatform.h; the callback functions of fmi2FunctionTypes.h).
 * compile_c writes this header next to every source it compiles.
 */
#ifndef FMI2_TYPES_H
#define FMI2_TYPES_H

#include <stddef.h>

typedef void *fmi2Component;
typedef int fmi2Status;
typedef unsigned fmi2ValueReference;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*free)(void *);
    void *step_finished;
    void *env;
} callbacks_t;

#endif
