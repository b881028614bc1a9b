#pragma once
/// CANopen (CiA 301) pieces the master needs, as pure encode/decode functions
/// over CanFrame: COB-IDs, NMT, SYNC, heartbeat, EMCY, SDO (expedited and
/// segmented frames), and PDOs encoded/decoded from mapping tables. All RT-safe
/// (noexcept, no allocation). Facts: ../shared/notes/canopen.md.

#include <array>
#include <cstdint>
#include <optional>

#include "hc/hal/can.hpp"
#include "hc/rt/fixed_vector.hpp"

namespace hc::hal::canopen {

// ---- COB-IDs (11-bit), node ids 1..127 -------------------------------------
inline constexpr std::uint32_t kNmtId = 0x000;
inline constexpr std::uint32_t kSyncId = 0x080;
inline constexpr std::uint32_t kEmcyBase = 0x080;
inline constexpr std::uint32_t kTpdoBase[4] = {0x180, 0x280, 0x380, 0x480};
inline constexpr std::uint32_t kRpdoBase[4] = {0x200, 0x300, 0x400, 0x500};
inline constexpr std::uint32_t kSdoTxBase = 0x580;  ///< server → client (responses)
inline constexpr std::uint32_t kSdoRxBase = 0x600;  ///< client → server (requests)
inline constexpr std::uint32_t kHeartbeatBase = 0x700;

constexpr bool validNodeId(unsigned id) noexcept { return id >= 1 && id <= 127; }

// ---- NMT ----------------------------------------------------------------------
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};
/// NMT states as a heartbeat reports them.
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
  kUnknown = 0xFF,  ///< nothing heard yet
};
const char* nmtStateName(NmtState s) noexcept;

/// NMT command to `node` (0 = all nodes).
CanFrame nmtFrame(NmtCommand cmd, std::uint8_t node) noexcept;
CanFrame syncFrame() noexcept;
/// A heartbeat (0x700 + node, 1 byte: the NMT state). The exo driver produces its
/// own from the cycle, as the NMT master: heartbeatFrame(master_node_id, kOperational).
CanFrame heartbeatFrame(std::uint8_t node, NmtState state) noexcept;
/// The node and state of a heartbeat / boot-up frame; nullopt if it is none.
struct Heartbeat {
  std::uint8_t node = 0;
  NmtState state = NmtState::kUnknown;
};
std::optional<Heartbeat> parseHeartbeat(const CanFrame& f) noexcept;

// ---- EMCY ---------------------------------------------------------------------
struct Emergency {
  std::uint8_t node = 0;
  std::uint16_t error_code = 0;     ///< 0x0000 = error reset / no error
  std::uint8_t error_register = 0;  ///< object 0x1001
  std::array<std::uint8_t, 5> manufacturer{};
};
CanFrame emcyFrame(const Emergency& e) noexcept;
/// An EMCY frame (0x081..0x0FF, 8 bytes); nullopt otherwise (SYNC 0x080 is not).
std::optional<Emergency> parseEmcy(const CanFrame& f) noexcept;
/// "generic error", "current", "voltage", "temperature", "device hardware",
/// "device software", "additional modules", "monitoring", "communication",
/// "protocol error", "external error", "additional functions", "device specific"
/// from the high byte (CiA 301 table 21). Static string.
const char* emcyClassName(std::uint16_t error_code) noexcept;

// ---- SDO ----------------------------------------------------------------------
/// SDO abort codes the master names in its messages (any code is reported).
const char* sdoAbortName(std::uint32_t code) noexcept;

/// Requests (client → server, COB-ID 0x600 + node).
CanFrame sdoExpeditedDownload(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                              const std::uint8_t* data, std::size_t len) noexcept;  // len 1..4
CanFrame sdoInitiateSegmentedDownload(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                      std::uint32_t size) noexcept;
CanFrame sdoDownloadSegment(std::uint8_t node, bool toggle, const std::uint8_t* data,
                            std::size_t len, bool last) noexcept;  // len 1..7
