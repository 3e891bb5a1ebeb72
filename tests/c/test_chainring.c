/* test_chainring.c - chainring geometry and crank kinematics (Rankin & Neptune 2008, eqs. 2-3),
 * for the superellipse and for general rings (Fourier series of the support function). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "chainopt/chainopt.h"
#include "co_test.h"

#define PI 3.14159265358979323846
#define P42 (42 * 0.0127) /* perimeter of a 42-tooth ring, 12.7 mm chain pitch */

/* Ellipse perimeter by the Gauss-Kummer series pi (a+b) sum binom(1/2,k)^2 h^k, exact to 1e-16
 * for the ratios used here (h < 0.1). */
static double ellipse_perimeter(double a, double b) {
  const double h = (a - b) * (a - b) / ((a + b) * (a + b));
  double sum = 1.0, coef = 1.0, hp = 1.0;
  for (int k = 1; k < 60; k++) {
    coef *= (0.5 - (k - 1)) / k; /* binom(1/2, k) */
    hp *= h;
    sum += coef * coef * hp;
  }
  return PI * (a + b) * sum;
}

static void test_perimeter(void) {
  co_ring c = CO_RING_SE(0.08, 0.08, 1, 1, 0.3);
  CHECK_REL(co_ring_perimeter(&c), 2 * PI * 0.08, 1e-15);
  co_ring e = CO_RING_SE(0.095, 0.0736, 1, 1, 0.0);
  CHECK_REL(co_ring_perimeter(&e), ellipse_perimeter(0.095, 0.0736), 1e-13);
  /* n = 2 on both axes is the rhombus |x|/A + |y|/B = 1 */
  co_ring r = CO_RING_SE(0.09, 0.05, 2, 2, 0.0);
  CHECK_REL(co_ring_perimeter(&r), 4 * hypot(0.09, 0.05), 1e-12);
  /* normalization */
  co_ring s = CO_RING_SE(1.0, 0.8, 0.7, 1.4, 1.0);
  CHECK(co_ring_normalize(&s, P42, NULL, 0) == CO_OK);
  CHECK_REL(co_ring_perimeter(&s), P42, 1e-13);
  CHECK_REL(s.a / s.b, 1.25, 1e-15);
}

/* support function against a brute-force maximum over dense curve samples */
static void test_support(void) {
  co_ring rings[3] = {CO_RING_SE(0.095, 0.0736, 1, 1, 1.6), CO_RING_SE(0.09, 0.07, 0.6, 1.3, -0.4),
                      CO_RING_SE(0.08, 0.085, 1.8, 0.45, 2.5)};
  const int ns = 200000;
  double *px = malloc(sizeof(double) * ns), *py = malloc(sizeof(double) * ns);
  for (int r = 0; r < 3; r++) {
    for (int i = 0; i < ns; i++) {
      double p[2];
      co_ring_point(&rings[r], 2 * PI * i / ns, p, NULL);
      px[i] = p[0];
      py[i] = p[1];
    }
    for (int j = 0; j < 37; j++) {
      const double psi = 0.17 * j;
      double h, dh, best = -1e9;
      co_ring_support(&rings[r], psi, &h, &dh);
      for (int i = 0; i < ns; i++) {
        const double v = px[i] * cos(psi) + py[i] * sin(psi);
        if (v > best) best = v;
      }
      /* sampling error of the brute force is O((2 pi/ns)^2) times the radius of curvature */
      CHECK(h >= best - 1e-15);
      CHECK_CLOSE(h, best, 2e-8);
      /* dh/dpsi by central differences of h */
      double hp, hm;
      co_ring_support(&rings[r], psi + 1e-6, &hp, NULL);
      co_ring_support(&rings[r], psi - 1e-6, &hm, NULL);
      CHECK_CLOSE(dh, (hp - hm) / 2e-6, 1e-8);
    }
    /* Cauchy: the integral of h over a turn is the perimeter (convex curve) */
    const int nq = 20000;
    double sum = 0.0;
    for (int i = 0; i < nq; i++) {
      double h;
      co_ring_support(&rings[r], 2 * PI * i / nq, &h, NULL);
      sum += h;
    }
    CHECK_REL(sum * 2 * PI / nq, co_ring_perimeter(&rings[r]), 1e-9);
  }
  free(px);
  free(py);
}

