/*
 * co_model.h - the musculoskeletal rider and the forward-dynamic pedaling simulation.
 *
 * Planar rider (Rankin & Neptune 2008, sec. 2.2): pelvis fixed; per leg thigh (femur), shank
 * (tibia) and foot (talus + calcaneus + toes, subtalar and MTP joints at 0); the foot is fixed
 * to the pedal and rotates with it about the pedal spindle; the crank motion is prescribed by the
 * chainring, so each leg has one free coordinate: beta, the foot angle relative to the pelvis.
 * Geometry, inertia and muscle paths: OpenSim gait2392 (Delp et al. 1990), joint axes sagittal.
 *
 * Coordinates are the gait2392 ones (model-data notes sec. 2.2): q[0] = hip_flexion_r
 * (+ flexion), q[1] = knee_angle_r (negative = flexion), q[2] = ankle_angle_r (+ dorsiflexion).
 * Frames: world x forward, y up (drive-side view, bicycle moving to the right), origin at the
 * crank centre; pelvis frame = world rotated by pelvis_tilt about z.
 */
#ifndef CHAINOPT_CO_MODEL_H
#define CHAINOPT_CO_MODEL_H

#include <limits.h>
#include <math.h>
#include <stddef.h>

#include "chainopt/chainopt.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CO_NGROUP 10          /* muscle groups (paper Fig. 1) */
#define CO_NEXC (4 * CO_NGROUP) /* excitation parameters (A, mu, sigma, n) per group, eq. (1) */
#define CO_MAX_ACT 24         /* actuators per leg */
#define CO_MAX_PATH 40        /* member muscle paths per leg */
#define CO_MAX_MEMBERS 4      /* member paths lumped into one actuator */
#define CO_MAX_PTS 8          /* points per path */
#define CO_MAX_KNOTS 24       /* knots per spline */
#define CO_MAX_SPL 96         /* splines per model */
#define CO_NQ 3               /* hip, knee, ankle */

enum co_body { CO_BODY_PELVIS = 0, CO_BODY_FEMUR = 1, CO_BODY_TIBIA = 2, CO_BODY_FOOT = 3 };
enum co_ptkind { CO_PT_FIXED = 0, CO_PT_CONDITIONAL = 1, CO_PT_MOVING = 2 };
enum co_passive_model {
  CO_PASSIVE_NONE = 0,
  CO_PASSIVE_ANDERSON = 1,   /* Anderson (1999) joint-limit moments (Falisse 3dpredictsim) */
  CO_PASSIVE_RIENER = 2,     /* Riener & Edrich (1999) whole-joint passive moments */
  CO_PASSIVE_DAVY_AUDU = 3   /* Davy & Audu (1987) hip and knee (Audu 1985 constants), ankle RE99 */
};
/* force-velocity curves (co_muscle_fv_curve; notes/literature secs. 3.1-3.3) */
enum co_fv_curve {
  CO_FV_DEGROOTE = 0, /* De Groote et al. (2016) eq. S4, OpenSim's constants (the default) */
  CO_FV_HILL = 1,     /* SIMM's default curve (Delp 1990): Hill hyperbola, eccentric to 1.8 */
  CO_FV_SCHUTTE = 2,  /* SIMM's 2-state model (Schutte 1993): kv 0.15, eccentric to 1.4 */
  CO_FV_THELEN = 3    /* Thelen (2003): Af 0.25, Flen 1.8 (gait2392), vmax x (0.25 + 0.75 a) */
};
/* activation dynamics (co_activation_rate; notes/literature sec. 2.1) */
enum co_activation_form {
  CO_ACT_RAASCH = 0,   /* Raasch et al. 1997, Dynamics Pipeline derivs.c models 1-3 (default) */
  CO_ACT_SCHUTTE = 1,  /* derivs.c models 4-5: Raasch rising, (u - a)/tau_deact falling */
  CO_ACT_DEGROOTE = 2  /* De Groote et al. 2016: tanh blend, time constants x (0.5 + 1.5 a) */
};
enum co_linsolver { CO_LS_ARROW = 0, CO_LS_DENSE = 1 };

/* Forsythe-Malcolm-Moler cubic interpolating spline as OpenSim's SimmSpline: value
 * y[i] + b[i] dx + c[i] dx^2 + d[i] dx^3 on [x[i], x[i+1]], linear extrapolation outside. */
typedef struct co_spline {
  int n;
  double x[CO_MAX_KNOTS], y[CO_MAX_KNOTS], b[CO_MAX_KNOTS], c[CO_MAX_KNOTS], d[CO_MAX_KNOTS];
} co_spline;

int co_spline_init(co_spline *s, int n, const double *x, const double *y, char *err,
                   size_t errsz);
/* value, first and second derivative (either pointer may be NULL) */
double co_spline_eval(const co_spline *s, double x, double *d1, double *d2);

typedef struct co_pathpt {
  int body;          /* enum co_body */
  int kind;          /* enum co_ptkind */
  double pos[3];     /* location in the body frame [m] (foot points: calcaneus frame) */
  int coord;         /* coordinate of a conditional or moving point (0 hip, 1 knee, 2 ankle) */
  double lo, hi;     /* conditional: active for lo - 1e-5 <= q <= hi + 1e-5 [rad] */
  double clamp_lo, clamp_hi; /* moving: coordinate clamped to its range before the splines */
  int spl[3];        /* moving: spline index of x, y, z (-1: constant pos[i]) */
} co_pathpt;

typedef struct co_path {
  int npts;
  co_pathpt pt[CO_MAX_PTS];
  int wrap;          /* 1: a sagittal cylinder acts on the pelvis->femur segment */
  double wrap_c[2];  /* cylinder centre in the pelvis frame [m] */
  double wrap_r;     /* radius [m] */
  int wrap_side;     /* +1: path passes counterclockwise around the centre, -1 clockwise */
} co_path;

