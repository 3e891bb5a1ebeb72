/*
 * chainopt.h - public C API of the chainopt core.
 *
 * The core is plain C11: no Python, no printing, no exit.  Every fallible function returns an
 * int status (CO_OK = 0, negative on error) and writes a human-readable message into a caller
 * buffer `err` of size `errsz` (may be NULL).  All quantities are SI (m, s, rad, N, W) unless a
 * comment says otherwise.
 *
 * Conventions (used everywhere in chainopt):
 *   - Crank angle theta: 0 at top dead centre (right crank arm pointing up), positive clockwise
 *     seen from the drive (right) side with the bicycle moving to the right.
 *   - Ring frame: fixed to the chainring, x axis along the right crank arm (centre -> pedal), y axis
 *     90 deg counterclockwise from it (seen from the drive side).  Angles in the ring frame are
 *     counterclockwise from the crank arm.
 *   - The chain's tight run leaves the ring at the top and is horizontal by default, so at crank
 *     angle theta the chain touches the ring in the ring-frame direction psi = theta (+ the run's
 *     inclination).  A ring whose largest radius lies phi counterclockwise from the crank arm is
 *     therefore slowest at crank angle phi (Rankin & Neptune 2008, "major axis rotated
 *     counterclockwise phi relative to the crank arm").
 */
#ifndef CHAINOPT_CHAINOPT_H
#define CHAINOPT_CHAINOPT_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---------------------------------------------------------------------------------------------
 * Status codes
 * ------------------------------------------------------------------------------------------- */
#define CO_STATUS_LIST(X)                                           \
  X(CO_OK, 0, "success")                                            \
  X(CO_ERR_ARG, -1, "invalid argument")                             \
  X(CO_ERR_MODEL, -2, "invalid model parameter")                    \
  X(CO_ERR_NOMEM, -3, "out of memory")                              \
  X(CO_ERR_NONFINITE, -4, "non-finite value in state or output")    \
  X(CO_ERR_CVODE, -5, "ODE integration failed")                     \
  X(CO_ERR_STOPPED, -6, "stopped by caller")                        \
  X(CO_ERR_BUSY, -7, "workspace in use by another thread")          \
  X(CO_ERR_NONPERIODIC, -8, "the motion is not periodic")           \
  X(CO_ERR_ADJOINT, -9, "the adjoint method's backward pass failed")

enum co_status {
#define CO_STATUS_ENUM(name, value, text) name = value,
  CO_STATUS_LIST(CO_STATUS_ENUM)
#undef CO_STATUS_ENUM
};

/* Name ("CO_ERR_ARG") and description of a status code; static strings, never NULL. */
const char *co_status_name(int status);
const char *co_status_text(int status);

/* Version of the SUNDIALS library the core was built against, e.g. "6.4.1". */
const char *co_sundials_version(void);

/* ---------------------------------------------------------------------------------------------
 * Chainring geometry (Rankin & Neptune 2008, eq. 2)
 *
 * Shape in its own frame, curve parameter t in [0, 2 pi):
 *     X(t) = A sgn(cos t) |cos t|^n1,   Y(t) = B sgn(sin t) |sin t|^n2,
 * rotated so that its X axis lies phi counterclockwise from the crank arm.  The sign-preserving
 * powers make eq. (2) defined for non-integer exponents.  n1 = n2 = 1 is an ellipse, n < 1 gives
 * "smooth squares", n > 1 pointed ends.  The curvature has the sign of
 * (2 - n2) cos^2 t + (2 - n1) sin^2 t (derived from eq. 2), so the ring is convex (no concave
 * region) exactly when n1 <= 2 and n2 <= 2.
 * ------------------------------------------------------------------------------------------- */
#define CO_RING_NMIN 1e-6     /* smallest exponent accepted (> 0) */
#define CO_RING_NMAX 2.0      /* largest exponent without concave regions */

/* ---------------------------------------------------------------------------------------------
 * General convex rings: the Fourier series of the support function (kind CO_RING_FOURIER)
 *
 * A convex ring is determined by its support function h(psi), the distance from the crank centre
 * to the tangent line with outward normal psi (ring frame).  With q = psi - phi,
 *     h(psi) = a_0 + sum_{k=1..K} (a_k cos kq + b_k sin kq),
 * and (classical convex geometry, e.g. Schneider, "Convex Bodies", sec. 1.7 and 2.5):
 *   - the support point (the curve point with normal psi) is
 *       p(psi) = h u + h' u_perp,  u = (cos psi, sin psi), u_perp = (-sin psi, cos psi);
 *   - the radius of curvature there is rho = h + h'' (dp/dpsi = rho u_perp), so the ring is
 *     convex exactly when h + h'' >= 0 for every psi;
 *   - the perimeter is  int_0^2pi h dpsi = 2 pi a_0  (Cauchy's formula).
 * An eccentric circle of radius R whose centre lies e from the crank centre in direction psi0 is
 * exactly h = R + e cos(psi - psi0) (K = 1); an ellipse's series converges geometrically.  The
 * crank centre must lie strictly inside the ring (h > 0).  Only the chainline radius is defined for
 * this kind: the paper-mode radius needs the curve parameter t of eq. (2).
 * ------------------------------------------------------------------------------------------- */
