// The plant's inner loop in C++: the multirate scheme (nodes of the dynamics projected on
// the closures' null space, fine friction steps, the assembly on the closures), and RK4 on
// pinocchio::constraintDynamics with joint friction and the projection onto the closures.
// Built at first use by delta_pin/simulation/native.py against the installed Pinocchio and
// loaded through ctypes; the Python plants (plant.py, multirate.py) are the references it
// is tested against.
//
// The tree is rebuilt here joint by joint from what the Python model holds (parents, joint
// types, placements, inertias, armature), so both sides run the same algorithms on the same
// model without parsing any file.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include "c/dp_controllers.c"  // the built-in controllers, C99 (one source with the export)

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

namespace pin = pinocchio;

namespace {

using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

pin::SE3 se3_from(const double* p) {  // 3 translation then 9 row-major rotation
  return pin::SE3(Eigen::Map<const RowMat3>(p + 3), Eigen::Map<const Eigen::Vector3d>(p));
}

struct Closure {
  int j1, j2;
  Eigen::Vector3d p1, p2;  // point in each joint's frame
};

// The multirate scheme's slow terms at one state (see the scheme below).
struct Node {
  Eigen::VectorXd a;  // tree accelerations with no actuation and no friction (nv)
  Eigen::MatrixXd K;  // tree accelerations per unit actuated torque (nv x 3)
};

// Buffers of the null-space node (eval_node), kept so that a node allocates nothing.
struct NodeWork {
  pin::Data data;  // its oMi only
  pin::container::aligned_vector<pin::Motion> S, vel, acc;  // per joint, world frame
  pin::container::aligned_vector<pin::Force> F;
  pin::container::aligned_vector<pin::Inertia> Io, Ic;  // body, then composite (world)
  std::vector<Eigen::Vector3d> axis;  // each joint's axis in its frame
  std::vector<bool> revolute;
  // Whether a body has mass. A massless one (the cross between a Delta's two elbow joints,
  // the platform's first two slides) has a zero world inertia and no body force, so both
  // are left at zero rather than computed (about a tenth of a node's work).
  std::vector<bool> massive;
  Eigen::VectorXd a0, bias, r;  // r: the closure gaps x1 - x2 at the node's q [m]
  Eigen::MatrixXd M;        // the tree's mass matrix (nv x nv)
  Eigen::MatrixXd J;        // closure Jacobian d(x1 - x2)/dv (3 nc x nv)
  Eigen::MatrixXd Jp, rhs, X;  // its passive block; [J_a | gamma]; J_p^-1 of that
  Eigen::MatrixXd inverse, eye;  // J_p^-1 (velocity_map's condition number) and I
  // The last passive block whose inverse was formed, and that inverse's 1-norm: the
  // reference of velocity_map's perturbation bound (valid when inverse_norm > 0).
  Eigen::MatrixXd block0;
  double inverse_norm = 0.0;
  Eigen::MatrixXd Ja;       // its actuated block, and the passive rates it maps to
  Eigen::VectorXd vp;
  Eigen::MatrixXd S_, MS;   // dv/dtheta_dot on the closures (nv x 3) and M S
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  bool lu_valid = false;  // lu holds a finite passive block (of the last node_kinematics)
};

// Buffers of the multirate period, kept so that a period allocates nothing.
struct Work {
  Node start, middle, end;
  Eigen::VectorXd q0, v0, qm, vm, q1, v1, r, dq;
};

struct Plant {
  pin::Model model;
  pin::Data cd_data;   // for constraintDynamics
  pin::Data kin_data;  // for the closure kinematics
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pin::RigidConstraintModel) cms;
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pin::RigidConstraintData) cds;
  pin::ProximalSettings prox{1e-14, 0.0, 1};
  std::vector<Closure> closures;
  std::vector<int> act, pas;
  int platform_joint = 0;
  Eigen::Vector3d platform_point = Eigen::Vector3d::Zero();
  double g[6][3];  // friction gamma1..gamma6 per actuated joint
  double sharp[3];  // the friction's steepest rate constant per joint [s/rad]
  bool stribeck = false;
  Eigen::VectorXd tau_tree;
  long evaluations = 0;
  long fine_steps = 0;  // RK4 steps on the reduced state (multirate)
  double kernel_seconds = 0.0;  // time spent inside the advance calls
  // The reciprocal condition number below which velocity_map reports the exact number
  // rather than its certified lower bound (dp_plant_set_rcond_floor); +inf: always exact.
  double rcond_floor = std::numeric_limits<double>::infinity();
  // The multirate scheme's last end node, kept for the next period when it starts there.
  Eigen::VectorXd node_q, node_v;
  Node node;
  Eigen::MatrixXd rhs;
  bool node_valid = false;
  // The multistep variant's memory: the exact nodes at the last two interval starts before
  // the state the last period ended at (node_q, node_v), oldest first, with intervals of
  // hist_h [s].
  Node past[2];
  int past_count = 0;
  double hist_h = 0.0;
  bool hist_valid = false;
  Work w;
  NodeWork nw;
  // The caller's buffers of the bound multirate call (dp_plant_bind).
  double *b_q = nullptr, *b_v = nullptr, *b_a1 = nullptr, *b_info = nullptr;
  const double *b_tau = nullptr, *b_params = nullptr;
  // The actuator lag of the period being advanced (dp_plant_bind_lag): the applied torque is
  // tau + lag_d exp(-lag_rate t) at t seconds into the period; lag_rate = 0 holds tau.
  // lag_t0 is the start of the interval (or step) being integrated, within the period [s].
  const double* b_lag = nullptr;  // (tau(t_k) - tau, rate) of the caller, four values
  double lag_d[3] = {0.0, 0.0, 0.0};
  double lag_rate = 0.0;
  double lag_t0 = 0.0;
};

// Read the caller's lag for the period about to be advanced (none when nothing is bound).
void load_lag(Plant& P) {
  P.lag_rate = P.b_lag != nullptr ? P.b_lag[3] : 0.0;
  for (int i = 0; i < 3; ++i) P.lag_d[i] = P.lag_rate > 0 ? P.b_lag[i] : 0.0;
  P.lag_t0 = 0.0;
}

// exp(-rate t) of the lag at t seconds into the period (0 without a lag).
inline double lag_decay(const Plant& P, double t) {
  return P.lag_rate > 0 ? std::exp(-P.lag_rate * t) : 0.0;
}

// The applied torque of joint i where the lag has decayed to e: tau + d e (tau itself
// without a lag), the order of operations of the Python plant's applied_torque.
inline double applied(const Plant& P, const double* tau, int i, double e) {
  return P.lag_rate > 0 ? tau[i] + P.lag_d[i] * e : tau[i];
}

