#pragma once
/// Recording and bit-exact replay of a loop's inputs.
///
/// Everything the cycle reads from outside goes through two seams: the CAN
/// transports (frames received, bus states) and the loop's clock. A Recorder
/// takes, in the order they happen, every clock reading, every receive() batch,
/// every bus-state read, and every send() batch with what the transport accepted
/// (the outputs, kept to check a replay against). RecordingTransport and
/// RecordingClock put it on those seams. The cycle pushes records into an SPSC
/// ring (RT-safe, no allocation, no I/O); a writer thread drains it to the file.
/// A ring that overflows is counted and makes close() fail: a recording with a
/// hole is never passed off as complete.
///
/// Replay reads the file back and serves the same seams: its clock returns the
/// recorded readings in order, its transports return the recorded batches and
/// compare every frame sent with the recorded one (id, flags, length, payload).
/// The code under replay is the same code, so it must call the seams in the same
/// order: the first call that differs (another kind, another port, another
/// frame) is a divergence, counted with its record index. A replay with no
/// divergence that consumed every record reproduced the outputs bit for bit.
///
/// File: "HCREC01\n", a u32 header length and the header text (what the run was,
/// e.g. the program's options as JSON), then fixed 96-byte records (little endian).
///
/// Setup: Recorder::open / close, Replay::load. RT-safe: the Recorder's record
/// calls, the transports' and clocks' calls.

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "hc/coupling/loop.hpp"
#include "hc/hal/can.hpp"
#include "hc/rt/expected.hpp"
#include "hc/rt/spsc_ring.hpp"

namespace hc::coupling {

enum class RecordKind : std::uint8_t {
  kClock = 1,    ///< value = the reading [ns]
  kRxBatch = 2,  ///< a receive() call on `port`: count frames follow (kRxFrame)
  kRxFrame = 3,
  kTxBatch = 4,  ///< a send() call on `port`: count frames follow, value = accepted
  kTxFrame = 5,
  kState = 6,  ///< a state() read on `port`: value = the BusState
};

struct Record {
  RecordKind kind = RecordKind::kClock;
  std::uint8_t port = 0;
  std::uint16_t count = 0;
  std::int64_t value = 0;
  hal::CanFrame frame;
};

class Recorder {
 public:
  static constexpr std::size_t kRingRecords = std::size_t{1} << 16;
  static constexpr std::size_t kRecordBytes = 96;

  /// Creates `path` (truncates), writes the header, starts the writer thread. Setup.
  static Expected<std::unique_ptr<Recorder>> open(const std::string& path,
                                                  const std::string& header);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // ---- the cycle's side (one producer thread; RT-safe) ----
  std::int64_t clock(std::int64_t t_ns) noexcept;  ///< records the reading, returns it
  void rx(std::uint8_t port, std::span<const hal::CanFrame> frames) noexcept;
  void tx(std::uint8_t port, std::span<const hal::CanFrame> frames, std::size_t accepted) noexcept;
  void state(std::uint8_t port, hal::BusState s) noexcept;

  /// Records lost to a full ring (the recording is then incomplete).
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  std::uint64_t pushed() const noexcept { return pushed_; }

  /// Drains the ring, stops the writer, closes the file. Fails if a record was
  /// dropped or a write failed, naming the file. Setup.
  Expected<void> close();

 private:
  Recorder() = default;
  void push(const Record& r) noexcept;
  void writerLoop();

  std::string path_;
  std::FILE* file_ = nullptr;
  std::unique_ptr<SpscRing<Record, kRingRecords>> ring_;
  std::thread writer_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<bool> write_failed_{false};
  std::uint64_t pushed_ = 0;
  bool closed_ = false;
};

/// A transport that records what passes through it (inner must outlive it).
class RecordingTransport final : public hal::CanTransport {
 public:
  RecordingTransport(hal::CanTransport& inner, Recorder& recorder, std::uint8_t port) noexcept
      : inner_(inner), rec_(recorder), port_(port) {}
  std::size_t receive(std::span<hal::CanFrame> out) noexcept override;
  std::size_t send(std::span<const hal::CanFrame> frames) noexcept override;
  hal::BusState state() const noexcept override;
  const hal::CanStats& stats() const noexcept override { return inner_.stats(); }
  bool fdCapable() const noexcept override { return inner_.fdCapable(); }

