/* A C closed loop of each rpfc controller (PFC, PFC + NDO, SDRE, IOL + ESO) through the
 * C API: the paper's airframe under a constant external disturbance (plant.c), the
 * controller called once per 10 ms period, its command held over the period (10 RK4
 * steps of 1 ms), the paper's reference (eq 27) for 3 s, and one sample (t = 1.5 s) with
 * a non-finite angle of attack, which the controller rejects (it holds its command).
 *
 * Usage: closed_loop                  one summary line per controller
 *        closed_loop --trace NAME     the command of each period (%.17g), then a line
 *                                     "telemetry fallbacks bad_measurements timing_faults
 *                                     d_hat[0] d_hat[1] d_hat[2]"
 * NAME is pfc, pfc-ndo, sdre or iol-eso. Exits 1 on an API error, 2 on bad usage. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "plant.h"
#include "rpfc.h"

#define PERIODS 300   /* 3 s */
#define TS 0.01       /* the control period of the default parameters (s) */
#define SUBSTEPS 10   /* RK4 steps per period */
#define DROPPED 150   /* the period whose angle of attack is NaN */

typedef struct {
    double u[PERIODS];     /* command of each period (deg) */
    double alpha[PERIODS]; /* angle of attack at each period's start (deg) */
    RpfcTelemetry tel;     /* at the end */
} Flight;

static const double DISTURBANCE[3] = {0.1, 50.0, 1.0};

/* One flight of the controller whose C functions are rpfc_<name>_..., storage type
 * Type, parameters Type##Params: the same eight calls for every controller. */
#define FLY(name, Type)                                                              \
    static int fly_##name(Flight *f) {                                               \
        Type ctrl; /* no heap: the storage is on the stack */                        \
        Type##Params p = rpfc_##name##_default_params();                             \
        Plant plant = plant_paper(DISTURBANCE);                                      \
        double x[3] = {0.0, 0.0, 0.0};                                               \
        int k, j;                                                                    \
        if (rpfc_##name##_init(&ctrl, sizeof ctrl, &p) != RPFC_OK) return 1;         \
        for (k = 0; k < PERIODS; k++) {                                              \
            double t = k * TS;                                                       \
            double alpha = k == DROPPED ? NAN : x[0];                                \
            double u = rpfc_##name##_step(&ctrl, t, alpha, x[1], x[2],               \
                                          reference_eq27, NULL);                     \
            f->u[k] = u;                                                             \
            f->alpha[k] = x[0];                                                      \
            for (j = 0; j < SUBSTEPS; j++) plant_rk4(&plant, x, u, TS / SUBSTEPS);   \
        }                                                                            \
        return rpfc_##name##_telemetry(&ctrl, &f->tel) != RPFC_OK;                   \
    }

FLY(pfc, RpfcPfc)
FLY(pfc_ndo, RpfcPfcNdo)
FLY(sdre, RpfcSdre)
FLY(iol_eso, RpfcIolEso)

static const struct {
    const char *name;
    int (*fly)(Flight *);
} CONTROLLERS[] = {
    {"pfc", fly_pfc},
    {"pfc-ndo", fly_pfc_ndo},
    {"sdre", fly_sdre},
    {"iol-eso", fly_iol_eso},
};
#define N_CONTROLLERS (sizeof CONTROLLERS / sizeof CONTROLLERS[0])

static void summary(const char *name, const Flight *f) {
    double sq = 0.0, umax = 0.0;
    int k;
    for (k = 0; k < PERIODS; k++) {
        double e = reference_eq27(k * TS, NULL) - f->alpha[k];
        sq += e * e;
        if (fabs(f->u[k]) > umax) umax = fabs(f->u[k]);
    }
    printf("%-8s rms error %6.3f deg  max |u| %6.3f deg  alpha(3 s) %7.3f deg  "
           "bad samples %u  timing faults %u  d_hat[1] %7.3f deg/s^2\n",
           name, sqrt(sq / PERIODS), umax, f->alpha[PERIODS - 1], f->tel.bad_measurements,
           f->tel.timing_faults, f->tel.d_hat[1]);
}

int main(int argc, char **argv) {
    static Flight f;
    size_t i;
    if (argc == 1) {
        printf("reference eq 27 for 3 s, disturbance {%g, %g, %g}, sample %d dropped\n",
               DISTURBANCE[0], DISTURBANCE[1], DISTURBANCE[2], DROPPED);
        for (i = 0; i < N_CONTROLLERS; i++) {
            if (CONTROLLERS[i].fly(&f) != 0) return 1;
            summary(CONTROLLERS[i].name, &f);
        }
        return 0;
    }
    for (i = 0; argc == 3 && strcmp(argv[1], "--trace") == 0 && i < N_CONTROLLERS; i++) {
        int k;
        if (strcmp(argv[2], CONTROLLERS[i].name) != 0) continue;
        if (CONTROLLERS[i].fly(&f) != 0) return 1;
        for (k = 0; k < PERIODS; k++) printf("%.17g\n", f.u[k]);
        printf("telemetry %u %u %u %.17g %.17g %.17g\n", f.tel.fallbacks, f.tel.bad_measurements,
               f.tel.timing_faults, f.tel.d_hat[0], f.tel.d_hat[1], f.tel.d_hat[2]);
        return 0;
    }
    fprintf(stderr, "usage: %s [--trace pfc|pfc-ndo|sdre|iol-eso]\n", argv[0]);
    return 2;
}
