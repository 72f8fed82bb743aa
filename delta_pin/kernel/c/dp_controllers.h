/* The built-in controllers of delta-pin in C99: the PD of Eq. (19), the paper's virtual
 * sensor (the super-twisting observer of Eqs. (5)-(6), zeta_hat of Eq. (16), the gain of
 * Eq. (18)) and the disturbance estimators a practitioner would pick instead (the filtered
 * super-twisting observer, Levant's third-order observer, the linear ESO, time-delay
 * estimation), each behind the same PD.
 *
 * One source serves the compiled loop of delta-pin (its kernel includes this file) and
 * `delta-pin export`, which copies it beside a controller's parameters for a robot's own
 * loop. No allocation, no global state, only <math.h>; a controller is a struct the caller
 * owns, set up once by dp_controller_init and then stepped once a sample.
 *
 * The equations and their readings are those of the Python implementation
 * (delta_pin/controllers, delta_pin/observers), which the tests hold this code equal to;
 * the departures from the printed paper are explained in the project's docs
 * (docs/reading-the-paper.md).
 */
#ifndef DP_CONTROLLERS_H
#define DP_CONTROLLERS_H

#ifdef __cplusplus
extern "C" {
#endif

#define DP_JOINTS 3

/* What a controller is. */
enum dp_kind {
  DP_PD = 0,              /* PD alone, Eq. (19) */
  DP_VIRTUAL_SENSOR = 1,  /* the paper's: PD - k zeta_hat, super-twisting observer */
  DP_STO_FILTERED = 2,    /* PD - k zeta_hat, standard STO with a low-pass injection */
  DP_LEVANT = 3,          /* PD - k zeta_hat, Levant's third-order observer */
  DP_LINEAR_ESO = 4,      /* PD - k zeta_hat, linear extended-state observer */
  DP_TIME_DELAY = 5       /* PD - k zeta_hat, time-delay estimation */
};

/* How the PD's filtered derivative N s / (s + N) is sampled. */
enum dp_discretisation {
  DP_BACKWARD_EULER = 0,  /* s = (1 - 1/z) / T, stable for any N T */
  DP_FORWARD_EULER = 1,   /* s = (z - 1) / T, needs N T < 2 */
  DP_TUSTIN = 2           /* s = 2 (z - 1) / (T (z + 1)) */
};

/* A controller's parameters, in physical units (what a study file gives). */
typedef struct {
  int kind;                 /* enum dp_kind */
  double period;            /* sample period T [s] */
  double kp[DP_JOINTS];     /* proportional gain k_p [N m/rad] */
  double kd[DP_JOINTS];     /* derivative gain k_d [N m s/rad] */
  double n;                 /* derivative filter bandwidth N [rad/s] */
  int discretisation;       /* enum dp_discretisation */
  /* The compensation tau = tau_PD + sign k zeta_hat (every kind but DP_PD). */
  double sign;              /* -1: tau_PD - k zeta_hat (corrected); +1: as printed */
  int adaptive;             /* 1: k of Eq. (18); 0: k = 1 */
  double kt;                /* kt of Eq. (18), in (0, 1) [-] */
  double e_max;             /* e_max of Eq. (18) [rad] */
  double inertia[DP_JOINTS];/* the known diagonal inertia I [kg m^2] */
  /* DP_VIRTUAL_SENSOR */
  double lambda1;           /* lambda_1 [rad^(1/2)/s] */
  double lambda2;           /* lambda_2 [rad/s^2; rad^(1/2)/s^2 as printed] */
  int z2_standard;          /* 1: z2 = lambda2 sign(e); 0: lambda2 |e|^(1/2) sign(e) */
  double x1_hat0;           /* initial position estimate [rad] */
  double x2_hat0;           /* initial rate estimate [rad/s] */
  /* DP_STO_FILTERED, DP_LEVANT, DP_LINEAR_ESO, DP_TIME_DELAY */
  double bandwidth;         /* the estimator's bandwidth w_o [rad/s] */
  double rho;               /* design bound on |zeta / I| [rad/s^2] */
} dp_params;

/* What one step logs beside the torque (the Python controllers' telemetry). */
typedef struct {
  double zeta_hat[DP_JOINTS];  /* the disturbance estimate [N m] */
  double gain[DP_JOINTS];      /* k of Eq. (18) [-] */
  double x1_hat[DP_JOINTS];    /* the position estimate before this sample's update [rad] */
  double x2_hat[DP_JOINTS];    /* the rate estimate before it [rad/s] */
  int has_zeta, has_gain, has_x1, has_x2;  /* which of them this controller has */
} dp_telemetry;

/* A controller: its parameters, the constants they give at T, and its state. */
typedef struct {
  dp_params p;
  /* constants */
  double fa, fb;            /* the filtered derivative: D+ = fa D + fb (r - r_last) */
  double slope;             /* (1 - kt) / e_max */
  double lambda1, lambda2;  /* the super-twisting gains in use */
  int z2_standard;
  double alpha;             /* the filtered STO's low-pass: 1 - exp(-w_o T) */
  double c1, c2, c3;        /* Levant: 3 L^(1/3), 1.5 L^(2/3), 1.1 L */
  double phi[3][3], gam[3], obs[3];  /* the ESO: x+ = Phi x + Gamma tau / I + L e */
  double tphi[2][2], tgam[2];        /* the TDE's low-pass, held over a period */
  double period_sq;         /* T^2 */
  /* state */
  int started;              /* the first sample has been seen */
  double last_r[DP_JOINTS], rate[DP_JOINTS];
  double x1[DP_JOINTS], x2[DP_JOINTS], x3[DP_JOINTS];
  double z1[DP_JOINTS], z2[DP_JOINTS], filtered[DP_JOINTS], e[DP_JOINTS];
  double eso[3][DP_JOINTS], theta_seen[DP_JOINTS];
  double angles[3][DP_JOINTS], torques[2][DP_JOINTS];
  int n_angles, n_torques;
  double tde[2][DP_JOINTS], tde_est[DP_JOINTS];
  dp_telemetry telemetry;
} dp_controller;

/* Set up `c` from `p`: the constants at p->period and the initial state. Returns 0, or a
 * negative code for parameters it cannot run: -1 an unknown kind, -2 an unknown
 * discretisation, -3 a forward-Euler or Tustin filter with |pole| >= 1 (N T too large),
 * -4 a period or an inertia that is not positive. */
int dp_controller_init(dp_controller* c, const dp_params* p);

/* Back to the initial state, the constants kept (a new run at the same period). */
void dp_controller_reset(dp_controller* c);

/* One sample: the torque `tau` (3) [N m] from the time t [s], the measured angles
 * `theta` (3) [rad] and the reference theta_d, its rate and acceleration (3 each). Returns
 * 0, or 1 when a torque is not finite (the state is then not to be trusted). The step's
 * telemetry is left in c->telemetry. */
int dp_controller_step(dp_controller* c, double t, const double* theta, const double* theta_d,
                       const double* theta_dot_d, const double* theta_ddot_d, double* tau);

/* sizeof(dp_controller), for callers that allocate it without this header (ctypes). */
int dp_controller_size(void);

/* The telemetry of the last step. */
const dp_telemetry* dp_controller_telemetry(const dp_controller* c);

#ifdef __cplusplus
}
#endif

#endif /* DP_CONTROLLERS_H */
