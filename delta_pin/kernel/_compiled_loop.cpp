// The whole sampled loop in compiled code: sensor chain, controller, actuator chain, plant
// period, guards and logging, sample after sample, with no Python call in between.
//
// Included at the end of _plant_kernel.cpp (it uses the plant's period functions). It is
// the twin of delta_pin/simulation/simulator.py's _Loop and of the chain in chain.py, line
// for line: the same operations in the same order, so that its records equal the Python
// loop's (the tests hold them to 1e-9 rad and N m; they agree to round-off). Python
// prepares everything beforehand (the noise drawn from the same generator, the reference
// sampled), runs the loop in chunks (so that a signal or a progress bar is served between
// them) and builds the run's record and its errors from what the loop left.
//
// A stop is a status with the sample it happened at: the Python side raises the error the
// Python loop would have raised there, with the same message, from the values left in
// LoopState. A conditioning check that the fast test cannot pass is handed to Python (its
// singular values decide), which resumes the loop when it passes.

extern "C" {

// What a run is: sizes, the scheme's arguments, the chain and the guards (a ctypes
// Structure of the same layout is built in delta_pin/kernel/compiled_loop.py).
struct LoopSpec {
  int samples;
  int multirate;        // 1: dp_plant_advance_multirate; 0: dp_plant_advance (RK4)
  double period;        // T [s]
  double scheme[7];     // multirate: (T, intervals, steps, refine, band, resolution,
                        // extrapolate); RK4: (substeps, refine, band)
  double quantum;       // encoder quantum 2 pi / counts [rad]; 0: no encoder
  int delay;            // measurement delay [samples]
  int limited;          // 1: clip the command to `limit`
  double limit[3];      // torque limit [N m]
  double lag_rate;      // 2 pi f [1/s]; 0: no lag
  double lag_decay;     // exp(-lag_rate T)
  double closure_bound; // [m]
  double max_angle;     // [rad]
  double rcond_bound;   // the passive block's reciprocal condition number bound
  int check_every;      // the geometry's conditioning test every this many samples; 0 none
  double lower_arm;     // L_b [m], with the geometry below (for the conditioning test)
  double upper_arm;     // L_a [m]
  double base_radius;   // f [m]
  double platform_radius;  // e [m]
  double u[9];          // u_i, the arms' azimuth vectors (rows) [-]
  double bound;         // SINGULARITY_CONDITION_BOUND
};

// The arrays a run reads (the reference and the noise, drawn beforehand) and writes (the
// record's columns), row-major (samples x 3) but t.
struct LoopArrays {
  const double *t, *theta_ref, *theta_dot_ref, *theta_ddot_ref, *noise;
  double *theta, *theta_dot, *theta_ddot, *tau, *tau_command, *zeta_hat, *x1_hat, *x2_hat,
      *gain, *platform, *closure_residual, *measured;
};

// The loop's state between chunks, and what a stop left.
struct LoopState {
  int k;                // the next sample to run
  int logged;           // samples logged
  int saturated;        // samples whose command exceeded the torque limit
  double applied[3];    // the applied torque at the period's start [N m]
  double residual;      // the last period's closure residual [m]
  double platform[3];   // the platform point at the current state [m]
  double failed[3];     // a stop's values: the torque, or theta_next
  double failed_value;  // a stop's value: the residual, or the rcond
  double refined;       // refined fine steps so far
};

// Computed torque through the kernel (ComputedTorqueController): the controller's model is
// a plant of its own (`model`, without friction), whose reduced terms M and C w + G the
// loop takes at the measured angles and their filtered rate, every sample. Mirrored in
// delta_pin/kernel/compiled_loop.py.
struct CTSpec {
  void* model;          // the controller's model in the kernel (dp_plant_create)
  double kp[3], kd[3];  // the PD's gains over I: K_p [1/s^2], K_d [1/s]
  double fa, fb;        // the rate filter N s / (s + N) sampled: w+ = fa w + fb (x - x_last)
  int friction;         // 1: add the controller's friction torque at w
  double g[6][3];       // its gamma_1..gamma_6 per joint
  int stribeck;         // its Stribeck term is not zero
};

// Its state; `q` (the model's nv) is the assembly's warm start, which Python provides when
// `warm` is 0 (before the first sample, and when the last assembly failed).
struct CTState {
  int started, warm;
  double last[3], rate[3];
  double* q;
};

}  // extern "C"

