#include "hc/coupling/dds_link.hpp"

#include <cstring>
#include <string>

namespace hc::coupling {

bool BridgeTargetSource::pollTarget(TargetSample& out) noexcept {
  dds::TargetSample t;
  if (!bridge_.pollTarget(t)) return false;
  out.point = t.point < dds::kMaxPoints && t.point < kMaxControlPoints
                  ? static_cast<std::uint16_t>(t.point)
                  : kUnknownPoint;
  out.stamp_ns = t.stamp_ns;
  out.position_m = t.position;
  out.orientation_xyzw = t.orientation;
  return true;
}

void fillBridgeConfig(dds::BridgeConfig& cfg, const sim::Model& manikin,
                      const hal::HapticDevice& device, const TargetGateConfig* gate) {
  cfg.manikin_joints.clear();
  for (std::size_t j = 1; j < manikin.nbodies && cfg.manikin_joints.size() < dds::kMaxJoints; ++j) {
    const sim::JointType t = manikin.joint_type[j];
    if (t == sim::JointType::kRevolute || t == sim::JointType::kPrismatic) {
      cfg.manikin_joints.push_back(manikin.joint_names[j]);
    }
  }
  cfg.exo_joints.clear();
  for (std::size_t i = 0; i < device.jointCount() && i < dds::kMaxJoints; ++i) {
    cfg.exo_joints.emplace_back(device.jointName(i));
  }
  cfg.points.clear();
  if (gate != nullptr) {
    for (const TargetPointLimits& p : gate->points) cfg.points.push_back(p.name);
  }
}

Expected<std::unique_ptr<DdsStatePublisher>> DdsStatePublisher::create(
    dds::Bridge& bridge, const sim::Model& manikin, const hal::HapticDevice& device) {
  std::unique_ptr<DdsStatePublisher> p(new DdsStatePublisher(bridge));
  const dds::BridgeConfig& c = bridge.config();
  if (c.manikin_joints.size() > dds::kMaxJoints || c.exo_joints.size() > dds::kMaxJoints) {
    return fail(StatusCode::kInvalidArgument, "dds state: more than kMaxJoints joints");
  }
  for (std::size_t i = 0; i < c.manikin_joints.size(); ++i) {
    const auto j = manikin.findJoint(c.manikin_joints[i]);
    if (!j) {
      return fail(StatusCode::kInvalidArgument,
                  "dds state: the manikin has no joint '" + c.manikin_joints[i] + "'");
    }
    p->manikin_q_[i] = manikin.idx_q[*j];
  }
  for (std::size_t i = 0; i < c.exo_joints.size(); ++i) {
    bool found = false;
    for (std::size_t d = 0; d < device.jointCount(); ++d) {
      if (device.jointName(d) == c.exo_joints[i]) {
        p->exo_j_[i] = d;
        found = true;
      }
    }
    if (!found) {
      return fail(StatusCode::kInvalidArgument,
                  "dds state: the device has no joint '" + c.exo_joints[i] + "'");
    }
  }
  p->manikin_n_ = c.manikin_joints.size();
  p->exo_n_ = c.exo_joints.size();
  p->device_ = &device;
  return p;
}

bool DdsStatePublisher::publish(const CouplingLoop& loop) noexcept {
  dds::StateSample& s = sample_;
  const CouplingState& st = loop.state();
  s.stamp_ns = 0;  // the bridge stamps it (CLOCK_REALTIME) when it writes
  s.has_manikin = loop.hasManikin() && manikin_n_ > 0;
  s.has_exo = exo_n_ > 0;
  s.has_wrench = loop.hasManikin();
  s.has_telemetry = true;
  if (s.has_manikin) {
    const sim::ConfigVector& q = loop.manikinConfiguration();
    for (std::size_t i = 0; i < manikin_n_; ++i) {
      s.manikin.position[i] = q[manikin_q_[i]];
      s.manikin.velocity[i] = 0.0;
      s.manikin.effort[i] = 0.0;
    }
  }
  for (std::size_t i = 0; i < exo_n_; ++i) {
    const hal::DeviceJointState& j = device_->joint(exo_j_[i]);
    s.exo.position[i] = j.position_rad;
    s.exo.velocity[i] = j.velocity_rad_s;
    s.exo.effort[i] = st.command.torque_nm[exo_j_[i]];
  }
  for (int k = 0; k < 3; ++k) {
    s.hand_force[k] = st.haptic_wrench[k];
    s.hand_torque[k] = st.haptic_wrench[3 + k];
  }
  dds::Telemetry& t = s.telemetry;
  const DeadlineMonitorData& m = loop.monitor();
  t.cycles = st.cycles;
  t.cycle_p50_ns = m.cycle_hist.percentileNs(0.5);
  t.cycle_p99_ns = m.cycle_hist.percentileNs(0.99);
  t.cycle_max_ns = m.cycle_hist.maxNs();
  t.overruns = m.cycle_overruns;
  t.energy_manikin_j = st.observer_j;
  t.energy_device_j = st.device_port_j;
  double guides_j = 0.0;
  if (const guides::GuideData* gd = loop.guideData(); gd != nullptr) {
    for (std::size_t g = 0; g < loop.guideModel()->size(); ++g) {
      guides_j += gd->state[g].ledger.operator_port_j;
    }
  }
  t.energy_guides_j = guides_j;
  t.fault_bits = static_cast<std::uint32_t>(st.faults.bits());
  t.safe_state = loop.inSafeState();
  t.safe_reason.fill('\0');
  if (t.safe_state) {
    const char* why = loopFaultName(st.fault);
    std::strncpy(t.safe_reason.data(), why, t.safe_reason.size() - 1);
  }
  t.refused.fill(0);
  t.target_timeouts = 0;
  if (const TargetGate* g = loop.targetGate(); g != nullptr) {
    const TargetCounters& c = g->total();
    using R = dds::Refusal;
    using V = TargetVerdict;
    const auto put = [&t](R r, std::uint64_t n) { t.refused[static_cast<std::size_t>(r)] += n; };
    put(R::kNonFinite, c.of(V::kRefusedNonFinite));
    put(R::kRotation, c.of(V::kRefusedQuaternion));
    put(R::kWorkspace, c.of(V::kRefusedWorkspace));
    put(R::kJump, c.of(V::kRefusedJump));
    put(R::kRate, c.of(V::kRefusedRate));
    put(R::kStale, c.of(V::kRefusedStale));
    put(R::kStale, c.of(V::kRefusedFuture));
    put(R::kUnknownPoint, c.of(V::kRefusedUnknownPoint));
    t.target_timeouts = c.timeouts;
  }
  return bridge_.publishState(s);
}

void DdsStatePublisher::afterCycle(const CycleInfo& /*info*/, const CouplingLoop& loop,
                                   void* user) noexcept {
  (void)static_cast<DdsStatePublisher*>(user)->publish(loop);
}

}  // namespace hc::coupling