 private:
  hal::CanTransport& inner_;
  Recorder& rec_;
  std::uint8_t port_;
};

/// A clock that records every reading of `inner` (sleeping is not an input).
class RecordingClock {
 public:
  RecordingClock(LoopClock inner, Recorder& recorder) noexcept : inner_(inner), rec_(&recorder) {}
  LoopClock clock() noexcept;  ///< valid while this object lives

 private:
  LoopClock inner_;
  Recorder* rec_;
};

class Replay {
 public:
  static constexpr std::size_t kMaxPorts = 8;
  /// Reads the whole file (setup); an error names the file and what is wrong.
  static Expected<std::unique_ptr<Replay>> load(const std::string& path);
  ~Replay();
  Replay(const Replay&) = delete;
  Replay& operator=(const Replay&) = delete;

  const std::string& header() const noexcept { return header_; }
  /// The recorded clock: readings in order. RT-safe.
  LoopClock clock() noexcept;
  /// The recorded transport of `port` (< kMaxPorts). Setup.
  hal::CanTransport& transport(std::uint8_t port) noexcept;

  std::size_t records() const noexcept { return records_.size(); }
  std::size_t consumed() const noexcept { return next_; }
  /// Calls that differed from the recording (0 for a bit-exact replay).
  std::uint64_t divergences() const noexcept { return divergences_; }
  /// The record index of the first divergence, and what it was. Setup side.
  std::size_t firstDivergence() const noexcept { return first_divergence_; }
  const char* firstDivergenceWhat() const noexcept { return first_what_; }
  /// Every record consumed and no divergence.
  bool exact() const noexcept { return divergences_ == 0 && next_ == records_.size(); }
  /// The records, in the order they were taken. Setup side.
  std::span<const Record> all() const noexcept { return records_; }

 private:
  class Port;
  friend class Port;
  Replay() = default;
  const Record* expect(RecordKind kind, std::uint8_t port, const char* what) noexcept;
  void diverge(const char* what) noexcept;

  std::string header_;
  std::vector<Record> records_;
  std::size_t next_ = 0;
  std::uint64_t divergences_ = 0;
  std::size_t first_divergence_ = 0;
  const char* first_what_ = "";
  std::int64_t last_clock_ = 0;
  std::vector<std::unique_ptr<Port>> ports_;
};

/// What writeCandumpLog wrote.
struct CandumpSummary {
  std::uint64_t received = 0;      ///< frames received (data and remote)
  std::uint64_t sent = 0;          ///< frames sent (those the transport accepted)
  std::uint64_t error_frames = 0;  ///< error frames received: not written (see below)
};

/// Writes the bus traffic of a recording as a candump log (can-utils'
/// `candump -l` format, which canplayer and log2asc read): one line a frame,
/// "(seconds.micros) IFACE ID#DATA" ("R" for a remote frame, 8 hex digits for a
/// 29-bit id, "ID##F" + data for CAN FD with F the BRS/ESI flags). A frame
/// received is stamped with its receive time, a frame sent with the clock
/// reading before its send() — both the loop's clock (CLOCK_MONOTONIC on a real
/// run, the virtual clock with --virtual-time), not wall time. Only the frames a
/// send() accepted are written: the others never reached the bus. Error frames
/// are counted, not written (their payload is the controller's, not ours).
/// port_names[p] names port p (the bus's interface, e.g. "can0"); a port
/// without a name is written "port<p>". Setup (allocates, does I/O); an error
/// names the file.
Expected<CandumpSummary> writeCandumpLog(std::span<const Record> records,
                                         std::span<const std::string> port_names,
                                         const std::string& path);

}  // namespace hc::coupling
