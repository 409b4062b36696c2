/* Ball: a ball dropped from h = 1 m, h'' = -g, bouncing with v -> -e v where it meets
 * the ground: Model Exchange with one event indicator (a state event), for a master's
 * event location to be checked against the closed form (impacts at t1 = sqrt(2 h0/g),
 * then every 2 e^k v1 / g). The indicator is h while falling and 1 while rising, so it
 * is away from 0 at every restart. Model Exchange only. */
#define MODEL_GUID "{b0a11e55-3c2d-4e1f-8a9b-7c6d5e4f3a21}"
#define N_REAL 6 /* 0: h, 1: v, 2: der(h), 3: der(v), 4: g, 5: e */
#define N_STATES 2
#define N_INDICATORS 1
#define TOY_ME
#include "toy.h"

static const fmi2ValueReference toy_states[N_STATES] = {0, 1};

static void toy_start(Inst *m) {
    m->r[0] = 1;
    m->r[1] = 0;
    m->r[4] = 9.81;
    m->r[5] = 0.7;
}

static void toy_derivatives(Inst *m, double dx[]) {
    dx[0] = m->r[1];
    dx[1] = -m->r[4];
}

static void toy_outputs(Inst *m) {
    double dx[2];
    toy_derivatives(m, dx);
    m->r[2] = dx[0];
    m->r[3] = dx[1];
}

static double toy_event(Inst *m) { (void)m; return INFINITY; }
static void toy_at_event(Inst *m) { (void)m; }
static void toy_indicators(Inst *m, double z[]) { z[0] = m->r[1] < 0 ? m->r[0] : 1.0; }
static void toy_at_state_event(Inst *m) {
    if (m->r[0] <= 0 && m->r[1] < 0) m->r[1] = -m->r[5] * m->r[1];
}

static fmi2Status toy_step(Inst *m, double t, double h) {
    (void)t; (void)h;
    say(m, fmi2Error, "fmi2DoStep: Ball is Model Exchange only");
    return fmi2Error;
}