typedef struct co_actuator {
  int nmem;                  /* member paths */
  int mem[CO_MAX_MEMBERS];   /* indices into co_model.path */
  double w[CO_MAX_MEMBERS];  /* weights of the member lengths (sum 1) */
  double f0;                 /* maximum isometric force [N] */
  double lopt;               /* optimal fiber length [m] */
  double lts;                /* tendon slack length [m] */
  double alpha0;             /* pennation angle at optimal fiber length [rad] */
  int group;                 /* excitation group 0..CO_NGROUP-1 */
} co_actuator;

typedef struct co_model {
  /* ---- segments: 0 thigh (femur), 1 shank (tibia), 2 foot (talus frame) */
  double mass[3];            /* [kg] */
  double com[3][2];          /* centre of mass in the segment frame [m] */
  double izz[3];             /* moment of inertia about the COM, sagittal axis [kg m^2] */
  /* ---- joints (pelvis frame at q = 0, every body frame parallel to its parent) */
  double hip[3];             /* hip centre in the pelvis frame [m] */
  int knee_tx, knee_ty;      /* spline indices: tibia origin in the femur frame vs knee angle */
  double ankle_in_tibia[2];  /* ankle centre in the tibia frame [m] */
  double calcn_in_talus[3];  /* calcaneus origin in the talus frame (subtalar offset) [m] */
  double spindle_in_calcn[2];/* pedal spindle location in the calcaneus frame [m] */
  double knee_lo, knee_hi;   /* knee_angle_r range used for the loop closure [rad] */
  /* ---- rider on the ergometer */
  double hip_world[2];       /* hip centre relative to the crank centre, world frame [m] */
  double pelvis_tilt;        /* pelvis frame rotation from world about z [rad] (- = anterior) */
  double crank_length;       /* [m] */
  double gravity;            /* [m/s^2], along -y of the world */
  /* ---- muscles */
  int nspl;
  co_spline spl[CO_MAX_SPL];
  int npath;
  co_path path[CO_MAX_PATH];
  int nact;
  co_actuator act[CO_MAX_ACT];
  double tau_act, tau_deact; /* activation / deactivation time constants [s] */
  int activation_form;       /* enum co_activation_form */
  double tendon_strain;      /* tendon strain at F0 [-] */
  int rigid_tendon;          /* 1: rigid tendons (fiber length from the path; state layout) */
  double fiber_damping;      /* normalized fiber damping beta (force / F0 per unit v/vmax) */
  double vmax;               /* maximum contraction velocity [optimal fiber lengths / s] */
  int fv_curve;              /* enum co_fv_curve */
  double fv_ecc;             /* eccentric plateau of a rational curve (0: the curve's own) */
  double pennation_max;      /* largest pennation angle [rad] */
  double lm_min;             /* smallest normalized fiber length used in the curves */
  double cond_width;         /* half-width of the smoothed conditional-point switch [rad] */
  /* ---- passive joint moments */
  int passive_model;         /* enum co_passive_model */
  double joint_damping;      /* viscous joint damping [N m s/rad], all three joints */
  /* ---- switches (for checks) */
  int muscles_on, passive_on;
  /* ---- initial state */
  double pedal_angle0;       /* foot angle in the world at t = 0 (both legs) [rad] */
  double pedal_rate0;        /* its angular velocity at t = 0 [rad/s] */
} co_model;

/* The plain fields of co_model that a model spec gives (chainopt.Rider.spec(), read by
 * chainopt._core.Model) and co_model_check validates, each defined once here:
 *   X(name, kind, n, unit, lo, hi, bounds, doc)
 *   kind    REAL (double), INT (int) or VEC (double[n]); the spec key is the field's name
 *   unit    SI unit of the value ("": dimensionless or an index)
 *   lo, hi, bounds  accepted range of the value (of every component of a VEC): bounds CC [lo, hi],
 *           CO [lo, hi), OC (lo, hi], OO (lo, hi); every value must also be finite.
 * The structured parts (com and knee_range, read into com[3][2] and knee_lo/knee_hi; splines,
 * paths and actuators) are read and checked by hand. */