// Adds the time from its construction to its destruction to `total` [s].
struct Stopwatch {
  double& total;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  ~Stopwatch() {
    total += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
};

bool add_joint(pin::Model& m, int parent, int type, const double* axis, const pin::SE3& placement,
               const char* name) {
  Eigen::Vector3d ax(axis[0], axis[1], axis[2]);
  switch (type) {
    case 0: m.addJoint(parent, pin::JointModelRX(), placement, name); break;
    case 1: m.addJoint(parent, pin::JointModelRY(), placement, name); break;
    case 2: m.addJoint(parent, pin::JointModelRZ(), placement, name); break;
    case 3: m.addJoint(parent, pin::JointModelPX(), placement, name); break;
    case 4: m.addJoint(parent, pin::JointModelPY(), placement, name); break;
    case 5: m.addJoint(parent, pin::JointModelPZ(), placement, name); break;
    case 6: m.addJoint(parent, pin::JointModelRevoluteUnaligned(ax), placement, name); break;
    case 7: m.addJoint(parent, pin::JointModelPrismaticUnaligned(ax), placement, name); break;
    default: return false;
  }
  return true;
}

// tanh from one exp (half the cost of std::tanh here); its absolute error is a few ulp of 1,
// which is what the friction torque needs (its relative error near 0 does not matter).
// Beyond |x| = 19 the quotient rounds to exactly +-1 (exp(-38) is below half an ulp of 1),
// so the exp is skipped there with the same result to the bit.
inline double tanh_abs(double x) {
  const double ax = std::abs(x);
  if (ax > 19.0) return std::copysign(1.0, x);
  const double e = std::exp(-2.0 * ax);
  return std::copysign((1.0 - e) / (1.0 + e), x);
}

double friction(const Plant& P, int i, double w) {
  double t = P.g[3][i] * tanh_abs(P.g[4][i] * w) + P.g[5][i] * w;
  if (P.stribeck) t += P.g[0][i] * (tanh_abs(P.g[1][i] * w) - tanh_abs(P.g[2][i] * w));
  return t;
}

void acceleration(Plant& P, const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                  const double* tau, Eigen::VectorXd& a) {
  for (int i = 0; i < 3; ++i) P.tau_tree[P.act[i]] = tau[i] - friction(P, i, v[P.act[i]]);
  a = pin::constraintDynamics(P.model, P.cd_data, q, v, P.tau_tree, P.cms, P.cds, P.prox);
  ++P.evaluations;
}

// One RK4 step; returns true when a stage rate of an actuated joint lies in the friction's
// sharp band (|w| sharp_i < band) or changes sign, i.e. when the step may not resolve it.
bool rk4(Plant& P, Eigen::VectorXd& q, Eigen::VectorXd& v, const double* tau, double h,
         const Eigen::VectorXd* k1_known, double band) {
  Eigen::VectorXd k1, k2, k3, k4;
  const double half = 0.5 * h;
  // The stages' applied torques at t0, t0 + h/2 and t0 + h (tau itself without a lag).
  double t1[3], t2[3], t4[3];
  const double e1 = lag_decay(P, P.lag_t0), e2 = lag_decay(P, P.lag_t0 + half),
               e4 = lag_decay(P, P.lag_t0 + h);
  for (int i = 0; i < 3; ++i) {
    t1[i] = applied(P, tau, i, e1);
    t2[i] = applied(P, tau, i, e2);
    t4[i] = applied(P, tau, i, e4);
  }
  if (k1_known) k1 = *k1_known; else acceleration(P, q, v, t1, k1);
  Eigen::VectorXd v2 = v + half * k1;
  acceleration(P, q + half * v, v2, t2, k2);
  Eigen::VectorXd v3 = v + half * k2;
  acceleration(P, q + half * v2, v3, t2, k3);
  Eigen::VectorXd v4 = v + h * k3;
  acceleration(P, q + h * v3, v4, t4, k4);
  Eigen::VectorXd v5 = v + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
  bool in_band = false;
  if (band > 0) {
    for (int i = 0; i < 3; ++i) {
      const int a = P.act[i];
      const double w[5] = {v[a], v2[a], v3[a], v4[a], v5[a]};
      double lo = w[0], hi = w[0], near = std::abs(w[0]);
      for (double x : w) { lo = std::min(lo, x); hi = std::max(hi, x); near = std::min(near, std::abs(x)); }
      // Only a joint with a sharp friction term has a band to resolve (sharp_i > 0).
      if (P.sharp[i] > 0 && ((lo < 0 && hi > 0) || near * P.sharp[i] < band)) in_band = true;
    }
  }
  q += (h / 6.0) * (v + 2.0 * (v2 + v3) + v4);
  v = v5;
  return in_band;
}

// The closure gaps r = x1 - x2 (world frame) [m], their Jacobian J = dr/dv with one column
// per joint from the joints' world motion subspaces S_j, the joints' world inertias (for
// node_dynamics) and the factorised passive block of J, all at q, into P.nw.
void node_kinematics(Plant& P, const Eigen::VectorXd& q) {
  NodeWork& N = P.nw;
  const pin::Model& m = P.model;
  pin::Data& d = N.data;
  const int nv = m.nv, nj = m.njoints, np = static_cast<int>(P.pas.size());
  const int nc = static_cast<int>(P.closures.size());
  pin::forwardKinematics(m, d, q);
  for (int j = 1; j < nj; ++j) {
    const pin::SE3& oMi = d.oMi[j];
    const Eigen::Vector3d u = oMi.rotation() * N.axis[j];
    if (N.revolute[j]) N.S[j] = pin::Motion(oMi.translation().cross(u), u);
    else N.S[j] = pin::Motion(u, Eigen::Vector3d::Zero());
    if (N.massive[j]) N.Io[j] = oMi.act(m.inertias[j]);
  }
  N.J.setZero(3 * nc, nv);
  N.r.resize(3 * nc);
  for (int c = 0; c < nc; ++c) {
    const Closure& cl = P.closures[c];
    for (int side = 0; side < 2; ++side) {
      const int j = side == 0 ? cl.j1 : cl.j2;
      const double sign = side == 0 ? 1.0 : -1.0;
      const Eigen::Vector3d x = d.oMi[j].act(side == 0 ? cl.p1 : cl.p2);
      if (side == 0) N.r.segment<3>(3 * c) = x; else N.r.segment<3>(3 * c) -= x;
      for (int k = j; k > 0; k = m.parents[k])
        N.J.block<3, 1>(3 * c, m.idx_vs[k]) +=
            sign * (N.S[k].linear() + N.S[k].angular().cross(x));
    }
  }
  N.Jp.resize(3 * nc, np);
  for (int k = 0; k < np; ++k) N.Jp.col(k) = N.J.col(P.pas[k]);
  N.lu.compute(N.Jp);
  N.lu_valid = N.Jp.allFinite();
}

// How far a passive block may move from the last one inverted (delta below) before its
// inverse is formed again; at 1/2 the bound is within a factor of three of the exact number.
constexpr double kPerturbationLimit = 0.5;
// The bound's margin for the rounding of its own few operations.
constexpr double kBoundMargin = 1.0 - 1e-12;

// The passive block's reciprocal condition number in the 1-norm, rcond = 1 / (|A| |A^-1|),
// exactly where it matters: when the certified lower bound below reaches the plant's floor
// (the guard's), the bound; else the exact number from the block's inverse. Either way the
// comparison with the floor is the exact number's. The bound: with X0 the inverse of an
// earlier block A0 and A = A0 + E, A^-1 = (I + X0 E)^-1 X0, so for delta = |X0| |E| < 1,
// |A^-1| <= |X0| / (1 - delta) and rcond >= (1 - delta) / (|A| |X0|). It costs two norms;
// the inverse (two thirds of Eigen's estimate lu.rcond(), which can read high) is formed
// only when the block has moved by delta > 1/2 or the bound falls below the floor. A
// singular block (an inverse that is not finite) has 0.
double passive_rcond(Plant& P) {
  NodeWork& N = P.nw;
  const double norm = N.Jp.cwiseAbs().colwise().sum().maxCoeff();
  if (N.inverse_norm > 0.0 && N.block0.rows() == N.Jp.rows() &&
      N.block0.cols() == N.Jp.cols()) {
    const double delta =
        N.inverse_norm * (N.Jp - N.block0).cwiseAbs().colwise().sum().maxCoeff();
    if (delta <= kPerturbationLimit) {
      const double lower = (1.0 - delta) / (norm * N.inverse_norm) * kBoundMargin;
      if (std::isfinite(lower) && lower >= P.rcond_floor) return lower;
    }
  }
  if (N.eye.rows() != N.Jp.cols()) N.eye.setIdentity(N.Jp.cols(), N.Jp.cols());
  N.inverse.noalias() = N.lu.solve(N.eye);
  const double norm_inverse = N.inverse.cwiseAbs().colwise().sum().maxCoeff();
  const bool regular = std::isfinite(norm_inverse) && norm_inverse > 0 && std::isfinite(norm);
  N.block0 = N.Jp;
  N.inverse_norm = regular ? norm_inverse : 0.0;
  return regular ? 1.0 / (norm * norm_inverse) : 0.0;
}

// The passive rates that keep the closures at the actuated rates of v, from the Jacobian of
// the last node_kinematics call (v = S(q) theta_dot exactly); rcond receives the passive
// block's reciprocal condition number (1-norm; passive_rcond).
void velocity_map(Plant& P, Eigen::VectorXd& v, double* rcond) {
  NodeWork& N = P.nw;
  *rcond = passive_rcond(P);
  N.Ja.resize(N.J.rows(), 3);
  Eigen::Vector3d wa;
  for (int k = 0; k < 3; ++k) {
    N.Ja.col(k) = N.J.col(P.act[k]);
    wa[k] = v[P.act[k]];
  }
  N.vp = N.lu.solve(N.Ja * wa);
  for (int k = 0; k < static_cast<int>(P.pas.size()); ++k) v[P.pas[k]] = -N.vp[k];
}

// The closure residual alone (world frame) [m].
void closure_residual(Plant& P, const Eigen::VectorXd& q, Eigen::VectorXd& r) {
  const int nc = static_cast<int>(P.closures.size());
  pin::forwardKinematics(P.model, P.kin_data, q);
  r.resize(3 * nc);
  for (int c = 0; c < nc; ++c) {
    const Closure& cl = P.closures[c];
    r.segment<3>(3 * c) = P.kin_data.oMi[cl.j1].act(cl.p1) - P.kin_data.oMi[cl.j2].act(cl.p2);
  }
}

// Project (q, v) onto the closures: one Newton step on the passive coordinates, then the
// velocity map at the corrected configuration. Returns the residual found before [m].
double project(Plant& P, Eigen::VectorXd& qq, Eigen::VectorXd& vv, double* rcond) {
  NodeWork& N = P.nw;
  node_kinematics(P, qq);
  const double before = N.r.norm();
  // Position: one Newton step on the passive coordinates.
  const Eigen::VectorXd dq = N.lu.solve(N.r);
  for (int k = 0; k < static_cast<int>(P.pas.size()); ++k) qq[P.pas[k]] -= dq[k];
  // Velocity: the map at the corrected configuration, so that v = S(q) theta_dot exactly.
  node_kinematics(P, qq);
  velocity_map(P, vv, rcond);
  return before;
}

// ---- The multirate scheme -----------------------------------------------------------------
//
// The actuated joints move by theta_dd = alpha(q, v) + K(q) (tau - f(w)): alpha (the
// accelerations with no actuation) and K (their response to a unit actuated torque) are the
// costly, slowly varying part, the friction f(w) the cheap, sharp one. Over each interval
// alpha and K are evaluated exactly (eval_node) at s = 0, 1/2 and 1 along a predicted path
// and interpolated quadratically in time, while the friction is evaluated at every stage of
// fine RK4 steps on the six reduced states. The end is assembled on the closures by Newton,
// so it holds them to round-off. See delta_pin/simulation/multirate.py, the reference
// implementation.

constexpr double kAssemblyTolerance = 1e-14;  // closure residual Newton stops at [m]
constexpr int kMaxNewton = 6;
constexpr int kChordSteps = 3;

// The node by constraintDynamics: the tau = 0 call, then three solves with the factorisation
// it leaves. The reference the null-space node below is tested against (dp_plant_node).
void eval_node_cd(Plant& P, const Eigen::VectorXd& q, const Eigen::VectorXd& v, Node& n) {
  P.tau_tree.setZero();
  n.a = pin::constraintDynamics(P.model, P.cd_data, q, v, P.tau_tree, P.cms, P.cds, P.prox);
  ++P.evaluations;
  const int nc = static_cast<int>(P.cd_data.constraint_chol.constraintDim());
  const int nv = P.model.nv;
  P.rhs.setZero(nc + nv, 3);
  for (int j = 0; j < 3; ++j) P.rhs(nc + P.act[j], j) = 1.0;
  P.cd_data.constraint_chol.solveInPlace(P.rhs);
  n.K = P.rhs.bottomRows(nv);
}

// The node in the null space of the closures, the scheme's (a little over half the cost of
// eval_node_cd, equal to it to round-off; tests/test_multirate.py). With e(q) = x1 - x2 the
// closure gaps (world frame), J = de/dq and gamma = d2e/dt2 at zero joint acceleration,
// every motion that keeps e'' = 0 is a = S theta_dd + a0, with S = [I; -J_p^-1 J_a] and
// a0 = [0; -J_p^-1 gamma]. Projecting the tree's dynamics M a + h = B tau + J^T lambda on S
// (S^T J^T = 0 removes the closure forces, S^T B = I):
//   (S^T M S) theta_dd = tau - S^T (M a0 + h).
// M and h = C v + g come from one pass over the tree in the world frame (every joint has one
// degree of freedom; its motion subspace S_j is fixed in its body, so dS_j/dt = v_j x S_j):
// velocities v_j = v_p + S_j w_j, accelerations at zero joint acceleration
// c_j = c_p + v_p x S_j w_j, body forces f_j = I_j (c_j - g) + v_j x* I_j v_j summed over
// subtrees (h_j = S_j . F_j), and M_ij = S_i . (I^c_j S_j) over the composite inertias.
//
// node_kinematics (above, shared with the projections) does what depends on q alone, so the
// node at an assembled state only adds node_dynamics; eval_node does both.

// The velocity pass at the tree rates v, from the last node_kinematics call: the bodies'
// velocities v_j, their accelerations c_j at zero joint acceleration and their forces
// f_j = I_j (c_j - g) + v_j x* I_j v_j (without the - g when `gravity` is false).
void velocity_pass(Plant& P, const Eigen::VectorXd& v, bool gravity) {
  NodeWork& N = P.nw;
  const pin::Model& m = P.model;
  for (int j = 1; j < m.njoints; ++j) {
    const int p = m.parents[j];
    const pin::Motion sw = N.S[j] * v[m.idx_vs[j]];
    N.vel[j] = N.vel[p] + sw;
    N.acc[j] = N.acc[p] + N.vel[p].cross(sw);
    if (N.massive[j]) {
      const pin::Motion a = gravity ? N.acc[j] - m.gravity : N.acc[j];
      N.F[j] = N.Io[j] * a + N.vel[j].cross(N.Io[j] * N.vel[j]);
    } else {
      N.F[j].setZero();
    }
  }
}

// Closure c's gap acceleration at zero joint acceleration (world frame), from the last
// velocity_pass: x1'' - x2'' of its two points with the joints' accelerations zero.
Eigen::Vector3d closure_drift(const Plant& P, int c) {
  const NodeWork& N = P.nw;
  const Closure& cl = P.closures[c];
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (int side = 0; side < 2; ++side) {
    const int j = side == 0 ? cl.j1 : cl.j2;
    const Eigen::Vector3d x = N.data.oMi[j].act(side == 0 ? cl.p1 : cl.p2);
    const Eigen::Vector3d w = N.vel[j].angular();
    const Eigen::Vector3d xd = N.vel[j].linear() + w.cross(x);
    const Eigen::Vector3d acc = N.acc[j].linear() + N.acc[j].angular().cross(x) + w.cross(xd);
    if (side == 0) g = acc; else g -= acc;
  }
  return g;
}

// The node at the q of the last node_kinematics call and the rates v.
void node_dynamics(Plant& P, const Eigen::VectorXd& v, Node& n) {
  NodeWork& N = P.nw;
  const pin::Model& m = P.model;
  const int nv = m.nv, nj = m.njoints, np = static_cast<int>(P.pas.size());
  const int nc = static_cast<int>(P.closures.size());
  velocity_pass(P, v, true);
  for (int j = 1; j < nj; ++j) N.Ic[j] = N.Io[j];
  for (int j = nj - 1; j >= 1; --j) {  // children come after their parents
    const int jv = m.idx_vs[j], p = m.parents[j];
    N.bias[jv] = N.S[j].dot(N.F[j]);
    const pin::Force f = N.Ic[j] * N.S[j];
    for (int i = j; i > 0; i = m.parents[i]) {
      const double mij = N.S[i].dot(f);
      N.M(m.idx_vs[i], jv) = mij;
      N.M(jv, m.idx_vs[i]) = mij;
    }
    N.M(jv, jv) += m.armature[jv];
    if (p > 0) {
      N.F[p] += N.F[j];
      N.Ic[p] += N.Ic[j];
    }
  }
  N.rhs.resize(3 * nc, 4);
  for (int k = 0; k < 3; ++k) N.rhs.col(k) = N.J.col(P.act[k]);
  for (int c = 0; c < nc; ++c)  // gamma: the gaps' acceleration at zero joint acceleration
    N.rhs.block<3, 1>(3 * c, 3) = closure_drift(P, c);
  N.X.noalias() = N.lu.solve(N.rhs);
  N.S_.setZero(nv, 3);
  N.a0.setZero(nv);
  for (int k = 0; k < 3; ++k) N.S_(P.act[k], k) = 1.0;
  for (int k = 0; k < np; ++k) {
    N.S_.row(P.pas[k]) = -N.X.block<1, 3>(k, 0);
    N.a0[P.pas[k]] = -N.X(k, 3);
  }
  N.bias.noalias() += N.M * N.a0;  // M a0 + h
  N.MS.noalias() = N.M.lazyProduct(N.S_);
  const Eigen::Matrix3d Mr = N.S_.transpose().lazyProduct(N.MS);
  const Eigen::Vector3d b = N.S_.transpose() * N.bias;
  const Eigen::Matrix3d Kr = Eigen::LLT<Eigen::Matrix3d>(Mr).solve(Eigen::Matrix3d::Identity());
  n.K.resize(nv, 3);
  n.K.noalias() = N.S_.lazyProduct(Kr);
  n.a = N.a0;
  n.a.noalias() -= n.K * b;
  ++P.evaluations;
}

void eval_node(Plant& P, const Eigen::VectorXd& q, const Eigen::VectorXd& v, Node& n) {
  node_kinematics(P, q);
  node_dynamics(P, v, n);
}

// The actuated rows of alpha and K as polynomials in the interval's normalised time s,
// through `count` (1, 2 or 3) nodes, in Newton's divided-difference form.
struct Slow {
  int count = 0;
  double s[3] = {0, 0, 0};
  Eigen::Vector3d alpha[3], da[3];  // node values, then divided differences
  Eigen::Matrix3d K[3], dK[3];

