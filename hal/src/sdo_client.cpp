#include "hc/hal/sdo_client.hpp"

#include <time.h>

#include <cstdio>
#include <utility>

#include "hc/hal/canopen.hpp"
#include "hc/rt/clock.hpp"

namespace hc::hal {

using namespace canopen;

std::string objectName(std::uint16_t index, std::uint8_t sub) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04X:%02X", index, sub);
  return b;
}

namespace {
std::string hex32(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%08X", v);
  return b;
}
void sleepNs(std::int64_t ns) {
  timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  ::nanosleep(&ts, nullptr);
}
}  // namespace

SdoClient::SdoClient(CanTransport& bus, SdoClientConfig config, std::function<void()> pump,
                     std::function<void(const CanFrame&)> other, std::function<std::int64_t()> now)
    : bus_(bus),
      config_(config),
      pump_(std::move(pump)),
      other_(std::move(other)),
      now_(now ? std::move(now) : std::function<std::int64_t()>([] { return monotonicNs(); })) {}

Expected<CanFrame> SdoClient::transact(const CanFrame& request, std::uint8_t node,
                                       std::uint16_t index, std::uint8_t sub, const char* what) {
  last_abort_ = 0;
  const std::string obj =
      "node " + std::to_string(node) + ": SDO " + what + " " + objectName(index, sub);
  if (bus_.send(std::span<const CanFrame>(&request, 1)) != 1) {
    return fail(StatusCode::kUnavailable,
                obj + ": the request could not be sent (bus " + busStateName(bus_.state()) + ")");
  }
  ++requests_;
  const std::int64_t deadline = now_() + config_.timeout_ns;
  std::array<CanFrame, 16> batch;
  while (true) {
    if (pump_) pump_();
    const std::size_t n = bus_.receive(batch);
    for (std::size_t i = 0; i < n; ++i) {
      const CanFrame& f = batch[i];
      if (!f.error && !f.extended && f.id == kSdoTxBase + node && f.len == 8) {
        if (f.data[0] == 0x80) {
          const std::uint32_t code =
              static_cast<std::uint32_t>(f.data[4] | f.data[5] << 8 | f.data[6] << 16 |
                                         static_cast<std::uint32_t>(f.data[7]) << 24);
          last_abort_ = code;
          return fail(StatusCode::kInvalidArgument,
                      obj + ": aborted by the drive: " + hex32(code) + " " + sdoAbortName(code));
        }
        return f;
      }
      if (other_) other_(f);
    }
    if (n == 0) {
      if (now_() > deadline) {
        return fail(StatusCode::kTimeout,
                    obj + ": no response within " + std::to_string(config_.timeout_ns / 1'000'000) +
                        " ms (is the drive powered, on this bus, with node id " +
                        std::to_string(node) + "?)");
      }
      if (!pump_) sleepNs(config_.poll_ns);
    }
  }
}

Expected<void> SdoClient::download(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                   std::span<const std::uint8_t> data) {
  if (data.empty()) {
    return fail(StatusCode::kInvalidArgument, "node " + std::to_string(node) + ": SDO write " +
                                                  objectName(index, sub) + ": no data");
  }
  auto bad = [&](const std::string& why) {
    return fail(StatusCode::kInvalidArgument, "node " + std::to_string(node) + ": SDO write " +
                                                  objectName(index, sub) + ": " + why);
  };
  if (data.size() <= 4) {
    auto r = transact(sdoExpeditedDownload(node, index, sub, data.data(), data.size()), node, index,
                      sub, "write");
    if (!r) return fail(r.error());
    if (r->data[0] != 0x60) return bad("unexpected response command " + std::to_string(r->data[0]));
    return {};
  }
  auto r = transact(
      sdoInitiateSegmentedDownload(node, index, sub, static_cast<std::uint32_t>(data.size())), node,
      index, sub, "write");
  if (!r) return fail(r.error());
  if (r->data[0] != 0x60) return bad("the drive did not accept a segmented download");
  bool toggle = false;
  for (std::size_t off = 0; off < data.size(); off += 7) {
    const std::size_t len = std::min<std::size_t>(7, data.size() - off);
    const bool last = off + len == data.size();
    auto s = transact(sdoDownloadSegment(node, toggle, data.data() + off, len, last), node, index,
                      sub, "write");
    if (!s) return fail(s.error());
    const std::uint8_t want = static_cast<std::uint8_t>(0x20 | (toggle ? 0x10 : 0x00));
    if ((s->data[0] & 0xF0) != want) return bad("segment response out of step (toggle bit)");
    toggle = !toggle;
  }
  return {};
}