#define CO_MODEL_FIELDS(X)                                                                     \
  X(mass, VEC, 3, "kg", 0.0, HUGE_VAL, OO, "segment masses (thigh, shank, foot)")             \
  X(izz, VEC, 3, "kg m^2", 0.0, HUGE_VAL, OO, "segment moments of inertia about the COM")     \
  X(hip, VEC, 3, "m", -HUGE_VAL, HUGE_VAL, OO, "hip centre in the pelvis frame")              \
  X(knee_tx, INT, 1, "", 0, CO_MAX_SPL - 1, CC, "spline of the tibia origin x vs knee angle") \
  X(knee_ty, INT, 1, "", 0, CO_MAX_SPL - 1, CC, "spline of the tibia origin y vs knee angle") \
  X(ankle_in_tibia, VEC, 2, "m", -HUGE_VAL, HUGE_VAL, OO, "ankle centre in the tibia frame")  \
  X(calcn_in_talus, VEC, 3, "m", -HUGE_VAL, HUGE_VAL, OO, "calcaneus origin in the talus frame") \
  X(spindle_in_calcn, VEC, 2, "m", -HUGE_VAL, HUGE_VAL, OO,                                    \
    "pedal spindle in the calcaneus frame")                                                    \
  X(hip_world, VEC, 2, "m", -HUGE_VAL, HUGE_VAL, OO, "hip centre relative to the crank centre") \
  X(pelvis_tilt, REAL, 1, "rad", -HUGE_VAL, HUGE_VAL, OO, "pelvis rotation from the world")   \
  X(crank_length, REAL, 1, "m", 0.0, HUGE_VAL, OO, "crank length")                            \
  X(gravity, REAL, 1, "m/s^2", -HUGE_VAL, HUGE_VAL, OO, "gravity along -y of the world")      \
  X(tau_act, REAL, 1, "s", 0.0, HUGE_VAL, OO, "activation time constant")                     \
  X(tau_deact, REAL, 1, "s", 0.0, HUGE_VAL, OO, "deactivation time constant")                 \
  X(activation_form, INT, 1, "", CO_ACT_RAASCH, CO_ACT_DEGROOTE, CC,                         \
    "activation dynamics (enum co_activation_form)")                                           \
  X(tendon_strain, REAL, 1, "", 0.0, HUGE_VAL, OO, "tendon strain at F0")                    \
  X(rigid_tendon, INT, 1, "", 0, 1, CC, "1: rigid tendons (tendon_strain unused)")            \
  X(fiber_damping, REAL, 1, "", 0.0, HUGE_VAL, OO, "normalized fiber damping")               \
  X(vmax, REAL, 1, "lopt/s", 0.0, HUGE_VAL, OO, "maximum contraction velocity")               \
  X(fv_curve, INT, 1, "", CO_FV_DEGROOTE, CO_FV_THELEN, CC,                                   \
    "force-velocity curve (enum co_fv_curve)")                                                 \
  X(fv_ecc, REAL, 1, "", 0.0, 3.0, CC,                                                        \
    "eccentric plateau of a rational force-velocity curve (0: the curve's own)")              \
  X(pennation_max, REAL, 1, "rad", 0.0, 1.5707963267948966, OO, "largest pennation angle")    \
  X(lm_min, REAL, 1, "", 0.0, 1.0, OO, "smallest normalized fiber length in the curves")     \
  X(cond_width, REAL, 1, "rad", 0.0, HUGE_VAL, CO, "half-width of the conditional-point blend") \
  X(passive_model, INT, 1, "", CO_PASSIVE_NONE, CO_PASSIVE_DAVY_AUDU, CC,                     \
    "passive joint moments (enum co_passive_model)")                                           \
  X(joint_damping, REAL, 1, "N m s/rad", 0.0, HUGE_VAL, CO, "viscous joint damping")          \
  X(muscles_on, INT, 1, "", 0, 1, CC, "1: muscles act")                                      \
  X(passive_on, INT, 1, "", 0, 1, CC, "1: passive joint moments act")                        \
  X(pedal_angle0, REAL, 1, "rad", -HUGE_VAL, HUGE_VAL, OO, "foot angle in the world at t = 0") \
  X(pedal_rate0, REAL, 1, "rad/s", -HUGE_VAL, HUGE_VAL, OO, "foot angular velocity at t = 0")

/* x within (lo, hi) as `bounds` (CC, CO, OC or OO) says; false for NaN */
#define CO_IN_BOUNDS_CC(x, lo, hi) ((x) >= (lo) && (x) <= (hi))
#define CO_IN_BOUNDS_CO(x, lo, hi) ((x) >= (lo) && (x) < (hi))
#define CO_IN_BOUNDS_OC(x, lo, hi) ((x) > (lo) && (x) <= (hi))
#define CO_IN_BOUNDS_OO(x, lo, hi) ((x) > (lo) && (x) < (hi))
/* the interval's brackets as text: CO_BOUNDS_LEFT_CC "[" ... */
#define CO_BOUNDS_LEFT_CC "["
#define CO_BOUNDS_LEFT_CO "["
#define CO_BOUNDS_LEFT_OC "("
#define CO_BOUNDS_LEFT_OO "("
#define CO_BOUNDS_RIGHT_CC "]"
#define CO_BOUNDS_RIGHT_CO ")"
#define CO_BOUNDS_RIGHT_OC "]"
#define CO_BOUNDS_RIGHT_OO ")"

/* Check a filled model; message names the offending field. */
int co_model_check(const co_model *m, char *err, size_t errsz);

/* ---------------------------------------------------------------------------------------------
 * Kernels (pure functions, SI, cited in co_muscle.c, co_activation.c and co_passive.c)
 * ------------------------------------------------------------------------------------------- */
double co_muscle_fl_active(double lm, double *dfl);  /* De Groote et al. 2016 */
double co_muscle_fl_passive(double lm, double *dfp); /* De Groote et al. 2016, C1 at l = 1 */
/* Force-velocity f_V(v) = D1 asinh(D2 v + D3) + D4, v = fiber velocity / vmax (shortening < 0)
 * (De Groote et al. 2016 eq. S4 with OpenSim's constants): f_V(-1) = 0, f_V(0) = 1 and
 * f_V(+1) = CO_FV_AT_VMAX = 1.794 (to four digits; tests/c/test_muscle.c checks it).  The one
 * definition used by co_muscle_fv, its inverse and the fiber-velocity solve (co_muscle.c). */
#define CO_FV_D1 (-0.3211346127989808)
#define CO_FV_D2 (-8.149)
#define CO_FV_D3 (-0.374)
#define CO_FV_D4 0.8825327733249912
#define CO_FV_AT_VMAX 1.794
/* the fiber solve's undamped first guess inverts f_V on [1e-3, CO_FV_GUESS_MAX], just inside
 * (0, CO_FV_AT_VMAX) */
#define CO_FV_GUESS_MAX 1.79
double co_muscle_fv(double v, double *dfv);          /* v = fiber velocity / vmax */
/* f_V of curve `curve` (enum co_fv_curve) at v = fiber velocity / vmax and activation a (only
 * Thelen's depends on it, through its scaled vmax); *dfv = d f_V / d v, *dfa = d f_V / d a at
 * fixed v (either may be NULL).  The rational curves are joined C1 over |V| <= CO_FV_JOIN. */
double co_muscle_fv_curve(int curve, double v, double a, double *dfv, double *dfa);
/* The same with the eccentric plateau `ecc` of a rational curve (0: the curve's own; else > 1,
 * with the eccentric branch's slope at v = 0 kept: co_muscle.c). */
double co_muscle_fv_curve_ecc(int curve, double ecc, double v, double a, double *dfv,
                              double *dfa);
#define CO_FV_JOIN 0.01
double co_muscle_fv_inverse(double f);
/* half-width of the tendon's smoothed toe region, as a fraction of the strain at F0 */
#define CO_TENDON_TOE 0.2
double co_tendon_force(double lt_norm, double strain0, double *dft); /* f_T(l_T / l_TS) */
/* da/dt of activation dynamics `form` (enum co_activation_form), u and a clipped to [0, 1];
 * *dda = d(da/dt)/da */
