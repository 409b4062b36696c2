/* A minimal FMI 2.0 Co-Simulation implementation for the importer's toy FMUs (and,
 * for a toy that defines TOY_ME, Model Exchange: see the end of this file).
 *
 * The toys reproduce, each in a few lines, the behaviours a general FMI 2.0 master
 * has to handle (termination, Discard, all variable types, initial="exact" states);
 * they are written in C, independently of the project's Rust plumbing, like the
 * third-party FMUs the master imports. A toy defines, before including this file:
 *   MODEL_GUID, N_REAL, N_INTEGER, N_BOOLEAN, N_STRING  (value references index the
 *   per-type arrays), and the functions
 *   static void toy_start(Inst *)                     start values
 *   static void toy_outputs(Inst *)                   outputs from inputs and state
 *   static fmi2Status toy_step(Inst *, double t, double h)
 * A toy may set `terminated` and `last_successful_time` and return fmi2Discard.
 * Calls out of order and unknown value references are errors, as the standard says;
 * the toys check no more than that. */
#include <math.h>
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
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED };

#ifndef N_REAL
#define N_REAL 1
#endif
#ifndef N_INTEGER
#define N_INTEGER 1
#endif
#ifndef N_BOOLEAN
#define N_BOOLEAN 1
#endif
#ifndef N_STRING
#define N_STRING 1
#endif

typedef struct {
    double r[N_REAL];
    int i[N_INTEGER];
    int b[N_BOOLEAN];
    char *s[N_STRING];
    double time;
    int state;
    int terminated;
    double last_successful_time;
    int steps;
    char name[128];
    fmi2CallbackFunctions cb;
} Inst;

static void say(Inst *m, fmi2Status st, const char *msg) {
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, st, st >= fmi2Error ? "logStatusError" : "logStatusWarning", msg);
}

static void set_text(char **slot, const char *v) {
    free(*slot);
    *slot = strdup(v ? v : "");
}

static void toy_start(Inst *m);
static void toy_outputs(Inst *m);
static fmi2Status toy_step(Inst *m, double t, double h);

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                                     const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)res; (void)visible; (void)logging;
#ifdef TOY_ME
    if ((type != fmi2CoSimulation && type != fmi2ModelExchange) || !guid || strcmp(guid, MODEL_GUID) != 0) return NULL;
#else
    if (type != fmi2CoSimulation || !guid || strcmp(guid, MODEL_GUID) != 0) return NULL;
#endif
    Inst *m = calloc(1, sizeof(Inst));
    if (!m) return NULL;
    if (cb) m->cb = *cb;
    snprintf(m->name, sizeof m->name, "%s", name ? name : "toy");
    for (int k = 0; k < N_STRING; k++) set_text(&m->s[k], "");
    toy_start(m);
    m->state = INSTANTIATED;
    return m;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Inst *m = c;
    if (!m) return;
    for (int k = 0; k < N_STRING; k++) free(m->s[k]);
    free(m);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stop_defined, fmi2Real stop) {
    Inst *m = c;
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    if (m->state != INSTANTIATED) return fmi2Error;
    m->time = start;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Inst *m = c;
    if (m->state != INSTANTIATED) return fmi2Error;
    m->state = INITIALIZATION;
    return fmi2OK;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst *m = c;
    if (m->state != INITIALIZATION) return fmi2Error;
    m->state = STEPPING;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    ((Inst *)c)->state = TERMINATED;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Inst *m = c;
    toy_start(m);
    m->state = INSTANTIATED;
    m->terminated = 0;
    m->steps = 0;
    return fmi2OK;
}

