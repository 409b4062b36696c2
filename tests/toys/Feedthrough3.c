/* Feedthrough3, the FMI 3.0 Feedthrough: each input of the four scalar types the master
 * reads (Float64, Int32, Boolean, String) to an output, and a Float64 state that
 * integrates the Float64 input. The model description also declares an Int64 output
 * and a Float64 array, which this toy does not implement: a master that reads scalar
 * Float64, Int32, Boolean and String only must skip them, and never call for them. */
#define MODEL_TOKEN "{6b1d4e2a-8c3f-4a5b-9d7e-1f0a2b3c4d5e}"
#define N_FLOAT64 4 /* vr 1: x_in, 2: x_out, 3: integral, 4: gain */
#define N_INT32 2   /* vr 5: n_in, 6: n_out */
#define N_BOOLEAN 2 /* vr 7: b_in, 8: b_out */
#define N_STRING 3  /* vr 9: s_in, 10: s_out, 11: resources (the resourcePath given) */
#include "toy3.h"

static void toy_start(Inst *m) {
    m->f[0] = 0.5;
    m->f[3] = 2;
    m->i[0] = 3;
    m->b[0] = true;
    set_text(&m->s[0], "rail");
}

static void toy_outputs(Inst *m) {
    m->f[1] = m->f[3] * m->f[0];
    m->i[1] = 2 * m->i[0];
    m->b[1] = !m->b[0];
    set_text(&m->s[1], m->s[0]);
    set_text(&m->s[2], m->resources);
}

static double toy_step(Inst *m, double t, double h) {
    (void)t;
    m->f[2] += h * m->f[0];
    return t + h;
}
