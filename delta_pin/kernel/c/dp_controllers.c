/* The built-in controllers of delta-pin in C99 (see dp_controllers.h).
 *
 * Every expression keeps the order of operations of the Python implementation it mirrors
 * (named beside it), so that the two agree to the last bits where they can: the tests hold
 * the torques equal to 1e-12 relative over whole runs with noise. This file is also
 * compiled as C++ inside delta-pin's kernel: it keeps to the common subset of the two
 * languages (no designated initialisers, no variable-length arrays, explicit casts).
 */
#include "dp_controllers.h"

#include <math.h>

/* sign(e) as numpy's: -1, 0 or 1, NaN for NaN. */
static double dp_sign(double e) {
  if (e > 0.0) return 1.0;
  if (e < 0.0) return -1.0;
  return e;  /* 0 (of its sign) or NaN */
}

/* The filtered derivative's recursion constants at T (DirtyDerivative). */
static int dp_derivative(dp_controller* c) {
  const double n = c->p.n, period = c->p.period, nt = n * period;
  if (c->p.discretisation == DP_BACKWARD_EULER) {
    c->fa = 1.0 / (1.0 + nt);
    c->fb = n / (1.0 + nt);
  } else if (c->p.discretisation == DP_FORWARD_EULER) {
    c->fa = 1.0 - nt;
    c->fb = n;
  } else if (c->p.discretisation == DP_TUSTIN) {
    const double two_t = 2.0 / period;
    c->fa = (two_t - n) / (two_t + n);
    c->fb = 2.0 * n / period / (two_t + n);
  } else {
    return -2;
  }
  return fabs(c->fa) >= 1.0 ? -3 : 0;
}

/* Solve the 3x3 system a x = b by Gaussian elimination with partial pivoting. */
static void dp_solve3(double a[3][3], double b[3], double x[3]) {
  int i, j, k;
  for (k = 0; k < 3; ++k) {
    int pivot = k;
    for (i = k + 1; i < 3; ++i)
      if (fabs(a[i][k]) > fabs(a[pivot][k])) pivot = i;
    if (pivot != k) {
      double tmp;
      for (j = 0; j < 3; ++j) {
        tmp = a[k][j];
        a[k][j] = a[pivot][j];
        a[pivot][j] = tmp;
      }
      tmp = b[k];
      b[k] = b[pivot];
      b[pivot] = tmp;
    }
    for (i = k + 1; i < 3; ++i) {
      const double f = a[i][k] / a[k][k];
      for (j = k; j < 3; ++j) a[i][j] -= f * a[k][j];
      b[i] -= f * b[k];
    }
  }
  for (i = 2; i >= 0; --i) {
    double s = b[i];
    for (j = i + 1; j < 3; ++j) s -= a[i][j] * x[j];
    x[i] = s / a[i][i];
  }
}

static void dp_matmul3(double a[3][3], double b[3][3], double out[3][3]) {
  int i, j, k;
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j) {
      double s = 0.0;
      for (k = 0; k < 3; ++k) s += a[i][k] * b[k][j];
      out[i][j] = s;
    }
}

/* The linear ESO's matrices (LinearESO._matrices): the ZOH chain and Ackermann's gain for
 * three poles at exp(-w_o T): L = p(Phi) O^-1 e3, p(z) = (z - beta)^3. */
static void dp_eso_matrices(dp_controller* c) {
  const double t = c->p.period, beta = exp(-c->p.bandwidth * t);
  double shifted[3][3], square[3][3], cube[3][3], obs[3][3], e3[3] = {0.0, 0.0, 1.0};
  double column[3];
  int i, j;
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j) c->phi[i][j] = 0.0;
  c->phi[0][0] = c->phi[1][1] = c->phi[2][2] = 1.0;
  c->phi[0][1] = t;
  c->phi[0][2] = t * t / 2;
  c->phi[1][2] = t;
  c->gam[0] = t * t / 2;
  c->gam[1] = t;
  c->gam[2] = 0.0;
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j) shifted[i][j] = c->phi[i][j] - (i == j ? beta : 0.0);
  dp_matmul3(shifted, shifted, square);
  dp_matmul3(square, shifted, cube);
  /* O = [C; C Phi; C Phi^2] with C = (1, 0, 0). */
  for (j = 0; j < 3; ++j) {
    obs[0][j] = j == 0 ? 1.0 : 0.0;
    obs[1][j] = c->phi[0][j];
  }
  for (j = 0; j < 3; ++j) {
    double s = 0.0;
    int k;
    for (k = 0; k < 3; ++k) s += c->phi[0][k] * c->phi[k][j];
    obs[2][j] = s;
  }
  dp_solve3(obs, e3, column);
  for (i = 0; i < 3; ++i) {
    double s = 0.0;
    for (j = 0; j < 3; ++j) s += cube[i][j] * column[j];
    c->obs[i] = s;
  }
}

