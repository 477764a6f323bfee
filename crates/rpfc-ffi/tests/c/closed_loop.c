/* A closed loop in C against the rpfc PFC + NDO library: the nominal airframe of the
 * paper (Table 1, eq 2) under a constant external disturbance, integrated with RK4 at
 * 1 ms, the command held over each 10 ms control period, the eq (27) reference for 3 s,
 * one sample (k = 150) with a NaN angle of attack.
 * Prints one command per line (%.17g); exits non-zero on an API error. */
#include <math.h>
#include <stdio.h>
#include "rpfc.h"

static const double PI = 3.14159265358979323846;

typedef struct { double k1, k2, cn, cm, an, bn, dn, am, bm, dm, tau; } Airframe;

static Airframe airframe(void) {
    double rho = 0.654, v = 947.6, s = 4.087e-2, m = 4410.0, iyy = 247.44, d = 0.229, mach = 3.0;
    double q = 0.5 * rho * v * v;
    Airframe a;
    a.k1 = 180.0 * q * s / (PI * m * v);
    a.k2 = 180.0 * q * s * d / (PI * iyy);
    a.an = 1.03e-4; a.bn = -9.45e-3; a.cn = -1.7e-1 * (2.0 - mach / 3.0); a.dn = -3.4e-2;
    a.am = 2.15e-4; a.bm = -1.95e-2; a.cm = 5.1e-2 * (-7.0 + 8.0 * mach / 3.0); a.dm = -2.06e-1;
    a.tau = 0.1;
    return a;
}

static const double D[3] = {0.1, 50.0, 1.0}; /* constant external disturbance */

static void deriv(const Airframe *a, const double x[3], double u, double out[3]) {
    double al = x[0], c = cos(al * PI / 180.0);
    double f1 = a->k1 * (a->an * al * al * al + a->bn * fabs(al) * al + a->cn * al) * c;
    double b1 = a->k1 * a->dn * c;
    double f2 = a->k2 * (a->am * al * al * al + a->bm * fabs(al) * al + a->cm * al);
    double b2 = a->k2 * a->dm;
    out[0] = f1 + x[1] + b1 * x[2] + D[0];
    out[1] = f2 + b2 * x[2] + D[1];
    out[2] = (u - x[2]) / a->tau + D[2];
}

static void rk4(const Airframe *a, double x[3], double u, double h) {
    double k1[3], k2[3], k3[3], k4[3], y[3];
    int i;
    deriv(a, x, u, k1);
    for (i = 0; i < 3; i++) y[i] = x[i] + 0.5 * h * k1[i];
    deriv(a, y, u, k2);
    for (i = 0; i < 3; i++) y[i] = x[i] + 0.5 * h * k2[i];
    deriv(a, y, u, k3);
    for (i = 0; i < 3; i++) y[i] = x[i] + h * k3[i];
    deriv(a, y, u, k4);
    for (i = 0; i < 3; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

static double eq27(double t, void *user) {
    (void)user;
    if (t < 2.0) return 15.0;
    if (t < 4.0) return -10.0;
    if (t < 6.0) return 0.0;
    return 10.0 * sin(2.0 * PI * t / 3.0);
}

int main(void) {
    RpfcPfcNdo ctrl;
    RpfcPfcNdoParams p = rpfc_pfc_ndo_default_params();
    RpfcTelemetry tel;
    Airframe a = airframe();
    double x[3] = {0.0, 0.0, 0.0};
    int k, j;
    if (rpfc_pfc_ndo_size() > sizeof ctrl) return 10;
    if (rpfc_pfc_ndo_init(&ctrl, sizeof ctrl, &p) != RPFC_OK) return 11;
    /* a bad parameter is refused */
    {
        RpfcPfcNdoParams bad = p;
        RpfcPfcNdo other;
        bad.rise_time = -1.0;
        if (rpfc_pfc_ndo_init(&other, sizeof other, &bad) != RPFC_ERR_PARAM) return 12;
        if (rpfc_pfc_ndo_init(NULL, sizeof other, &p) != RPFC_ERR_NULL) return 13;
        if (rpfc_pfc_ndo_init(&other, 8, &p) != RPFC_ERR_STORAGE) return 14;
    }
    for (k = 0; k < 300; k++) {
        double t = k * 0.01;
        /* one dropped sample at k = 150: the last command is held, the observer keeps time */
        double alpha = k == 150 ? NAN : x[0];
        double u = rpfc_pfc_ndo_step(&ctrl, t, alpha, x[1], x[2], eq27, NULL);
        printf("%.17g\n", u);
        for (j = 0; j < 10; j++) rk4(&a, x, u, 0.001);
    }
    if (rpfc_pfc_ndo_telemetry(&ctrl, &tel) != RPFC_OK) return 15;
    /* the NDO has found the external disturbance */
    printf("dhat %.17g %.17g %.17g\n", tel.d_hat[0], tel.d_hat[1], tel.d_hat[2]);
    if (tel.bad_measurements != 1 || tel.timing_faults != 0) return 17;
    if (rpfc_pfc_ndo_reset(&ctrl) != RPFC_OK) return 16;
    /* the timing contract: a call 1.5 periods after the last is counted */
    rpfc_pfc_ndo_step(&ctrl, 0.0, 0.0, 0.0, 0.0, eq27, NULL);
    rpfc_pfc_ndo_step(&ctrl, 0.015, 0.0, 0.0, 0.0, eq27, NULL);
    if (rpfc_pfc_ndo_telemetry(&ctrl, &tel) != RPFC_OK || tel.timing_faults != 1) return 18;
    /* the design condition from the atmosphere, a rise-time table, the schedule */
    {
        RpfcPfcNdoParams s = p;
        RpfcPfcNdo c2;
        double u;
        s.use_atmosphere = 1;
        s.altitude = 6096.0;
        s.n_rise_time_table = 2;
        s.rise_time_table[0][0] = 2.0;
        s.rise_time_table[0][1] = 0.25;
        s.rise_time_table[1][0] = 3.0;
        s.rise_time_table[1][1] = 0.2;
        if (rpfc_pfc_ndo_init(&c2, sizeof c2, &s) != RPFC_OK) return 27;
        if (rpfc_pfc_ndo_schedule(&c2, 2.5, 10000.0) != RPFC_OK) return 28;
        if (rpfc_pfc_ndo_schedule(&c2, NAN, 0.0) != RPFC_ERR_PARAM) return 29;
        if (rpfc_pfc_ndo_schedule(NULL, 2.5, 0.0) != RPFC_ERR_NULL) return 30;
        u = rpfc_pfc_ndo_step(&c2, 0.0, 1.0, 0.0, 0.0, eq27, NULL);
        if (!(u == u) || u > 20.0 || u < -20.0) return 31;
        if (rpfc_pfc_ndo_telemetry(&c2, &tel) != RPFC_OK || tel.bad_measurements != 1) return 32;
        s.altitude = 40000.0;
        if (rpfc_pfc_ndo_init(&c2, sizeof c2, &s) != RPFC_ERR_PARAM) return 33;
        s.altitude = 6096.0;
        s.rise_time_table[1][0] = 1.0; /* Mach not increasing */
        if (rpfc_pfc_ndo_init(&c2, sizeof c2, &s) != RPFC_ERR_PARAM) return 34;
    }
    return 0;
}
