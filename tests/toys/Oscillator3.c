/* Oscillator3, the FMI 3.0 Oscillator: x'' = -w^2 x as Model Exchange (states x, v),
 * x(0) = 1, v(0) = 0, and a time event at t_kick = 1 s where v jumps by `kick`:
 * x(t) = cos(w t) before it and cos(w t) + kick sin(w (t - t_kick)) / w after. Its
 * Co-Simulation side steps the same solution in closed form. */
#define MODEL_TOKEN "{8e1d7c3b-2a4f-4b6e-9d0c-1f2e3d4c5b6a}"
#define N_FLOAT64 6 /* vr 1: x, 2: v, 3: der(x), 4: der(v), 5: w, 6: kick (f[vr - 1]) */
#define N_INT32 0
#define N_BOOLEAN 0
#define N_STRING 0
#define N_STATES 2
#define TOY_ME
#include "toy3.h"

static const int toy_states[N_STATES] = {0, 1};
#define T_KICK 1.0

static void toy_start(Inst *m) {
    m->f[0] = 1;
    m->f[1] = 0;
    m->f[4] = 2;
    m->f[5] = 1;
    m->kicked = 0;
}

static void toy_derivatives(Inst *m, double dx[]) {
    dx[0] = m->f[1];
    dx[1] = -m->f[4] * m->f[4] * m->f[0];
}

static void toy_outputs(Inst *m) {
    double dx[2];
    toy_derivatives(m, dx);
    m->f[2] = dx[0];
    m->f[3] = dx[1];
}

static double toy_event(Inst *m) { return m->kicked ? INFINITY : T_KICK; }
static void toy_at_event(Inst *m) {
    m->f[1] += m->f[5];
    m->kicked = 1;
}

static double toy_step(Inst *m, double t, double h) {
    double w = m->f[4], t1 = t + h;
    m->f[0] = cos(w * t1) + (t1 >= T_KICK ? m->f[5] * sin(w * (t1 - T_KICK)) / w : 0);
    m->f[1] = -w * sin(w * t1) + (t1 >= T_KICK ? m->f[5] * cos(w * (t1 - T_KICK)) : 0);
    return t1;
}
