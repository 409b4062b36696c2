/* Discard: y = time, until a step would pass `discard_at` (parameter, default 0.5 s):
 * from then on every fmi2DoStep returns fmi2Discard without asking to terminate
 * (fmi2Terminated false, fmi2LastSuccessfulTime = the start of the refused step),
 * as a model whose solver fails there does. With `pending` true, every step returns
 * fmi2Pending, as an asynchronous FMU would (canRunAsynchronuously is false: wrong).
 * A step that passes `error_at` returns fmi2Error, as a model that fails outright. */
#define MODEL_GUID "{5d1c0c4e-0b8e-4f0e-9a53-2f4d6a7b9c01}"
#define N_REAL 3    /* 0: y, 1: discard_at, 2: error_at */
#define N_BOOLEAN 1 /* 0: pending */
#include "toy.h"

static void toy_start(Inst *m) {
    m->r[0] = 0;
    m->r[1] = 0.5;
    m->r[2] = 1e300;
}

static void toy_outputs(Inst *m) { m->r[0] = m->time; }

static fmi2Status toy_step(Inst *m, double t, double h) {
    if (m->b[0]) return fmi2Pending;
    if (t + h > m->r[2] + 1e-12) {
        say(m, fmi2Error, "the step passes error_at: the model fails");
        return fmi2Error;
    }
    if (t + h > m->r[1] + 1e-12) {
        m->last_successful_time = t;
        say(m, fmi2Discard, "the step passes discard_at: refused");
        return fmi2Discard;
    }
    return fmi2OK;
}
