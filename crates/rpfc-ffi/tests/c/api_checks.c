/* The C API's contract, from C, for each controller: sizes, every refusal (null
 * pointers, small storage, a parameter out of range, storage never initialized or of
 * another controller), a rejected sample, the timing contract, the schedule, the reset;
 * then what only some controllers have (SDRE's gain, the ESO's estimate, PFC + NDO's
 * design condition from the atmosphere and its rise-time table; every controller's
 * grids over Mach x altitude).
 * Prints nothing and exits 0 when every check holds; else names the first that failed. */
#include <math.h>
#include <stdio.h>

#include "rpfc.h"

#define CHECK(cond)                                                                  \
    do {                                                                             \
        if (!(cond)) {                                                               \
            fprintf(stderr, "%s: check failed: %s\n", __func__, #cond);              \
            return 1;                                                                \
        }                                                                            \
    } while (0)

static double ramp(double t, void *user) {
    (void)user;
    return 2.0 + t;
}

static int counters(const RpfcTelemetry *t, unsigned fallbacks, unsigned bad, unsigned timing) {
    return t->fallbacks == fallbacks && t->bad_measurements == bad && t->timing_faults == timing;
}

/* The contract of the controller rpfc_<name>_... (storage Type, parameters Type##Params);
 * `keeps_time`: 1 when the controller counts timing faults (PFC + NDO, IOL + ESO). */
#define CHECKS(name, Type, keeps_time)                                               \
    static int check_##name(void) {                                                  \
        static Type never; /* zeroed, never initialized */                           \
        Type ctrl, other;                                                            \
        Type##Params p = rpfc_##name##_default_params(), bad = p;                    \
        RpfcTelemetry tel;                                                           \
        double u0, u1;                                                               \
        CHECK(rpfc_##name##_size() <= sizeof(Type));                                 \
        CHECK(rpfc_##name##_align() <= _Alignof(Type));                              \
        CHECK(rpfc_##name##_init(&ctrl, sizeof ctrl, &p) == RPFC_OK);                \
        /* refusals leave the storage alone */                                       \
        bad.u_limit = -1.0;                                                          \
        CHECK(rpfc_##name##_init(&other, sizeof other, &bad) == RPFC_ERR_PARAM);     \
        CHECK(rpfc_##name##_init(NULL, sizeof other, &p) == RPFC_ERR_NULL);          \
        CHECK(rpfc_##name##_init(&other, sizeof other, NULL) == RPFC_ERR_NULL);      \
        CHECK(rpfc_##name##_init(&other, 8, &p) == RPFC_ERR_STORAGE);                \
        CHECK(rpfc_##name##_init(&never, sizeof never, &bad) == RPFC_ERR_PARAM);     \
        CHECK(rpfc_##name##_telemetry(&never, &tel) == RPFC_ERR_STATE);              \
        CHECK(rpfc_##name##_step(&never, 0.0, 1.0, 0.0, 0.0, ramp, NULL) == 0.0);    \
        CHECK(rpfc_##name##_schedule(&never, 3.0, 6096.0) == RPFC_ERR_STATE);        \
        CHECK(rpfc_##name##_reset(&never) == RPFC_ERR_STATE);                        \
        CHECK(rpfc_##name##_step(NULL, 0.0, 1.0, 0.0, 0.0, ramp, NULL) == 0.0);      \
        CHECK(rpfc_##name##_step(&ctrl, 0.0, 1.0, 0.0, 0.0, NULL, NULL) == 0.0);     \
        CHECK(rpfc_##name##_telemetry(NULL, &tel) == RPFC_ERR_NULL);                 \
        CHECK(rpfc_##name##_telemetry(&ctrl, NULL) == RPFC_ERR_NULL);                \
        CHECK(rpfc_##name##_schedule(NULL, 3.0, 6096.0) == RPFC_ERR_NULL);           \
        CHECK(rpfc_##name##_reset(NULL) == RPFC_ERR_NULL);                           \
        /* a rejected sample holds the last command */                               \
        u0 = rpfc_##name##_step(&ctrl, 0.0, 1.0, 0.0, 0.0, ramp, NULL);              \
        u1 = rpfc_##name##_step(&ctrl, 0.01, NAN, 0.0, 0.0, ramp, NULL);             \
        CHECK(u0 != 0.0 && u1 == u0 && fabs(u0) <= p.u_limit);                       \
        /* 2.5 periods after the last valid sample: off the fixed rate */            \
        rpfc_##name##_step(&ctrl, 0.025, 1.0, 0.0, 0.0, ramp, NULL);                 \
        CHECK(rpfc_##name##_telemetry(&ctrl, &tel) == RPFC_OK);                      \
        CHECK(counters(&tel, 0, 1, keeps_time));                                     \
        /* the schedule: a condition, a non-finite one (ignored, counted) */         \
        CHECK(rpfc_##name##_schedule(&ctrl, 2.5, 10000.0) == RPFC_OK);               \
        CHECK(rpfc_##name##_schedule(&ctrl, NAN, 0.0) == RPFC_ERR_PARAM);            \
        u0 = rpfc_##name##_step(&ctrl, 0.035, 1.0, 0.0, 0.0, ramp, NULL);            \
        CHECK(isfinite(u0) && fabs(u0) <= p.u_limit);                                \
        CHECK(rpfc_##name##_telemetry(&ctrl, &tel) == RPFC_OK);                      \
        CHECK(counters(&tel, 0, 2, keeps_time));                                     \
        /* the reset clears the counters */                                          \
        CHECK(rpfc_##name##_reset(&ctrl) == RPFC_OK);                                \
        CHECK(rpfc_##name##_telemetry(&ctrl, &tel) == RPFC_OK);                      \
        CHECK(counters(&tel, 0, 0, 0));                                              \
        return 0;                                                                    \
    }

CHECKS(pfc, RpfcPfc, 0)
CHECKS(pfc_ndo, RpfcPfcNdo, 1)
CHECKS(sdre, RpfcSdre, 0)
CHECKS(iol_eso, RpfcIolEso, 1)

/* What only some controllers have. */
static int check_extras(void) {
    RpfcPfc pfc;
    RpfcSdre sdre;
    RpfcIolEso iol;
    RpfcPfcParams pp = rpfc_pfc_default_params();
    RpfcSdreParams sp = rpfc_sdre_default_params();
    RpfcIolEsoParams ip = rpfc_iol_eso_default_params();
    RpfcTelemetry tel;
    double k[3] = {0.0, 0.0, 0.0}, z[4] = {0.0, 0.0, 0.0, 0.0};
    CHECK(rpfc_pfc_init(&pfc, sizeof pfc, &pp) == RPFC_OK);
    CHECK(rpfc_sdre_init(&sdre, sizeof sdre, &sp) == RPFC_OK);
    CHECK(rpfc_iol_eso_init(&iol, sizeof iol, &ip) == RPFC_OK);
    /* storage of another controller is refused, not read as this one */
    CHECK(rpfc_sdre_telemetry((const RpfcSdre *)(const void *)&pfc, &tel) == RPFC_ERR_STATE);
    CHECK(rpfc_pfc_ndo_step((RpfcPfcNdo *)(void *)&pfc, 0.0, 1.0, 0.0, 0.0, ramp, NULL) == 0.0);
    CHECK(rpfc_pfc_ndo_reset((RpfcPfcNdo *)(void *)&pfc) == RPFC_ERR_STATE);
    /* SDRE's gain after a Riccati solve; the ESO's estimate after a sample */
    rpfc_sdre_step(&sdre, 0.0, 1.0, 0.0, 0.0, ramp, NULL);
    CHECK(rpfc_sdre_gain(&sdre, k) == RPFC_OK && k[0] != 0.0 && k[1] != 0.0);
    CHECK(rpfc_sdre_gain(&sdre, NULL) == RPFC_ERR_NULL);
    CHECK(rpfc_sdre_gain((const RpfcSdre *)(const void *)&iol, k) == RPFC_ERR_STATE);
    rpfc_iol_eso_step(&iol, 0.0, 1.5, 0.0, 0.0, ramp, NULL);
    CHECK(rpfc_iol_eso_estimate(&iol, z) == RPFC_OK && z[0] == 1.5);
    CHECK(rpfc_iol_eso_estimate(NULL, z) == RPFC_ERR_NULL);
    /* 0/1 flags are 0 or 1 */
    sp.warm_start = 2;
    CHECK(rpfc_sdre_init(&sdre, sizeof sdre, &sp) == RPFC_ERR_PARAM);
    ip.design.use_atmosphere = 1;
    ip.design.altitude = 40000.0;
    CHECK(rpfc_iol_eso_init(&iol, sizeof iol, &ip) == RPFC_ERR_PARAM);
    pp.n_coincidence = 9;
    CHECK(rpfc_pfc_init(&pfc, sizeof pfc, &pp) == RPFC_ERR_PARAM);
    return 0;
}

/* PFC + NDO: the design condition from the atmosphere, a rise-time table. */
static int check_pfc_ndo_schedule(void) {
    RpfcPfcNdoParams s = rpfc_pfc_ndo_default_params();
    RpfcPfcNdo c;
    RpfcTelemetry tel;
    double u;
    s.use_atmosphere = 1;
    s.altitude = 6096.0;
    s.n_rise_time_table = 2;
    s.rise_time_table[0][0] = 2.0;
    s.rise_time_table[0][1] = 0.25;
    s.rise_time_table[1][0] = 3.0;
    s.rise_time_table[1][1] = 0.2;
    CHECK(rpfc_pfc_ndo_init(&c, sizeof c, &s) == RPFC_OK);
    CHECK(rpfc_pfc_ndo_schedule(&c, 2.5, 10000.0) == RPFC_OK);
    u = rpfc_pfc_ndo_step(&c, 0.0, 1.0, 0.0, 0.0, ramp, NULL);
    CHECK(isfinite(u) && fabs(u) <= 20.0);
    CHECK(rpfc_pfc_ndo_telemetry(&c, &tel) == RPFC_OK && counters(&tel, 0, 0, 0));
    s.altitude = 40000.0;
    CHECK(rpfc_pfc_ndo_init(&c, sizeof c, &s) == RPFC_ERR_PARAM);
    s.altitude = 6096.0;
    s.rise_time_table[1][0] = 1.0; /* Mach not increasing */
    CHECK(rpfc_pfc_ndo_init(&c, sizeof c, &s) == RPFC_ERR_PARAM);
    return 0;
}

/* A grid of `width` numbers per point over Mach {2, 4} x altitude {0, 20 km}, each
 * point's numbers `v[k] * (1 + bump * i)` (point i). */
static RpfcGrid grid(unsigned width, const double *v, double bump) {
    RpfcGrid g = {{2.0, 4.0}, 2, {0.0, 20000.0}, 2, width, {0}};
    for (unsigned i = 0; i < 4; i++) {
        for (unsigned k = 0; k < width; k++) {
            g.values[i * width + k] = v[k] * (1.0 + bump * i);
        }
    }
    return g;
}

/* Fly `steps` periods at (mach, altitude) told each period; the last command. */
static double fly_pfc_ndo(RpfcPfcNdo *c, double mach, double altitude, int steps) {
    double u = 0.0;
    for (int k = 0; k < steps; k++) {
        if (rpfc_pfc_ndo_schedule(c, mach, altitude) != RPFC_OK) {
            return NAN;
        }
        u = rpfc_pfc_ndo_step(c, 0.01 * k, 1.0 + 0.01 * k, 0.1, 0.5, ramp, NULL);
    }
    return u;
}

/* The _set_grid functions: a constant grid is the fixed design bit for bit, a grid
 * that varies changes the command, refusals leave the controller as it was. */
static int check_grids(void) {
    RpfcPfcNdoParams p = rpfc_pfc_ndo_default_params();
    RpfcPfcNdo fixed, sched;
    const double gains[3] = {20.0, 30.0, 40.0}, tr = 0.2;
    RpfcGrid g3 = grid(3, gains, 0.0), g1 = grid(1, &tr, 0.0);
    double a, b;
    p.use_atmosphere = 1;
    CHECK(rpfc_pfc_ndo_init(&fixed, sizeof fixed, &p) == RPFC_OK);
    CHECK(rpfc_pfc_ndo_init(&sched, sizeof sched, &p) == RPFC_OK);
    CHECK(rpfc_pfc_ndo_set_grid(&sched, RPFC_KEY_NDO_GAINS, &g3) == RPFC_OK);
    CHECK(rpfc_pfc_ndo_set_grid(&sched, RPFC_KEY_PFC_RISE_TIME, &g1) == RPFC_OK);
    a = fly_pfc_ndo(&fixed, 3.0, 6096.0, 50);
    b = fly_pfc_ndo(&sched, 3.0, 6096.0, 50);
    CHECK(isfinite(a) && a == b);
    /* gains that grow with the point index: at (3, 10 km) the NDO is another design */
    g3 = grid(3, gains, 0.5);
    CHECK(rpfc_pfc_ndo_set_grid(&sched, RPFC_KEY_NDO_GAINS, &g3) == RPFC_OK);
    {
        RpfcTelemetry tf, ts;
        fly_pfc_ndo(&fixed, 3.0, 10000.0, 5);
        fly_pfc_ndo(&sched, 3.0, 10000.0, 5);
        CHECK(rpfc_pfc_ndo_telemetry(&fixed, &tf) == RPFC_OK && rpfc_pfc_ndo_telemetry(&sched, &ts) == RPFC_OK);
        CHECK(tf.d_hat[0] != ts.d_hat[0] && tf.d_hat[2] != ts.d_hat[2]);
    }
    /* refusals: a key of another controller, a grid of the wrong width, Mach not
     * increasing, too many points, a null controller */
    CHECK(rpfc_pfc_ndo_set_grid(&sched, RPFC_KEY_SDRE_R, &g1) == RPFC_ERR_PARAM);
    CHECK(rpfc_pfc_ndo_set_grid(&sched, RPFC_KEY_NDO_GAINS, &g1) == RPFC_ERR_PARAM);
    g1.mach[1] = 1.0;
    CHECK(rpfc_pfc_ndo_set_grid(&sched, RPFC_KEY_PFC_RISE_TIME, &g1) == RPFC_ERR_PARAM);
    g1.mach[1] = 4.0;
    g1.n_mach = 8;
    g1.n_altitude = 8;
    CHECK(rpfc_pfc_ndo_set_grid(&sched, RPFC_KEY_PFC_RISE_TIME, &g1) == RPFC_ERR_PARAM);
    CHECK(rpfc_pfc_ndo_set_grid(NULL, RPFC_KEY_PFC_RISE_TIME, NULL) == RPFC_ERR_NULL);
    /* null: fixed again; plain PFC has no NDO gains */
    CHECK(rpfc_pfc_ndo_set_grid(&sched, RPFC_KEY_NDO_GAINS, NULL) == RPFC_OK);
    {
        RpfcPfc pfc;
        RpfcPfcParams pp = rpfc_pfc_default_params();
        CHECK(rpfc_pfc_init(&pfc, sizeof pfc, &pp) == RPFC_OK);
        CHECK(rpfc_pfc_set_grid(&pfc, RPFC_KEY_NDO_GAINS, &g3) == RPFC_ERR_PARAM);
    }
    /* SDRE and IOL + ESO take theirs */
    {
        RpfcSdre sdre;
        RpfcSdreParams sp = rpfc_sdre_default_params();
        const double q[3] = {100.0, 4.0, 1.0}, r = 10.0;
        RpfcGrid gq = grid(3, q, 0.1), gr = grid(1, &r, 0.1);
        CHECK(rpfc_sdre_init(&sdre, sizeof sdre, &sp) == RPFC_OK);
        CHECK(rpfc_sdre_set_grid(&sdre, RPFC_KEY_SDRE_Q, &gq) == RPFC_OK);
        CHECK(rpfc_sdre_set_grid(&sdre, RPFC_KEY_SDRE_R, &gr) == RPFC_OK);
        CHECK(rpfc_sdre_set_grid(&sdre, RPFC_KEY_PFC_RISE_TIME, &gr) == RPFC_ERR_PARAM);
        CHECK(rpfc_sdre_schedule(&sdre, 2.5, 5000.0) == RPFC_OK);
        CHECK(isfinite(rpfc_sdre_step(&sdre, 0.0, 1.0, 0.0, 0.0, ramp, NULL)));
    }
    {
        RpfcIolEso iol;
        RpfcIolEsoParams ip = rpfc_iol_eso_default_params();
        const double w[3] = {10.0, 100.0, 20.0};
        RpfcGrid gc = grid(1, &w[0], 0.1), go = grid(1, &w[1], 0.1), gf = grid(1, &w[2], 0.1);
        CHECK(rpfc_iol_eso_init(&iol, sizeof iol, &ip) == RPFC_OK);
        CHECK(rpfc_iol_eso_set_grid(&iol, RPFC_KEY_IOL_ESO_CONTROL_BANDWIDTH, &gc) == RPFC_OK);
        CHECK(rpfc_iol_eso_set_grid(&iol, RPFC_KEY_IOL_ESO_OBSERVER_BANDWIDTH, &go) == RPFC_OK);
        CHECK(rpfc_iol_eso_set_grid(&iol, RPFC_KEY_IOL_ESO_PREFILTER_BANDWIDTH, &gf) == RPFC_OK);
        CHECK(rpfc_iol_eso_set_grid(&iol, RPFC_KEY_SDRE_Q, &gc) == RPFC_ERR_PARAM);
        CHECK(rpfc_iol_eso_schedule(&iol, 3.5, 15000.0) == RPFC_OK);
        CHECK(isfinite(rpfc_iol_eso_step(&iol, 0.0, 1.0, 0.0, 0.0, ramp, NULL)));
    }
    return 0;
}

int main(void) {
    return check_pfc() || check_pfc_ndo() || check_sdre() || check_iol_eso() || check_extras() ||
           check_pfc_ndo_schedule() || check_grids();
}
