/* Feedthrough: inputs and parameters of every FMI 2.0 type (Real, Integer, Boolean,
 * String, Enumeration) passed to outputs of the same type, plus the time, the step
 * count and a String that changes at every step (with a comma and quotes in it, for
 * the CSV writer). */
#define MODEL_GUID "{a7f3c2d1-6e5b-4a49-8c3d-2b1a0f9e8d7c}"
#define N_REAL 4    /* Real_input, Real_tunable_parameter, Real_output, time_output */
#define N_INTEGER 6 /* Integer_input, Integer_parameter, Integer_output, Enumeration_input, Enumeration_output, steps */
#define N_BOOLEAN 3 /* Boolean_input, Boolean_parameter, Boolean_output */
#define N_STRING 4  /* String_input, String_parameter, String_output, String_steps */
#include "toy.h"

static void toy_start(Inst *m) {
    m->r[0] = 0;
    m->r[1] = 0.25;
    m->i[0] = 0;
    m->i[1] = 7;
    m->i[3] = 1;
    m->b[0] = 0;
    m->b[1] = 0;
    set_text(&m->s[0], "in");
    set_text(&m->s[1], "-param");
}

static void toy_outputs(Inst *m) {
    char buf[512];
    m->r[2] = 2 * m->r[0] + m->r[1];
    m->r[3] = m->time;
    m->i[2] = m->i[0] + m->i[1];
    m->i[4] = m->i[3];
    m->i[5] = m->steps;
    m->b[2] = m->b[0] != m->b[1];
    snprintf(buf, sizeof buf, "%s%s", m->s[0], m->s[1]);
    set_text(&m->s[2], buf);
    snprintf(buf, sizeof buf, "%d steps, \"%s\"", m->steps, m->s[0]);
    set_text(&m->s[3], buf);
}

static fmi2Status toy_step(Inst *m, double t, double h) {
    (void)m; (void)t; (void)h;
    return fmi2OK;
}
