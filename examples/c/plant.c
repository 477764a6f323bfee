/* See plant.h. */
#include <math.h>
#include "plant.h"

static const double PI = 3.14159265358979323846;

Plant plant_paper(const double d[3]) {
    double rho = 0.654, v = 947.6, s = 4.087e-2, m = 4410.0, iyy = 247.44, diam = 0.229, mach = 3.0;
    double q = 0.5 * rho * v * v;
    Plant p;
    p.k1 = 180.0 * q * s / (PI * m * v);
    p.k2 = 180.0 * q * s * diam / (PI * iyy);
    p.an = 1.03e-4; p.bn = -9.45e-3; p.cn = -1.7e-1 * (2.0 - mach / 3.0); p.dn = -3.4e-2;
    p.am = 2.15e-4; p.bm = -1.95e-2; p.cm = 5.1e-2 * (-7.0 + 8.0 * mach / 3.0); p.dm = -2.06e-1;
    p.tau = 0.1;
    p.disturbance[0] = d[0];
    p.disturbance[1] = d[1];
    p.disturbance[2] = d[2];
    return p;
}

/* eq 2: alpha' = f1 + q + b1 delta, q' = f2 + b2 delta, delta' = (u - delta) / tau */
static void derivative(const Plant *p, const double x[3], double u, double out[3]) {
    double al = x[0], c = cos(al * PI / 180.0);
    double f1 = p->k1 * (p->an * al * al * al + p->bn * fabs(al) * al + p->cn * al) * c;
    double b1 = p->k1 * p->dn * c;
    double f2 = p->k2 * (p->am * al * al * al + p->bm * fabs(al) * al + p->cm * al);
    double b2 = p->k2 * p->dm;
    out[0] = f1 + x[1] + b1 * x[2] + p->disturbance[0];
    out[1] = f2 + b2 * x[2] + p->disturbance[1];
    out[2] = (u - x[2]) / p->tau + p->disturbance[2];
}

void plant_rk4(const Plant *p, double x[3], double u, double h) {
    double k1[3], k2[3], k3[3], k4[3], y[3];
    int i;
    derivative(p, x, u, k1);
    for (i = 0; i < 3; i++) y[i] = x[i] + 0.5 * h * k1[i];
    derivative(p, y, u, k2);
    for (i = 0; i < 3; i++) y[i] = x[i] + 0.5 * h * k2[i];
    derivative(p, y, u, k3);
    for (i = 0; i < 3; i++) y[i] = x[i] + h * k3[i];
    derivative(p, y, u, k4);
    for (i = 0; i < 3; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

double reference_eq27(double t, void *user) {
    (void)user;
    if (t < 2.0) return 15.0;
    if (t < 4.0) return -10.0;
    if (t < 6.0) return 0.0;
    return 10.0 * sin(2.0 * PI * t / 3.0);
}
