/* Oscillator: x'' = -w^2 x as Model Exchange (states x, v), x(0) = 1, v(0) = 0, and a
 * time event at t_kick where v jumps by `kick`: x(t) = cos(w t) before it and
 * cos(w t) + kick sin(w (t - t_kick)) / w after, for a master's ME solver and event
 * handling to be checked against. Its Co-Simulation side steps the same solution in
 * closed form. */
#define MODEL_GUID "{5a3c1e2f-7b6d-4c8e-9f01-2b3c4d5e6f70}"
#define N_REAL 6 /* 0: x, 1: v, 2: der(x), 3: der(v), 4: w, 5: kick */
#define N_STATES 2
#define TOY_ME
#include "toy.h"

static const fmi2ValueReference toy_states[N_STATES] = {0, 1};
#define T_KICK 1.0
/* Whether the kick happened: an Integer of the instance's no variable declares. */
#define KICKED(m) ((m)->i[0])

static void toy_start(Inst *m) {
    m->r[0] = 1;
    m->r[1] = 0;
    m->r[4] = 2;
    m->r[5] = 1;
    KICKED(m) = 0;
}

static void toy_derivatives(Inst *m, double dx[]) {
    dx[0] = m->r[1];
    dx[1] = -m->r[4] * m->r[4] * m->r[0];
}

static void toy_outputs(Inst *m) {
    double dx[2];
    toy_derivatives(m, dx);
    m->r[2] = dx[0];
    m->r[3] = dx[1];
}

static double toy_event(Inst *m) { return KICKED(m) ? INFINITY : T_KICK; }
static void toy_at_event(Inst *m) {
    m->r[1] += m->r[5];
    KICKED(m) = 1;
}

static fmi2Status toy_step(Inst *m, double t, double h) {
    double w = m->r[4], t1 = t + h;
    m->r[0] = cos(w * t1) + (t1 >= T_KICK ? m->r[5] * sin(w * (t1 - T_KICK)) / w : 0);
    m->r[1] = -w * sin(w * t1) + (t1 >= T_KICK ? m->r[5] * cos(w * (t1 - T_KICK)) : 0);
    return fmi2OK;
}