double co_activation_rate(int form, double u, double a, double tau_act, double tau_deact,
                          double *dda);
/* d(da/dt)/du of co_activation_rate [1/s] */
double co_activation_rate_du(int form, double u, double a, double tau_act, double tau_deact);
/* the tanh sharpness b of CO_ACT_DEGROOTE (De Groote et al. 2016) */
#define CO_ACT_DEGROOTE_B 10.0
/* eq. (1): A exp(-0.5 |d/sigma|^n), d = phase - mu wrapped into [-0.5, 0.5) */
double co_excitation(const double p[4], double phase);
/* eq. (1) and its partial derivatives du[4] with respect to (A, mu, sigma, n) */
double co_excitation_grad(const double p[4], double phase, double du[4]);
/* Passive joint moments on (hip, knee, ankle) generalized coordinates [N m]. */
void co_passive_moments(int model, const double q[3], const double qd[3], double damping,
                        double M[3]);

/* ---------------------------------------------------------------------------------------------
 * Leg evaluation: kinematics, muscle paths, muscles, dynamics.  State layout per leg:
 *   y[0] beta, y[1] beta_dot, y[2..2+nact) activation, y[2+nact..2+2 nact) normalized fiber
 *   length, y[2+2nact] crank work, y[3+2nact] passive joint work, y[4+2nact..4+3nact) per-
 *   actuator musculotendon work.
 * With rigid tendons (co_model.rigid_tendon) the fiber length is no state but a function of
 * the path; its slot y[2+nact+i] then integrates the activation a second time (the same
 * equation from the same start) and is the activation the tendon force uses, so that the force
 * couples to beta through the slot as a compliant fiber does and the structured solver, the
 * sensitivities and the adjoint keep one layout (co_leg.c).  co_legout.lm, .vm are then the
 * path's fiber length and velocity, .dft_dlm is d(tendon force)/d(slot), .dlmd_* the slot's
 * activation-rate derivatives.
 * ------------------------------------------------------------------------------------------- */
#define CO_LEG_NY(nact) (4 + 3 * (nact))

typedef struct co_legout {
  double q[3], qd[3], qdd[3];   /* joint angles, rates, accelerations */
  double g[3];                  /* dq/dbeta at fixed crank */
  double pedal_force[2];        /* force of the foot on the pedal, world frame [N] */
  double crank_power;           /* power delivered to the crank by this foot [W] */
  double crank_torque;          /* [N m] */
  double energy;                /* kinetic + potential energy of the leg [J] */
  double passive[3];            /* passive joint moments [N m] */
  double mus_moment[3];         /* joint moments of the muscles [N m] */
  double beta_dd;               /* foot angular acceleration [rad/s^2] */
  double u[CO_MAX_ACT], a[CO_MAX_ACT], lm[CO_MAX_ACT], vm[CO_MAX_ACT]; /* lm, vm normalized */
  double ft[CO_MAX_ACT];        /* tendon force [N] */
  double lmt[CO_MAX_ACT];       /* musculotendon length [m] */
  double vmt[CO_MAX_ACT];       /* musculotendon lengthening velocity [m/s] */
  double pmt[CO_MAX_ACT];       /* musculotendon power delivered to the skeleton [W] */
  double arm[CO_MAX_ACT][3];    /* moment arms -dL/dq [m] */
  double cosa[CO_MAX_ACT];      /* cosine of pennation */
  double dft_dlm[CO_MAX_ACT];   /* d(tendon force)/d(slot y[2+nact+i]) [N] (above) */
  double dlmd_da[CO_MAX_ACT], dlmd_dlm[CO_MAX_ACT]; /* d(slot')/da, d(slot')/d(slot) */
  double meff;                  /* effective inertia g' M g [kg m^2] */
  double dpower_dQ[3];          /* d(crank_power)/d(generalized force Q) at fixed state [rad/s] */
  double knee_interseg[2];      /* intersegmental force on the shank at the knee, tibia frame */
  double knee_compression;      /* tibiofemoral contact force along the shank, + compressive [N] */
  double knee_shear;            /* tibiofemoral contact force across the shank, + anterior [N] */
  int warn_pennation, warn_lm;
} co_legout;

/* Crank and excitation inputs of one leg. */
/* Constants of the muscle kernels that depend on the model alone (co_legconst_init), computed
 * once per simulation instead of in every right-hand side: sin and cos of the largest
 * pennation angle, the tendon curve's exponent and toe-region values, and per actuator the
 * fiber's constant height l_opt sin(alpha0). */
#define CO_KNEE_NODES 65 /* nodes of the knee angle's start table (co_kinematics.c) */
typedef struct co_legconst {
  double smax, cmax;        /* sin, cos of pennation_max */
  double kt, toe_f1, toe_hg1; /* co_tendon_force's kT and its toe-region constants */
  double h[CO_MAX_ACT];     /* l_opt sin(alpha0) [m] */
  double ct, st;            /* cos, sin of pelvis_tilt */
  /* the knee angle of the loop closure against the hip-ankle distance r (co_kinematics.c):
   * nk nodes r_lo + j dr, the angle and its derivative there; nk = 0: no table */
  int nk;
  double r_lo, r_hi, dr, kq[CO_KNEE_NODES], kdq[CO_KNEE_NODES];
} co_legconst;
/* the constants of model m; knee_table: also the knee angle's start table (65 loop closures) */
void co_legconst_init(const co_model *m, co_legconst *k, int knee_table);

typedef struct co_legin {
  double theta, omega, alpha;   /* crank angle of this leg's crank (0 = its TDC) */
  double phase;                 /* time / period of this leg's excitation pattern */
  const double *exc;            /* CO_NEXC excitation parameters */
  double *wfib; /* per actuator: the last fiber solve's w = asinh(d2 v + d3) (co_muscle_state),
                 * the next one's start, NaN for a cold start; NULL: every solve starts cold */
  const co_legconst *k; /* the model's kernel constants; NULL: computed in each call */
  const double *ug;     /* CO_NGROUP excitations at `phase` (eq. 1); NULL: computed here */
} co_legin;