  void set(int i, double si, const Plant& P, const Node& n) {
    s[i] = si;
    for (int r = 0; r < 3; ++r) {
      alpha[i][r] = n.a[P.act[r]];
      for (int c = 0; c < 3; ++c) K[i](r, c) = n.K(P.act[r], c);
    }
    count = i + 1;
    da[0] = alpha[0];
    dK[0] = K[0];
    if (count > 1) {
      da[1] = (alpha[1] - alpha[0]) / (s[1] - s[0]);
      dK[1] = (K[1] - K[0]) / (s[1] - s[0]);
    }
    if (count > 2) {
      da[2] = ((alpha[2] - alpha[1]) / (s[2] - s[1]) - da[1]) / (s[2] - s[0]);
      dK[2] = ((K[2] - K[1]) / (s[2] - s[1]) - dK[1]) / (s[2] - s[0]);
    }
  }

  void at(double x, Eigen::Vector3d& al, Eigen::Matrix3d& k) const {
    if (count == 1) {
      al = da[0];
      k = dK[0];
    } else if (count == 2) {
      al = da[0] + (x - s[0]) * da[1];
      k = dK[0] + (x - s[0]) * dK[1];
    } else {
      const double u = x - s[0], w = x - s[1];
      al = da[0] + u * (da[1] + w * da[2]);
      k = dK[0] + u * (dK[1] + w * dK[2]);
    }
  }
};

// The reduced state: theta, w and, for the predictor (N = 18), the integrals of
// g = tau - f(w) the tree predictor needs: P1 = int g dt, P2 = int P1 dt, Q1 = int s g dt,
// Q2 = int Q1 dt. The corrector (N = 6) carries theta and w only.
template <int N>
using Reduced = Eigen::Matrix<double, N, 1>;
using Aug = Reduced<18>;

// The slow terms at one stage time s of a step, evaluated once for the stages that share it.
struct SlowAt {
  double s;
  Eigen::Vector3d alpha;
  Eigen::Matrix3d K;
  double decay;  // the actuator lag's exp(-rate t) at this stage (lag_decay)
  SlowAt(const Slow& c, double s_, double decay_) : s(s_), decay(decay_) { c.at(s, alpha, K); }
};

template <int N>
void reduced_rate(const Plant& P, const SlowAt& c, const double* tau, const Reduced<N>& y,
                  Reduced<N>& dy) {
  const double s = c.s;
  const Eigen::Vector3d& al = c.alpha;
  const Eigen::Matrix3d& k = c.K;
  Eigen::Vector3d g;
  for (int i = 0; i < 3; ++i) g[i] = applied(P, tau, i, c.decay) - friction(P, i, y[3 + i]);
  dy.template segment<3>(0) = y.template segment<3>(3);
  dy.template segment<3>(3) = al + k * g;
  if constexpr (N == 18) {
    dy.template segment<3>(6) = g;
    dy.template segment<3>(9) = y.template segment<3>(6);
    dy.template segment<3>(12) = s * g;
    dy.template segment<3>(15) = y.template segment<3>(12);
  }
}

// One RK4 step from s0 over ds (of an interval of h seconds); true when a stage rate lies in
// the friction's sharp band or changes sign (only when band > 0), as rk4() above. `turn`
// then receives the largest spread of sharp_i * w_i over the stages.
template <int N>
bool rk4_reduced(const Plant& P, const Slow& c, const double* tau, double h, double s0,
                 double ds, Reduced<N>& y, double band, double* turn = nullptr) {
  const double dt = h * ds;
  Reduced<N> k1, k2, k3, k4;
  const SlowAt first(c, s0, lag_decay(P, P.lag_t0 + h * s0)),  // k2, k3 share one
      middle(c, s0 + 0.5 * ds, lag_decay(P, P.lag_t0 + h * (s0 + 0.5 * ds))),
      last(c, s0 + ds, lag_decay(P, P.lag_t0 + h * (s0 + ds)));
  reduced_rate<N>(P, first, tau, y, k1);
  const Reduced<N> y2 = y + 0.5 * dt * k1;
  reduced_rate<N>(P, middle, tau, y2, k2);
  const Reduced<N> y3 = y + 0.5 * dt * k2;
  reduced_rate<N>(P, middle, tau, y3, k3);
  const Reduced<N> y4 = y + dt * k3;
  reduced_rate<N>(P, last, tau, y4, k4);
  const Reduced<N> y5 = y + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
  bool in_band = false;
  if (band > 0) {
    for (int i = 0; i < 3; ++i) {
      const double w[5] = {y[3 + i], y2[3 + i], y3[3 + i], y4[3 + i], y5[3 + i]};
      double lo = w[0], hi = w[0], near = std::abs(w[0]);
      for (double x : w) { lo = std::min(lo, x); hi = std::max(hi, x); near = std::min(near, std::abs(x)); }
      // Only a joint with a sharp friction term has a band to resolve (sharp_i > 0).
      if (P.sharp[i] > 0 && ((lo < 0 && hi > 0) || near * P.sharp[i] < band)) in_band = true;
      if (turn != nullptr) *turn = std::max(*turn, P.sharp[i] * (hi - lo));
    }
  }
  y = y5;
  return in_band;
}

// From s = sa to sb in steps of 1/steps, each redone, when it touches the band and moves
// some sharp_i * w_i by more than `resolution`, as enough equal steps (up to `refine`) that
// each moves it by about that much. refine = 1 turns that off. Returns the number of steps
// redone.
template <int N>
long fine_pass(Plant& P, const Slow& c, const double* tau, double h, double sa, double sb,
               int steps, int refine, double band, double resolution, Reduced<N>& y) {
  const int n = std::max(1, static_cast<int>(std::lround(steps * (sb - sa))));
  const double ds = (sb - sa) / n;
  long refined = 0;
  for (int i = 0; i < n; ++i) {
    const double s0 = sa + i * ds;
    const Reduced<N> start = y;
    double turn = 0.0;
    if (rk4_reduced<N>(P, c, tau, h, s0, ds, y, refine > 1 ? band : 0.0, &turn)) {
      const int nr = std::min(refine, static_cast<int>(std::ceil(turn / resolution)));
      if (nr > 1) {
        y = start;
        for (int r = 0; r < nr; ++r)
          rk4_reduced<N>(P, c, tau, h, s0 + r * ds / nr, ds / nr, y, 0.0);
        P.fine_steps += nr;
        ++refined;
      }
    }
    ++P.fine_steps;
  }
  return refined;
}

// The whole tree's state at s, predicted from the interval's start (q0, v0) with the tree
// terms a(s) = A.a + aB s and K(s) = A.K + KB s (slope zero when B is null; else the slope
// through A at 0 and B at 1/2); the actuated rows are then set from the reduced state y.
void tree_predict(const Plant& P, const Eigen::VectorXd& q0, const Eigen::VectorXd& v0,
                  const Node& A, const Node* B, double h, double s, const Aug& y,
                  Eigen::VectorXd& q, Eigen::VectorXd& v) {
  const double t = s * h;
  v = v0 + t * A.a;
  v.noalias() += A.K * y.segment<3>(6);
  q = q0 + t * v0 + (0.5 * t * t) * A.a;
  q.noalias() += A.K * y.segment<3>(9);
  if (B != nullptr) {  // the slopes 2 (B - A) of a and K
    v += (t * t / h) * (B->a - A.a);
    v.noalias() += 2.0 * (B->K - A.K) * y.segment<3>(12);
    q += (t * t * t / (3.0 * h)) * (B->a - A.a);
    q.noalias() += 2.0 * (B->K - A.K) * y.segment<3>(15);
  }
  for (int i = 0; i < 3; ++i) {
    q[P.act[i]] = y[i];
    v[P.act[i]] = y[3 + i];
  }
}

// Put (q, v) on the closures at the actuated (theta, w) they hold: Newton on the passive
// coordinates from q's, then the velocity map at the final configuration. Returns the
// closure residual of the result [m]; rcond receives the passive block's reciprocal condition
// number (1-norm).
// It leaves node_kinematics at the result, so the node there needs only node_dynamics.
double assemble(Plant& P, Eigen::VectorXd& q, Eigen::VectorXd& v, double* rcond) {
  Work& W = P.w;
  NodeWork& N = P.nw;
  const int np = static_cast<int>(P.pas.size());
  // Chord steps with the factorised passive block of the last node_kinematics, on the residual
  // alone (closure_residual leaves that factorisation alone). In the multirate period it is
  // the end node's, at the predicted end: the guess is that state corrected to the
  // corrector's theta, so one step usually closes to the tolerance (the last assembly's, a
  // period away, gained about three digits a step). A step that does not shrink the
  // residual (a state far from the last node) is undone.
  if (N.lu_valid) {
    closure_residual(P, q, W.r);
    double norm = W.r.norm();
    for (int it = 0; it < kChordSteps && norm > kAssemblyTolerance; ++it) {
      W.dq = N.lu.solve(W.r);
      for (int k = 0; k < np; ++k) q[P.pas[k]] -= W.dq[k];
      closure_residual(P, q, W.r);
      const double next = W.r.norm();
      if (!(next < norm)) {
        for (int k = 0; k < np; ++k) q[P.pas[k]] += W.dq[k];
        break;
      }
      norm = next;
    }
  }
  // Newton at the current configuration until the residual is below the tolerance; the
  // last factorisation, at the final configuration, gives the velocity map.
  double residual = 0.0;
  for (int it = 0;; ++it) {
    node_kinematics(P, q);
    residual = N.r.norm();
    if (residual <= kAssemblyTolerance || it == kMaxNewton || !std::isfinite(residual)) break;
    W.dq = N.lu.solve(N.r);
    for (int k = 0; k < np; ++k) q[P.pas[k]] -= W.dq[k];
  }
  velocity_map(P, v, rcond);
  return residual;
}

}  // namespace