#define CO_RING_KMAX 64 /* largest number of harmonics of a Fourier ring */

typedef enum co_ring_kind {
  CO_RING_SUPERELLIPSE = 0, /* eq. (2); the zero default, as in {a, b, n1, n2, phi} */
  CO_RING_FOURIER = 1       /* Fourier series of the support function */
} co_ring_kind;

typedef struct co_ring {
  double a;     /* scale factor A along the ring's X axis, eq. (2) [m] */
  double b;     /* scale factor B along the ring's Y axis, eq. (2) [m] */
  double n1;    /* shape exponent n1 of X(t), eq. (2) [-] */
  double n2;    /* shape exponent n2 of Y(t), eq. (2) [-] */
  double phi;   /* rotation of the X axis (Fourier kind: of the series), counterclockwise from the
                   crank arm [rad] */
  int kind;     /* co_ring_kind; a, b, n1, n2 are unused by the Fourier kind */
  int nharm;    /* Fourier kind: harmonics K in [0, CO_RING_KMAX] */
  double fc[CO_RING_KMAX + 1]; /* Fourier kind: cosine coefficients a_0 .. a_K [m] */
  double fs[CO_RING_KMAX + 1]; /* Fourier kind: sine coefficients b_0 (ignored) .. b_K [m] */
} co_ring;

/* A superellipse ring of eq. (2) (the Fourier fields zero).  Designated initializers keep
 * -Wmissing-field-initializers quiet: prefer this to a positional {a, b, n1, n2, phi}. */
#define CO_RING_SE(a_, b_, n1_, n2_, phi_) \
  ((co_ring){.a = (a_), .b = (b_), .n1 = (n1_), .n2 = (n2_), .phi = (phi_)})

/* Effective-radius definitions (Rankin & Neptune 2008, eq. 3). */
typedef enum co_radius_mode {
  /* The paper's radius: distance from the centre to the curve point at parameter t = theta - phi. */
  CO_RADIUS_PAPER = 0,
  /* Exact: perpendicular distance from the crank centre to the chain's tight run, i.e. the
   * support function of the convex ring in the direction normal to the run. */
  CO_RADIUS_CHAINLINE = 1
} co_radius_mode;

/* Check a ring.  Superellipse: A, B > 0 and finite, CO_RING_NMIN <= n <= CO_RING_NMAX, phi finite.
 * Fourier: K in range, coefficients and phi finite, a_0 > 0, the crank centre inside (h > 0) and
 * the ring convex (h + h'' >= -1e-12 a_0 everywhere; the message names the ring-frame direction
 * where it fails).  Returns CO_OK or CO_ERR_ARG with a message naming the offending value. */
int co_ring_check(const co_ring *ring, char *err, size_t errsz);

/* Make `ring` a Fourier ring: K = nharm harmonics, cosine coefficients a_0..a_K (cosc, K + 1
 * values), sine coefficients b_1..b_K (sinc, K values; may be NULL when K = 0), rotation phi, then
 * co_ring_check.  Returns CO_OK or CO_ERR_ARG. */
int co_ring_fourier_init(co_ring *ring, int nharm, const double *cosc, const double *sinc,
                         double phi, char *err, size_t errsz);

/* Fourier kind: support function h, h' and h'' at the ring-frame direction psi (any pointer may be
 * NULL).  h + h'' is the radius of curvature of the ring at its support point p(psi). */
void co_ring_fourier_eval(const co_ring *ring, double psi, double *h, double *dh, double *d2h);

/* Fourier kind: smallest value over a turn of f = h (what = 0) or f = h + h'' (what = 1), and the
 * ring-frame direction where it occurs (psi_at may be NULL).  Dense samples refined by bisection on
 * the derivative; exact to rounding for the isolated minima of a trigonometric polynomial. */
double co_ring_fourier_min(const co_ring *ring, int what, double *psi_at);

/* Continuous infeasibility of the shape: max(0, n1 - 2) + max(0, n2 - 2), 0 iff convex
 * (derived from the curvature sign above).  Defined for any positive exponents. */
double co_ring_concavity(double n1, double n2);

/* Perimeter of the curve of eq. (2) [same unit as a, b] by tanh-sinh quadrature of each quadrant
 * (the integrand has integrable endpoint singularities for n < 1).  Relative accuracy ~1e-14.
 * Fourier kind: 2 pi a_0 (Cauchy's formula), exact. */
double co_ring_perimeter(const co_ring *ring);

/* Scale A and B (Fourier kind: every coefficient) by one factor so that the perimeter equals
 * `perimeter`. */
int co_ring_normalize(co_ring *ring, double perimeter, char *err, size_t errsz);

/* Point of the curve at parameter t in the ring frame, and its derivative d/dt (either may be
 * NULL).  Superellipse: t is the parameter of eq. (2); dp is infinite where an exponent < 1 meets
 * |cos t| or |sin t| = 0.  Fourier kind: t is the ring-frame direction psi of the outward normal,
 * p = h u + h' u_perp and dp/dpsi = (h + h'') u_perp (envelope of the tangent lines). */
