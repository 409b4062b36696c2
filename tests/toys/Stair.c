/* Stair: an Integer `counter` that starts at 1 and goes up by one at every whole
 * second; when it reaches `last` (parameter, default 10) the FMU asks to end the
 * simulation there, the FMI 2.0 way: fmi2DoStep returns fmi2Discard,
 * fmi2Terminated is true and fmi2LastSuccessfulTime is the time of that last rise. */
#define MODEL_GUID "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
#define N_INTEGER 2 /* 0: counter, 1: last */
#include "toy.h"

static void toy_start(Inst *m) {
    m->i[0] = 1;
    m->i[1] = 10;
}

static void toy_outputs(Inst *m) { (void)m; }

static fmi2Status toy_step(Inst *m, double t, double h) {
    double end = t + h;
    /* every whole second in (t, t + h] */
    for (double next = floor(t + 1e-9) + 1; next <= end + 1e-9; next += 1) {
        m->i[0]++;
        if (m->i[0] >= m->i[1]) {
            m->terminated = 1;
            m->last_successful_time = next;
            m->time = next;
            return fmi2Discard;
        }
    }
    return fmi2OK;
}