extern "C" {

// Returns a handle, or null when a joint type is not supported.
void* dp_plant_create(int njoints, const int* parents, const int* types, const double* axes,
                      const double* placements, const double* inertias, const double* armature,
                      int nclosures, const int* j1, const double* p1, const int* j2,
                      const double* p2, const int* actuated, const double* gammas,
                      int platform_joint, const double* platform_point) {
  Plant* P = new Plant();
  for (int j = 1; j < njoints; ++j) {
    const std::string name = "j" + std::to_string(j);
    if (!add_joint(P->model, parents[j], types[j], axes + 3 * j, se3_from(placements + 12 * j),
                   name.c_str())) {
      delete P;
      return nullptr;
    }
    const double* in = inertias + 10 * j;  // mass, lever (3), Ixx Ixy Iyy Ixz Iyz Izz
    Eigen::Matrix3d I;
    I << in[4], in[5], in[7], in[5], in[6], in[8], in[7], in[8], in[9];
    P->model.appendBodyToJoint(j, pin::Inertia(in[0], Eigen::Vector3d(in[1], in[2], in[3]), I),
                               pin::SE3::Identity());
  }
  for (int i = 0; i < P->model.nv; ++i) P->model.armature[i] = armature[i];
  P->cd_data = pin::Data(P->model);
  P->kin_data = pin::Data(P->model);
  {
    NodeWork& N = P->nw;
    const int nj1 = P->model.njoints;
    N.data = pin::Data(P->model);
    N.S.assign(nj1, pin::Motion::Zero());
    N.vel.assign(nj1, pin::Motion::Zero());
    N.acc.assign(nj1, pin::Motion::Zero());
    N.F.assign(nj1, pin::Force::Zero());
    N.Io.assign(nj1, pin::Inertia::Zero());
    N.Ic.assign(nj1, pin::Inertia::Zero());
    N.axis.assign(nj1, Eigen::Vector3d::Zero());
    N.revolute.assign(nj1, false);
    N.massive.assign(nj1, false);
    for (int j = 1; j < nj1; ++j) {  // the joint types add_joint accepted
      const int t = types[j];
      N.revolute[j] = t <= 2 || t == 6;
      // DeltaModel refuses an <inertial> without a positive mass, so a body without mass has
      // no inertia at all.
      N.massive[j] = P->model.inertias[j].mass() != 0.0;
      if (t <= 5) N.axis[j][t % 3] = 1.0;
      else N.axis[j] = Eigen::Map<const Eigen::Vector3d>(axes + 3 * j);
    }
    N.bias.setZero(P->model.nv);
    N.M.setZero(P->model.nv, P->model.nv);
  }
  for (int c = 0; c < nclosures; ++c) {
    const pin::SE3 m1 = se3_from(p1 + 12 * c), m2 = se3_from(p2 + 12 * c);
    P->cms.push_back(pin::RigidConstraintModel(pin::CONTACT_3D, P->model, j1[c], m1, j2[c], m2,
                                               pin::LOCAL));
    P->closures.push_back({j1[c], j2[c], m1.translation(), m2.translation()});
  }
  for (auto& cm : P->cms) P->cds.push_back(pin::RigidConstraintData(cm));
  pin::initConstraintDynamics(P->model, P->cd_data, P->cms, P->cds);
  for (int i = 0; i < 3; ++i) P->act.push_back(actuated[i]);
  for (int i = 0; i < P->model.nv; ++i)
    if (i != actuated[0] && i != actuated[1] && i != actuated[2]) P->pas.push_back(i);
  for (int k = 0; k < 6; ++k)
    for (int i = 0; i < 3; ++i) P->g[k][i] = gammas[3 * k + i];
  for (int i = 0; i < 3; ++i)
    if (P->g[0][i] * std::abs(P->g[1][i] - P->g[2][i]) > 0) P->stribeck = true;
  for (int i = 0; i < 3; ++i) {
    P->sharp[i] = P->g[3][i] > 0 ? P->g[4][i] : 0.0;
    if (P->g[0][i] * std::abs(P->g[1][i] - P->g[2][i]) > 0)
      P->sharp[i] = std::max(P->sharp[i], std::max(P->g[1][i], P->g[2][i]));
  }
  P->tau_tree = Eigen::VectorXd::Zero(P->model.nv);
  P->platform_joint = platform_joint;
  P->platform_point = Eigen::Map<const Eigen::Vector3d>(platform_point);
  return P;
}

void dp_plant_destroy(void* handle) { delete static_cast<Plant*>(handle); }

// The reciprocal condition number below which the plant reports the passive block's exact
// number (the guard's bound); above it a certified lower bound may stand in (passive_rcond).
void dp_plant_set_rcond_floor(void* handle, double floor) {
  static_cast<Plant*>(handle)->rcond_floor = floor;
}

int dp_plant_nv(void* handle) { return static_cast<Plant*>(handle)->model.nv; }

long dp_plant_evaluations(void* handle) { return static_cast<Plant*>(handle)->evaluations; }

long dp_plant_fine_steps(void* handle) { return static_cast<Plant*>(handle)->fine_steps; }

double dp_plant_kernel_seconds(void* handle) {
  return static_cast<Plant*>(handle)->kernel_seconds;
}

// Tree accelerations under actuated torques tau (3) minus friction.
void dp_plant_acceleration(void* handle, const double* q, const double* v, const double* tau,
                           double* a) {
  Plant& P = *static_cast<Plant*>(handle);
  const int nv = P.model.nv;
  Eigen::VectorXd A;
  acceleration(P, Eigen::Map<const Eigen::VectorXd>(q, nv),
               Eigen::Map<const Eigen::VectorXd>(v, nv), tau, A);
  Eigen::Map<Eigen::VectorXd>(a, nv) = A;
}

// One control period: `substeps` RK4 steps of period/substeps with tau held (each step
// that touches the friction's sharp band is redone as `refine` steps, when refine > 1),
// each followed by the projection onto the closures. q and v are updated in place; a1 (nv)
// receives the acceleration at the start (the true theta_ddot of the sample); info[0] the
// largest closure residual found before a projection [m], info[1] the reciprocal condition
// number (1-norm) of the passive block (passive_rcond), info[2] the number of refined
// steps, info[3..5] the platform point at the projected configuration [m]. Returns 0, or 1
// when the state is not finite.
int dp_plant_advance(void* handle, double* q, double* v, const double* tau, double period,
                     int substeps, int refine, double band, double* a1, double* info) {
  Plant& P = *static_cast<Plant*>(handle);
  Stopwatch watch{P.kernel_seconds};
  load_lag(P);
  const int nv = P.model.nv;
  Eigen::Map<Eigen::VectorXd> Q(q, nv), V(v, nv);
  Eigen::VectorXd qq = Q, vv = V, k1;
  double tau0[3];
  for (int i = 0; i < 3; ++i) tau0[i] = applied(P, tau, i, lag_decay(P, 0.0));
  acceleration(P, qq, vv, tau0, k1);
  Eigen::Map<Eigen::VectorXd>(a1, nv) = k1;
  const double h = period / substeps;
  long refined = 0;
  info[0] = 0.0;
  for (int s = 0; s < substeps; ++s) {
    Eigen::VectorXd q0 = qq, v0 = vv;
    const Eigen::VectorXd* known = s == 0 ? &k1 : nullptr;
    P.lag_t0 = s * h;
    if (rk4(P, qq, vv, tau, h, known, refine > 1 ? band : 0.0)) {
      qq = q0;
      vv = v0;
      for (int r = 0; r < refine; ++r) {
        P.lag_t0 = s * h + r * (h / refine);
        rk4(P, qq, vv, tau, h / refine, r == 0 ? known : nullptr, 0.0);
      }
      ++refined;
    }
    info[0] = std::max(info[0], project(P, qq, vv, &info[1]));
  }
  info[2] = static_cast<double>(refined);
  if (!qq.allFinite() || !vv.allFinite()) return 1;
  // project() left the node's kinematics at the projected configuration.
  Eigen::Map<Eigen::Vector3d>(info + 3) = P.nw.data.oMi[P.platform_joint].act(P.platform_point);
  Q = qq;
  V = vv;
  return 0;
}

// One control period by the multirate scheme, in `intervals` intervals of period/intervals
// with tau held. Per interval: the middle and the end are predicted (fine RK4 steps on the
// reduced state, unrefined, with the slow terms frozen, then linear) and the slow terms are
// evaluated there; the corrector integrates the interval again with them quadratic through
// the three nodes, in `steps` fine steps refined in the friction band (up to `refine`); the
// end is assembled on the closures and evaluated there, which starts the next interval (and
// gives the next sample's exact theta_ddot), so an interval costs three node evaluations.
// Arguments and info as dp_plant_advance, except that info[0] is the closure residual of the
// assembled end state (the scheme integrates only theta, so there is no drift to project
// away), and that the scalars come in one array, params = (period, intervals, steps,
// refine, band, resolution, extrapolate): one pointer for the Python side instead of seven
// conversions; extrapolate != 0 runs the multistep variant (one node an interval).
int dp_plant_advance_multirate(void* handle, double* q, double* v, const double* tau,
                               const double* params, double* a1, double* info) {
  const double period = params[0], band = params[4], resolution = params[5];
  const int intervals = static_cast<int>(params[1]), steps = static_cast<int>(params[2]);
  const int refine = static_cast<int>(params[3]);
  const bool extrapolate = params[6] != 0.0;
  Plant& P = *static_cast<Plant*>(handle);
  Stopwatch watch{P.kernel_seconds};
  load_lag(P);
  const int nv = P.model.nv;
  Eigen::Map<Eigen::VectorXd> Q(q, nv), V(v, nv);
  Work& W = P.w;
  Eigen::VectorXd &q0 = W.q0, &v0 = W.v0, &qm = W.qm, &vm = W.vm, &q1 = W.q1, &v1 = W.v1;
  Node &start = W.start, &middle = W.middle, &end = W.end;
  q0 = Q;
  v0 = V;
  if (P.node_valid && P.node_q == q0 && P.node_v == v0) {
    start.a = P.node.a;
    start.K = P.node.K;
  } else {
    eval_node(P, q0, v0, start);
  }
  Eigen::Vector3d g;
  const double e0 = lag_decay(P, 0.0);
  for (int i = 0; i < 3; ++i) g[i] = applied(P, tau, i, e0) - friction(P, i, v0[P.act[i]]);
  Eigen::Map<Eigen::VectorXd> A1(a1, nv);
  A1 = start.a;
  A1.noalias() += start.K * g;
  const double h = period / intervals;
  long refined = 0;
  info[0] = 0.0;
  // The multistep variant continues its history only from where it ended, at the same h.
  if (!(extrapolate && P.hist_valid && P.hist_h == h && P.node_valid && P.node_q == q0 &&
        P.node_v == v0))
    P.past_count = 0;
  for (int k = 0; k < intervals; ++k) {
    P.lag_t0 = k * h;
    Aug y0 = Aug::Zero();
    for (int i = 0; i < 3; ++i) {
      y0[i] = q0[P.act[i]];
      y0[3 + i] = v0[P.act[i]];
    }
    Slow slow;
    if (extrapolate && P.past_count == 2) {
      // The multistep interval: the slow terms quadratic through the exact nodes at the
      // starts of the two intervals before and of this one, extrapolated over it; one
      // pass, refined in the band. The passive guess takes the tree terms linear through
      // the last interval's start and this one's (as a node at s = 1/2 would give them).
      slow.set(0, -2.0, P, P.past[0]);
      slow.set(1, -1.0, P, P.past[1]);
      slow.set(2, 0.0, P, start);
      Aug y = y0;
      refined += fine_pass<18>(P, slow, tau, h, 0.0, 1.0, steps, refine, band, resolution, y);
      middle.a = 1.5 * start.a - 0.5 * P.past[1].a;
      middle.K = 1.5 * start.K - 0.5 * P.past[1].K;
      tree_predict(P, q0, v0, start, &middle, h, 1.0, y, q1, v1);
    } else {
      // Predict the middle with the slow terms frozen at the start.
      slow.set(0, 0.0, P, start);
      Aug y = y0;
      fine_pass<18>(P, slow, tau, h, 0.0, 0.5, steps, 1, 0.0, resolution, y);
      tree_predict(P, q0, v0, start, nullptr, h, 0.5, y, qm, vm);
      eval_node(P, qm, vm, middle);
      // Predict the end with them linear through the start and the middle.
      slow.set(1, 0.5, P, middle);
      fine_pass<18>(P, slow, tau, h, 0.5, 1.0, steps, 1, 0.0, resolution, y);
      tree_predict(P, q0, v0, start, &middle, h, 1.0, y, q1, v1);
      eval_node(P, q1, v1, end);
      // Correct: the whole interval again with them quadratic through the three nodes.
      slow.set(2, 1.0, P, end);
      Reduced<6> x = y0.head<6>();
      refined += fine_pass<6>(P, slow, tau, h, 0.0, 1.0, steps, refine, band, resolution, x);
      // The passive guess follows the corrector's theta to first order: at the predicted end
      // the passive rows of K are S_p times its actuated rows, so S_p = K_p K_a^-1.
      Eigen::Matrix3d Ka;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) Ka(i, j) = end.K(P.act[i], j);
      Eigen::Vector3d dtheta;
      for (int i = 0; i < 3; ++i) dtheta[i] = x[i] - q1[P.act[i]];
      const Eigen::Vector3d z = Ka.partialPivLu().solve(dtheta);
      for (int k = 0; k < static_cast<int>(P.pas.size()); ++k) q1[P.pas[k]] += end.K.row(P.pas[k]).dot(z);
      for (int i = 0; i < 3; ++i) {
        q1[P.act[i]] = x[i];
        v1[P.act[i]] = x[3 + i];
      }
    }
    info[0] = std::max(info[0], assemble(P, q1, v1, &info[1]));
    if (!q1.allFinite() || !v1.allFinite()) return 1;
    if (extrapolate) {  // this interval's start joins the history
      if (P.past_count == 2) P.past[0] = P.past[1];
      P.past[std::min(P.past_count, 1)] = start;
      P.past_count = std::min(P.past_count + 1, 2);
    }
    node_dynamics(P, v1, start);  // the next interval's start, at the assembled state
    q0 = q1;
    v0 = v1;
  }
  P.hist_valid = extrapolate;
  P.hist_h = h;
  P.node_q = q0;
  P.node_v = v0;
  P.node.a = start.a;
  P.node.K = start.K;
  P.node_valid = true;
  info[2] = static_cast<double>(refined);
  // assemble() left the node's kinematics at the final configuration.
  Eigen::Map<Eigen::Vector3d>(info + 3) = P.nw.data.oMi[P.platform_joint].act(P.platform_point);
  Q = q0;
  V = v0;
  return 0;
}

