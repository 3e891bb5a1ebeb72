/*
 * co_passive.c - passive joint moments: Anderson (1999), Riener & Edrich (1999), Davy & Audu
 * (1987), the straight-knee stop and viscous joint damping.
 */
#include <math.h>

#include "chainopt/co_model.h"
#include "co_util.h"

/* ---------------------------------------------------------------------------------------------
 * Passive joint moments on the generalized coordinates (hip_flexion_r, knee_angle_r,
 * ankle_angle_r) [N m].
 * ------------------------------------------------------------------------------------------- */
/* Riener & Edrich (1999) J Biomech 32:539, angles in degrees: hip flexion phH, knee flexion phK,
 * ankle plantarflexion phA; moments positive in the sense of the angle. */
static void riener_edrich(double phH, double phK, double phA, double *MH, double *MK,
                          double *MA) {
  *MH = exp(1.4655 - 0.0034 * phK - 0.0750 * phH) - exp(1.3403 - 0.0226 * phK + 0.0305 * phH) +
        8.072;
  *MK = exp(1.800 - 0.0460 * phA - 0.0352 * phK + 0.0217 * phH) -
        exp(-3.971 - 0.0004 * phA + 0.0495 * phK - 0.0128 * phH) - 4.820 + exp(2.220 - 0.150 * phK);
  *MA = exp(2.1016 - 0.0843 * phA - 0.0176 * phK) - exp(-7.9763 + 0.1949 * phA + 0.0008 * phK) -
        1.792;
}

void co_passive_moments(int model, const double q[3], const double qd[3], double damping,
                        double M[3]) {
  const double deg = 180.0 / CO_PI;
  M[0] = M[1] = M[2] = 0.0;
  if (model == CO_PASSIVE_ANDERSON) {
    /* Anderson (1999) joint-limit moments as coded in Falisse et al. 3dpredictsim
     * PassiveMomentsData.m: tau = k1 exp(k2 (q - th2)) + k3 exp(k4 (q - th1)), OpenSim signs. */
    static const double K[3][6] = {{-2.44, 5.05, 1.51, -21.88, -0.6981, 1.81},
                                   {-6.09, 33.94, 11.03, -11.33, -2.40, 0.13},
                                   {-2.03, 38.11, 0.18, -12.12, -0.74, 0.52}};
    for (int j = 0; j < 3; j++)
      M[j] = K[j][0] * exp(K[j][1] * (q[j] - K[j][5])) + K[j][2] * exp(K[j][3] * (q[j] - K[j][4]));
  } else if (model == CO_PASSIVE_RIENER) {
    double MH, MK, MA;
    riener_edrich(q[0] * deg, -q[1] * deg, -q[2] * deg, &MH, &MK, &MA);
    M[0] = MH;  /* hip flexion moment acts on +hip_flexion */
    M[1] = -MK; /* knee flexion moment acts on -knee_angle */
    M[2] = -MA; /* plantarflexion moment acts on -ankle_angle */
  } else if (model == CO_PASSIVE_DAVY_AUDU) {
    /* Davy & Audu (1987) form with the constants of Audu's thesis (1985, Table 2.4), angles in
     * rad, flexion positive, moments positive in flexion (literature notes sec. 1.1) */
    const double h = q[0], k = -q[1];
    M[0] = 2.6 * exp(-5.8 * (h - 0.1744)) - 8.7 * exp(-1.3 * (0.95 - h));
    M[1] = -(-3.1 * exp(-5.9 * (-k + 1.218)) + 10.5 * exp(-11.8 * (k - 0.09)));
    double MH, MK, MA;
    riener_edrich(q[0] * deg, -q[1] * deg, -q[2] * deg, &MH, &MK, &MA);
    M[2] = -MA;
  }
  if (model != CO_PASSIVE_NONE) {
    /* Straight-knee stop: the pedal linkage (hip, knee, ankle, spindle) has a dead point with
     * the knee straight, where the foot angle cannot drive the chain.  Anderson's knee-extension
     * limit (k1 = -6.09 N m, k2 = 33.94 /rad) moved from +7.4 deg hyperextension to 5.2 deg
     * flexion (q = -0.09 rad) keeps the leg off it; below 25 deg flexion its moment is < 2e-4
     * N m, so ordinary pedaling is unaffected (chainopt's choice). */
    M[1] += -6.09 * exp(33.94 * (q[1] + 0.09));
  }
  for (int j = 0; j < 3; j++) M[j] -= damping * qd[j];
}