#define GETTER(NAME, T, ARR, N)                                                                 \
    EXPORT fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) {    \
        Inst *m = c;                                                                             \
        toy_outputs(m);                                                                          \
        for (size_t k = 0; k < n; k++) {                                                         \
            if (vr[k] >= N) { say(m, fmi2Error, #NAME ": unknown value reference"); return fmi2Error; } \
            v[k] = m->ARR[vr[k]];                                                                \
        }                                                                                        \
        return fmi2OK;                                                                           \
    }
GETTER(fmi2GetReal, fmi2Real, r, N_REAL)
GETTER(fmi2GetInteger, fmi2Integer, i, N_INTEGER)
GETTER(fmi2GetBoolean, fmi2Boolean, b, N_BOOLEAN)
GETTER(fmi2GetString, fmi2String, s, N_STRING)

#define SETTER(NAME, T, ARR, N, STORE)                                                              \
    EXPORT fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T v[]) { \
        Inst *m = c;                                                                                \
        for (size_t k = 0; k < n; k++) {                                                            \
            if (vr[k] >= N) { say(m, fmi2Error, #NAME ": unknown value reference"); return fmi2Error; } \
            STORE;                                                                                  \
        }                                                                                           \
        return fmi2OK;                                                                              \
    }
SETTER(fmi2SetReal, fmi2Real, r, N_REAL, m->r[vr[k]] = v[k])
SETTER(fmi2SetInteger, fmi2Integer, i, N_INTEGER, m->i[vr[k]] = v[k])
SETTER(fmi2SetBoolean, fmi2Boolean, b, N_BOOLEAN, m->b[vr[k]] = v[k] != 0)
SETTER(fmi2SetString, fmi2String, s, N_STRING, set_text(&m->s[vr[k]], v[k]))

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    Inst *m = c;
    (void)no_set_prior;
    if (m->state != STEPPING || m->terminated) return fmi2Error;
    fmi2Status st = toy_step(m, t, h);
    if (st == fmi2OK) {
        m->time = t + h;
        m->steps++;
        m->last_successful_time = m->time;
    }
    return st;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, fmi2StatusKind s, fmi2Real *v) {
    Inst *m = c;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = m->last_successful_time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, fmi2StatusKind s, fmi2Boolean *v) {
    Inst *m = c;
    if (s != fmi2Terminated) return fmi2Discard;
    *v = m->terminated;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }

/* Not supported by the toys (their model descriptions say so). */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)c; (void)s; (void)n; return fmi2Error; }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real d[]) {
    (void)c; (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)d;
    return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}

#ifdef TOY_ME
/* Model Exchange: a toy that defines TOY_ME defines N_STATES, the Real value
 * references of its states in `toy_states`, and
 *   static void toy_derivatives(Inst *, double dx[])      dx/dt at m->time and the states
 *   static double toy_event(Inst *)                        the next time event (INFINITY: none)
 *   static void toy_at_event(Inst *)                       what happens at it
 * The states live in m->r; fmi2SetContinuousStates writes them there.
 * A toy that also defines N_INDICATORS has state events:
 *   static void toy_indicators(Inst *, double z[])        the event indicators
 *   static void toy_at_state_event(Inst *)                what happens where one changes sign */
static const fmi2ValueReference toy_states[N_STATES];
static void toy_derivatives(Inst *m, double dx[]);
static double toy_event(Inst *m);
static void toy_at_event(Inst *m);

typedef struct {
    fmi2Boolean newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    fmi2Real nextEventTime;
} fmi2EventInfo;

EXPORT fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Inst *)c)->time = t; return fmi2OK; }
EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Inst *m = c;
    if (nx != N_STATES) { say(m, fmi2Error, "fmi2SetContinuousStates: wrong nx"); return fmi2Error; }
    for (size_t k = 0; k < nx; k++) m->r[toy_states[k]] = x[k];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Inst *m = c;
    if (nx != N_STATES) { say(m, fmi2Error, "fmi2GetContinuousStates: wrong nx"); return fmi2Error; }
    for (size_t k = 0; k < nx; k++) x[k] = m->r[toy_states[k]];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Inst *m = c;
    if (nx != N_STATES) { say(m, fmi2Error, "fmi2GetDerivatives: wrong nx"); return fmi2Error; }
    toy_derivatives(m, dx);
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)c;
    for (size_t k = 0; k < nx; k++) x[k] = 1;
    return fmi2OK;
}
#ifdef N_INDICATORS
static void toy_indicators(Inst *m, double z[]);
static void toy_at_state_event(Inst *m);
EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    Inst *m = c;
    if (n != N_INDICATORS) { say(m, fmi2Error, "fmi2GetEventIndicators: wrong ni"); return fmi2Error; }
    toy_indicators(m, z);
    return fmi2OK;
}
#else
EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) { (void)c; (void)z; return n == 0 ? fmi2OK : fmi2Error; }
#endif
EXPORT fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) {
    Inst *m = c;
    memset(e, 0, sizeof *e);
    if (m->time >= toy_event(m)) {
        toy_at_event(m);
        e->valuesOfContinuousStatesChanged = 1;
    }
#ifdef N_INDICATORS
    toy_at_state_event(m);
    e->valuesOfContinuousStatesChanged = 1;
#endif
    double next = toy_event(m);
    if (isfinite(next)) {
        e->nextEventTimeDefined = 1;
        e->nextEventTime = next;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set_prior, fmi2Boolean *enter, fmi2Boolean *stop) {
    (void)c; (void)no_set_prior;
    *enter = 0;
    *stop = 0;
    return fmi2OK;
}
#endif
