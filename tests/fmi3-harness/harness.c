/* A minimal FMI 3.0 Co-Simulation master in C, built for the host and for aarch64
 * (tests/test_fmi3.py runs the aarch64 build under qemu-user): BogieTrack's
 * accelerations into CccDetector at 2048 Hz, every output printed as a hexadecimal
 * float, so two builds agree only if every bit does.
 *
 * usage: harness BOGIE_SO BOGIE_RES BOGIE_TOKEN DET_SO DET_RES DET_TOKEN SECONDS KMH DEGREE
 *        VR... (BogieTrack: V damper2_failure a_b1 a_b2; CccDetector: a1 a2 V ccc
 *        windows fault suspect_axle degree2)
 */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *inst_t;
typedef int status_t;
typedef void (*log_t)(void *, status_t, const char *, const char *);
typedef inst_t (*instantiate_t)(const char *, const char *, const char *, bool, bool, bool, bool,
                                const uint32_t *, size_t, void *, log_t, void *);
typedef status_t (*enter_init_t)(inst_t, bool, double, double, bool, double);
typedef status_t (*inst_fn_t)(inst_t);
typedef status_t (*set_f64_t)(inst_t, const uint32_t *, size_t, const double *, size_t);
typedef status_t (*get_f64_t)(inst_t, const uint32_t *, size_t, double *, size_t);
typedef status_t (*get_i32_t)(inst_t, const uint32_t *, size_t, int32_t *, size_t);
typedef status_t (*get_bool_t)(inst_t, const uint32_t *, size_t, bool *, size_t);
typedef status_t (*do_step_t)(inst_t, double, double, bool, bool *, bool *, bool *, double *);
typedef void (*free_t)(inst_t);

struct fmu {
    instantiate_t instantiate;
    enter_init_t enter_init;
    inst_fn_t exit_init, terminate;
    set_f64_t set_f64;
    get_f64_t get_f64;
    get_i32_t get_i32;
    get_bool_t get_bool;
    do_step_t do_step;
    free_t free_instance;
    inst_t inst;
};

static void logger(void *env, status_t status, const char *category, const char *message) {
    (void)env;
    fprintf(stderr, "[%d] %s: %s\n", status, category, message);
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(2);
    }
    return f;
}

static void load(struct fmu *m, const char *so, const char *res, const char *token, const char *name) {
    void *lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen %s: %s\n", so, dlerror());
        exit(2);
    }
    m->instantiate = (instantiate_t)sym(lib, "fmi3InstantiateCoSimulation");
    m->enter_init = (enter_init_t)sym(lib, "fmi3EnterInitializationMode");
    m->exit_init = (inst_fn_t)sym(lib, "fmi3ExitInitializationMode");
    m->terminate = (inst_fn_t)sym(lib, "fmi3Terminate");
    m->set_f64 = (set_f64_t)sym(lib, "fmi3SetFloat64");
    m->get_f64 = (get_f64_t)sym(lib, "fmi3GetFloat64");
    m->get_i32 = (get_i32_t)sym(lib, "fmi3GetInt32");
    m->get_bool = (get_bool_t)sym(lib, "fmi3GetBoolean");
    m->do_step = (do_step_t)sym(lib, "fmi3DoStep");
    m->free_instance = (free_t)sym(lib, "fmi3FreeInstance");
    m->inst = m->instantiate(name, token, res, false, false, false, false, NULL, 0, NULL, logger, NULL);
    if (!m->inst) {
        fprintf(stderr, "%s: instantiation failed\n", name);
        exit(2);
    }
}

static void check(status_t s, const char *what) {
    if (s != 0) {
        fprintf(stderr, "%s: status %d\n", what, s);
        exit(3);
    }
}

int main(int argc, char **argv) {
    if (argc != 10 + 12) {
        fprintf(stderr, "usage: see harness.c\n");
        return 1;
    }
    uint32_t vr[12];
    for (int k = 0; k < 12; k++) vr[k] = (uint32_t)strtoul(argv[10 + k], NULL, 10);
    enum { B_V, B_D2, B_A1, B_A2, D_A1, D_A2, D_V, D_CCC, D_WIN, D_FAULT, D_AXLE, D_DEG2 };
    struct fmu b, d;
    load(&b, argv[1], argv[2], argv[3], "bogie");
    load(&d, argv[4], argv[5], argv[6], "detector");
    double seconds = atof(argv[7]), v = atof(argv[8]) / 3.6, degree = atof(argv[9]);
    const double h = 1.0 / 2048.0;
    check(b.enter_init(b.inst, false, 0, 0, false, 0), "bogie init");
    check(d.enter_init(d.inst, false, 0, 0, false, 0), "detector init");
    check(b.set_f64(b.inst, &vr[B_V], 1, &v, 1), "set V");
    check(b.set_f64(b.inst, &vr[B_D2], 1, &degree, 1), "set degree");
    check(b.exit_init(b.inst), "bogie exit");
    check(d.exit_init(d.inst), "detector exit");
    int32_t windows = 0;
    long n = (long)(seconds * 2048.0);
    for (long i = 0; i < n; i++) {
        double t = i * h, a[2], in[3], last;
        bool event, stop, early;
        check(b.get_f64(b.inst, &vr[B_A1], 2, a, 2), "get a_b1 a_b2");
        in[0] = a[0];
        in[1] = a[1];
        in[2] = v;
        check(d.set_f64(d.inst, &vr[D_A1], 3, in, 3), "set a1 a2 V");
        check(b.do_step(b.inst, t, h, true, &event, &stop, &early, &last), "bogie step");
        check(d.do_step(d.inst, t, h, true, &event, &stop, &early, &last), "detector step");
        printf("%a %a\n", a[0], a[1]);
        int32_t w, axle;
        bool fault;
        double out[2];
        check(d.get_i32(d.inst, &vr[D_WIN], 1, &w, 1), "get windows");
        if (w != windows) {
            windows = w;
            uint32_t two[2] = {vr[D_CCC], vr[D_DEG2]};
            check(d.get_f64(d.inst, two, 2, out, 2), "get ccc degree2");
            check(d.get_bool(d.inst, &vr[D_FAULT], 1, &fault, 1), "get fault");
            check(d.get_i32(d.inst, &vr[D_AXLE], 1, &axle, 1), "get suspect_axle");
            printf("window %d at %a: ccc %a degree2 %a fault %d axle %d\n", w, last, out[0], out[1], fault, axle);
        }
    }
    check(b.terminate(b.inst), "bogie terminate");
    check(d.terminate(d.inst), "detector terminate");
    b.free_instance(b.inst);
    d.free_instance(d.inst);
    return 0;
}