/* The TDE's critically damped low-pass x'' = w^2 (u - x) - 2 w x', held over a period
 * (TimeDelayEstimator._matrices), in closed form: exp(A T) = e^(-wT) [1 + wT, T;
 * -w^2 T, 1 - wT] and Gamma = [1 - e^(-wT) (1 + wT), w^2 T e^(-wT)]. */
static void dp_tde_matrices(dp_controller* c) {
  const double w = c->p.bandwidth, t = c->p.period, wt = w * t, decay = exp(-wt);
  c->tphi[0][0] = decay * (1.0 + wt);
  c->tphi[0][1] = decay * t;
  c->tphi[1][0] = -decay * w * wt;
  c->tphi[1][1] = decay * (1.0 - wt);
  c->tgam[0] = -expm1(-wt) - wt * decay;
  c->tgam[1] = w * wt * decay;
}

int dp_controller_init(dp_controller* c, const dp_params* p) {
  int i, status;
  c->p = *p;
  if (!(p->period > 0.0)) return -4;
  for (i = 0; i < DP_JOINTS; ++i)
    if (p->kind != DP_PD && !(p->inertia[i] > 0.0)) return -4;
  if (p->kind < DP_PD || p->kind > DP_TIME_DELAY) return -1;
  status = dp_derivative(c);
  if (status != 0) return status;
  c->slope = (1.0 - p->kt) / p->e_max;  /* AdaptiveGain: (1 - kt) / e_max */
  c->lambda1 = p->lambda1;
  c->lambda2 = p->lambda2;
  c->z2_standard = p->z2_standard;
  c->alpha = 0.0;
  c->c1 = c->c2 = c->c3 = 0.0;
  c->period_sq = pow(p->period, 2.0);
  if (p->kind == DP_STO_FILTERED) {  /* FilteredSuperTwisting: Levant's gains from rho */
    c->lambda1 = 1.5 * sqrt(p->rho);
    c->lambda2 = 1.1 * p->rho;
    c->z2_standard = 1;
    c->alpha = 1.0 - exp(-p->bandwidth * p->period);
  } else if (p->kind == DP_LEVANT) {  /* L = rho w_o / 100 */
    const double lipschitz = p->rho * p->bandwidth / 100.0;
    c->c1 = 3.0 * pow(lipschitz, 1.0 / 3.0);
    c->c2 = 1.5 * pow(lipschitz, 2.0 / 3.0);
    c->c3 = p->period * 1.1 * lipschitz;
  } else if (p->kind == DP_LINEAR_ESO) {
    dp_eso_matrices(c);
  } else if (p->kind == DP_TIME_DELAY) {
    dp_tde_matrices(c);
  }
  dp_controller_reset(c);
  return 0;
}

void dp_controller_reset(dp_controller* c) {
  int i, k;
  const double x1_start = c->p.kind == DP_STO_FILTERED ? 0.0 : c->p.x1_hat0;
  const double x2_start = c->p.kind == DP_STO_FILTERED ? 0.0 : c->p.x2_hat0;
  c->started = 0;
  c->n_angles = c->n_torques = 0;
  for (i = 0; i < DP_JOINTS; ++i) {
    c->last_r[i] = c->rate[i] = 0.0;
    c->x1[i] = x1_start;
    c->x2[i] = x2_start;
    c->x3[i] = c->z1[i] = c->z2[i] = c->filtered[i] = c->e[i] = 0.0;
    c->theta_seen[i] = c->tde_est[i] = 0.0;
    for (k = 0; k < 3; ++k) c->eso[k][i] = c->angles[k][i] = 0.0;
    for (k = 0; k < 2; ++k) c->torques[k][i] = c->tde[k][i] = 0.0;
    if (c->p.kind == DP_LEVANT) c->x2[i] = 0.0;
  }
  c->telemetry.has_zeta = c->telemetry.has_gain = c->telemetry.has_x1 = c->telemetry.has_x2 = 0;
}