// Keeps the buffers of dp_plant_advance_multirate's arguments, so that a period is a call
// with one argument (a ctypes call costs about half a microsecond per pointer argument).
void dp_plant_bind(void* handle, double* q, double* v, const double* tau, const double* params,
                   double* a1, double* info) {
  Plant& P = *static_cast<Plant*>(handle);
  P.b_q = q;
  P.b_v = v;
  P.b_tau = tau;
  P.b_params = params;
  P.b_a1 = a1;
  P.b_info = info;
}

// Binds the caller's lag buffer, four values: (tau(t_k) - tau) per joint and the rate [1/s],
// read by every period call; a rate of 0 holds tau over the period (no lag).
void dp_plant_bind_lag(void* handle, const double* lag) {
  static_cast<Plant*>(handle)->b_lag = lag;
}

// dp_plant_advance_multirate on the buffers of the last dp_plant_bind; -1 if none is bound.
int dp_plant_advance_bound(void* handle) {
  Plant& P = *static_cast<Plant*>(handle);
  if (P.b_q == nullptr) return -1;
  return dp_plant_advance_multirate(handle, P.b_q, P.b_v, P.b_tau, P.b_params, P.b_a1,
                                    P.b_info);
}

// The node at (q, v): a (nv) and K (nv x 3, row-major), by the null-space formula
// (method 0, the scheme's) or by constraintDynamics (method 1, the reference).
void dp_plant_node(void* handle, const double* q, const double* v, int method, double* a,
                   double* K) {
  Plant& P = *static_cast<Plant*>(handle);
  const int nv = P.model.nv;
  const Eigen::VectorXd Q = Eigen::Map<const Eigen::VectorXd>(q, nv);
  const Eigen::VectorXd V = Eigen::Map<const Eigen::VectorXd>(v, nv);
  Node n;
  if (method == 0) eval_node(P, Q, V, n); else eval_node_cd(P, Q, V, n);
  Eigen::Map<Eigen::VectorXd>(a, nv) = n.a;
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(K, nv, 3) = n.K;
}