static void test_ellipse_radius(void) {
  const double a = 0.095, b = 0.0736, phi = 91.8 * PI / 180;
  co_ring e = CO_RING_SE(a, b, 1, 1, phi);
  for (int j = 0; j < 50; j++) {
    const double th = 0.13 * j;
    double h, r;
    co_ring_radius(&e, CO_RADIUS_CHAINLINE, 0.0, th, &h, NULL);
    co_ring_radius(&e, CO_RADIUS_PAPER, 0.0, th, &r, NULL);
    const double q = th - phi;
    /* support of an ellipse: sqrt(a^2 cos^2 + b^2 sin^2); paper radius at parameter t = q */
    CHECK_CLOSE(h, sqrt(a * a * cos(q) * cos(q) + b * b * sin(q) * sin(q)), 1e-15);
    CHECK_CLOSE(r, hypot(a * cos(q), b * sin(q)), 1e-15);
  }
  co_ring_desc d;
  CHECK(co_ring_describe(&e, CO_RADIUS_CHAINLINE, 0.0, &d, NULL, 0) == CO_OK);
  CHECK_REL(d.ratio, a / b, 1e-12);
  CHECK_CLOSE(fmod(d.theta_rmax, PI), phi, 1e-7);
  CHECK_REL(d.r_mean, co_ring_perimeter(&e) / (2 * PI), 1e-12);
}

static void test_crank(void) {
  static co_crank c; /* large: not on the stack */
  char err[256];
  /* circle: constant speed equal to the cadence */
  co_ring circ = CO_RING_SE(P42 / (2 * PI), P42 / (2 * PI), 1, 1, 0);
  CHECK(co_crank_init(&c, &circ, CO_RADIUS_CHAINLINE, 0.0, 90.0, 512, 0.0, err, sizeof err) == 0);
  for (int j = 0; j < 20; j++) {
    double th, w, al;
    co_crank_at_time(&c, 0.0371 * j, &th, &w, &al);
    CHECK_REL(w, 90 * 2 * PI / 60, 1e-14);
    CHECK_CLOSE(al, 0.0, 1e-9);
    CHECK_CLOSE(th, w * 0.0371 * j, 1e-12);
  }
  /* ellipse, both modes: period exact, t(theta(t)) = t, alpha = d omega/dt */
  co_ring e = CO_RING_SE(0.095, 0.0736, 1, 1, 1.6);
  for (int mode = 0; mode < 2; mode++) {
    CHECK(co_crank_init(&c, &e, (co_radius_mode)mode, 0.0, 60.0, 512, 0.4, err, sizeof err) == 0);
    CHECK_REL(c.period, 1.0, 1e-15);
    CHECK_CLOSE(co_crank_time_at(&c, 0.4 + 2 * PI), 1.0, 1e-13);
    CHECK_CLOSE(co_crank_time_at(&c, 0.4 + 6 * PI), 3.0, 1e-12);
    for (int j = 0; j < 40; j++) {
      const double t = 0.0731 * j;
      double th, w, al, thp, wp, thm, wm;
      co_crank_at_time(&c, t, &th, &w, &al);
      CHECK_CLOSE(co_crank_time_at(&c, th), t, 1e-13);
      const double dt = 1e-5;
      co_crank_at_time(&c, t + dt, &thp, &wp, NULL);
      co_crank_at_time(&c, t - dt, &thm, &wm, NULL);
      CHECK_CLOSE((thp - thm) / (2 * dt), w, 1e-7 * w);
      CHECK_CLOSE((wp - wm) / (2 * dt), al, 1e-5 * (1 + fabs(al)));
      /* the interpolant matches the exact radius */
      double r, rx;
      co_crank_radius(&c, th, &r, NULL);
      co_ring_radius(&e, (co_radius_mode)mode, 0.0, th, &rx, NULL);
      CHECK_CLOSE(r, rx, 1e-10);
    }
  }
  /* chainline mode: r_c = perimeter / 2 pi (Cauchy) */
  CHECK(co_crank_init(&c, &e, CO_RADIUS_CHAINLINE, 0.0, 90.0, 512, 0.0, err, sizeof err) == 0);
  CHECK_REL(c.r_c, co_ring_perimeter(&e) / (2 * PI), 1e-12);
}

