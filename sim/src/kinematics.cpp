#include "hc/sim/kinematics.hpp"

#include <cmath>

namespace hc::sim {

namespace {

// q stores quaternions as [x, y, z, w]; Eigen's constructor takes (w, x, y, z)
Quat readQuat(const ConfigVector& q, int at) noexcept {
  Quat r(q[at + 3], q[at], q[at + 1], q[at + 2]);
  const double n = r.norm();
  if (n > 0.0 && std::isfinite(n)) {
    r.coeffs() /= n;
  } else {
    r = Quat::Identity();  // a zero or NaN quaternion reads as identity, never NaN
  }
  return r;
}

void writeQuat(ConfigVector& q, int at, const Quat& r) noexcept {
  q[at] = r.x();
  q[at + 1] = r.y();
  q[at + 2] = r.z();
  q[at + 3] = r.w();
}

// rotation vector of a unit quaternion, |ω| in [0, π]
Vec3 logQuat(Quat r) noexcept {
  if (r.w() < 0.0) r.coeffs() = -r.coeffs();
  const Vec3 v = r.vec();
  const double n = v.norm();
  if (n < 1e-8) return (2.0 / r.w()) * v;  // θ ≈ 2n/w, error O(n³)
  return (2.0 * std::atan2(n, r.w()) / n) * v;
}

Se3 jointMotion(const Model& m, std::size_t i, const ConfigVector& q) noexcept {
  const int iq = m.idx_q[i];
  switch (m.joint_type[i]) {
    case JointType::kFixed:
      return Se3::identity();
    case JointType::kRevolute:
      return {Eigen::AngleAxisd(q[iq], m.axis[i]).toRotationMatrix(), Vec3::Zero()};
    case JointType::kPrismatic:
      return {Mat3::Identity(), m.axis[i] * q[iq]};
    case JointType::kSpherical:
      return {readQuat(q, iq).toRotationMatrix(), Vec3::Zero()};
    case JointType::kFree:
      return {readQuat(q, iq + 3).toRotationMatrix(), Vec3(q[iq], q[iq + 1], q[iq + 2])};
  }
  return Se3::identity();
}

}  // namespace

Data::Data(const Model& model) {
  for (std::size_t i = 0; i < model.nbodies; ++i) {
    oMi[i] = Se3::identity();
    liMi[i] = Se3::identity();
    com_w[i].setZero();
  }
  for (auto& f : oMf) f = Se3::identity();
}

void forwardKinematics(const Model& model, Data& data, const ConfigVector& q) noexcept {
  data.oMi[0] = Se3::identity();
  data.com_w[0].setZero();
  for (std::size_t i = 1; i < model.nbodies; ++i) {
    data.liMi[i] = model.joint_placement[i] * jointMotion(model, i, q);
    data.oMi[i] = data.oMi[model.parent[i]] * data.liMi[i];
    data.com_w[i] = data.oMi[i].act(model.inertial[i].com_m);
  }
}

void updateFramePlacements(const Model& model, Data& data) noexcept {
  const std::size_t n = model.frames.size();
  for (std::size_t f = 0; f < n; ++f) {
    const Frame& fr = model.frames[f];
    data.oMf[f] = data.oMi[fr.body] * fr.placement;
  }
}

Se3 framePlacement(const Model& model, const Data& data, std::size_t frame) noexcept {
  const Frame& fr = model.frames[frame];
  return data.oMi[fr.body] * fr.placement;
}

void computeFrameJacobian(const Model& model, const Data& data, std::size_t frame,
                          Jacobian& J) noexcept {
  J.setZero(6, model.nv);
  const Frame& fr = model.frames[frame];
  const Vec3 p = data.oMi[fr.body].act(fr.placement.p);
  // walk from the frame's body to the root: at most nbodies steps
  for (std::size_t j = fr.body, steps = 0; j != 0 && steps < model.nbodies;
       j = model.parent[j], ++steps) {
    const int iv = model.idx_v[j];
    const Se3& M = data.oMi[j];
    const Vec3 r = p - M.p;
    switch (model.joint_type[j]) {
      case JointType::kFixed:
        break;
      case JointType::kRevolute: {
        const Vec3 a = M.R * model.axis[j];
        J.block<3, 1>(0, iv) = a.cross(r);
        J.block<3, 1>(3, iv) = a;
        break;
      }
      case JointType::kPrismatic:
        J.block<3, 1>(0, iv) = M.R * model.axis[j];
        break;
      case JointType::kSpherical:
        for (int k = 0; k < 3; ++k) {
          const Vec3 a = M.R.col(k);
          J.block<3, 1>(0, iv + k) = a.cross(r);
          J.block<3, 1>(3, iv + k) = a;
        }
        break;
      case JointType::kFree:
        J.block<3, 3>(0, iv) = M.R;
        for (int k = 0; k < 3; ++k) {
          const Vec3 a = M.R.col(k);
          J.block<3, 1>(0, iv + 3 + k) = a.cross(r);
          J.block<3, 1>(3, iv + 3 + k) = a;
        }
        break;
    }
  }
}

Vec6 frameVelocity(const Model& model, const Data& data, std::size_t frame,
                   const TangentVector& v) noexcept {
  Vec3 lin = Vec3::Zero(), ang = Vec3::Zero();
  const Frame& fr = model.frames[frame];
  const Vec3 p = data.oMi[fr.body].act(fr.placement.p);
  for (std::size_t j = fr.body, steps = 0; j != 0 && steps < model.nbodies;
       j = model.parent[j], ++steps) {
    const int iv = model.idx_v[j];
    const Se3& M = data.oMi[j];
    const Vec3 r = p - M.p;
    switch (model.joint_type[j]) {
      case JointType::kFixed:
        break;
      case JointType::kRevolute: {
        const Vec3 w = (M.R * model.axis[j]) * v[iv];
        lin += w.cross(r);
        ang += w;
        break;
      }
      case JointType::kPrismatic:
        lin += (M.R * model.axis[j]) * v[iv];
        break;
      case JointType::kSpherical: {
        const Vec3 w = M.R * v.segment<3>(iv);
        lin += w.cross(r);
        ang += w;
        break;
      }
      case JointType::kFree: {
        const Vec3 w = M.R * v.segment<3>(iv + 3);
        lin += M.R * v.segment<3>(iv) + w.cross(r);
        ang += w;
        break;
      }
    }
  }
  Vec6 out;
  out << lin, ang;
  return out;
}

void integrate(const Model& model, const ConfigVector& q, const TangentVector& v, double dt,
               ConfigVector& q_out) noexcept {
  if (&q_out != &q) q_out = q;
  for (std::size_t i = 1; i < model.nbodies; ++i) {
    const int iq = model.idx_q[i];
    const int iv = model.idx_v[i];
    switch (model.joint_type[i]) {
      case JointType::kFixed:
        break;
      case JointType::kRevolute:
      case JointType::kPrismatic:
        q_out[iq] = q_out[iq] + v[iv] * dt;
        break;
      case JointType::kSpherical: {
        const Quat r = readQuat(q_out, iq) * expQuat(v.segment<3>(iv) * dt);
        writeQuat(q_out, iq, r.normalized());
        break;
      }
      case JointType::kFree: {
        const Quat r0 = readQuat(q_out, iq + 3);
        const Vec3 w = v.segment<3>(iv + 3) * dt;
        const Vec3 dp = r0 * (leftJacobianSo3(w) * (v.segment<3>(iv) * dt));
        q_out.segment<3>(iq) += dp;
        writeQuat(q_out, iq + 3, (r0 * expQuat(w)).normalized());
        break;
      }
    }
  }
}

void difference(const Model& model, const ConfigVector& q0, const ConfigVector& q1,
                TangentVector& v_out) noexcept {
  v_out.setZero(model.nv);
  for (std::size_t i = 1; i < model.nbodies; ++i) {
    const int iq = model.idx_q[i];
    const int iv = model.idx_v[i];
    switch (model.joint_type[i]) {
      case JointType::kFixed:
        break;
      case JointType::kRevolute:
      case JointType::kPrismatic:
        v_out[iv] = q1[iq] - q0[iq];
        break;
      case JointType::kSpherical:
        v_out.segment<3>(iv) = logQuat(readQuat(q0, iq).conjugate() * readQuat(q1, iq));
        break;
      case JointType::kFree: {
        const Quat r0 = readQuat(q0, iq + 3);
        const Quat r1 = readQuat(q1, iq + 3);
        const Vec3 w = logQuat(r0.conjugate() * r1);
        const Vec3 dp = r0.conjugate() * (q1.segment<3>(iq) - q0.segment<3>(iq));
        v_out.segment<3>(iv) = leftJacobianInverseSo3(w) * dp;
        v_out.segment<3>(iv + 3) = w;
        break;
      }
    }
  }
}

void normalizeConfiguration(const Model& model, ConfigVector& q) noexcept {
  for (std::size_t i = 1; i < model.nbodies; ++i) {
    const int iq = model.idx_q[i];
    if (model.joint_type[i] == JointType::kSpherical) writeQuat(q, iq, readQuat(q, iq));
    if (model.joint_type[i] == JointType::kFree) writeQuat(q, iq + 3, readQuat(q, iq + 3));
  }
}

void computeGeneralizedGravity(const Model& model, Data& data, const ConfigVector& q,
                               TangentVector& G) noexcept {
  forwardKinematics(model, data, q);
  G.setZero(model.nv);
  const std::size_t n = model.nbodies;
  for (std::size_t i = 0; i < n; ++i) {
    data.sub_mass[i] = model.inertial[i].mass_kg;
    data.sub_mc[i] = model.inertial[i].mass_kg * data.com_w[i];
  }
  // subtree sums, leaves first (parent[i] < i)
  for (std::size_t i = n; i-- > 1;) {
    data.sub_mass[model.parent[i]] += data.sub_mass[i];
    data.sub_mc[model.parent[i]] += data.sub_mc[i];
  }
  const Vec3& g = model.gravity_m_s2;
  for (std::size_t j = 1; j < n; ++j) {
    const int iv = model.idx_v[j];
    const Se3& M = data.oMi[j];
    const Vec3 force = data.sub_mass[j] * g;                                 // on the subtree
    const Vec3 moment = (data.sub_mc[j] - data.sub_mass[j] * M.p).cross(g);  // about the joint
    // G = −(generalised gravity force) = −(column of the joint)ᵀ [force; moment]
    switch (model.joint_type[j]) {
      case JointType::kFixed:
        break;
      case JointType::kRevolute:
        G[iv] = -(M.R * model.axis[j]).dot(moment);
        break;
      case JointType::kPrismatic:
        G[iv] = -(M.R * model.axis[j]).dot(force);
        break;
      case JointType::kSpherical:
        G.segment<3>(iv) = -(M.R.transpose() * moment);
        break;
      case JointType::kFree:
        G.segment<3>(iv) = -(M.R.transpose() * force);
        G.segment<3>(iv + 3) = -(M.R.transpose() * moment);
        break;
    }
  }
}

double gravityPotential(const Model& model, const Data& data) noexcept {
  double V = 0.0;
  for (std::size_t i = 1; i < model.nbodies; ++i) {
    V -= model.inertial[i].mass_kg * model.gravity_m_s2.dot(data.com_w[i]);
  }
  return V;
}

}  // namespace hc::sim