// The reduced dynamics' terms for a controller's model: M (3x3, row-major) and
// h = C(theta, w) w + G(theta) (3) at (theta, w), from one node at the tree assembled on
// the closures: M = K_a^-1 and h = -M alpha_a. q (nv) is the guess for the passive joints
// and receives the assembled configuration (the next call's warm start). Returns 0, or 2
// when the assembly does not close to 1e-10 m (far from the guess or near a singularity).
int dp_plant_reduced_terms(void* handle, double* q, const double* theta, const double* w,
                           double* M, double* h, double* rcond) {
  Plant& P = *static_cast<Plant*>(handle);
  const int nv = P.model.nv;
  Work& W = P.w;
  W.q1 = Eigen::Map<Eigen::VectorXd>(q, nv);
  W.v1.setZero(nv);
  for (int i = 0; i < 3; ++i) {
    W.q1[P.act[i]] = theta[i];
    W.v1[P.act[i]] = w[i];
  }
  const double residual = assemble(P, W.q1, W.v1, rcond);
  if (!(residual <= 1e-10)) return 2;
  node_dynamics(P, W.v1, W.end);
  Eigen::Matrix3d Ka;
  Eigen::Vector3d alpha;
  for (int i = 0; i < 3; ++i) {
    alpha[i] = W.end.a[P.act[i]];
    for (int j = 0; j < 3; ++j) Ka(i, j) = W.end.K(P.act[i], j);
  }
  const Eigen::Matrix3d mass = Ka.inverse();
  Eigen::Map<RowMat3> mass_out(M);
  Eigen::Map<Eigen::Vector3d> h_out(h);
  Eigen::Map<Eigen::VectorXd> q_out(q, nv);
  mass_out = mass;
  h_out = -(mass * alpha);
  q_out = W.q1;
  return 0;
}