CanFrame sdoInitiateUpload(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept;
CanFrame sdoUploadSegmentRequest(std::uint8_t node, bool toggle) noexcept;
CanFrame sdoAbort(std::uint32_t cob_id, std::uint16_t index, std::uint8_t sub,
                  std::uint32_t code) noexcept;

/// A decoded SDO frame (either direction): command specifier byte 0 and fields.
struct SdoFrame {
  std::uint8_t node = 0;
  bool request = false;  ///< 0x600 + node (else 0x580 + node)
  std::uint8_t cmd = 0;  ///< byte 0
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::array<std::uint8_t, 8> raw{};
};
std::optional<SdoFrame> parseSdo(const CanFrame& f) noexcept;

// ---- PDOs ---------------------------------------------------------------------
inline constexpr std::size_t kMaxPdoEntries = 8;

/// One mapped object: index, sub-index, length in bits (8, 16 or 32), as in a
/// mapping entry of 0x1600+n / 0x1A00+n (index << 16 | sub << 8 | bits).
struct PdoEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t bits = 0;
  constexpr std::uint32_t mappingValue() const noexcept {
    return static_cast<std::uint32_t>(index) << 16 | static_cast<std::uint32_t>(sub) << 8 | bits;
  }
};

/// A PDO: its COB-ID and mapped objects, packed little-endian in order.
struct PdoMapping {
  std::uint32_t cob_id = 0;
  FixedVector<PdoEntry, kMaxPdoEntries> entries;
  std::size_t bytes() const noexcept;
};

/// A process image: object values by (index, sub), what PDOs are encoded from
/// and decoded into. Values are held as raw words of the object's width (a
/// 16-bit object's upper bits are 0); the typed accessors read them signed. Bounded (kMaxObjects),
/// RT-safe lookups.
class ProcessImage {
 public:
  static constexpr std::size_t kMaxObjects = 32;
  /// Declares an object (setup). Returns false if full or already there.
  [[nodiscard]] bool declare(std::uint16_t index, std::uint8_t sub) noexcept;
  bool has(std::uint16_t index, std::uint8_t sub) const noexcept;
  std::uint32_t raw(std::uint16_t index, std::uint8_t sub) const noexcept;
  void setRaw(std::uint16_t index, std::uint8_t sub, std::uint32_t v) noexcept;
  std::int32_t i32(std::uint16_t index, std::uint8_t sub = 0) const noexcept {
    return static_cast<std::int32_t>(raw(index, sub));
  }
  std::int16_t i16(std::uint16_t index, std::uint8_t sub = 0) const noexcept {
    return static_cast<std::int16_t>(raw(index, sub) & 0xFFFF);
  }
  std::uint16_t u16(std::uint16_t index, std::uint8_t sub = 0) const noexcept {
    return static_cast<std::uint16_t>(raw(index, sub) & 0xFFFF);
  }

 private:
  struct Slot {
    std::uint16_t index;
    std::uint8_t sub;
    std::uint32_t value;
  };
  FixedVector<Slot, kMaxObjects> slots_;
};

/// Encodes the mapped objects of `image` into a frame with the PDO's COB-ID.
/// Objects the image lacks encode as 0. RT-safe.
CanFrame encodePdo(const PdoMapping& m, const ProcessImage& image) noexcept;
/// Decodes a frame of the PDO's length into `image` (objects it lacks are
/// skipped); false if the length does not match the mapping. RT-safe.
bool decodePdo(const PdoMapping& m, const CanFrame& f, ProcessImage& image) noexcept;