namespace {

// FrictionParameters.torque at w for joint i, with the C library's tanh (numpy's).
double ct_friction(const CTSpec& C, int i, double w) {
  const double stick = C.g[3][i] * std::tanh(C.g[4][i] * w) + C.g[5][i] * w;
  if (!C.stribeck) return stick;
  return C.g[0][i] * (std::tanh(C.g[1][i] * w) - std::tanh(C.g[2][i] * w)) + stick;
}

// One sample of ComputedTorqueController.update. Returns 0, or 1 when the model's assembly
// needs Python (the warm start is missing or the kernel's assembly failed): nothing of the
// sample is then committed.
int ct_step(const CTSpec& C, CTState& st, const double* theta, const double* theta_d,
            const double* theta_dot_d, const double* theta_ddot_d, double* tau) {
  double w[3], mass[9], h[3], rcond = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double last = st.started ? st.last[i] : theta[i];
    const double rate = st.started ? st.rate[i] : 0.0;
    w[i] = C.fa * rate + C.fb * (theta[i] - last);  // DirtyDerivative on theta
  }
  if (!st.warm) return 1;
  if (dp_plant_reduced_terms(C.model, st.q, theta, w, mass, h, &rcond) != 0) {
    st.warm = 0;
    return 1;
  }
  st.started = 1;
  for (int i = 0; i < 3; ++i) {
    st.last[i] = theta[i];
    st.rate[i] = w[i];
  }
  double a[3];
  for (int i = 0; i < 3; ++i)
    a[i] = theta_ddot_d[i] + C.kd[i] * (theta_dot_d[i] - w[i]) + C.kp[i] * (theta_d[i] - theta[i]);
  for (int i = 0; i < 3; ++i) {
    tau[i] = mass[3 * i] * a[0] + mass[3 * i + 1] * a[1] + mass[3 * i + 2] * a[2] + h[i];
    if (C.friction) tau[i] = tau[i] + ct_friction(C, i, w[i]);
  }
  return 0;
}

// The fast conditioning test of DeltaGeometry.check_conditioning (_surely_conditioned and
// the serial bound): true when both matrices of the velocity relation are surely conditioned.
bool surely_conditioned(const LoopSpec& S, const double* theta, const double* p) {
  double d[3][3], b[3];
  for (int i = 0; i < 3; ++i) {
    const double* u = S.u + 3 * i;
    const double s = std::sin(theta[i]), c = std::cos(theta[i]);
    // elbow E_i = u_i (f + L_a cos t) - e_z L_a sin t; platform joint B_i = p + u_i e
    const double reach = S.base_radius + S.upper_arm * c;
    const double elbow[3] = {u[0] * reach, u[1] * reach, -S.upper_arm * s};
    double de[3] = {u[0] * (-S.upper_arm * s), u[1] * (-S.upper_arm * s), -S.upper_arm * c};
    for (int j = 0; j < 3; ++j) d[i][j] = p[j] + u[j] * S.platform_radius - elbow[j];
    b[i] = d[i][0] * de[0] + d[i][1] * de[1] + d[i][2] * de[2];
  }
  const double det = d[0][0] * (d[1][1] * d[2][2] - d[1][2] * d[2][1]) -
                     d[0][1] * (d[1][0] * d[2][2] - d[1][2] * d[2][0]) +
                     d[0][2] * (d[1][0] * d[2][1] - d[1][1] * d[2][0]);
  double frobenius2 = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) frobenius2 += d[i][j] * d[i][j];
  if (!(std::pow(frobenius2, 1.5) < S.bound * std::abs(det))) return false;
  const double smallest = std::max(std::min({std::abs(b[0]), std::abs(b[1]), std::abs(b[2])}),
                                   1e-300);
  return S.upper_arm * S.lower_arm / smallest < S.bound;
}

}  // namespace

