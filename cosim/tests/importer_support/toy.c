/*
 * A tiny FMI 2.0 Co-Simulation FMU in C, written for the importer tests:
 * an integrator x' = u with a step counter. It logs through the importer's
 * variadic logger with printf arguments, returns fmi2Warning for a negative
 * input and fmi2Error from the step number `fail_at`, and allocates its
 * instance with the importer's allocateMemory.
 *
 * Value references: 0 u (Real input), 1 x (Real output; 5 is an alias),
 * 2 steps (Integer output), 3 fail_at (Integer parameter, 0: never),
 * 4 positive (Boolean output: x > 0).
 */
#include <string.h>

#include "fmi2_types.h"

typedef struct {
    callbacks_t cb;
    char name[64];
    double u, x;
    int steps, fail_at, initialized;
} toy_t;

#define LOG(t, status, cat, ...) (t)->cb.logger((t)->cb.env, (t)->name, status, cat, __VA_ARGS__)

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *resources,
                              const callbacks_t *cb, int visible, int logging_on)
{
    toy_t *t;
    (void)resources; (void)visible; (void)logging_on;
    if (cb == NULL || cb->logger == NULL || cb->allocate == NULL)
        return NULL;
    if (type != 1 || strcmp(guid, "{toy-guid}") != 0 || strcmp(name, "refuse") == 0) {
        cb->logger(cb->env, name, 3, "logStatusError",
                   "cannot instantiate %s: type %d, GUID %s", name, type, guid);
        return NULL;
    }
    t = cb->allocate(1, sizeof *t);
    t->cb = *cb;
    strncpy(t->name, name, sizeof t->name - 1);
    return t;
}

void fmi2FreeInstance(fmi2Component c) { toy_t *t = c; t->cb.free(t); }
fmi2Status fmi2SetDebugLogging(fmi2Component c, int on, size_t n, const char *const *cats)
{ (void)c; (void)on; (void)n; (void)cats; return 0; }
fmi2Status fmi2SetupExperiment(fmi2Component c, int td, double tol, double t0, int sd, double t1)
{ (void)c; (void)td; (void)tol; (void)t0; (void)sd; (void)t1; return 0; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((toy_t *)c)->initialized = 1; return 0; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return 0; }
fmi2Status fmi2Terminate(fmi2Component c)
{
    toy_t *t = c;
    LOG(t, 0, "logEvents", "terminated after %d steps", t->steps);
    return 0;
}
fmi2Status fmi2Reset(fmi2Component c) { toy_t *t = c; t->x = 0; t->steps = 0; return 0; }

static fmi2Status unknown(toy_t *t, const char *f, unsigned vr)
{
    LOG(t, 3, "logStatusError", "%s: unknown value reference %u", f, vr);
    return 3;
}

fmi2Status fmi2GetReal(fmi2Component c, const unsigned *vr, size_t n, double *v)
{
    toy_t *t = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = t->u;
        else if (vr[i] == 1 || vr[i] == 5) v[i] = t->x;
        else return unknown(t, "fmi2GetReal", vr[i]);
    }
    return 0;
}
fmi2Status fmi2SetReal(fmi2Component c, const unsigned *vr, size_t n, const double *v)
{
    toy_t *t = c;
    fmi2Status status = 0;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return unknown(t, "fmi2SetReal", vr[i]);
        if (v[i] < 0) {
            LOG(t, 1, "logStatusWarning", "u = %g is negative; the integral decreases", v[i]);
            status = 1;
        }
        t->u = v[i];
    }
    return status;
}
fmi2Status fmi2GetInteger(fmi2Component c, const unsigned *vr, size_t n, int *v)
{
    toy_t *t = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 2) v[i] = t->steps;
        else if (vr[i] == 3) v[i] = t->fail_at;
        else return unknown(t, "fmi2GetInteger", vr[i]);
    }
    return 0;
}
fmi2Status fmi2SetInteger(fmi2Component c, const unsigned *vr, size_t n, const int *v)
{
    toy_t *t = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 3) return unknown(t, "fmi2SetInteger", vr[i]);
        t->fail_at = v[i];
    }
    return 0;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const unsigned *vr, size_t n, int *v)
{
    toy_t *t = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 4) return unknown(t, "fmi2GetBoolean", vr[i]);
        v[i] = t->x > 0;
    }
    return 0;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const unsigned *vr, size_t n, const int *v)
{ (void)v; return n ? unknown(c, "fmi2SetBoolean", vr[0]) : 0; }
fmi2Status fmi2GetString(fmi2Component c, const unsigned *vr, size_t n, const char **v)
{ (void)v; return n ? unknown(c, "fmi2GetString", vr[0]) : 0; }
fmi2Status fmi2SetString(fmi2Component c, const unsigned *vr, size_t n, const char *const *v)
{ (void)v; return n ? unknown(c, "fmi2SetString", vr[0]) : 0; }

fmi2Status fmi2DoStep(fmi2Component c, double t0, double h, int no_prior)
{
    toy_t *t = c;
    (void)no_prior;
    if (t->fail_at > 0 && t->steps + 1 == t->fail_at) {
        LOG(t, 3, "logStatusError", "step %d from t = %g s (h = %g s) fails on purpose: %s",
            t->steps + 1, t0, h, "fail_at reached");
        return 3;
    }
    t->x += t->u * h;
    t->steps += 1;
    return 0;
}
