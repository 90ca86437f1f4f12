/* A minimal FMI 3.0 Co-Simulation FMU for the import tests, the FMI 3.0 twin of gain.c: y = k * (u + du * h).
 * Plain C with libc only: the FMI 3.0 types it needs are declared here.
 *
 * Variables (FMI 3.0 value references are unique): Float64 u (vr 0, input, m/s), y (vr 1, output, km/h),
 * k (vr 2, parameter, start 2), der(u) (vr 7, input, the derivative of u); Int32 steps (vr 3, output),
 * resource_value (vr 4, output: the integer in resources/data.txt); Boolean flag (vr 5, parameter);
 * String label (vr 6, parameter). It refuses event mode and records every function called, in order, in the
 * String output calls (vr 8). */
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef int32_t fmi3Int32;
typedef bool fmi3Boolean;
typedef const char *fmi3String;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(void);

#ifndef GAIN_TOKEN
#define GAIN_TOKEN "{5d0c4a3e-8f1b-4c2a-9e7d-3b6a1f0e3000}"
#endif

typedef struct {
    double u, y, k, du, time, start, stop;
    int steps, resource_value, flag, stop_defined;
    char label[64];
    char calls[512];
} State;

typedef struct {
    State s;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int logging;
} Gain;

static void logf_(Gain *g, fmi3Status st, const char *cat, const char *fmt, ...) __attribute__((format(printf, 4, 5)));
#include <stdarg.h>
static void logf_(Gain *g, fmi3Status st, const char *cat, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    g->log(g->env, st, cat, buf);
}

static void called(Gain *g, const char *f) {
    size_t n = strlen(g->s.calls);
    if (n + strlen(f) + 2 < sizeof g->s.calls) {
        if (n) strcat(g->s.calls, ",");
        strcat(g->s.calls, f);
    }
}

static void defaults(Gain *g) {
    int rv = g->s.resource_value;
    memset(&g->s, 0, sizeof g->s);
    g->s.k = 2.0;
    g->s.resource_value = rv;
    strcpy(g->s.label, "gain");
}

