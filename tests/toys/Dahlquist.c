/* Dahlquist: x' = -k x by forward Euler on the model's own grid of DT (as the
 * Modelica Reference-FMUs integrate: the result does not hang on the last bit of the
 * master's step h, which fmpy computes as t_{k+1} - t_k and we pass as h), x(0) set
 * by the master: x is an output with initial="exact", which FMI 2.0 lets a master
 * set before the end of initialisation (fmpy does: BouncingBall's h). */
#define MODEL_GUID "{0f1e2d3c-4b5a-4968-8776-a5b4c3d2e1f0}"
#define N_REAL 4 /* 0: x, 1: der(x), 2: k, 3: c (constant) */
#include "toy.h"

static void toy_start(Inst *m) {
    m->r[0] = 1;
    m->r[2] = 1;
    m->r[3] = 2;
}

static void toy_outputs(Inst *m) { m->r[1] = -m->r[2] * m->r[0]; }

#define DT 0.01

static fmi2Status toy_step(Inst *m, double t, double h) {
    (void)t;
    long n = lround(h / DT);
    for (long k = 0; k < (n > 0 ? n : 1); k++) m->r[0] += DT * (-m->r[2] * m->r[0]);
    return fmi2OK;
}