/* Evaluate ydot (may be NULL) and outputs (may be NULL).  Returns 0, or a positive code if the
 * state is outside the model's domain: CO_DOMAIN_REACH (the leg cannot reach the pedal),
 * CO_DOMAIN_FOLD (the knee would flex past its limit), CO_DOMAIN_SINGULAR (straight-leg
 * singularity), CO_DOMAIN_NONFINITE (non-finite state or result). */
enum { CO_DOMAIN_REACH = 1, CO_DOMAIN_FOLD = 2, CO_DOMAIN_SINGULAR = 3, CO_DOMAIN_NONFINITE = 4 };
const char *co_domain_text(int code);
int co_leg_eval(const co_model *m, const co_legin *in, const double *y, double *ydot,
                co_legout *out);

/* Joint angles (and rates) of the closed chain for a foot angle beta (rate beta_d) at crank
 * angle theta (rate omega); 0 or 1 as co_leg_eval. */
int co_leg_kinematics(const co_model *m, double theta, double omega, double beta, double beta_d,
                      double q[3], double qd[3]);

/* Points of the leg for drawing, world frame (x forward, y up, origin at the crank centre) [m],
 * at joint angles q (open-chain forward kinematics, co_kinematics.c): pts[0] hip centre,
 * [1] knee (tibia origin), [2] ankle centre, [3] calcaneus origin (heel), [4] pedal spindle,
 * [5] pelvis origin (fixed; with the hip it shows the pelvis tilt). */
#define CO_LEG_NPOINTS 6
void co_leg_points(const co_model *m, const double q[3], double pts[CO_LEG_NPOINTS][2]);
/* The points member path p passes through at joint angles q, world frame [m], in order: its
 * active points (conditional points by their exact range, as co_knee_crossing) and, where the
 * path wraps its cylinder, the two tangent points between them.  Returns the count (at most
 * 3 CO_MAX_PTS: a point adds itself and at most two tangent points). */
int co_path_points(const co_model *m, int p, const double q[3], double X[][2]);

/* Musculotendon length of actuator k and its moment arms -dL/dq at joint angles q. */
double co_actuator_length(const co_model *m, int k, const double q[3], double arm[3]);
/* Path length of member path p (straight segments and its wrap) and -dL/dq. */
double co_path_length(const co_model *m, int p, const double q[3], double arm[3]);

/* Tendon force [N] and normalized fiber velocity (v / vmax) of actuator k at activation a,
 * normalized fiber length lm and musculotendon length lmt. */
void co_muscle_force(const co_model *m, int k, double a, double lm, double lmt, double *ft,
                     double *v);

/* Normalized fiber length in static equilibrium (zero fiber velocity) at activation a and
 * musculotendon length lmt. */
double co_muscle_equilibrium(const co_model *m, int k, double a, double lmt);

/* Rigid tendon: tendon force [N], normalized fiber length and velocity (v / vmax) of actuator k
 * at activation a, musculotendon length lmt [m] and lengthening velocity vmt [m/s]; *dft_da
 * the force's derivative in a (each output may be NULL). */
void co_muscle_force_rigid(const co_model *m, int k, double a, double lmt, double vmt,
                           double *ft, double *lm, double *v, double *dft_da);

/* ---------------------------------------------------------------------------------------------
 * Simulation
 * ------------------------------------------------------------------------------------------- */
/* Simulation options, each defined once here:
 *   X(name, type, parse, default, lo, hi, bounds, when, kw, doc)
 *   type     C type of the co_simopts field
 *   parse    how chainopt._core reads the keyword: REAL, INT, LONG, or MODE ('paper' or
 *            'chainline', the co_radius_mode)
 *   default  co_simopts_default() and chainopt._core.SIMOPT_DEFAULTS
 *   lo, hi, bounds  the accepted range (bounds as CO_MODEL_FIELDS), checked by co_simopts_check
 *            (co_simulate, co_simulate_sens, co_simulate_batch) when `when`, a condition on the
 *            options `opt`, holds; chainopt._core exports SIMOPT_RANGES (name -> (lo, hi))
 *   kw       the keyword of chainopt._core.simulate, simulate_grad and simulate_batch: ALL, SIM
 *            (simulate only), or NONE (cadence_rpm is a positional argument; cycles_min,
 *            cycles_max and cycle_tol come together as steady=(cycles_min, cycles_max, cycle_tol))
 * Steady cycles (cycles == 0): revolutions are integrated until the mean power of the last two
 * differs by at most cycle_tol of the last, |P_k - P_(k-1)| <= cycle_tol |P_k|, and the foot
 * angle returns to within drift_tol of its value a revolution earlier (a motion drifting slowly
 * toward another orbit can keep its power within cycle_tol for revolutions), with at least
 * cycles_min (>= 2) and at most cycles_max of them; the last one is analysed.  The defaults
 * (steady, 2, 4, 1e-4, one leg) are the default integration path that chainopt.simulate reads
 * (docs/model.md, "Integration": its accuracy against the paper's 4 revolutions of both legs):
 * at most the paper's 4 revolutions, fewer where the power has settled; cycles = 4 with
 * one_leg = 0 is the paper's path.
 * one_leg = 1: where the symmetry holds (a superellipse ring, centrally symmetric, and the left
 * excitation half a cycle after the right), integrate the right leg only and take the left
 * leg's analysed cycle, and its recorded series, from the right leg half a cycle later; in
 * steady mode only when the right leg's power settled (a motion that is not yet periodic has
 * no such symmetry), otherwise both legs are integrated. */
