// The wire format against an independent encoder: a tiny hand-written CDR writer
// (OMG CDR / XCDR1 rules: little endian, each primitive aligned to its own size
// counted from the start of the body after the 4-byte encapsulation header,
// strings as uint32 length including the NUL then the bytes and the NUL, sequences
// as uint32 count then the elements) encodes the ROS 2 messages from their .msg
// definitions alone; the bytes a plain reader receives as serialized data must be
// the same. And the other way: hand-encoded PoseStamped bytes injected as raw CDR
// are decoded by the bridge into the right target.
#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "dds_test_env.hpp"
#include "geometry_msgs/msg/PoseStamped.h"
#include "hc/dds/bridge.hpp"
#include "sensor_msgs/msg/JointState.h"

namespace {

using hc::dds::test::countingQos;
using hc::dds::test::loopbackDomain;
using hc::dds::test::waitFor;

/// The independent encoder: XCDR1, little endian, with the encapsulation header.
class HandCdr {
 public:
  /// max_align 8: XCDR1 (the rule under test); 4: XCDR2's rule, the baseline.
  explicit HandCdr(std::size_t max_align = 8) : max_align_(max_align) {
    out_ = {0x00, 0x01, 0x00, 0x00};  // CDR_LE, options 0
  }
  void align(std::size_t n) {
    while ((out_.size() - 4) % n != 0) out_.push_back(0);
  }
  template <class T>
  void raw(T v) {
    align(sizeof(T) < max_align_ ? sizeof(T) : max_align_);
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));  // this host is little endian (checked below)
    out_.insert(out_.end(), b, b + sizeof(T));
  }
  void i32(std::int32_t v) { raw(v); }
  void u32(std::uint32_t v) { raw(v); }
  void f64(double v) { raw(v); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size() + 1));
    out_.insert(out_.end(), s.begin(), s.end());
    out_.push_back(0);
  }
  void header(std::int32_t sec, std::uint32_t nsec, const std::string& frame) {
    i32(sec);
    u32(nsec);
    str(frame);
  }
  const std::vector<unsigned char>& bytes() const { return out_; }

 private:
  std::size_t max_align_;
  std::vector<unsigned char> out_;
};

bool littleEndian() {
  const std::uint16_t one = 1;
  unsigned char b[2];
  std::memcpy(b, &one, 2);
  return b[0] == 1;
}

std::vector<unsigned char> serialized(ddsi_serdata* sd) {
  std::vector<unsigned char> v(ddsi_serdata_size(sd));
  ddsi_serdata_to_ser(sd, 0, v.size(), v.data());
  return v;
}

/// Received bytes vs expected: same header kind and body; the writer may pad the
/// body to a multiple of 4 with zeros, and then says so in the options' low 2 bits.
void expectSameCdr(const std::vector<unsigned char>& got, const std::vector<unsigned char>& want) {
  ASSERT_GE(got.size(), want.size());
  EXPECT_EQ(got[0], 0x00);
  EXPECT_EQ(got[1], 0x01);  // CDR_LE (XCDR1), not XCDR2 (0x07 / 0x09)
  const std::size_t pad = got.size() - want.size();
  EXPECT_LT(pad, 4u);
  EXPECT_EQ(static_cast<std::size_t>(got[3] & 0x3), pad);
  for (std::size_t i = want.size(); i < got.size(); ++i) EXPECT_EQ(got[i], 0) << "pad byte " << i;
  std::vector<unsigned char> g(got.begin() + 4, got.begin() + static_cast<long>(want.size()));
  std::vector<unsigned char> w(want.begin() + 4, want.end());
  EXPECT_EQ(g, w);
}

std::string uniqueNs(const char* test) { return std::string("wire_") + test; }

