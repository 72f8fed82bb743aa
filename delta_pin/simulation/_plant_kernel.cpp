// The plant's inner loop in C++: RK4 on pinocchio::constraintDynamics with joint friction,
// and the projection onto the loop closures. Built at first use by delta_pin/simulation/
// native.py against the installed Pinocchio, loaded through ctypes; the Python plant in
// plant.py is the reference it is tested against.
//
// The tree is rebuilt here joint by joint from what the Python model holds (parents, joint
// types, placements, inertias, armature), so both sides run the same algorithms on the same
// model without parsing any file.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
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

double friction(const Plant& P, int i, double w) {
  double t = P.g[3][i] * std::tanh(P.g[4][i] * w) + P.g[5][i] * w;
  if (P.stribeck) t += P.g[0][i] * (std::tanh(P.g[1][i] * w) - std::tanh(P.g[2][i] * w));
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
  if (k1_known) k1 = *k1_known; else acceleration(P, q, v, tau, k1);
  const double half = 0.5 * h;
  Eigen::VectorXd v2 = v + half * k1;
  acceleration(P, q + half * v, v2, tau, k2);
  Eigen::VectorXd v3 = v + half * k2;
  acceleration(P, q + half * v2, v3, tau, k3);
  Eigen::VectorXd v4 = v + h * k3;
  acceleration(P, q + h * v3, v4, tau, k4);
  Eigen::VectorXd v5 = v + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
  bool in_band = false;
  if (band > 0) {
    for (int i = 0; i < 3; ++i) {
      const int a = P.act[i];
      const double w[5] = {v[a], v2[a], v3[a], v4[a], v5[a]};
      double lo = w[0], hi = w[0], near = std::abs(w[0]);
      for (double x : w) { lo = std::min(lo, x); hi = std::max(hi, x); near = std::min(near, std::abs(x)); }
      if ((lo < 0 && hi > 0) || near * P.sharp[i] < band) in_band = true;
    }
  }
  q += (h / 6.0) * (v + 2.0 * (v2 + v3) + v4);
  v = v5;
  return in_band;
}

// Closure residual (world frame) and its Jacobian d(x1 - x2)/dv.
void closure_terms(Plant& P, const Eigen::VectorXd& q, Eigen::VectorXd& r, Eigen::MatrixXd& J) {
  const int nc = static_cast<int>(P.closures.size());
  pin::computeJointJacobians(P.model, P.kin_data, q);
  r.resize(3 * nc);
  J.setZero(3 * nc, P.model.nv);
  pin::Data::Matrix6x Jj(6, P.model.nv);
  for (int c = 0; c < nc; ++c) {
    const Closure& cl = P.closures[c];
    for (int side = 0; side < 2; ++side) {
      const int j = side == 0 ? cl.j1 : cl.j2;
      const Eigen::Vector3d& p = side == 0 ? cl.p1 : cl.p2;
      const pin::SE3& oMi = P.kin_data.oMi[j];
      const Eigen::Vector3d x = oMi.act(p);
      Jj.setZero();
      pin::getJointJacobian(P.model, P.kin_data, j, pin::LOCAL_WORLD_ALIGNED, Jj);
      const Eigen::Vector3d d = x - oMi.translation();
      Eigen::Matrix3d skew;
      skew << 0, -d.z(), d.y(), d.z(), 0, -d.x(), -d.y(), d.x(), 0;
      const double sign = side == 0 ? 1.0 : -1.0;
      J.middleRows<3>(3 * c) += sign * (Jj.topRows<3>() - skew * Jj.bottomRows<3>());
      if (side == 0) r.segment<3>(3 * c) = x; else r.segment<3>(3 * c) -= x;
    }
  }
}

// Project (q, v) onto the closures: one Newton step on the passive coordinates, then the
// velocity map at the corrected configuration. Returns the residual found before [m].
double project(Plant& P, Eigen::VectorXd& qq, Eigen::VectorXd& vv, double* rcond) {
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  closure_terms(P, qq, r, J);
  const double before = r.norm();
  const int np = static_cast<int>(P.pas.size());
  Eigen::MatrixXd Jp(r.size(), np), Ja(r.size(), 3);
  for (int k = 0; k < np; ++k) Jp.col(k) = J.col(P.pas[k]);
  for (int k = 0; k < 3; ++k) Ja.col(k) = J.col(P.act[k]);
  // Position: one Newton step on the passive coordinates.
  Eigen::PartialPivLU<Eigen::MatrixXd> lu(Jp);
  const Eigen::VectorXd dq = lu.solve(r);
  for (int k = 0; k < np; ++k) qq[P.pas[k]] -= dq[k];
  // Velocity: the map at the corrected configuration, so that v = S(q) theta_dot exactly.
  closure_terms(P, qq, r, J);
  for (int k = 0; k < np; ++k) Jp.col(k) = J.col(P.pas[k]);
  for (int k = 0; k < 3; ++k) Ja.col(k) = J.col(P.act[k]);
  lu.compute(Jp);
  *rcond = lu.rcond();
  const Eigen::Vector3d wa(vv[P.act[0]], vv[P.act[1]], vv[P.act[2]]);
  const Eigen::VectorXd vp = lu.solve(Ja * wa);
  for (int k = 0; k < np; ++k) vv[P.pas[k]] = -vp[k];
  return before;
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

int dp_plant_nv(void* handle) { return static_cast<Plant*>(handle)->model.nv; }

long dp_plant_evaluations(void* handle) { return static_cast<Plant*>(handle)->evaluations; }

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
// each followed by the projection onto the closures. q and v are updated in place; a1 (nv) receives the
// acceleration at the start (the true theta_ddot of the sample); info[0] the largest
// closure residual found before a projection [m], info[1] the reciprocal condition estimate of the passive
// block, info[2] the number of refined steps, info[3..5] the platform point at the projected
// configuration [m]. Returns 0, or 1 when the state is not finite.
int dp_plant_advance(void* handle, double* q, double* v, const double* tau, double period,
                     int substeps, int refine, double band, double* a1, double* info) {
  Plant& P = *static_cast<Plant*>(handle);
  const int nv = P.model.nv;
  Eigen::Map<Eigen::VectorXd> Q(q, nv), V(v, nv);
  Eigen::VectorXd qq = Q, vv = V, k1;
  acceleration(P, qq, vv, tau, k1);
  Eigen::Map<Eigen::VectorXd>(a1, nv) = k1;
  const double h = period / substeps;
  long refined = 0;
  info[0] = 0.0;
  for (int s = 0; s < substeps; ++s) {
    Eigen::VectorXd q0 = qq, v0 = vv;
    const Eigen::VectorXd* known = s == 0 ? &k1 : nullptr;
    if (rk4(P, qq, vv, tau, h, known, refine > 1 ? band : 0.0)) {
      qq = q0;
      vv = v0;
      for (int r = 0; r < refine; ++r) rk4(P, qq, vv, tau, h / refine, r == 0 ? known : nullptr, 0.0);
      ++refined;
    }
    info[0] = std::max(info[0], project(P, qq, vv, &info[1]));
  }
  info[2] = static_cast<double>(refined);
  if (!qq.allFinite() || !vv.allFinite()) return 1;
  pin::forwardKinematics(P.model, P.kin_data, qq);
  Eigen::Map<Eigen::Vector3d>(info + 3) = P.kin_data.oMi[P.platform_joint].act(P.platform_point);
  Q = qq;
  V = vv;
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

}  // extern "C"