// The reduced dynamics split, from one assembly: M (3x3, row-major), c = C(theta, w) w (3)
// and G(theta) (3). G = S^T g(q): the tree's gravity torques (one pass over the subtrees, the
// node's bias at rest) projected on the null space S the node left; c = h - G.
// Arguments and statuses as dp_plant_reduced_terms.
int dp_plant_reduced_dynamics(void* handle, double* q, const double* theta, const double* w,
                              double* M, double* c, double* G, double* rcond) {
  Plant& P = *static_cast<Plant*>(handle);
  double h[3];
  const int status = dp_plant_reduced_terms(handle, q, theta, w, M, h, rcond);
  if (status != 0) return status;
  // dp_plant_reduced_terms left the node's kinematics and S at the assembled configuration.
  NodeWork& N = P.nw;
  const pin::Model& m = P.model;
  const int nj = m.njoints;
  for (int j = 1; j < nj; ++j) {
    if (N.massive[j])
      N.F[j] = N.Io[j] * (-m.gravity);
    else
      N.F[j].setZero();
  }
  Eigen::VectorXd& g = P.w.v0;
  g.setZero(m.nv);
  for (int j = nj - 1; j >= 1; --j) {
    g[m.idx_vs[j]] = N.S[j].dot(N.F[j]);
    if (m.parents[j] > 0) N.F[m.parents[j]] += N.F[j];
  }
  const Eigen::Vector3d grav = N.S_.transpose() * g;
  for (int i = 0; i < 3; ++i) {
    G[i] = grav[i];
    c[i] = h[i] - grav[i];
  }
  return 0;
}