#define CO_SIMOPT_LIST(X)                                                                      \
  X(cadence_rpm, double, REAL, 90.0, 0.0, HUGE_VAL, OO, 1, NONE, "mean cadence [rpm]")        \
  X(cycles, int, INT, 0, 0, 1000, CC, 1, ALL,                                                  \
    "crank revolutions simulated, the last analysed; 0 (default): steady cycles")             \
  X(mode, co_radius_mode, MODE, CO_RADIUS_CHAINLINE, CO_RADIUS_PAPER, CO_RADIUS_CHAINLINE, CC, \
    1, ALL, "effective radius definition")                                                    \
  X(run_angle, double, REAL, 0.0, -HUGE_VAL, HUGE_VAL, OO, 1, ALL,                             \
    "chain run inclination [rad]")                                                            \
  X(nodes, int, INT, CO_CRANK_NDEFAULT, CO_CRANK_NMIN, CO_CRANK_NMAX, CC, 1, ALL,              \
    "crank table nodes")                                                                      \
  X(rtol, double, REAL, 1e-5, 0.0, 1.0, OO, 1, ALL, "CVODE relative tolerance")               \
  X(atol, double, REAL, 1e-5, 0.0, 1.0, OO, 1, ALL,                                            \
    "CVODE absolute tolerance (angles, activations, fiber lengths; x10 on rates, x1000 on "   \
    "work integrals [J])")                                                                    \
  X(max_steps, long, LONG, 200000, 10, LONG_MAX, CC, 1, ALL, "CVODE step limit per leg")       \
  X(samples_per_cycle, int, INT, 100, 0, 100000, CC, 1, SIM,                                   \
    "recorded samples per revolution (0: no time series)")                                    \
  X(linsolver, int, INT, CO_LS_ARROW, CO_LS_ARROW, CO_LS_DENSE, CC, 1, SIM,                    \
    "linear solver (enum co_linsolver: 0 arrow, 1 dense)")                                    \
  X(cycles_min, int, INT, 2, 2, 1000, CC, opt->cycles == 0, NONE,                              \
    "steady cycles: fewest revolutions")                                                      \
  X(cycles_max, int, INT, 4, 2, 1000, CC, opt->cycles == 0, NONE,                              \
    "steady cycles: most revolutions (>= cycles_min)")                                        \
  X(cycle_tol, double, REAL, 1e-4, 0.0, 1.0, OO, opt->cycles == 0, NONE,                       \
    "steady cycles: the mean power's estimated relative error (co_simulate.c, cycle_settled)")                                       \
  X(contraction_max, double, REAL, 0.1, 0.0, 1.0, CO, opt->cycles == 0, NONE,                \
    "steady cycles: largest factor per revolution of a transient judged by what is left of "   \
    "it (co_simulate.c, cycle_settled)")                                                       \
  X(spinup_factor, double, REAL, 10.0, 1.0, 1000.0, CC, opt->cycles == 0, NONE,               \
    "steady cycles: the first revolution's tolerances x this (a spin-up toward the periodic "  \
    "orbit; 1: none); a leg that does not end settled runs again without it")                 \
  X(start_retries, int, INT, 4, 0, 4, CC, 1, ALL,                                             \
    "where a leg fails within its first revolution, start it again from the initial foot "    \
    "angle -10, +10, -20, +20 deg off (this many of them, in that order, at most 20000 steps "  \
    "per output; co_simulate.c) and keep the first run that succeeds (steady cycles: that "    \
    "settles); 0: never")                                                                       \
  X(one_leg, int, INT, 1, 0, 1, CC, 1, ALL,                                                    \
    "1 (default): integrate one leg where the legs' symmetry holds; 0: both legs")              \
  X(drift_tol, double, REAL, 2e-4, 0.0, HUGE_VAL, CC, 1, ALL,                                  \
    "steady cycles: largest change of the foot angle over the last revolution [rad]")          \
  X(drift_max, double, REAL, HUGE_VAL, 0.0, HUGE_VAL, CC, 1, ALL,                              \
    "fail (not periodic) where the foot angle changes by more over the analysed revolution "   \
    "[rad] and that change is not shrinking (drift_decay); inf (default): no limit")           \
  X(drift_decay, double, REAL, 0.7, 0.0, 1.0, CC, 1, ALL,                                      \
    "a foot-angle change beyond drift_max is a settling transient, not a failure, when it is "  \
    "at most this fraction of the revolution before's")

#define CO_SIMOPT_FIELD_(name, type, parse, def, lo, hi, bounds, when, kw, doc) type name;
typedef struct co_simopts {
  CO_SIMOPT_LIST(CO_SIMOPT_FIELD_)
  double exc[CO_NEXC];          /* excitation parameters, eq. (1) (per point, no default) */
} co_simopts;
#undef CO_SIMOPT_FIELD_

/* Options with every default of CO_SIMOPT_LIST (exc zero: the caller gives the pattern). */
co_simopts co_simopts_default(void);
/* Check the model (co_model_check) and the options as co_simulate does: every range of
 * CO_SIMOPT_LIST, cycles_min <= cycles_max in steady mode, and the excitation parameters. */
int co_simopts_check(const co_model *m, const co_simopts *opt, char *err, size_t errsz);

/* Rows per leg of a simulation's record: cycles x samples_per_cycle + 1, with cycles_max in
 * place of cycles in steady mode and one cycle more where one_leg is set (the right leg runs
 * half a cycle longer to give the left leg's series). */
int co_rec_rows(const co_simopts *opt);

/* Recorded channels per leg and sample, each defined once here: X(name, width, doc, value).  A row
 * holds CO_REC_NSCALAR scalars, then CO_REC_NPERACT values per actuator.  `value` is the
 * expression of component j (0 <= j < width) in terms of the leg's inputs `in` (co_legin), outputs
 * `o` (co_legout), state `y`, actuator count `na` and, per actuator, its index `i`; record_row
 * (co_simulate.c) writes them, and chainopt._core exports the table (name, offset, width, doc) as
 * REC_SCALARS / REC_PER_ACT, from which python/chainopt/simulate.py reads every channel.  A new
 * output is one line here (and its field of SimResult). */
