/*
 * An FMI 2.0 Co-Simulation FMU that wraps the plant's library and numbers
 * the items of HP.mode its own way: the plant built elsewhere, as an
 * importer may meet it. Its modelDescription is the plant's with the
 * ProducerMode items renumbered (and its own GUID); this library loads the
 * plant's from `resources/` at fmi2Instantiate, forwards every call and
 * translates HP.mode between the two numberings in fmi2SetInteger and
 * fmi2GetInteger. A value of HP.mode that this FMU does not declare is an
 * error, as it would be in an FMU that numbers its items so.
 *
 * Compiled by the tests with these macros defined in front of the source:
 * MODE_VR (HP.mode's value reference), OUTER_SETPOINT / OUTER_REACTIVE
 * (this FMU's numbering), INNER_SETPOINT / INNER_REACTIVE (the plant's,
 * read from the plant FMU's modelDescription), OUTER_GUID and PLANT_GUID
 * (string literals), PLANT_LIBRARY (the plant library's file name in
 * resources/). With TERMINATE_AT_S defined as well, the wrapper ends the
 * simulation as the Reference FMU Stair does: the step that reaches that
 * time is taken, then fmi2DoStep returns fmi2Discard, fmi2GetBooleanStatus
 * reports fmi2Terminated and fmi2GetRealStatus fmi2LastSuccessfulTime.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_types.h"

enum { OK = 0, ERROR = 3 };

/* The plant's functions, resolved once. */
static struct {
    void *library;
    fmi2Component (*instantiate)(const char *, int, const char *, const char *,
                                 const callbacks_t *, int, int);
    void (*free_instance)(fmi2Component);
    fmi2Status (*set_debug_logging)(fmi2Component, int, size_t, const char *const *);
    fmi2Status (*setup_experiment)(fmi2Component, int, double, double, int, double);
    fmi2Status (*enter_initialization_mode)(fmi2Component);
    fmi2Status (*exit_initialization_mode)(fmi2Component);
    fmi2Status (*terminate)(fmi2Component);
    fmi2Status (*reset)(fmi2Component);
    fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, double *);
    fmi2Status (*get_integer)(fmi2Component, const fmi2ValueReference *, size_t, int *);
    fmi2Status (*get_boolean)(fmi2Component, const fmi2ValueReference *, size_t, int *);
    fmi2Status (*get_string)(fmi2Component, const fmi2ValueReference *, size_t, const char **);
    fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
    fmi2Status (*set_integer)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
    fmi2Status (*set_boolean)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
    fmi2Status (*set_string)(fmi2Component, const fmi2ValueReference *, size_t,
                             const char *const *);
    fmi2Status (*do_step)(fmi2Component, double, double, int);
} plant;

/* An instance: the plant's, with what this wrapper needs to log. */
typedef struct {
    fmi2Component inner;
    callbacks_t cb;
    char name[64];
    int terminated;
    double time;
} wrapper_t;

#define FAIL(cb, name, ...) (cb)->logger((cb)->env, name, ERROR, "logStatusError", __VA_ARGS__)
#define INNER(c) (((wrapper_t *)(c))->inner)