extern "C" {

// Statuses of dp_loop_run.
enum {
  DP_LOOP_DONE = 0,       // every sample of [from, to) ran
  DP_LOOP_TORQUE = 1,     // the controller's torque is not finite (state.failed)
  DP_LOOP_PLANT = 2,      // the plant's state became non-finite
  DP_LOOP_CLOSURE = 3,    // closure residual past the bound (state.failed_value)
  DP_LOOP_WORKSPACE = 4,  // |theta| past max_angle (state.failed)
  DP_LOOP_RCOND = 5,      // the passive block near singular (state.failed_value)
  DP_LOOP_CONDITION = 6,  // the fast conditioning test failed: Python decides
  DP_LOOP_ASSEMBLE = 7    // computed torque's model needs an assembly from Python
};

int dp_loop_sizeof_spec() { return static_cast<int>(sizeof(LoopSpec)); }
int dp_loop_sizeof_arrays() { return static_cast<int>(sizeof(LoopArrays)); }
int dp_loop_sizeof_state() { return static_cast<int>(sizeof(LoopState)); }

// Run samples [state->k, to) of a run on `handle`'s plant from (q, v), with the controller
// `ctrl` (initialised and reset by the caller). q and v (nv) hold the state and are left at
// the state after the last sample run; `lag` is the plant's bound lag buffer (four values:
// dp_plant_bind_lag), written here every period.
int dp_loop_sizeof_ct_spec() { return static_cast<int>(sizeof(CTSpec)); }
int dp_loop_sizeof_ct_state() { return static_cast<int>(sizeof(CTState)); }

// As described above; the controller is `ctrl` (a C controller) or, when it is null,
// computed torque (`ct`, `ct_state`).
int dp_loop_run(void* handle, const LoopSpec* spec, const LoopArrays* arr, LoopState* state,
                dp_controller* ctrl, const CTSpec* ct, CTState* ct_state, double* q, double* v,
                double* lag, int to) {
  Plant& P = *static_cast<Plant*>(handle);
  const LoopSpec& S = *spec;
  const LoopArrays& A = *arr;
  const int nv = P.model.nv;
  std::vector<double> a1(nv), info(6);
  double measured[3], command[3], target[3], applied[3];
  for (int k = state->k; k < to; ++k) {
    state->k = k;
    const double tk = A.t[k];
    double theta[3], theta_dot[3];
    for (int i = 0; i < 3; ++i) {
      theta[i] = q[P.act[i]];
      theta_dot[i] = v[P.act[i]];
    }
    // Sensor.measure: the encoder's count (round half to even, as numpy), the noise, the
    // delay (before the run the robot rests at its first measurement).
    if (S.quantum == 0.0 && S.delay == 0) {
      for (int i = 0; i < 3; ++i) measured[i] = theta[i] + A.noise[3 * k + i];
    } else {
      for (int i = 0; i < 3; ++i) {
        const double count = S.quantum == 0.0 ? theta[i]
                                              : std::nearbyint(theta[i] / S.quantum) * S.quantum;
        A.measured[3 * k + i] = count + A.noise[3 * k + i];
      }
      const int row = std::max(k - S.delay, 0);
      for (int i = 0; i < 3; ++i) measured[i] = A.measured[3 * row + i];
    }
    int bad;
    if (ctrl != nullptr) {
      bad = dp_controller_step(ctrl, tk, measured, A.theta_ref + 3 * k, A.theta_dot_ref + 3 * k,
                               A.theta_ddot_ref + 3 * k, command);
    } else {
      if (ct_step(*ct, *ct_state, measured, A.theta_ref + 3 * k, A.theta_dot_ref + 3 * k,
                  A.theta_ddot_ref + 3 * k, command)) {
        for (int i = 0; i < 3; ++i) state->failed[i] = measured[i];
        return DP_LOOP_ASSEMBLE;  // sample k is run again once Python has assembled
      }
      bad = 0;
      for (int i = 0; i < 3; ++i) bad = bad || !std::isfinite(command[i]);
    }
    if (bad) {
      for (int i = 0; i < 3; ++i) state->failed[i] = command[i];
      return DP_LOOP_TORQUE;
    }
    // Actuator.period: the limit (a saturated sample counted once), then the lag.
    const double* u = command;
    double clipped[3];
    if (S.limited) {
      bool over = false;
      for (int i = 0; i < 3; ++i) over = over || std::abs(command[i]) > S.limit[i];
      if (over) {
        ++state->saturated;
        for (int i = 0; i < 3; ++i)
          clipped[i] = std::min(std::max(command[i], -S.limit[i]), S.limit[i]);
        u = clipped;
      }
    }
    if (S.lag_rate == 0.0) {
      for (int i = 0; i < 3; ++i) applied[i] = target[i] = u[i];
      lag[3] = 0.0;
    } else {
      for (int i = 0; i < 3; ++i) {
        const double start = state->applied[i];
        state->applied[i] = u[i] + (start - u[i]) * S.lag_decay;
        applied[i] = start;
        target[i] = u[i];
        lag[i] = start - u[i];
      }
      lag[3] = S.lag_rate;
    }
    // The sample's log, before the plant runs (computed torque logs no estimate).
    static const dp_telemetry none = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 0, 0, 0, 0};
    const dp_telemetry& tel = ctrl != nullptr ? ctrl->telemetry : none;
    for (int i = 0; i < 3; ++i) {
      A.theta[3 * k + i] = theta[i];
      A.theta_dot[3 * k + i] = theta_dot[i];
      A.tau[3 * k + i] = applied[i];
      A.tau_command[3 * k + i] = command[i];
      if (tel.has_zeta) A.zeta_hat[3 * k + i] = tel.zeta_hat[i];
      if (tel.has_gain) A.gain[3 * k + i] = tel.gain[i];
      if (tel.has_x1) A.x1_hat[3 * k + i] = tel.x1_hat[i];
      if (tel.has_x2) A.x2_hat[3 * k + i] = tel.x2_hat[i];
      A.platform[3 * k + i] = state->platform[i];
    }
    A.closure_residual[k] = state->residual;
    // The plant's period (it reads the bound lag buffer).
    int status;
    if (S.multirate) {
      status = dp_plant_advance_multirate(handle, q, v, target, S.scheme, a1.data(), info.data());
    } else {
      status = dp_plant_advance(handle, q, v, target, S.period, static_cast<int>(S.scheme[0]),
                                static_cast<int>(S.scheme[1]), S.scheme[2], a1.data(),
                                info.data());
    }
    if (status != 0) return DP_LOOP_PLANT;
    for (int i = 0; i < 3; ++i) A.theta_ddot[3 * k + i] = a1[P.act[i]];
    state->logged = k + 1;
    state->residual = info[0];
    state->refined += info[2];
    for (int i = 0; i < 3; ++i) state->platform[i] = info[3 + i];
    // _Guards.check, in its order.
    double next[3];
    for (int i = 0; i < 3; ++i) next[i] = q[P.act[i]];
    state->k = k + 1;
    if (info[0] > S.closure_bound) {
      state->failed_value = info[0];
      return DP_LOOP_CLOSURE;
    }
    if (std::max({std::abs(next[0]), std::abs(next[1]), std::abs(next[2])}) > S.max_angle) {
      for (int i = 0; i < 3; ++i) state->failed[i] = next[i];
      return DP_LOOP_WORKSPACE;
    }
    if (info[1] < S.rcond_bound) {
      state->failed_value = info[1];
      return DP_LOOP_RCOND;
    }
    if (S.check_every > 0 && k % S.check_every == 0 &&
        !surely_conditioned(S, next, state->platform)) {
      for (int i = 0; i < 3; ++i) state->failed[i] = next[i];
      return DP_LOOP_CONDITION;
    }
  }
  state->k = to;
  return DP_LOOP_DONE;
}

}  // extern "C"