Expected<std::vector<std::uint8_t>> SdoClient::upload(std::uint8_t node, std::uint16_t index,
                                                      std::uint8_t sub) {
  auto bad = [&](const std::string& why) {
    return fail(StatusCode::kInvalidArgument, "node " + std::to_string(node) + ": SDO read " +
                                                  objectName(index, sub) + ": " + why);
  };
  auto r = transact(sdoInitiateUpload(node, index, sub), node, index, sub, "read");
  if (!r) return fail(r.error());
  const std::uint8_t cmd = r->data[0];
  if ((cmd & 0xE0) != 0x40) return bad("unexpected response command " + std::to_string(cmd));
  if (cmd & 0x02) {  // expedited
    const std::size_t n = (cmd & 0x01) ? 4 - ((cmd >> 2) & 0x03) : 4;
    return std::vector<std::uint8_t>(r->data.begin() + 4, r->data.begin() + 4 + n);
  }
  // segmented
  std::size_t size = 0;
  if (cmd & 0x01) {
    size = static_cast<std::size_t>(r->data[4] | r->data[5] << 8 | r->data[6] << 16 |
                                    static_cast<std::uint32_t>(r->data[7]) << 24);
  }
  std::vector<std::uint8_t> out;
  bool toggle = false;
  for (int seg = 0; seg < 1 << 16; ++seg) {
    auto s = transact(sdoUploadSegmentRequest(node, toggle), node, index, sub, "read");
    if (!s) return fail(s.error());
    const std::uint8_t c = s->data[0];
    if ((c & 0xE0) != 0x00) return bad("unexpected segment command " + std::to_string(c));
    if (((c & 0x10) != 0) != toggle) return bad("segment out of step (toggle bit)");
    const std::size_t n = 7 - ((c >> 1) & 0x07);
    out.insert(out.end(), s->data.begin() + 1, s->data.begin() + 1 + n);
    if (c & 0x01) {
      if (size != 0 && out.size() != size) {
        return bad("the drive announced " + std::to_string(size) + " bytes and sent " +
                   std::to_string(out.size()));
      }
      return out;
    }
    toggle = !toggle;
  }
  return bad("more than 65536 segments");
}

namespace {
template <class T>
std::array<std::uint8_t, sizeof(T)> le(T v) {
  std::array<std::uint8_t, sizeof(T)> b{};
  for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = static_cast<std::uint8_t>(v >> (8 * i));
  return b;
}
}  // namespace

Expected<void> SdoClient::writeU8(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                  std::uint8_t v) {
  return download(node, index, sub, le(v));
}
Expected<void> SdoClient::writeU16(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                   std::uint16_t v) {
  return download(node, index, sub, le(v));
}
Expected<void> SdoClient::writeU32(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                   std::uint32_t v) {
  return download(node, index, sub, le(v));
}

Expected<std::uint32_t> SdoClient::readU32(std::uint8_t node, std::uint16_t index,
                                           std::uint8_t sub) {
  auto r = upload(node, index, sub);
  if (!r) return fail(r.error());
  if (r->empty() || r->size() > 4) {
    return fail(StatusCode::kInvalidArgument,
                "node " + std::to_string(node) + ": SDO read " + objectName(index, sub) + ": " +
                    std::to_string(r->size()) + " bytes, expected 1 to 4");
  }
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < r->size(); ++i) v |= static_cast<std::uint32_t>((*r)[i]) << (8 * i);
  return v;
}

Expected<std::string> SdoClient::readString(std::uint8_t node, std::uint16_t index,
                                            std::uint8_t sub) {
  auto r = upload(node, index, sub);
  if (!r) return fail(r.error());
  std::string s(r->begin(), r->end());
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

}  // namespace hc::hal