#define CO_REC_SCALARS(X)                                                                     \
  X(theta, 1, "crank angle of the leg's own crank, 0 at its top dead centre [rad]", in->theta) \
  X(omega, 1, "crank angular velocity [rad/s]", in->omega)                                     \
  X(alpha, 1, "crank angular acceleration [rad/s^2]", in->alpha)                               \
  X(power, 1, "power delivered to the crank by this foot [W]", o->crank_power)                 \
  X(torque, 1, "crank torque of this foot [N m]", o->crank_torque)                             \
  X(pedal_force, 2, "force of the foot on the pedal, world frame (x, y) [N]", o->pedal_force[j]) \
  X(q, 3, "hip flexion, knee angle, ankle angle (gait2392 signs) [rad]", o->q[j])              \
  X(qd, 3, "joint angular velocities [rad/s]", o->qd[j])                                       \
  X(beta, 1, "foot angle in the pelvis frame [rad]", y[0])                                     \
  X(betad, 1, "foot angular velocity [rad/s]", y[1])                                           \
  X(passive, 3, "passive joint moments [N m]", o->passive[j])                                  \
  X(mus, 3, "joint moments of the muscles [N m]", o->mus_moment[j])                            \
  X(energy, 1, "kinetic + potential energy of the leg [J]", o->energy)                         \
  X(wcrank, 1, "crank work integral [J]", y[2 + 2 * na])                                       \
  X(wpass, 1, "passive joint work integral [J]", y[3 + 2 * na])                                \
  X(knee_comp, 1, "tibiofemoral contact force along the shank, + compressive [N]",             \
    o->knee_compression)                                                                       \
  X(knee_shear, 1, "tibiofemoral contact force across the shank, + anterior on the tibia [N]", \
    o->knee_shear)                                                                             \
  X(knee_is, 2, "intersegmental force on the shank at the knee, tibia frame [N]",             \
    o->knee_interseg[j])
#define CO_REC_PER_ACT(X)                                                                     \
  X(u, 1, "excitation", o->u[i])                                                               \
  X(a, 1, "activation", o->a[i])                                                               \
  X(lm, 1, "fiber length / optimal fiber length", o->lm[i])                                    \
  X(vm, 1, "fiber velocity / vmax (shortening < 0)", o->vm[i])                                 \
  X(ft, 1, "tendon force [N]", o->ft[i])                                                       \
  X(pmt, 1, "musculotendon power delivered to the skeleton [W]", o->pmt[i])                    \
  X(lmt, 1, "musculotendon length [m]", o->lmt[i])                                             \
  X(arm, 3, "moment arms -dL/dq about hip, knee, ankle [m]", o->arm[i][j])                     \
  X(wmt, 1, "musculotendon work integral [J]", y[4 + 2 * na + i])

/* CO_REC_<name> / CO_RECA_<name>: the offset of each channel's first component */
#define CO_REC_OFFSET_(name, width, doc, value) \
  CO_REC_##name, CO_REC_##name##_last_ = CO_REC_##name + (width) - 1,
#define CO_RECA_OFFSET_(name, width, doc, value) \
  CO_RECA_##name, CO_RECA_##name##_last_ = CO_RECA_##name + (width) - 1,
enum co_rec_scalar { CO_REC_SCALARS(CO_REC_OFFSET_) CO_REC_NSCALAR };
enum co_rec_act { CO_REC_PER_ACT(CO_RECA_OFFSET_) CO_REC_NPERACT };
#undef CO_REC_OFFSET_
#undef CO_RECA_OFFSET_
#define CO_REC_WIDTH(nact) (CO_REC_NSCALAR + CO_REC_NPERACT * (nact))

typedef struct co_simresult {
  double period;                   /* [s] */
  double mean_power[2];            /* per leg, analysed cycle [W] */
  double crank_work[2];            /* analysed cycle [J] */
  double passive_work[2];
  double mt_work[2][CO_MAX_ACT];
  double energy0[2], energy1[2];   /* leg mechanical energy at the start / end of the cycle */
  long nsteps[2], nrhs[2], njac[2], nsetups[2], nerrfails[2], nniters[2], nncfails[2];
  long nrhs_jac[2];                /* RHS evaluations spent on Jacobians */
  long warn_pennation, warn_lm;
  /* heap held while a leg integrates [bytes]: CVODE(S)' own workspace (CVodeGetWorkSpace and
   * CVodeGetLinWorkSpace, sunrealtype and long words) plus chainopt's allocations for the leg
   * (context, scratch, state and tolerance vectors, the Newton matrix and CVODE's saved copy,
   * sensitivity arrays); the crank table (shared by the legs) separately */
  long workspace_bytes[2];
  long crank_table_bytes;
  double fail_t, fail_theta;       /* where a failure happened */
  int fail_flag;                   /* CVODE's flag there (CV_TOO_MUCH_WORK, ...; 0: none) */
  int cycles[2];                   /* revolutions integrated per leg (the last is analysed) */
  int steady[2];                   /* 1 if the steady-cycle test held (always 1 when fixed) */
  double drift[2];                 /* change of the foot angle beta over the analysed
                                      revolution [rad]: 0 for a periodic motion */
  double contraction[2];           /* steady cycles: the settling transient's estimated factor
                                      per revolution at the analysed one (NAN: not estimated) */
  int legs_integrated;             /* 2, or 1 when the left leg was taken from the right */
  double start_offset[2];          /* the initial foot angle's offset from pedal_angle0 of
                                      the run kept (start_retries; 0 as a rule) [rad] */
} co_simresult;

/* Simulate both legs.  `rec` (may be NULL) receives 2 x nrec x CO_REC_WIDTH(nact) doubles, with
 * nrec = cycles * samples_per_cycle + 1 at times k * period / samples_per_cycle.  The ring may be
 * of either kind.  The left leg's crank angle is the right one + pi at the same crank speed (one
 * rigid crank); its excitation phase starts at its own top dead centre, t(pi) (T / 2 on a
 * centrally symmetric ring). */
int co_simulate(const co_model *m, const co_ring *ring, const co_simopts *opt, double *rec,
                co_simresult *res, char *err, size_t errsz);