TEST(DdsWire, JointStateBytesFromTheBridgeMatchAHandEncoder) {
  ASSERT_TRUE(littleEndian());
  hc::dds::BridgeConfig cfg;
  cfg.domain_id = loopbackDomain();
  cfg.ns = uniqueNs("joint_state");
  cfg.manikin_joints = {"hip", "knee_left", "a"};  // name lengths 3, 9, 1: padding after each
  cfg.joint_frame = "base";
  cfg.state_qos = {true, true, 16};
  auto bridge = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(bridge) << bridge.error().message;

  hc::dds::StateSample s;
  s.stamp_ns = 1'700'000'123LL * 1'000'000'000 + 456'789'012;
  s.has_manikin = true;
  const double pos[3] = {0.5, -1.25, 3.0e-7}, vel[3] = {1.0, 2.0, -3.5},
               eff[3] = {10.0, 0.0, -7.75};
  for (int i = 0; i < 3; ++i) {
    s.manikin.position[static_cast<std::size_t>(i)] = pos[i];
    s.manikin.velocity[static_cast<std::size_t>(i)] = vel[i];
    s.manikin.effort[static_cast<std::size_t>(i)] = eff[i];
  }
  ASSERT_TRUE((*bridge)->publishState(s));

  const dds_entity_t pp = dds_create_participant(cfg.domain_id, nullptr, nullptr);
  ASSERT_GT(pp, 0);
  const dds_entity_t topic = dds_create_topic(pp, &sensor_msgs_msg_dds__JointState__desc,
                                              (*bridge)->topicManikin().c_str(), nullptr, nullptr);
  ASSERT_GT(topic, 0);
  dds_qos_t* q = countingQos();
  const dds_entity_t reader = dds_create_reader(pp, topic, q, nullptr);
  dds_delete_qos(q);
  ASSERT_GT(reader, 0);

  ddsi_serdata* sd = nullptr;
  dds_sample_info_t info;
  ASSERT_TRUE(waitFor([&] { return dds_takecdr(reader, &sd, 1, &info, 0) == 1; }));
  const std::vector<unsigned char> got = serialized(sd);
  ddsi_serdata_unref(sd);

  auto encode = [&](HandCdr& h) {
    h.header(1'700'000'123, 456'789'012, "base");
    h.u32(3);
    for (const char* n : {"hip", "knee_left", "a"}) h.str(n);
    for (const double* arr : {pos, vel, eff}) {
      h.u32(3);
      for (int i = 0; i < 3; ++i) h.f64(arr[i]);
    }
  };
  HandCdr h;
  encode(h);
  expectSameCdr(got, h.bytes());
  // baseline: with XCDR2's 4-byte alignment of doubles the first position would sit
  // at body offset 60 instead of 64, and the bytes would not match what was received
  HandCdr xcdr2(4);
  encode(xcdr2);
  EXPECT_NE(got.size(), xcdr2.bytes().size());
  EXPECT_NE(std::vector<unsigned char>(got.begin() + 4, got.begin() + 72),
            std::vector<unsigned char>(xcdr2.bytes().begin() + 4, xcdr2.bytes().begin() + 72));
  dds_delete(pp);
}

TEST(DdsWire, PoseStampedBytesMatchAHandEncoderAndTheBridgeDecodesHandBytes) {
  ASSERT_TRUE(littleEndian());
  hc::dds::BridgeConfig cfg;
  cfg.domain_id = loopbackDomain();
  cfg.ns = uniqueNs("pose");
  cfg.points = {"wrist"};
  cfg.target_qos = {true, true, 16};
  auto bridge = hc::dds::Bridge::create(cfg);
  ASSERT_TRUE(bridge) << bridge.error().message;

  const dds_entity_t pp = dds_create_participant(cfg.domain_id, nullptr, nullptr);
  ASSERT_GT(pp, 0);
  const dds_entity_t topic = dds_create_topic(pp, &geometry_msgs_msg_dds__PoseStamped__desc,
                                              (*bridge)->topicTarget(0).c_str(), nullptr, nullptr);
  ASSERT_GT(topic, 0);
  dds_qos_t* q = countingQos();
  const dds_entity_t writer = dds_create_writer(pp, topic, q, nullptr);
  const dds_entity_t reader = dds_create_reader(pp, topic, q, nullptr);
  dds_delete_qos(q);
  ASSERT_GT(writer, 0);
  ASSERT_GT(reader, 0);

  // 1. a PoseStamped written through the C API, received as bytes
  geometry_msgs_msg_dds__PoseStamped_ m{};
  m.header.stamp.sec = 42;
  m.header.stamp.nanosec = 7;
  m.header.frame_id = const_cast<char*>("world");
  m.pose.position = {0.1, -0.2, 0.3};
  m.pose.orientation = {0.0, 0.0, 0.6, 0.8};
  ASSERT_EQ(dds_write(writer, &m), DDS_RETCODE_OK);
  ddsi_serdata* sd = nullptr;
  dds_sample_info_t info;
  ASSERT_TRUE(waitFor([&] { return dds_takecdr(reader, &sd, 1, &info, 0) == 1; }));
  const std::vector<unsigned char> got = serialized(sd);

  HandCdr h;
  h.header(42, 7, "world");  // body 17 bytes: the Point's doubles start at 24
  for (double v : {0.1, -0.2, 0.3, 0.0, 0.0, 0.6, 0.8}) h.f64(v);
  expectSameCdr(got, h.bytes());

  // 2. hand-encoded bytes of another pose, written as raw CDR: the bridge decodes them
  HandCdr h2;
  h2.header(1000, 999'999'999, "mocap");
  for (double v : {1.5, 2.5, -3.5, 0.5, -0.5, 0.5, 0.5}) h2.f64(v);
  std::vector<unsigned char> bytes = h2.bytes();
  ddsrt_iovec_t iov;
  iov.iov_base = bytes.data();
  iov.iov_len = static_cast<ddsrt_iov_len_t>(bytes.size());
  ddsi_serdata* raw = ddsi_serdata_from_ser_iov(sd->type, SDK_DATA, 1, &iov, bytes.size());
  ddsi_serdata_unref(sd);
  ASSERT_NE(raw, nullptr);
  ASSERT_EQ(dds_writecdr(writer, raw), DDS_RETCODE_OK);  // takes over the reference

  // the bridge sees the C API sample first, then the hand-encoded one
  std::vector<hc::dds::TargetSample> seen;
  ASSERT_TRUE(waitFor([&] {
    hc::dds::TargetSample t;
    while ((*bridge)->pollTarget(t)) seen.push_back(t);
    return seen.size() >= 2;
  }));
  ASSERT_EQ(seen.size(), 2u);
  const hc::dds::TargetSample& t = seen[1];
  EXPECT_EQ(t.point, 0u);
  EXPECT_EQ(t.stamp_ns, 1000LL * 1'000'000'000 + 999'999'999);
  EXPECT_STREQ(t.frame_id.data(), "mocap");
  const double want[7] = {1.5, 2.5, -3.5, 0.5, -0.5, 0.5, 0.5};
  for (int i = 0; i < 3; ++i) EXPECT_EQ(t.position[static_cast<std::size_t>(i)], want[i]);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(t.orientation[static_cast<std::size_t>(i)], want[3 + i]);
  EXPECT_EQ(seen[0].stamp_ns, 42LL * 1'000'000'000 + 7);
  dds_delete(pp);
}

TEST(DdsWire, TypeNamesAreRos2s) {
  EXPECT_STREQ(sensor_msgs_msg_dds__JointState__desc.m_typename,
               "sensor_msgs::msg::dds_::JointState_");
  EXPECT_STREQ(geometry_msgs_msg_dds__PoseStamped__desc.m_typename,
               "geometry_msgs::msg::dds_::PoseStamped_");
}

}  // namespace