// The reduced Coriolis torque c(u) = S^T (M a0 + C_tree v) at the tree rates v = S u, from
// the last node's kinematics, basis S, passive factorisation and tree mass matrix M: the
// node's velocity pass without gravity, and without what depends on q alone (M, K).
Eigen::Vector3d reduced_coriolis(Plant& P, const Eigen::VectorXd& v) {
  NodeWork& N = P.nw;
  const pin::Model& m = P.model;
  const int nv = m.nv, nj = m.njoints, np = static_cast<int>(P.pas.size());
  const int nc = static_cast<int>(P.closures.size());
  velocity_pass(P, v, false);
  for (int j = nj - 1; j >= 1; --j) {
    N.bias[m.idx_vs[j]] = N.S[j].dot(N.F[j]);
    if (m.parents[j] > 0) N.F[m.parents[j]] += N.F[j];
  }
  Eigen::VectorXd gamma(3 * nc);
  for (int c = 0; c < nc; ++c) gamma.segment<3>(3 * c) = closure_drift(P, c);
  const Eigen::VectorXd x = N.lu.solve(gamma);
  N.a0.setZero(nv);
  for (int k = 0; k < np; ++k) N.a0[P.pas[k]] = -x[k];
  N.bias.noalias() += N.M * N.a0;
  return N.S_.transpose() * N.bias;
}

// The Coriolis matrix C(theta, w) (3x3, row-major), Christoffel's, from one assembly: the
// reduced Coriolis torque c(u) is a quadratic form in the rates u, so C e_j is its
// polarisation (c(w + e_j) - c(w - e_j)) / 4, each c from reduced_coriolis at the tree rates
// S u, S the null-space basis at the assembled configuration (so that each S u keeps the
// closures exactly). The same polarisation as DeltaModel.coriolis_matrix's six assemblies,
// in one call. M (3x3) receives M(theta). Arguments and statuses as dp_plant_reduced_terms.
int dp_plant_coriolis_matrix(void* handle, double* q, const double* theta, const double* w,
                             double* M, double* C, double* rcond) {
  Plant& P = *static_cast<Plant*>(handle);
  double h[3];
  const int status = dp_plant_reduced_terms(handle, q, theta, w, M, h, rcond);
  if (status != 0) return status;
  Work& W = P.w;
  const Eigen::Map<const Eigen::Vector3d> rates(w);
  Eigen::Map<RowMat3> out(C);
  for (int j = 0; j < 3; ++j) {
    Eigen::Vector3d side[2];
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector3d u = rates;
      u[j] += k == 0 ? 1.0 : -1.0;
      W.v1.noalias() = P.nw.S_ * u;
      side[k] = reduced_coriolis(P, W.v1);
    }
    out.col(j) = (side[0] - side[1]) / 4.0;
  }
  return 0;
}

// Timing in C++, side by side: `n` raw constraintDynamics calls and `n` plant evaluations
// (constraintDynamics plus friction) at (q, v, tau), interleaved in `rounds` blocks.
// out[0] and out[1] receive the median seconds per call of each.
void dp_plant_time(void* handle, const double* q, const double* v, const double* tau, int n,
                   int rounds, double* out) {
  Plant& P = *static_cast<Plant*>(handle);
  const int nv = P.model.nv;
  const Eigen::VectorXd Q = Eigen::Map<const Eigen::VectorXd>(q, nv);
  const Eigen::VectorXd V = Eigen::Map<const Eigen::VectorXd>(v, nv);
  Eigen::VectorXd T = Eigen::VectorXd::Zero(nv), a;
  for (int i = 0; i < 3; ++i) T[P.act[i]] = tau[i];
  std::vector<double> raw, plant;
  for (int r = 0; r < rounds; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k)
      a = pin::constraintDynamics(P.model, P.cd_data, Q, V, T, P.cms, P.cds, P.prox);
    auto t1 = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k) acceleration(P, Q, V, tau, a);
    auto t2 = std::chrono::steady_clock::now();
    raw.push_back(std::chrono::duration<double>(t1 - t0).count() / n);
    plant.push_back(std::chrono::duration<double>(t2 - t1).count() / n);
  }
  std::sort(raw.begin(), raw.end());
  std::sort(plant.begin(), plant.end());
  out[0] = raw[raw.size() / 2];
  out[1] = plant[plant.size() / 2];
}

// Timing of the multirate scheme's parts in C++ at (q, v, tau), median seconds per call over
// `rounds` blocks of `n`: out[0] one node (eval_node, the scheme's), out[1] the
// assembly on the closures from a guess 1e-9 rad off, out[2] one corrector pass of 16
// unrefined steps with quadratic slow terms, out[3] a raw constraintDynamics call, out[4] the
// node by constraintDynamics and three solves (what the null-space node replaced).
void dp_plant_time_multirate(void* handle, const double* q, const double* v, const double* tau,
                             int n, int rounds, double* out) {
  Plant& P = *static_cast<Plant*>(handle);
  const int nv = P.model.nv;
  const Eigen::VectorXd Q = Eigen::Map<const Eigen::VectorXd>(q, nv);
  const Eigen::VectorXd V = Eigen::Map<const Eigen::VectorXd>(v, nv);
  Node node;
  eval_node(P, Q, V, node);
  Slow slow;
  slow.set(0, 0.0, P, node);
  slow.set(1, 0.5, P, node);
  slow.set(2, 1.0, P, node);
  Aug y0 = Aug::Zero();
  for (int i = 0; i < 3; ++i) { y0[i] = Q[P.act[i]]; y0[3 + i] = V[P.act[i]]; }
  std::vector<double> t[5];
  double rc = 0.0, sink = 0.0;
  for (int r = 0; r < rounds; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k) eval_node(P, Q, V, node);
    auto t1 = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k) {
      Eigen::VectorXd qq = Q, vv = V;
      for (int j = 0; j < static_cast<int>(P.pas.size()); ++j) qq[P.pas[j]] += 1e-9;
      sink += assemble(P, qq, vv, &rc);
    }
    auto t2 = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k) {
      Reduced<6> y = y0.head<6>();
      fine_pass<6>(P, slow, tau, 1e-3, 0.0, 1.0, 16, 1, 0.0, 1.0, y);
      sink += y[0];
    }
    auto t3 = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k)
      node.a = pin::constraintDynamics(P.model, P.cd_data, Q, V, P.tau_tree, P.cms, P.cds, P.prox);
    auto t4 = std::chrono::steady_clock::now();
    for (int k = 0; k < n; ++k) eval_node_cd(P, Q, V, node);
    auto t5 = std::chrono::steady_clock::now();
    t[4].push_back(std::chrono::duration<double>(t5 - t4).count() / n);
    t[0].push_back(std::chrono::duration<double>(t1 - t0).count() / n);
    t[1].push_back(std::chrono::duration<double>(t2 - t1).count() / n);
    t[2].push_back(std::chrono::duration<double>(t3 - t2).count() / n);
    t[3].push_back(std::chrono::duration<double>(t4 - t3).count() / n);
  }
  for (int i = 0; i < 5; ++i) {
    std::sort(t[i].begin(), t[i].end());
    out[i] = t[i][t[i].size() / 2];
  }
  if (sink == 12345.678) out[0] = sink;  // keep the work from being optimised away
}

}  // extern "C"

#include "_compiled_loop.cpp"  // the whole sampled loop, on the functions above
