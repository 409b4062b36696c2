/* Stair3, the FMI 3.0 Stair: an Int32 `counter` that starts at 1 and goes up by one at
 * every whole second. With early return allowed, a step returns early at each rise
 * strictly inside it (an event at its exact time). When the counter reaches `last`
 * (parameter, default 10) the FMU asks to end the simulation there
 * (terminateSimulation, lastSuccessfulTime = that rise). As Model Exchange it has no
 * continuous states: the rises are time events. */
#define MODEL_TOKEN "{0f3a2b7c-5d1e-4c8a-9b6f-3e2d1c0b9a87}"
#define N_FLOAT64 0
#define N_INT32 2 /* vr 1: counter, vr 2: last */
#define N_BOOLEAN 0
#define N_STRING 0
#define N_STATES 0
#define TOY_ME
#include "toy3.h"

static const int toy_states[1] = {0}; /* none is used: N_STATES is 0 */

static void toy_start(Inst *m) {
    m->i[0] = 1;
    m->i[1] = 10;
}

static void toy_outputs(Inst *m) { (void)m; }

static double toy_step(Inst *m, double t, double h) {
    double end = t + h;
    for (double next = floor(t + 1e-9) + 1; next <= end + 1e-9; next += 1) {
        m->i[0]++;
        if (m->i[0] >= m->i[1]) {
            m->terminate = true;
            return next;
        }
        if (m->early_return_allowed && next < end - 1e-9) return next;
    }
    return end;
}

static void toy_derivatives(Inst *m, double dx[]) { (void)m; (void)dx; }
/* The counter rises at t = counter (1 at t = 0, 2 at t = 1, ...). */
static double toy_event(Inst *m) { return m->terminate ? INFINITY : (double)m->i[0]; }
static void toy_at_event(Inst *m) {
    m->i[0]++;
    if (m->i[0] >= m->i[1]) m->terminate = true;
}