void co_ring_point(const co_ring *ring, double t, double p[2], double dp[2]);

/* Support function h(psi) = max over the curve of p . (cos psi, sin psi) in the ring frame,
 * and dh/dpsi = p* . (-sin psi, cos psi) at the support point p* (envelope theorem).  For a
 * convex ring h(psi) is the distance from the centre to the tangent line with normal psi. */
void co_ring_support(const co_ring *ring, double psi, double *h, double *dh);

/* Effective radius at crank angle theta and its derivative d r / d theta in the given mode.
 * `run_angle` is the inclination of the chain's tight run (0 = horizontal) [rad].  The paper mode
 * is defined for the superellipse only: a Fourier ring gives NaN there (co_ring_describe and
 * co_crank_init reject that combination with a message). */
void co_ring_radius(const co_ring *ring, co_radius_mode mode, double run_angle, double theta,
                    double *r, double *dr);

/* Shape descriptors. */
typedef struct co_ring_desc {
  double perimeter;     /* [m] */
  double width_max;     /* largest width Dmax (distance between parallel tangents) [m] */
  double width_min;     /* smallest width Dmin [m] */
  double ratio;         /* Dmax / Dmin, the paper's "eccentricity" [-] */
  double width_max_dir; /* ring-frame direction of Dmax, in [0, pi) [rad] */
  double r_max;         /* largest effective radius (mode given) [m] */
  double r_min;         /* smallest effective radius [m] */
  double theta_rmax;    /* crank angle of r_max = slowest crank speed, in [0, 2 pi) [rad] */
  double theta_rmin;    /* crank angle of r_min = fastest crank speed [rad] */
  double r_mean;        /* mean effective radius over crank angle [m] */
} co_ring_desc;

int co_ring_describe(const co_ring *ring, co_radius_mode mode, double run_angle, co_ring_desc *out,
                     char *err, size_t errsz);

/* ---------------------------------------------------------------------------------------------
 * Crank motion prescribed by the ring at constant chain speed (Rankin & Neptune 2008, eq. 3):
 *     omega(theta) = omega_c r_c / r(theta),   alpha = d omega / dt = -omega^2 r'(theta) / r(theta).
 * r is tabulated at `n` equally spaced crank angles with its exact derivative and interpolated by
 * cubic Hermite polynomials; t(theta) is the exact integral of that interpolant divided by the
 * chain speed.  r_c is the mean of the interpolated radius over one revolution, so the revolution
 * period is exactly 60 / rpm in both modes (in chainline mode r_c = perimeter / 2 pi by Cauchy's
 * formula).  For an ellipse the two modes coincide (|p(t)|^2 = a^2 cos^2 t + b^2 sin^2 t = h^2);
 * for other exponents they differ.
 * ------------------------------------------------------------------------------------------- */
#define CO_CRANK_NMIN 16
#define CO_CRANK_NMAX 8192
#define CO_CRANK_NDEFAULT 512

typedef struct co_crank {
  int n;                         /* nodes per revolution */
  co_radius_mode mode;
  double run_angle;              /* chain run inclination [rad] */
  double theta0;                 /* crank angle at t = 0 [rad] */
  double omega_c;                /* mean crank angular velocity [rad/s] */
  double period;                 /* revolution period 2 pi / omega_c [s] */
  double r_c;                    /* mean effective radius [m] */
  double chain_speed;            /* omega_c r_c [m/s] */
  double dtheta;                 /* node spacing 2 pi / n [rad] */
  double r[CO_CRANK_NMAX + 1];   /* effective radius at node k (periodic copy at k = n) [m] */
  double dr[CO_CRANK_NMAX + 1];  /* dr/dtheta at node k [m/rad] */
  double t[CO_CRANK_NMAX + 1];   /* time to turn from crank angle 0 to node k*dtheta [s];
                                    t[0] = 0, t[n] = period */
  double t_theta0;               /* time from crank angle 0 to theta0 [s] */
} co_crank;

/* Build the table.  cadence_rpm > 0; n in [CO_CRANK_NMIN, CO_CRANK_NMAX]. */
int co_crank_init(co_crank *crank, const co_ring *ring, co_radius_mode mode, double run_angle,
                  double cadence_rpm, int n, double theta0, char *err, size_t errsz);

/* Crank angle (unwrapped, theta0 at t = 0), angular velocity and acceleration at time t. */
void co_crank_at_time(const co_crank *crank, double t, double *theta, double *omega,
                      double *alpha);

/* Time at which the crank reaches the (unwrapped) crank angle theta; 0 at theta0. */
double co_crank_time_at(const co_crank *crank, double theta);

/* Interpolated effective radius and its derivative at crank angle theta. */
void co_crank_radius(const co_crank *crank, double theta, double *r, double *dr);

#ifdef __cplusplus
}
#endif
#endif /* CHAINOPT_CHAINOPT_H */