/* ---------------------------------------------------------------------------------------------
 * Forward sensitivities (CVODES, staggered corrector): the gradient of the mean crank power with
 * respect to the excitation parameters (eq. 1) and the ring parameters (eq. 2).  The
 * sensitivity right-hand side J(t, y) s + df/dp is assembled from the analytic muscle entries of
 * the leg's Jacobian, difference columns in (beta, beta_dot) and in the crank inputs (theta,
 * omega, alpha), the analytic derivatives of eq. (1) and the derivatives of the crank motion
 * with respect to the ring parameters from perturbed crank tables (co_sens.c).  The adjoint
 * method (co_sensopts.adjoint, co_adjoint.c) gives the same gradient from one backward
 * integration per leg with the same Jacobian entries.
 * ------------------------------------------------------------------------------------------- */
#define CO_NRING 5                    /* ring parameters (a, b, n1, n2, phi) */
#define CO_NSENS (CO_NEXC + CO_NRING) /* largest number of sensitivity parameters */

typedef struct co_sensopts {
  int exc;          /* 1: gradient with respect to the CO_NEXC excitation parameters opt->exc */
  int ring;         /* 1: with respect to the ring parameters (a, b, n1, n2, phi) */
  double perimeter; /* > 0: the ring is normalized to this perimeter [m] (co_ring_normalize)
                       before simulating, and so is every perturbed ring: a and b are then
                       relative scale factors and their gradient includes the normalization
                       (a dP/da + b dP/db = 0).  0: the ring is used as given (absolute a, b) */
  int errcon;       /* 1: sensitivities take part in CVODES' local error test (more steps) */
  int central;      /* 1: central instead of forward differences for f's columns in beta,
                       beta_dot, theta, omega and alpha */
  double ring_step; /* step of the perturbed crank tables: relative for a and b, absolute for
                       n1, n2 and phi [rad]; 0 selects 1e-5 */
  int threads;      /* 1 or 2: integrate the two legs on two threads (same results) */
  int adjoint;      /* 1: the gradient by the adjoint method (one backward integration of the
                       leg's adjoint system and the parameter quadratures, co_adjoint.c); 0:
                       forward sensitivities.  errcon then gives the parameter quadratures the
                       state's tolerances (else 100 times looser ones) */
  int checkpoint_steps; /* adjoint: integration steps between checkpoints of the forward
                       solution; 0 selects 150.  Longer intervals skip most of the forward
                       re-integration of the backward pass at 2 ny doubles per step of memory */
} co_sensopts;

typedef struct co_sensresult {
  int nexc, nring;               /* grad[0, nexc): excitation; grad[nexc, nexc + nring): ring */
  double grad[CO_NSENS];         /* d(mean crank power, both legs)/dp [W per unit of p; phi in
                                    rad] */
  double leg_grad[2][CO_NSENS];  /* per leg */
  int ring_stencil[CO_NRING];    /* crank-table difference used: 0 central, 1 backward, 2
                                    forward (second order each) */
  long nfsens[2];                /* sensitivity right-hand side calls */
  long nevals[2];                /* leg evaluations (co_leg_eval) spent in them */
  long nsens_errfails[2], nsens_niters[2], nsens_ncfails[2];
  /* adjoint method (sopt->adjoint; nfsens and nevals then count the backward right-hand side
   * calls and the leg evaluations they made) */
  long adj_steps[2];             /* backward steps */
  long adj_checkpoints[2];       /* checkpoints of the forward pass */
  long adj_bytes[2];             /* checkpoint and interpolation memory [bytes] */
} co_sensresult;

/* co_simulate (samples_per_cycle treated as 0: no time series) plus the gradient of the mean
 * crank power.  With sopt->perimeter > 0 the ring is normalized first and res->mean_power is
 * the mean power of the normalized ring.  The sensitivities' corrector can shorten steps, so
 * the power agrees with co_simulate's to the integration tolerance, not bit for bit (so does the
 * adjoint method's: CVodeF refreshes the Newton matrix at each checkpoint); without
 * sopt->errcon the forward sensitivities are not in the error test (their accuracy follows the
 * state's step sequence: tests/test_sensitivity.py and tests/test_adjoint.py measure it).
 * A failure of the adjoint method's backward pass (its set-up, CVodeB or the restart at t_a)
 * returns CO_ERR_ADJOINT, with res->fail_t nan; the forward pass had run, so it is not a start
 * transient's failure and is not retried from other initial foot angles. */
int co_simulate_sens(const co_model *m, const co_ring *ring, const co_simopts *opt,
                     const co_sensopts *sopt, co_simresult *res, co_sensresult *sres, char *err,
                     size_t errsz);

/* Mean crank power (both legs, analysed cycle) of n (ring, excitation) points on `nthreads`
 * threads.  rings: n x 5 (a, b, n1, n2, phi); excs: n x CO_NEXC; other options from `opt`
 * (its exc is ignored).  status[i] is the co_simulate status of point i (power 0 on failure);
 * residual (may be NULL) receives each point's co_energy_residual (nan on failure). */
int co_simulate_batch(const co_model *m, const co_simopts *opt, int n, const double *rings,
                      const double *excs, int nthreads, double *power, int *status,
                      double *residual, char *err, size_t errsz);

/* As co_simulate_batch with the rings given as structs of any kind: nrings = 1 (every point uses
 * rings[0], e.g. a fixed commercial ring) or nrings = n (one ring per point). */
int co_simulate_batch_rings(const co_model *m, const co_simopts *opt, int n, const co_ring *rings,
                            int nrings, const double *excs, int nthreads, double *power,
                            int *status, double *residual, char *err, size_t errsz);

/* Relative energy residual of a simulation's analysed cycle, both legs together:
 * |sum_legs (W_crank - (W_mt + W_passive - (E_end - E_start)))| / max(|sum_legs W_crank|, 1e-12),
 * the balance of work and leg mechanical energy that holds exactly for the model's equations
 * (the EnergyAccount of python/chainopt/simulate.py); what is left is integration error. */
double co_energy_residual(const co_simresult *r, int nact);

#ifdef __cplusplus
}
#endif
#endif