static int hex(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The path of `file:///…/resources` + "/" + PLANT_LIBRARY, percent-decoded;
 * NULL if the URI is not a file URI. The caller frees it. */
static char *library_path(const char *uri)
{
    const char *prefix = "file://";
    size_t n;
    char *path, *out;
    if (uri == NULL || strncmp(uri, prefix, strlen(prefix)) != 0)
        return NULL;
    uri += strlen(prefix);
    n = strlen(uri) + 1 + strlen(PLANT_LIBRARY) + 1;
    path = malloc(n);
    if (path == NULL)
        return NULL;
    for (out = path; *uri != '\0'; uri++) {
        if (uri[0] == '%' && hex(uri[1]) >= 0 && hex(uri[2]) >= 0) {
            *out++ = (char)(hex(uri[1]) * 16 + hex(uri[2]));
            uri += 2;
        } else {
            *out++ = *uri;
        }
    }
    *out++ = '/';
    strcpy(out, PLANT_LIBRARY);
    return path;
}

#define RESOLVE(field, symbol)                                   \
    do {                                                         \
        *(void **)(&plant.field) = dlsym(plant.library, symbol); \
        if (plant.field == NULL) {                               \
            FAIL(cb, name, "the plant library lacks %s", symbol);\
            return 0;                                            \
        }                                                        \
    } while (0)

static int load_plant(const callbacks_t *cb, const char *name, const char *resources)
{
    char *path;
    if (plant.library != NULL)
        return 1;
    path = library_path(resources);
    if (path == NULL) {
        FAIL(cb, name, "cannot find the plant library from the resource location %s", resources);
        return 0;
    }
    plant.library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (plant.library == NULL) {
        FAIL(cb, name, "cannot load %s: %s", path, dlerror());
        free(path);
        return 0;
    }
    free(path);
    RESOLVE(instantiate, "fmi2Instantiate");
    RESOLVE(free_instance, "fmi2FreeInstance");
    RESOLVE(set_debug_logging, "fmi2SetDebugLogging");
    RESOLVE(setup_experiment, "fmi2SetupExperiment");
    RESOLVE(enter_initialization_mode, "fmi2EnterInitializationMode");
    RESOLVE(exit_initialization_mode, "fmi2ExitInitializationMode");
    RESOLVE(terminate, "fmi2Terminate");
    RESOLVE(reset, "fmi2Reset");
    RESOLVE(get_real, "fmi2GetReal");
    RESOLVE(get_integer, "fmi2GetInteger");
    RESOLVE(get_boolean, "fmi2GetBoolean");
    RESOLVE(get_string, "fmi2GetString");
    RESOLVE(set_real, "fmi2SetReal");
    RESOLVE(set_integer, "fmi2SetInteger");
    RESOLVE(set_boolean, "fmi2SetBoolean");
    RESOLVE(set_string, "fmi2SetString");
    RESOLVE(do_step, "fmi2DoStep");
    return 1;
}

/* The plant's library stays loaded until this one is unloaded. */
__attribute__((destructor)) static void unload_plant(void)
{
    if (plant.library != NULL)
        dlclose(plant.library);
}

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *resources,
                              const callbacks_t *cb, int visible, int logging_on)
{
    wrapper_t *w;
    if (cb == NULL || cb->logger == NULL || name == NULL)
        return NULL;
    if (guid == NULL || strcmp(guid, OUTER_GUID) != 0) {
        FAIL(cb, name, "GUID mismatch: expected %s", OUTER_GUID);
        return NULL;
    }
    if (!load_plant(cb, name, resources))
        return NULL;
    w = calloc(1, sizeof *w);
    if (w == NULL)
        return NULL;
    w->inner = plant.instantiate(name, type, PLANT_GUID, resources, cb, visible, logging_on);
    if (w->inner == NULL) {
        free(w);
        return NULL;
    }
    w->cb = *cb;
    strncpy(w->name, name, sizeof w->name - 1);
    return w;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c == NULL)
        return;
    plant.free_instance(INNER(c));
    free(c);
}
fmi2Status fmi2SetDebugLogging(fmi2Component c, int on, size_t n, const char *const *categories)
{ return plant.set_debug_logging(INNER(c), on, n, categories); }
fmi2Status fmi2SetupExperiment(fmi2Component c, int tolerance_defined, double tolerance,
                               double start, int stop_defined, double stop)
{ return plant.setup_experiment(INNER(c), tolerance_defined, tolerance, start, stop_defined, stop); }
fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{ return plant.enter_initialization_mode(INNER(c)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{ return plant.exit_initialization_mode(INNER(c)); }
fmi2Status fmi2Terminate(fmi2Component c) { return plant.terminate(INNER(c)); }
fmi2Status fmi2Reset(fmi2Component c) { return plant.reset(INNER(c)); }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference *vr, size_t n, double *v)
{ return plant.get_real(INNER(c), vr, n, v); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference *vr, size_t n, int *v)
{ return plant.get_boolean(INNER(c), vr, n, v); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference *vr, size_t n, const char **v)
{ return plant.get_string(INNER(c), vr, n, v); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference *vr, size_t n, const double *v)
{ return plant.set_real(INNER(c), vr, n, v); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference *vr, size_t n, const int *v)
{ return plant.set_boolean(INNER(c), vr, n, v); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference *vr, size_t n,
                         const char *const *v)
{ return plant.set_string(INNER(c), vr, n, v); }
#ifndef TERMINATE_AT_S
fmi2Status fmi2DoStep(fmi2Component c, double t, double h, int no_prior_state)
{ return plant.do_step(INNER(c), t, h, no_prior_state); }
#else
enum { DISCARD = 2, LAST_SUCCESSFUL_TIME = 2, TERMINATED = 3 };
fmi2Status fmi2DoStep(fmi2Component c, double t, double h, int no_prior_state)
{
    wrapper_t *w = c;
    fmi2Status status;
    if (w->terminated) {
        FAIL(&w->cb, w->name, "fmi2DoStep: the simulation ended at t = %g s", w->time);
        return ERROR;
    }
    status = plant.do_step(w->inner, t, h, no_prior_state);
    if (status > 1)
        return status;
    w->time = t + h;
    if (w->time >= TERMINATE_AT_S) {
        w->terminated = 1;
        w->cb.logger(w->cb.env, w->name, OK, "logEvents", "the simulation ends at t = %g s", w->time);
        return DISCARD;
    }
    return status;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, int kind, int *value)
{
    if (kind != TERMINATED) return DISCARD;
    *value = ((wrapper_t *)c)->terminated;
    return OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, int kind, double *value)
{
    if (kind != LAST_SUCCESSFUL_TIME) return DISCARD;
    *value = ((wrapper_t *)c)->time;
    return OK;
}
#endif

/* HP.mode in this FMU's numbering -> the plant's; -1 for an undeclared value. */
static int to_plant(int value)
{
    if (value == OUTER_SETPOINT) return INNER_SETPOINT;
    if (value == OUTER_REACTIVE) return INNER_REACTIVE;
    return -1;
}

/* HP.mode in the plant's numbering -> this FMU's. */
static int from_plant(int value)
{
    if (value == INNER_SETPOINT) return OUTER_SETPOINT;
    if (value == INNER_REACTIVE) return OUTER_REACTIVE;
    return value;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference *vr, size_t n, const int *v)
{
    wrapper_t *w = c;
    fmi2Status status;
    int *values = malloc((n > 0 ? n : 1) * sizeof *values);
    if (values == NULL)
        return ERROR;
    for (size_t i = 0; i < n; i++) {
        values[i] = v[i];
        if (vr[i] == MODE_VR) {
            values[i] = to_plant(v[i]);
            if (values[i] < 0) {
                FAIL(&w->cb, w->name,
                     "fmi2SetInteger: HP.mode = %d is not an item of ProducerMode (%d setpoint, %d reactive)",
                     v[i], OUTER_SETPOINT, OUTER_REACTIVE);
                free(values);
                return ERROR;
            }
        }
    }
    status = plant.set_integer(w->inner, vr, n, values);
    free(values);
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference *vr, size_t n, int *v)
{
    fmi2Status status = plant.get_integer(INNER(c), vr, n, v);
    for (size_t i = 0; i < n; i++)
        if (vr[i] == MODE_VR)
            v[i] = from_plant(v[i]);
    return status;
}