static void test_errors(void) {
  char err[256];
  co_ring bad[] = {CO_RING_SE(-1, 1, 1, 1, 0),       CO_RING_SE(1, 0, 1, 1, 0),
                   CO_RING_SE(1, 1, NAN, 1, 0),      CO_RING_SE(1, 1, 1, 2.5, 0),
                   CO_RING_SE(1, 1, 0, 1, 0),        CO_RING_SE(1, 1, 1, 1, INFINITY),
                   CO_RING_SE(INFINITY, 1, 1, 1, 0)};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    err[0] = 0;
    CHECK(co_ring_check(&bad[i], err, sizeof err) == CO_ERR_ARG);
    CHECK(strlen(err) > 10);
  }
  CHECK(strstr((co_ring_check(&bad[3], err, sizeof err), err), "n2 = 2.5") != NULL);
  CHECK(co_ring_concavity(1.0, 1.9) == 0.0);
  CHECK_CLOSE(co_ring_concavity(2.3, 2.1), 0.4, 1e-15);
  static co_crank c;
  co_ring e = CO_RING_SE(0.09, 0.08, 1, 1, 0);
  CHECK(co_crank_init(&c, &e, CO_RADIUS_CHAINLINE, 0, 0.0, 512, 0, err, sizeof err) == CO_ERR_ARG);
  CHECK(strstr(err, "cadence_rpm") != NULL);
  CHECK(co_crank_init(&c, &e, CO_RADIUS_CHAINLINE, 0, -5, 512, 0, err, sizeof err) == CO_ERR_ARG);
  CHECK(co_crank_init(&c, &e, CO_RADIUS_CHAINLINE, 0, NAN, 512, 0, err, sizeof err) == CO_ERR_ARG);
  CHECK(co_crank_init(&c, &e, CO_RADIUS_CHAINLINE, 0, 90, 3, 0, err, sizeof err) == CO_ERR_ARG);
  CHECK(co_crank_init(&c, &e, (co_radius_mode)7, 0, 90, 512, 0, err, sizeof err) == CO_ERR_ARG);
  co_ring sq = CO_RING_SE(0.09, 0.08, 0.3, 1, 0);
  CHECK(co_crank_init(&c, &sq, CO_RADIUS_PAPER, 0, 90, 512, 0, err, sizeof err) == CO_ERR_ARG);
  CHECK(co_crank_init(&c, &sq, CO_RADIUS_CHAINLINE, 0, 90, 512, 0, err, sizeof err) == CO_OK);
  CHECK(strcmp(co_status_name(CO_ERR_CVODE), "CO_ERR_CVODE") == 0);
  /* IntegrationError.status */
  CHECK(strcmp(co_status_name(CO_ERR_ADJOINT), "CO_ERR_ADJOINT") == 0);
  CHECK(strlen(co_sundials_version()) >= 5);
}

/* ---------------------------------------------------------------------------------------------
 * General rings: the Fourier series of the support function (kind CO_RING_FOURIER)
 * ------------------------------------------------------------------------------------------- */