// ---- the CiA 402 cyclic synchronous torque mapping used by the exoskeleton ----
inline constexpr std::uint16_t kControlword = 0x6040;
inline constexpr std::uint16_t kStatusword = 0x6041;
inline constexpr std::uint16_t kModesOfOperation = 0x6060;
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;
inline constexpr std::uint16_t kPositionActual = 0x6064;
inline constexpr std::uint16_t kVelocityActual = 0x606C;
inline constexpr std::uint16_t kTargetTorque = 0x6071;
inline constexpr std::uint16_t kRatedTorque = 0x6076;
inline constexpr std::uint16_t kTorqueActual = 0x6077;
/// Position encoder resolution (CiA 402): sub 1 encoder increments, sub 2 motor revolutions (u32).
inline constexpr std::uint16_t kEncoderResolution = 0x608F;
/// Gear ratio (CiA 402): sub 1 motor revolutions, sub 2 shaft revolutions (u32).
inline constexpr std::uint16_t kGearRatio = 0x6091;
inline constexpr std::uint16_t kDeviceType = 0x1000;
inline constexpr std::uint16_t kErrorRegister = 0x1001;
inline constexpr std::uint16_t kIdentity = 0x1018;
inline constexpr std::uint16_t kHeartbeatProducerTime = 0x1017;
/// Consumer heartbeat time (CiA 301 1016h): ARRAY of UNSIGNED32, sub0 the number
/// of entries; each entry bits 23..16 the monitored node id, bits 15..0 the
/// consumer time [ms], bits 31..24 reserved (0). Time 0 or node 0/>127: unused.
inline constexpr std::uint16_t kConsumerHeartbeatTime = 0x1016;
/// Error behaviour (CiA 301 1029h, V4.2.0 §7.5.2.32), sub1 communication error:
/// 0 operational → pre-operational (the default), 1 no change, 2 → stopped.
inline constexpr std::uint16_t kErrorBehavior = 0x1029;
/// Abort connection option code (CiA 402 6007h, INTEGER16): what a drive does on
/// a communication error (heartbeat or life guarding event, bus-off, leaving
/// NMT operational); see CommErrorReaction.
inline constexpr std::uint16_t kAbortConnectionOption = 0x6007;
/// EMCY error code "life guard error or heartbeat error" (CiA 301): a drive's
/// heartbeat consumer expired.
inline constexpr std::uint16_t kEmcyHeartbeatError = 0x8130;

/// The 0x1016 entry that watches `node` with `time_ms`.
constexpr std::uint32_t consumerHeartbeatEntry(std::uint8_t node, std::uint16_t time_ms) noexcept {
  return static_cast<std::uint32_t>(node) << 16 | time_ms;
}

/// CiA 402 abort connection option codes (6007h) this library uses; other values
/// (negative: manufacturer specific) exist.
enum class CommErrorReaction : std::int16_t {
  kNoAction = 0,
  kFaultSignal = 1,     ///< the drive goes to fault (needs a fault reset)
  kDisableVoltage = 2,  ///< power off at once: switch on disabled
  kQuickStop = 3,       ///< quick stop (torque 0), then switch on disabled
};
/// "no_action", "fault_signal", "disable_voltage", "quick_stop" (static).
const char* commErrorReactionName(CommErrorReaction r) noexcept;
/// The reaction named so (the names above); nullopt for another name.
std::optional<CommErrorReaction> parseCommErrorReaction(const char* name) noexcept;
inline constexpr std::int8_t kModeCyclicSyncTorque = 10;
inline constexpr std::uint32_t kDeviceTypeCia402Servo = 0x00020192;

/// RPDO1: controlword (16) + target torque (16) = 4 bytes on 0x200 + node.
PdoMapping defaultRpdo1(std::uint8_t node) noexcept;
/// TPDO1: statusword (16) + position actual (32) = 6 bytes on 0x180 + node.
PdoMapping defaultTpdo1(std::uint8_t node) noexcept;
/// TPDO2: velocity actual (32) + torque actual (16) = 6 bytes on 0x280 + node.
PdoMapping defaultTpdo2(std::uint8_t node) noexcept;

}  // namespace hc::hal::canopen