/* The super-twisting injections at theta (SuperTwistingObserver.estimate). */
static void dp_sto_estimate(dp_controller* c, const double* theta, double* zeta) {
  int i;
  for (i = 0; i < DP_JOINTS; ++i) {
    const double err = theta[i] - c->x1[i];  /* x1_tilde = x1 - x1_hat */
    const double root = copysign(sqrt(fabs(err)), err);
    c->z1[i] = c->lambda1 * root;  /* Eq. (6), z1 */
    if (c->z2_standard)  /* Eq. (6) corrected (docs/reading-the-paper.md) */
      c->z2[i] = c->lambda2 * (err > 0 ? 1.0 : err < 0 ? -1.0 : err);
    else
      c->z2[i] = c->lambda2 * root;  /* Eq. (6) as printed */
  }
  if (c->p.kind == DP_STO_FILTERED) {
    for (i = 0; i < DP_JOINTS; ++i) zeta[i] = c->p.inertia[i] * c->filtered[i];
  } else {  /* Eq. (16), dot restored (docs/reading-the-paper.md) */
    for (i = 0; i < DP_JOINTS; ++i) zeta[i] = c->p.inertia[i] * c->z2[i];
  }
}

/* Eq. (5), one explicit Euler step (SuperTwistingObserver.propagate). */
static void dp_sto_propagate(dp_controller* c, const double* tau) {
  const double period = c->p.period;
  int i;
  if (c->p.kind == DP_STO_FILTERED)  /* FilteredSuperTwisting.propagate, first */
    for (i = 0; i < DP_JOINTS; ++i)
      c->filtered[i] = c->filtered[i] + c->alpha * (c->z2[i] - c->filtered[i]);
  for (i = 0; i < DP_JOINTS; ++i) {
    const double x1 = c->x1[i], x2 = c->x2[i];
    c->x1[i] = x1 + period * (x2 + c->z1[i]);  /* Eq. (5) */
    c->x2[i] = x2 + period * (tau[i] / c->p.inertia[i] + c->z2[i]);  /* Eq. (5) */
  }
}

static void dp_levant_propagate(dp_controller* c, const double* tau) {
  const double period = c->p.period;
  int i;
  for (i = 0; i < DP_JOINTS; ++i) {  /* LevantDifferentiatorObserver.propagate */
    const double s = dp_sign(c->e[i]), a = fabs(c->e[i]);
    const double x2 = c->x2[i], x3 = c->x3[i];
    c->x1[i] = c->x1[i] + period * (x2 - c->c1 * pow(a, 2.0 / 3.0) * s);
    c->x2[i] = x2 + period * (tau[i] / c->p.inertia[i] + x3 - c->c2 * pow(a, 1.0 / 3.0) * s);
    c->x3[i] = x3 - c->c3 * s;
  }
}

static void dp_eso_propagate(dp_controller* c, const double* tau) {
  double next[3][DP_JOINTS];
  int i, j;
  for (j = 0; j < DP_JOINTS; ++j) {  /* LinearESO.propagate */
    const double innovation = c->theta_seen[j] - c->eso[0][j];
    const double input = tau[j] / c->p.inertia[j];
    for (i = 0; i < 3; ++i) {
      const double drift = c->phi[i][0] * c->eso[0][j] + c->phi[i][1] * c->eso[1][j] +
                          c->phi[i][2] * c->eso[2][j];
      next[i][j] = drift + c->gam[i] * input + c->obs[i] * innovation;
    }
  }
  for (i = 0; i < 3; ++i)
    for (j = 0; j < DP_JOINTS; ++j) c->eso[i][j] = next[i][j];
}

static void dp_tde_propagate(dp_controller* c, const double* tau) {
  int j;
  if (c->n_torques == 2) {  /* TimeDelayEstimator.propagate: three angles are in */
    for (j = 0; j < DP_JOINTS; ++j) {
      const double raw = c->p.inertia[j] *
                             (c->angles[2][j] - 2 * c->angles[1][j] + c->angles[0][j]) /
                             c->period_sq -
                         0.5 * (c->torques[0][j] + c->torques[1][j]);
      const double f0 = c->tde[0][j], f1 = c->tde[1][j];
      c->tde[0][j] = c->tphi[0][0] * f0 + c->tphi[0][1] * f1 + c->tgam[0] * raw;
      c->tde[1][j] = c->tphi[1][0] * f0 + c->tphi[1][1] * f1 + c->tgam[1] * raw;
      c->tde_est[j] = c->tde[0][j];
    }
  }
  if (c->n_torques == 2)
    for (j = 0; j < DP_JOINTS; ++j) c->torques[0][j] = c->torques[1][j];
  for (j = 0; j < DP_JOINTS; ++j) c->torques[c->n_torques == 2 ? 1 : c->n_torques][j] = tau[j];
  if (c->n_torques < 2) ++c->n_torques;
}