/* an eccentric circle: h = R + e cos(psi - psi0) exactly (derived: h = R + c . u) */
static void test_fourier_eccentric(void) {
  const double R = P42 / (2 * PI), e = 0.25 * R, psi0 = 1.1;
  const double cosc[2] = {R, e}, sinc[1] = {0.0};
  co_ring ring;
  char err[512];
  CHECK(co_ring_fourier_init(&ring, 1, cosc, sinc, psi0, err, sizeof err) == CO_OK);
  CHECK(ring.kind == CO_RING_FOURIER && ring.nharm == 1);
  CHECK_REL(co_ring_perimeter(&ring), P42, 1e-15);
  for (int j = 0; j < 73; j++) {
    const double psi = 0.087 * j;
    double h, dh, r, dr, p[2], dp[2];
    co_ring_support(&ring, psi, &h, &dh);
    CHECK_CLOSE(h, R + e * cos(psi - psi0), 1e-17);
    CHECK_CLOSE(dh, -e * sin(psi - psi0), 1e-17);
    co_ring_radius(&ring, CO_RADIUS_CHAINLINE, 0.0, psi, &r, &dr);
    CHECK(r == h && dr == dh);
    /* support point on the circle of radius R about the offset centre, tangent normal to psi */
    co_ring_point(&ring, psi, p, dp);
    CHECK_CLOSE(hypot(p[0] - e * cos(psi0), p[1] - e * sin(psi0)), R, 1e-16);
    CHECK_CLOSE(p[0] * cos(psi) + p[1] * sin(psi), h, 1e-16);
    CHECK_CLOSE(dp[0] * cos(psi) + dp[1] * sin(psi), 0.0, 1e-16);
    CHECK_CLOSE(hypot(dp[0], dp[1]), R, 1e-16); /* |dp/dpsi| = h + h'' = R */
    /* the paper mode has no meaning here */
    co_ring_radius(&ring, CO_RADIUS_PAPER, 0.0, psi, &r, &dr);
    CHECK(isnan(r) && isnan(dr));
  }
  double psi;
  CHECK_CLOSE(co_ring_fourier_min(&ring, 0, &psi), R - e, 1e-16);
  CHECK_CLOSE(psi, psi0 + PI, 1e-9);
  CHECK_CLOSE(co_ring_fourier_min(&ring, 1, NULL), R, 1e-16);
  co_ring_desc d;
  CHECK(co_ring_describe(&ring, CO_RADIUS_CHAINLINE, 0.0, &d, err, sizeof err) == CO_OK);
  CHECK_CLOSE(d.ratio, 1.0, 1e-15);
  CHECK_CLOSE(d.r_max, R + e, 1e-16);
  CHECK_CLOSE(d.r_min, R - e, 1e-16);
  CHECK_CLOSE(d.theta_rmax, psi0, 1e-9);
  CHECK_REL(d.r_mean, R, 1e-15);
  CHECK(co_ring_describe(&ring, CO_RADIUS_PAPER, 0.0, &d, err, sizeof err) == CO_ERR_ARG);
  CHECK(strstr(err, "chainline") != NULL);
  /* crank motion: the half-turn centred on psi0 takes 1/2 + 2 e / (2 pi R) of the period */
  static co_crank c;
  CHECK(co_crank_init(&c, &ring, CO_RADIUS_PAPER, 0.0, 90.0, 512, 0.0, err, sizeof err) ==
        CO_ERR_ARG);
  CHECK(co_crank_init(&c, &ring, CO_RADIUS_CHAINLINE, 0.0, 90.0, 512, 0.0, err, sizeof err) ==
        CO_OK);
  CHECK_REL(c.period, 60.0 / 90.0, 1e-15);
  CHECK_REL(c.r_c, R, 1e-13);
  const double frac = (co_crank_time_at(&c, psi0 + PI / 2) - co_crank_time_at(&c, psi0 - PI / 2)) /
                      c.period;
  CHECK_CLOSE(frac, 0.5 + e / (PI * R), 1e-11);
  /* normalization scales every coefficient */
  CHECK(co_ring_normalize(&ring, 2 * P42, err, sizeof err) == CO_OK);
  CHECK_REL(co_ring_perimeter(&ring), 2 * P42, 1e-15);
  CHECK_REL(ring.fc[1], 2 * e, 1e-15);
}

/* an ellipse: its support function sampled and transformed gives the same crank motion */
static void test_fourier_ellipse(void) {
  const co_ring se = CO_RING_SE(0.0952616, 0.0738462, 1, 1, 91.8 * PI / 180);
  enum { M = 1024, K = 64 };
  static double h[M];
  for (int j = 0; j < M; j++) co_ring_support(&se, se.phi + 2 * PI * j / M, &h[j], NULL);
  double cosc[K + 1], sinc[K];
  for (int k = 0; k <= K; k++) { /* discrete Fourier transform of equally spaced samples */
    double a = 0, b = 0;
    for (int j = 0; j < M; j++) {
      a += h[j] * cos(2 * PI * k * j / M);
      b += h[j] * sin(2 * PI * k * j / M);
    }
    cosc[k] = (k ? 2.0 : 1.0) * a / M;
    if (k) sinc[k - 1] = 2.0 * b / M;
  }
  co_ring fo;
  char err[512];
  CHECK(co_ring_fourier_init(&fo, K, cosc, sinc, se.phi, err, sizeof err) == CO_OK);
  CHECK_REL(co_ring_perimeter(&fo), co_ring_perimeter(&se), 1e-14);
  static co_crank a, b;
  CHECK(co_crank_init(&a, &se, CO_RADIUS_CHAINLINE, 0.0, 90.0, 512, 0.3, err, sizeof err) == 0);
  CHECK(co_crank_init(&b, &fo, CO_RADIUS_CHAINLINE, 0.0, 90.0, 512, 0.3, err, sizeof err) == 0);
  for (int j = 0; j < 50; j++) {
    const double t = 0.0137 * j;
    double th1, w1, al1, th2, w2, al2;
    co_crank_at_time(&a, t, &th1, &w1, &al1);
    co_crank_at_time(&b, t, &th2, &w2, &al2);
    CHECK_CLOSE(th2, th1, 1e-13);
    CHECK_REL(w2, w1, 1e-13);
    CHECK_CLOSE(al2, al1, 1e-10);
  }
  co_ring_desc d1, d2;
  CHECK(co_ring_describe(&se, CO_RADIUS_CHAINLINE, 0.0, &d1, NULL, 0) == CO_OK);
  CHECK(co_ring_describe(&fo, CO_RADIUS_CHAINLINE, 0.0, &d2, NULL, 0) == CO_OK);
  CHECK_REL(d2.ratio, d1.ratio, 1e-13);
  /* either lobe of the centrally symmetric ring */
  CHECK_CLOSE(fmod(d2.theta_rmax, PI), fmod(d1.theta_rmax, PI), 1e-8);
  /* the support points lie on the ellipse */
  for (int j = 0; j < 40; j++) {
    double p[2];
    co_ring_point(&fo, 0.157 * j, p, NULL);
    const double c = cos(se.phi), s = sin(se.phi);
    const double x = p[0] * c + p[1] * s, y = -p[0] * s + p[1] * c;
    CHECK_CLOSE(x * x / (se.a * se.a) + y * y / (se.b * se.b), 1.0, 1e-13);
  }
}

