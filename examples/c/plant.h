/* The simulation side of the C closed loop: the paper's airframe (Table 1, eq 2, the
 * nominal model at Mach 3, 6096 m) with a constant external disturbance, integrated with
 * RK4, and the paper's reference signal (eq 27). Nothing here is part of rpfc's C API. */
#ifndef RPFC_EXAMPLE_PLANT_H
#define RPFC_EXAMPLE_PLANT_H

/* State x = {alpha (deg), q (deg/s), delta (deg)}, command u (deg). */
typedef struct {
    double k1, k2;                  /* 180 Q S / (pi m V), 180 Q S d / (pi Iyy) */
    double an, bn, cn, dn;          /* normal-force coefficients, c_n with its Mach factor */
    double am, bm, cm, dm;          /* pitching-moment coefficients, c_m with its Mach factor */
    double tau;                     /* servo time constant (s) */
    double disturbance[3];          /* added to the three derivatives */
} Plant;

/* The paper's airframe with the external disturbance d. */
Plant plant_paper(const double d[3]);

/* Advance x by one RK4 step of h seconds, the command u held. */
void plant_rk4(const Plant *p, double x[3], double u, double h);

/* The paper's reference alpha_c(t) (deg), eq 27; `user` is unused. */
double reference_eq27(double t, void *user);

#endif
