/* A minimal FMI 2.0 Co-Simulation FMU for the import tests: y = k * (u + du * h).
 * Plain C with libc only: the FMI 2.0 types it needs are declared here.
 *
 * Variables: Real u (vr 0, input, m/s), y (vr 1, output, km/h), k (vr 2, parameter, start 2);
 * Integer steps (vr 0, output), resource_value (vr 1, output: the integer in resources/data.txt);
 * Boolean flag (vr 0, parameter); String label (vr 0, parameter).
 * -DOMIT_DOSTEP leaves out fmi2DoStep. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#ifndef GAIN_GUID
#define GAIN_GUID "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
#endif

typedef struct {
    double u, y, k, du, time;
    int steps, resource_value, flag;
    char label[64];
} State;

typedef struct {
    State s;
    const fmi2CallbackFunctions *cb;
    char name[64];
    int logging;
} Gain;

#define LOG(g, status, cat, ...) \
    (g)->cb->logger((g)->cb->componentEnvironment, (g)->name, status, cat, __VA_ARGS__)

static void defaults(Gain *g) {
    int rv = g->s.resource_value;
    memset(&g->s, 0, sizeof g->s);
    g->s.k = 2.0;
    g->s.resource_value = rv;
    strcpy(g->s.label, "gain");
}

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Gain *g;
    (void)visible;
    if (cb == NULL || cb->logger == NULL || cb->allocateMemory == NULL) return NULL;
    if (guid == NULL || strcmp(guid, GAIN_GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "GUID mismatch: the binary is %s, the instantiation asked for %s", GAIN_GUID,
                   guid ? guid : "(null)");
        return NULL;
    }
    if (type != fmi2CoSimulation) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "only co-simulation");
        return NULL;
    }
    g = (Gain *)cb->allocateMemory(1, sizeof(Gain));
    if (g == NULL) return NULL;
    g->cb = cb;
    strncpy(g->name, name ? name : "", sizeof g->name - 1);
    g->logging = loggingOn;
    g->s.resource_value = -1;
    if (resources != NULL && strncmp(resources, "file://", 7) == 0) {
        char path[4096];
        FILE *f;
        snprintf(path, sizeof path, "%s/data.txt", resources + 7);
        f = fopen(path, "r");
        if (f != NULL) {
            if (fscanf(f, "%d", &g->s.resource_value) != 1) g->s.resource_value = -2;
            fclose(f);
        }
    }
    defaults(g);
    if (loggingOn) LOG(g, fmi2OK, "logAll", "instantiated %s with %d variables", g->name, 7);
    return g;
}

void fmi2FreeInstance(fmi2Component c) {
    Gain *g = (Gain *)c;
    if (g) g->cb->freeMemory(g);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    ((Gain *)c)->logging = on;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    ((Gain *)c)->s.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Gain *g = (Gain *)c;
    if (g->logging) {
        char big[3001];
        memset(big, 'x', 3000);
        memcpy(big + 2997, "END", 3);
        big[3000] = 0;
        LOG(g, fmi2OK, "logAll", "long: %s", big);
    }
    return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Gain *g = (Gain *)c;
    g->s.y = g->s.k * g->s.u;
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { defaults((Gain *)c); return fmi2OK; }

static double *real_ref(Gain *g, fmi2ValueReference vr) {
    switch (vr) {
    case 0: return &g->s.u;
    case 1: return &g->s.y;
    case 2: return &g->s.k;
    default: return NULL;
    }
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Gain *g = (Gain *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = real_ref(g, vr[i]);
        if (!p) { LOG(g, fmi2Error, "logStatusError", "fmi2GetReal: unknown value reference %u", vr[i]); return fmi2Error; }
        v[i] = *p;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Gain *g = (Gain *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = real_ref(g, vr[i]);
        if (!p || vr[i] == 1) { LOG(g, fmi2Error, "logStatusError", "fmi2SetReal: cannot set #r%u#", vr[i]); return fmi2Error; }
        *p = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Gain *g = (Gain *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = g->s.steps;
        else if (vr[i] == 1) v[i] = g->s.resource_value;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Gain *g = (Gain *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        v[i] = g->s.flag;
    }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Gain *g = (Gain *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        g->s.flag = v[i] != 0;
    }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Gain *g = (Gain *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        v[i] = g->s.label;
    }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Gain *g = (Gain *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        strncpy(g->s.label, v[i], sizeof g->s.label - 1);
        g->s.label[sizeof g->s.label - 1] = 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Gain *g = (Gain *)c;
    State *s = *state ? (State *)*state : (State *)g->cb->allocateMemory(1, sizeof(State));
    if (!s) return fmi2Error;
    *s = g->s;
    *state = s;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (!state) return fmi2Error;
    ((Gain *)c)->s = *(State *)state;
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (state && *state) { ((Gain *)c)->cb->freeMemory(*state); *state = NULL; }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(State);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte out[], size_t size) {
    (void)c;
    if (size != sizeof(State)) return fmi2Error;
    memcpy(out, state, sizeof(State));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size, fmi2FMUstate *state) {
    Gain *g = (Gain *)c;
    State *s;
    if (size != sizeof(State)) { LOG(g, fmi2Error, "logStatusError", "bad state size %d", (int)size); return fmi2Error; }
    s = (State *)g->cb->allocateMemory(1, sizeof(State));
    memcpy(s, in, sizeof(State));
    *state = s;
    return fmi2OK;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dz[], fmi2Real du[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dz; (void)du;
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    Gain *g = (Gain *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 0 || order[i] != 1) return fmi2Error;
        g->s.du = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)v;
    return fmi2Error;
}

#ifndef OMIT_DOSTEP
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Gain *g = (Gain *)c;
    (void)noSetPrior;
    if (h <= 0) {
        LOG(g, fmi2Error, "logStatusError", "fmi2DoStep: invalid communication step size %g at t=%g", h, t);
        return fmi2Error;
    }
    g->s.y = g->s.k * (g->s.u + g->s.du * h);
    g->s.steps += 1;
    g->s.time = t + h;
    if (g->logging) LOG(g, fmi2OK, "logAll", "step %d done, #r1# = %g", g->s.steps, g->s.y);
    if (g->s.u > 1000) {
        LOG(g, fmi2Warning, "logStatusWarning", "u = %g is suspiciously large", g->s.u);
        return fmi2Warning;
    }
    return fmi2OK;
}
#endif
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Gain *)c)->s.time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)c;
    if (k != fmi2Terminated) return fmi2Discard;
    *v = 0;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
