#include "controller_internal.hpp"

// The cycle's inputs: targets, checked before they can pull (setTarget; a first
// target again at the next step's q), and the port wrenches.

namespace hc::control {

namespace {

Status refuse(ControllerData& cd, ControllerFault bit, std::int64_t now_ns,
              const char* why) noexcept {
  cd.faults.raise(bit, now_ns);
  ++cd.refused_targets;
  return {StatusCode::kInvalidArgument, why};
}

}  // namespace

// Every bound is tested as !(x <= bound): a NaN that slipped through fails it.
Status setTarget(const ControllerModel& cm, ControllerData& cd, std::size_t point, const Target& t,
                 std::int64_t now_ns) noexcept {
  if (point >= cm.pointCount()) return {StatusCode::kOutOfRange, "no such control point"};
  if (!t.pose.R.allFinite() || !t.pose.p.allFinite() || !t.twist.allFinite()) {
    return refuse(cd, kFaultNonFiniteTarget, now_ns,
                  "target is not finite: the last valid one is held");
  }
  // a zero or scaled matrix has no log (NaN error) or pulls with a wrong one
  const double orthonormality = (t.pose.R.transpose() * t.pose.R - sim::Mat3::Identity()).norm();
  if (!(orthonormality <= cm.rotationTolerance()) || !(t.pose.R.determinant() > 0.0)) {
    return refuse(cd, kFaultTargetNotRotation, now_ns,
                  "target rotation is not orthonormal with det +1: the last valid one is held");
  }
  if (!(t.twist.head<3>().norm() <= cm.maxTargetSpeed()) ||
      !(t.twist.tail<3>().norm() <= cm.maxTargetRate())) {
    return refuse(cd, kFaultTargetTwist, now_ns,
                  "target twist is faster than the configured bound: the last valid one is held");
  }
  if (cd.has_target[point]) {
    const Target& last = cd.target[point];
    const double jump_m = (t.pose.p - last.pose.p).norm();
    const double jump_rad = sim::logSo3(t.pose.R * last.pose.R.transpose()).norm();
    if (!(jump_m <= cm.maxJumpM()) || !(jump_rad <= cm.maxJumpRad())) {
      return refuse(cd, kFaultTargetJump, now_ns,
                    "target jumps beyond the configured bound: the last valid one is held");
    }
  } else {
    cd.first_pending[point] = true;  // checked against the frame at the next step
  }
  cd.target[point] = t;
  cd.has_target[point] = true;
  return Status::ok();
}

void clearTarget(ControllerData& cd, std::size_t point) noexcept {
  if (point < kMaxControlPoints) {
    cd.has_target[point] = false;
    cd.first_pending[point] = false;
  }
}

Status setPortWrench(const ControllerModel& cm, ControllerData& cd, std::size_t port,
                     const Vec6& wrench, std::int64_t now_ns) noexcept {
  if (port >= cm.wrenchPortCount()) return {StatusCode::kOutOfRange, "no such wrench port"};
  if (!wrench.allFinite()) {
    cd.port_wrench[port].setZero();
    cd.faults.raise(kFaultNonFiniteWrench, now_ns);
    ++cd.refused_wrenches;
    return {StatusCode::kInvalidArgument, "port wrench is not finite: the port is set to zero"};
  }
  cd.port_wrench[port] = wrench;
  return Status::ok();
}

namespace detail {

// The first targets set since the last step, against the frames' poses at q (FK
// done): one too far is dropped before it pulls. A frame that is not finite
// (q is not) leaves the check for a step that can make it.
void checkFirstTargets(const sim::Model& model, const ControllerModel& cm, ControllerData& cd,
                       std::int64_t now_ns) noexcept {
  for (std::size_t i = 0; i < cm.pointCount(); ++i) {
    if (!cd.first_pending[i]) continue;
    const Se3 x = sim::framePlacement(model, cd.kin, cm.frame(i));
    if (!x.p.allFinite() || !x.R.allFinite()) continue;
    cd.first_pending[i] = false;
    if (!cd.has_target[i]) continue;
    const Vec6 e = poseError(x, cd.target[i].pose);
    if (!(e.head<3>().norm() <= cm.maxFirstTargetM()) ||
        !(e.tail<3>().norm() <= cm.maxFirstTargetRad())) {
      cd.has_target[i] = false;
      cd.faults.raise(kFaultFirstTargetFar, now_ns);
      ++cd.refused_targets;
    }
  }
}

}  // namespace detail

}  // namespace hc::control