const char *fmi3GetVersion(void) { return "3.0"; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[],
                                         size_t nRequired, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    Gain *g;
    (void)name; (void)visible; (void)earlyReturnAllowed; (void)required; (void)nRequired; (void)update;
    if (log == NULL) return NULL;
    if (token == NULL || strcmp(token, GAIN_TOKEN) != 0) {
        log(env, fmi3Error, "logStatusError", "instantiation token mismatch");
        return NULL;
    }
    if (eventModeUsed) {
        log(env, fmi3Error, "logStatusError", "event mode is not supported");
        return NULL;
    }
    g = (Gain *)calloc(1, sizeof(Gain));
    if (g == NULL) return NULL;
    g->env = env;
    g->log = log;
    g->logging = loggingOn;
    g->s.resource_value = -1;
    if (resources != NULL) {
        char path[4096];
        FILE *f;
        snprintf(path, sizeof path, "%sdata.txt", resources);
        f = fopen(path, "r");
        if (f != NULL) {
            if (fscanf(f, "%d", &g->s.resource_value) != 1) g->s.resource_value = -2;
            fclose(f);
        }
    }
    defaults(g);
    if (loggingOn) logf_(g, fmi3OK, "logAll", "instantiated with %d variables", 9);
    return g;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cats[]) {
    (void)n; (void)cats;
    ((Gain *)c)->logging = on;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean stopDef, fmi3Float64 stop) {
    Gain *g = (Gain *)c;
    (void)tolDef; (void)tol;
    g->s.time = g->s.start = start;
    g->s.stop_defined = stopDef;
    g->s.stop = stop;
    called(g, "EnterInitializationMode");
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Gain *g = (Gain *)c;
    g->s.y = g->s.k * g->s.u;
    called(g, "ExitInitializationMode");
    return fmi3OK;
}
fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    Gain *g = (Gain *)c;
    logf_(g, fmi3Error, "logStatusError", "fmi3EnterStepMode: the instance is not in event mode");
    return fmi3Error;
}
fmi3Status fmi3Terminate(fmi3Instance c) { called((Gain *)c, "Terminate"); return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { defaults((Gain *)c); called((Gain *)c, "Reset"); return fmi3OK; }

static double *float_ref(Gain *g, fmi3ValueReference vr) {
    switch (vr) {
    case 0: return &g->s.u;
    case 1: return &g->s.y;
    case 2: return &g->s.k;
    case 7: return &g->s.du;
    default: return NULL;
    }
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    Gain *g = (Gain *)c;
    size_t i;
    if (nv != n) return fmi3Error;
    for (i = 0; i < n; i++) {
        double *p = float_ref(g, vr[i]);
        if (!p) { logf_(g, fmi3Error, "logStatusError", "fmi3GetFloat64: unknown value reference %u", vr[i]); return fmi3Error; }
        v[i] = *p;
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    Gain *g = (Gain *)c;
    size_t i;
    if (nv != n) return fmi3Error;
    for (i = 0; i < n; i++) {
        double *p = float_ref(g, vr[i]);
        if (!p || vr[i] == 1) { logf_(g, fmi3Error, "logStatusError", "fmi3SetFloat64: cannot set value reference %u", vr[i]); return fmi3Error; }
        *p = v[i];
    }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Int32 v[], size_t nv) {
    Gain *g = (Gain *)c;
    size_t i;
    if (nv != n) return fmi3Error;
    for (i = 0; i < n; i++) {
        if (vr[i] == 3) v[i] = g->s.steps;
        else if (vr[i] == 4) v[i] = g->s.resource_value;
        else return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 v[], size_t nv) {
    (void)c; (void)vr; (void)v; (void)nv;
    return n == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Boolean v[], size_t nv) {
    Gain *g = (Gain *)c;
    size_t i;
    if (nv != n) return fmi3Error;
    for (i = 0; i < n; i++) {
        if (vr[i] != 5) return fmi3Error;
        v[i] = g->s.flag;
    }
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Boolean v[], size_t nv) {
    Gain *g = (Gain *)c;
    size_t i;
    if (nv != n) return fmi3Error;
    for (i = 0; i < n; i++) {
        if (vr[i] != 5) return fmi3Error;
        g->s.flag = v[i];
    }
    return fmi3OK;
}
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3String v[], size_t nv) {
    Gain *g = (Gain *)c;
    size_t i;
    if (nv != n) return fmi3Error;
    for (i = 0; i < n; i++) {
        if (vr[i] == 6) v[i] = g->s.label;
        else if (vr[i] == 8) v[i] = g->s.calls;
        else return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3String v[], size_t nv) {
    Gain *g = (Gain *)c;
    size_t i;
    if (nv != n) return fmi3Error;
    for (i = 0; i < n; i++) {
        if (vr[i] != 6) return fmi3Error;
        strncpy(g->s.label, v[i], sizeof g->s.label - 1);
        g->s.label[sizeof g->s.label - 1] = 0;
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Gain *g = (Gain *)c;
    (void)noSetPrior;
    *eventHandlingNeeded = false;
    *earlyReturn = false;
    *terminateSimulation = false;
    *lastSuccessfulTime = t;
    if (h <= 0) {
        logf_(g, fmi3Error, "logStatusError", "fmi3DoStep: invalid communication step size %g at t=%g", h, t);
        return fmi3Error;
    }
    g->s.y = g->s.k * (g->s.u + g->s.du * h);
    g->s.steps += 1;
    g->s.time = t + h;
    *lastSuccessfulTime = t + h;
    if (g->s.steps == 1) called(g, "DoStep");
    if (g->logging) logf_(g, fmi3OK, "logAll", "step %d done, y = %g", g->s.steps, g->s.y);
    /* Asks to stop past the stop time it was told. */
    if (g->s.stop_defined && g->s.time > g->s.stop + 1e-9) *terminateSimulation = true;
    if (g->s.u > 1000) {
        logf_(g, fmi3Warning, "logStatusWarning", "u = %g is suspiciously large", g->s.u);
        return fmi3Warning;
    }
    return fmi3OK;
}