static void test_fourier_errors(void) {
  co_ring ring;
  char err[512];
  /* h = 1 + h3 cos 3q: rho = 1 - 8 h3 cos 3q < 0 for h3 > 1/8 (at q = 0) */
  const double concave[4] = {1.0, 0.0, 0.0, 0.2}, zeros[3] = {0, 0, 0};
  CHECK(co_ring_fourier_init(&ring, 3, concave, zeros, 0.0, err, sizeof err) == CO_ERR_ARG);
  CHECK(strstr(err, "not convex") != NULL && strstr(err, " 0.000 deg") != NULL);
  const double corner[4] = {1.0, 0.0, 0.0, 0.125}; /* rho touches 0: a corner is allowed */
  CHECK(co_ring_fourier_init(&ring, 3, corner, zeros, 0.0, err, sizeof err) == CO_OK);
  CHECK_CLOSE(co_ring_fourier_min(&ring, 1, NULL), 0.0, 1e-15);
  const double outside[2] = {1.0, 1.2};
  CHECK(co_ring_fourier_init(&ring, 1, outside, zeros, 0.5, err, sizeof err) == CO_ERR_ARG);
  CHECK(strstr(err, "not inside") != NULL);
  const double neg[1] = {-1.0};
  CHECK(co_ring_fourier_init(&ring, 0, neg, NULL, 0.0, err, sizeof err) == CO_ERR_ARG);
  const double nan1[2] = {1.0, NAN};
  CHECK(co_ring_fourier_init(&ring, 1, nan1, zeros, 0.0, err, sizeof err) == CO_ERR_ARG);
  CHECK(co_ring_fourier_init(&ring, CO_RING_KMAX + 1, corner, zeros, 0.0, err, sizeof err) ==
        CO_ERR_ARG);
  CHECK(co_ring_fourier_init(&ring, 0, corner, NULL, NAN, err, sizeof err) == CO_ERR_ARG);
  co_ring bad = CO_RING_SE(0.09, 0.08, 1, 1, 0);
  bad.kind = 7;
  CHECK(co_ring_check(&bad, err, sizeof err) == CO_ERR_ARG && strstr(err, "kind") != NULL);
  /* a circle as a Fourier ring of no harmonics */
  const double circ[1] = {P42 / (2 * PI)};
  CHECK(co_ring_fourier_init(&ring, 0, circ, NULL, 0.0, err, sizeof err) == CO_OK);
  double h, dh;
  co_ring_support(&ring, 1.0, &h, &dh);
  CHECK(h == circ[0] && dh == 0.0);
}

int main(void) {
  test_perimeter();
  test_support();
  test_ellipse_radius();
  test_crank();
  test_errors();
  test_fourier_eccentric();
  test_fourier_ellipse();
  test_fourier_errors();
  return co_test_report("test_chainring");
}