int dp_controller_step(dp_controller* c, double t, const double* theta, const double* theta_d,
                       const double* theta_dot_d, const double* theta_ddot_d, double* tau) {
  dp_telemetry* out = &c->telemetry;
  double zeta[DP_JOINTS], r[DP_JOINTS];
  const int kind = c->p.kind;
  int i;
  (void)t;
  (void)theta_dot_d;
  (void)theta_ddot_d;
  out->has_zeta = out->has_gain = kind != DP_PD;
  out->has_x1 = kind == DP_VIRTUAL_SENSOR || kind == DP_STO_FILTERED ||
                (kind == DP_LEVANT && c->started);
  out->has_x2 = kind == DP_VIRTUAL_SENSOR || kind == DP_STO_FILTERED || kind == DP_LEVANT;
  for (i = 0; i < DP_JOINTS; ++i) {  /* the estimates before this sample's update */
    out->x1_hat[i] = c->x1[i];
    out->x2_hat[i] = c->x2[i];
  }
  /* The estimate from the angles of this sample (Estimator.estimate). */
  if (kind == DP_VIRTUAL_SENSOR || kind == DP_STO_FILTERED) {
    dp_sto_estimate(c, theta, zeta);
  } else if (kind == DP_LEVANT) {
    if (!c->started)
      for (i = 0; i < DP_JOINTS; ++i) c->x1[i] = theta[i];
    for (i = 0; i < DP_JOINTS; ++i) {
      c->e[i] = c->x1[i] - theta[i];
      zeta[i] = c->p.inertia[i] * c->x3[i];
    }
  } else if (kind == DP_LINEAR_ESO) {
    if (!c->started)
      for (i = 0; i < DP_JOINTS; ++i) {
        c->eso[0][i] = theta[i];
        c->eso[1][i] = c->eso[2][i] = 0.0;
      }
    for (i = 0; i < DP_JOINTS; ++i) {
      c->theta_seen[i] = theta[i];
      zeta[i] = c->p.inertia[i] * c->eso[2][i];
    }
  } else if (kind == DP_TIME_DELAY) {
    if (c->n_angles == 3) {
      int k;
      for (k = 0; k < 2; ++k)
        for (i = 0; i < DP_JOINTS; ++i) c->angles[k][i] = c->angles[k + 1][i];
    }
    for (i = 0; i < DP_JOINTS; ++i) {
      c->angles[c->n_angles == 3 ? 2 : c->n_angles][i] = theta[i];
      zeta[i] = c->tde_est[i];
    }
    if (c->n_angles < 3) ++c->n_angles;
  } else {
    for (i = 0; i < DP_JOINTS; ++i) zeta[i] = 0.0;
  }
  /* The PD of Eq. (19) on r = theta_d - theta, its derivative filtered (PDLaw). */
  for (i = 0; i < DP_JOINTS; ++i) r[i] = theta_d[i] - theta[i];
  if (!c->started)  /* no derivative kick on the first sample */
    for (i = 0; i < DP_JOINTS; ++i) c->last_r[i] = r[i];
  for (i = 0; i < DP_JOINTS; ++i) {
    c->rate[i] = c->fa * c->rate[i] + c->fb * (r[i] - c->last_r[i]);
    c->last_r[i] = r[i];
    tau[i] = c->p.kp[i] * r[i] + c->p.kd[i] * c->rate[i];  /* Eq. (19) */
  }
  if (kind != DP_PD) {  /* tau = tau_PD + sign k zeta_hat (CompensatedPD.update) */
    for (i = 0; i < DP_JOINTS; ++i) {
      /* Eq. (18) on e = theta - theta_d, clipped to [kt, 1] (|e| = |r|) */
      double k = 1.0;
      if (c->p.adaptive) {
        k = 1.0 - c->slope * fabs(theta[i] - theta_d[i]);
        if (c->p.kt > k) k = c->p.kt;
      }
      out->gain[i] = k;
      out->zeta_hat[i] = zeta[i];
      tau[i] = tau[i] + c->p.sign * k * zeta[i];  /* Section 5 (errata: the sign) */
    }
    /* The estimator advances with the applied torque (Estimator.propagate). */
    if (kind == DP_VIRTUAL_SENSOR || kind == DP_STO_FILTERED) dp_sto_propagate(c, tau);
    else if (kind == DP_LEVANT) dp_levant_propagate(c, tau);
    else if (kind == DP_LINEAR_ESO) dp_eso_propagate(c, tau);
    else if (kind == DP_TIME_DELAY) dp_tde_propagate(c, tau);
  }
  c->started = 1;
  for (i = 0; i < DP_JOINTS; ++i)
    if (!isfinite(tau[i])) return 1;
  return 0;
}

int dp_controller_size(void) { return (int)sizeof(dp_controller); }

const dp_telemetry* dp_controller_telemetry(const dp_controller* c) { return &c->telemetry; }
