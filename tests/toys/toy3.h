/* A minimal FMI 3.0 Co-Simulation implementation for the importer's FMI 3.0 toys, in
 * C and independent of the project's Rust plumbing (like toy.h for FMI 2.0). A toy
 * defines MODEL_TOKEN, N_FLOAT64, N_INT32, N_BOOLEAN, N_STRING (value references
 * index the per-type arrays, Float64 first: vr k of type T is T's k-th) and
 *   static void toy_start(Inst *)
 *   static void toy_outputs(Inst *)
 *   static double toy_step(Inst *, double t, double h)   returns where the step ended:
 *       t + h, or an earlier event time (used only when early return is allowed);
 *       a toy sets `terminate` to end the simulation there.
 * Calls out of order and unknown value references are errors.
 *
 * A toy that defines TOY_ME is Model Exchange too: it defines N_STATES, the Float64
 * indices of its states in `toy_states`, and
 *   static void toy_derivatives(Inst *, double dx[])   dx/dt at m->time and the states
 *   static double toy_event(Inst *)                     the next time event (INFINITY: none)
 *   static void toy_at_event(Inst *)                    what happens at it
 * (ModelExchange's state machine: after initialisation Event Mode, then Continuous-Time
 * Mode and back.) */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef uint32_t fmi3ValueReference;
typedef int fmi3Status; /* fmi3OK 0, fmi3Warning 1, fmi3Discard 2, fmi3Error 3, fmi3Fatal 4 */
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, const char *, const char *);

#define EXPORT __attribute__((visibility("default")))
enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, EVENT, CONTINUOUS };

typedef struct {
    double f[N_FLOAT64 > 0 ? N_FLOAT64 : 1];
    int32_t i[N_INT32 > 0 ? N_INT32 : 1];
    bool b[N_BOOLEAN > 0 ? N_BOOLEAN : 1];
    char *s[N_STRING > 0 ? N_STRING : 1];
    double time;
    int state;
    bool early_return_allowed;
    bool terminate;
    bool me; /* a Model Exchange instance */
    int32_t kicked; /* Model Exchange: the toy's own discrete state */
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
    /* resourcePath as the importer gave it (NULL: "") */
    char *resources;
} Inst;

static void say(Inst *m, const char *msg) {
    if (m->log) m->log(m->env, 3, "logStatusError", msg);
}

static void set_text(char **slot, const char *v) {
    free(*slot);
    *slot = strdup(v ? v : "");
}

static void toy_start(Inst *m);
static void toy_outputs(Inst *m);
static double toy_step(Inst *m, double t, double h);

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(const char *name, const char *token, const char *res, bool visible,
                                                bool logging, bool event_mode_used, bool early_return_allowed,
                                                const fmi3ValueReference req[], size_t n_req,
                                                fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                                void *intermediate) {
    (void)name; (void)visible; (void)logging; (void)req; (void)n_req; (void)intermediate;
    if (!token || strcmp(token, MODEL_TOKEN) != 0 || event_mode_used) return NULL;
    Inst *m = calloc(1, sizeof(Inst));
    if (!m) return NULL;
    m->log = log;
    m->env = env;
    m->early_return_allowed = early_return_allowed;
    m->resources = strdup(res ? res : "");
    for (int k = 0; k < N_STRING; k++) set_text(&m->s[k], "");
    toy_start(m);
    m->state = INSTANTIATED;
    return m;
}

EXPORT void fmi3FreeInstance(fmi3Instance c) {
    Inst *m = c;
    if (!m) return;
    for (int k = 0; k < N_STRING; k++) free(m->s[k]);
    free(m->resources);
    free(m);
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, bool tol_defined, double tol, double start,
                                              bool stop_defined, double stop) {
    Inst *m = c;
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    if (m->state != INSTANTIATED) return 3;
    m->time = start;
    m->state = INITIALIZATION;
    return 0;
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Inst *m = c;
    if (m->state != INITIALIZATION) return 3;
    m->state = m->me ? EVENT : STEPPING;
    return 0;
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance c) {
    ((Inst *)c)->state = TERMINATED;
    return 0;
}

#define GETTER(NAME, T, ARR, N)                                                                          \
    EXPORT fmi3Status NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t n, T v[], size_t nv) { \
        Inst *m = c;                                                                                      \
        if (nv != n) { say(m, #NAME ": nValues"); return 3; }                                             \
        toy_outputs(m);                                                                                   \
        for (size_t k = 0; k < n; k++) {                                                                  \
            if (vr[k] < BASE_##ARR || vr[k] >= BASE_##ARR + N) { say(m, #NAME ": unknown value reference"); return 3; } \
            v[k] = m->ARR[vr[k] - BASE_##ARR];                                                            \
        }                                                                                                 \
        return 0;                                                                                         \
    }
#define SETTER(NAME, T, ARR, N, STORE)                                                                         \
    EXPORT fmi3Status NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const T v[], size_t nv) { \
        Inst *m = c;                                                                                            \
        if (nv != n) { say(m, #NAME ": nValues"); return 3; }                                                   \
        for (size_t k = 0; k < n; k++) {                                                                        \
            if (vr[k] < BASE_##ARR || vr[k] >= BASE_##ARR + N) { say(m, #NAME ": unknown value reference"); return 3; } \
            STORE;                                                                                              \
        }                                                                                                       \
        return 0;                                                                                               \
    }
/* Value references: Float64 from 1 (0 is time), then Int32, Boolean, String. */
#define BASE_f 1
#define BASE_i (BASE_f + N_FLOAT64)
#define BASE_b (BASE_i + N_INT32)
#define BASE_s (BASE_b + N_BOOLEAN)
GETTER(fmi3GetFloat64, double, f, N_FLOAT64)
GETTER(fmi3GetInt32, int32_t, i, N_INT32)
GETTER(fmi3GetBoolean, bool, b, N_BOOLEAN)
GETTER(fmi3GetString, const char *, s, N_STRING)
SETTER(fmi3SetFloat64, double, f, N_FLOAT64, m->f[vr[k] - BASE_f] = v[k])
SETTER(fmi3SetInt32, int32_t, i, N_INT32, m->i[vr[k] - BASE_i] = v[k])
SETTER(fmi3SetBoolean, bool, b, N_BOOLEAN, m->b[vr[k] - BASE_b] = v[k])
SETTER(fmi3SetString, const char *, s, N_STRING, set_text(&m->s[vr[k] - BASE_s], v[k]))

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, double t, double h, bool no_prior, bool *event, bool *terminate,
                             bool *early, double *last) {
    Inst *m = c;
    (void)no_prior;
    if (m->me || m->state != STEPPING || fabs(t - m->time) > 1e-9) return 3;
    double end = toy_step(m, t, h);
    *event = false;
    *terminate = m->terminate;
    *early = end < t + h;
    *last = m->time = end;
    return 0;
}

/* The rest of fmi3Functions.h, which importers such as fmpy look up when they load
 * the binary: every one refuses (the toys have no such capability). Declared without
 * a parameter list, since none reads its arguments (the System V x86-64 calling
 * convention leaves the caller's arguments unread). */
#define REFUSED(NAME) EXPORT fmi3Status NAME() { return 3; }
REFUSED(fmi3SetDebugLogging)
REFUSED(fmi3InstantiateScheduledExecution)
REFUSED(fmi3Reset)
REFUSED(fmi3GetFloat32)
REFUSED(fmi3GetInt8)
REFUSED(fmi3GetUInt8)
REFUSED(fmi3GetInt16)
REFUSED(fmi3GetUInt16)
REFUSED(fmi3GetUInt32)
REFUSED(fmi3GetInt64)
REFUSED(fmi3GetUInt64)
REFUSED(fmi3GetBinary)
REFUSED(fmi3GetClock)
REFUSED(fmi3SetFloat32)
REFUSED(fmi3SetInt8)
REFUSED(fmi3SetUInt8)
REFUSED(fmi3SetInt16)
REFUSED(fmi3SetUInt16)
REFUSED(fmi3SetUInt32)
REFUSED(fmi3SetInt64)
REFUSED(fmi3SetUInt64)
REFUSED(fmi3SetBinary)
REFUSED(fmi3SetClock)
REFUSED(fmi3GetNumberOfVariableDependencies)
REFUSED(fmi3GetVariableDependencies)
REFUSED(fmi3GetFMUState)
REFUSED(fmi3SetFMUState)
REFUSED(fmi3FreeFMUState)
REFUSED(fmi3SerializedFMUStateSize)
REFUSED(fmi3SerializeFMUState)
REFUSED(fmi3DeserializeFMUState)
REFUSED(fmi3GetDirectionalDerivative)
REFUSED(fmi3GetAdjointDerivative)
REFUSED(fmi3EnterConfigurationMode)
REFUSED(fmi3ExitConfigurationMode)
REFUSED(fmi3GetIntervalDecimal)
REFUSED(fmi3GetIntervalFraction)
REFUSED(fmi3GetShiftDecimal)
REFUSED(fmi3GetShiftFraction)
REFUSED(fmi3SetIntervalDecimal)
REFUSED(fmi3SetIntervalFraction)
REFUSED(fmi3SetShiftDecimal)
REFUSED(fmi3SetShiftFraction)
REFUSED(fmi3EvaluateDiscreteStates)
REFUSED(fmi3EnterStepMode)
REFUSED(fmi3GetOutputDerivatives)
REFUSED(fmi3ActivateModelPartition)

#ifdef TOY_ME
static const int toy_states[N_STATES > 0 ? N_STATES : 1];
static void toy_derivatives(Inst *m, double dx[]);
static double toy_event(Inst *m);
static void toy_at_event(Inst *m);

EXPORT fmi3Instance fmi3InstantiateModelExchange(const char *name, const char *token, const char *res, bool visible,
                                                 bool logging, fmi3InstanceEnvironment env,
                                                 fmi3LogMessageCallback log) {
    Inst *m = fmi3InstantiateCoSimulation(name, token, res, visible, logging, false, false, NULL, 0, env, log, NULL);
    if (m) m->me = true;
    return m;
}
EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    Inst *m = c;
    if (m->state != EVENT && m->state != CONTINUOUS) return 3;
    m->state = EVENT;
    return 0;
}
EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, bool *need, bool *terminate, bool *nominals,
                                           bool *values, bool *next_defined, double *next) {
    Inst *m = c;
    if (m->state != EVENT) return 3;
    *values = false;
    if (m->time >= toy_event(m) - 1e-12) {
        toy_at_event(m);
        *values = true;
    }
    *need = false;
    *terminate = m->terminate;
    *nominals = false;
    *next = toy_event(m);
    *next_defined = isfinite(*next);
    return 0;
}
EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    Inst *m = c;
    if (m->state != EVENT) return 3;
    m->state = CONTINUOUS;
    return 0;
}
EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, bool no_prior, bool *enter_event, bool *terminate) {
    Inst *m = c;
    (void)no_prior;
    if (m->state != CONTINUOUS) return 3;
    *enter_event = false;
    *terminate = false;
    return 0;
}
EXPORT fmi3Status fmi3SetTime(fmi3Instance c, double t) {
    ((Inst *)c)->time = t;
    return 0;
}
#define ME_ARRAY(NAME, BODY)                                        \
    EXPORT fmi3Status NAME(fmi3Instance c, double x[], size_t nx) { \
        Inst *m = c;                                                \
        if (nx != N_STATES) { say(m, #NAME ": wrong nx"); return 3; } \
        BODY;                                                       \
        return 0;                                                   \
    }
ME_ARRAY(fmi3GetContinuousStates, for (size_t k = 0; k < nx; k++) x[k] = m->f[toy_states[k]])
ME_ARRAY(fmi3GetContinuousStateDerivatives, toy_derivatives(m, x))
ME_ARRAY(fmi3GetNominalsOfContinuousStates, for (size_t k = 0; k < nx; k++) x[k] = 1.0)
EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance c, const double x[], size_t nx) {
    Inst *m = c;
    if (m->state != CONTINUOUS || nx != N_STATES) { say(m, "fmi3SetContinuousStates: wrong state or nx"); return 3; }
    for (size_t k = 0; k < nx; k++) m->f[toy_states[k]] = x[k];
    return 0;
}
EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance c, double z[], size_t n) {
    (void)c; (void)z;
    return n == 0 ? 0 : 3;
}
EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    (void)c;
    *n = N_STATES;
    return 0;
}
EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    (void)c;
    *n = 0;
    return 0;
}
#else
REFUSED(fmi3InstantiateModelExchange)
REFUSED(fmi3EnterEventMode)
REFUSED(fmi3UpdateDiscreteStates)
REFUSED(fmi3EnterContinuousTimeMode)
REFUSED(fmi3CompletedIntegratorStep)
REFUSED(fmi3SetTime)
REFUSED(fmi3SetContinuousStates)
REFUSED(fmi3GetContinuousStateDerivatives)
REFUSED(fmi3GetEventIndicators)
REFUSED(fmi3GetContinuousStates)
REFUSED(fmi3GetNominalsOfContinuousStates)
REFUSED(fmi3GetNumberOfEventIndicators)
REFUSED(fmi3GetNumberOfContinuousStates)
#endif
