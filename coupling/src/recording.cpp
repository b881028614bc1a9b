#include "hc/coupling/recording.hpp"

#include "hc/hal/candump.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstring>

namespace hc::coupling {

namespace {

constexpr char kMagic[8] = {'H', 'C', 'R', 'E', 'C', '0', '1', '\n'};
constexpr std::uint32_t kMaxHeader = 1u << 20;
constexpr std::uint64_t kMaxFileBytes = std::uint64_t{4} << 30;  // 4 GiB

// flags of a frame in its record
constexpr std::uint8_t kFlExtended = 1, kFlRtr = 2, kFlFd = 4, kFlBrs = 8, kFlEsi = 16,
                       kFlError = 32;

template <class T>
void put(std::uint8_t*& p, T v) {
  std::memcpy(p, &v, sizeof v);  // little endian on every target we build for
  p += sizeof v;
}
template <class T>
T get(const std::uint8_t*& p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  p += sizeof v;
  return v;
}

void encode(const Record& r, std::uint8_t* out) {
  std::uint8_t* p = out;
  put<std::uint8_t>(p, static_cast<std::uint8_t>(r.kind));
  put<std::uint8_t>(p, r.port);
  put<std::uint16_t>(p, r.count);
  put<std::uint32_t>(p, 0);
  put<std::int64_t>(p, r.value);
  const hal::CanFrame& f = r.frame;
  put<std::uint32_t>(p, f.id);
  put<std::uint8_t>(p, f.len);
  put<std::uint8_t>(
      p, static_cast<std::uint8_t>((f.extended ? kFlExtended : 0) | (f.rtr ? kFlRtr : 0) |
                                   (f.fd ? kFlFd : 0) | (f.brs ? kFlBrs : 0) |
                                   (f.esi ? kFlEsi : 0) | (f.error ? kFlError : 0)));
  put<std::uint16_t>(p, 0);
  put<std::int64_t>(p, f.t_ns);
  std::memcpy(p, f.data.data(), f.data.size());
}

bool decode(const std::uint8_t* in, Record& r) {
  const std::uint8_t* p = in;
  const auto kind = get<std::uint8_t>(p);
  if (kind < 1 || kind > 6) return false;
  r.kind = static_cast<RecordKind>(kind);
  r.port = get<std::uint8_t>(p);
  r.count = get<std::uint16_t>(p);
  (void)get<std::uint32_t>(p);  // padding
  r.value = get<std::int64_t>(p);
  hal::CanFrame& f = r.frame;
  f.id = get<std::uint32_t>(p);
  f.len = get<std::uint8_t>(p);
  const auto fl = get<std::uint8_t>(p);
  (void)get<std::uint16_t>(p);  // padding
  f.extended = (fl & kFlExtended) != 0;
  f.rtr = (fl & kFlRtr) != 0;
  f.fd = (fl & kFlFd) != 0;
  f.brs = (fl & kFlBrs) != 0;
  f.esi = (fl & kFlEsi) != 0;
  f.error = (fl & kFlError) != 0;
  f.t_ns = get<std::int64_t>(p);
  std::memcpy(f.data.data(), p, f.data.size());
  return f.len <= f.data.size() && r.port < Replay::kMaxPorts;
}
static_assert(4 + 4 + 8 + 4 + 4 + 8 + hal::kCanFdMaxData == Recorder::kRecordBytes);

}  // namespace

// ---- Recorder ----

Expected<std::unique_ptr<Recorder>> Recorder::open(const std::string& path,
                                                   const std::string& header) {
  if (path.empty()) return fail(StatusCode::kInvalidArgument, "recording: an empty file name");
  if (header.size() > kMaxHeader) {
    return fail(StatusCode::kInvalidArgument, "recording: the header is over 1 MiB");
  }
  std::unique_ptr<Recorder> r(new Recorder());
  r->path_ = path;
  r->file_ = std::fopen(path.c_str(), "wb");
  if (r->file_ == nullptr) {
    return fail(StatusCode::kIoError,
                "recording: cannot create " + path + ": " + std::strerror(errno));
  }
  const auto n = static_cast<std::uint32_t>(header.size());
  if (std::fwrite(kMagic, 1, sizeof kMagic, r->file_) != sizeof kMagic ||
      std::fwrite(&n, sizeof n, 1, r->file_) != 1 ||
      std::fwrite(header.data(), 1, header.size(), r->file_) != header.size()) {
    std::fclose(r->file_);
    r->file_ = nullptr;
    return fail(StatusCode::kIoError, "recording: cannot write " + path);
  }
  r->ring_ = std::make_unique<SpscRing<Record, kRingRecords>>();
  Recorder* self = r.get();
  r->writer_ = std::thread([self] { self->writerLoop(); });
  return r;
}

Recorder::~Recorder() {
  if (!closed_) (void)close();  // the destructor cannot report; close() does
}

void Recorder::push(const Record& r) noexcept {
  ++pushed_;
  if (!ring_->tryPush(r)) dropped_.fetch_add(1, std::memory_order_relaxed);
}

std::int64_t Recorder::clock(std::int64_t t_ns) noexcept {
  Record r;
  r.kind = RecordKind::kClock;
  r.value = t_ns;
  push(r);
  return t_ns;
}

void Recorder::rx(std::uint8_t port, std::span<const hal::CanFrame> frames) noexcept {
  Record r;
  r.kind = RecordKind::kRxBatch;
  r.port = port;
  r.count = static_cast<std::uint16_t>(frames.size());
  push(r);
  for (const hal::CanFrame& f : frames) {
    Record x;
    x.kind = RecordKind::kRxFrame;
    x.port = port;
    x.frame = f;
    push(x);
  }
}

void Recorder::tx(std::uint8_t port, std::span<const hal::CanFrame> frames,
                  std::size_t accepted) noexcept {
  Record r;
  r.kind = RecordKind::kTxBatch;
  r.port = port;
  r.count = static_cast<std::uint16_t>(frames.size());
  r.value = static_cast<std::int64_t>(accepted);
  push(r);
  for (const hal::CanFrame& f : frames) {
    Record x;
    x.kind = RecordKind::kTxFrame;
    x.port = port;
    x.frame = f;
    push(x);
  }
}

void Recorder::state(std::uint8_t port, hal::BusState s) noexcept {
  Record r;
  r.kind = RecordKind::kState;
  r.port = port;
  r.value = static_cast<std::int64_t>(s);
  push(r);
}

void Recorder::writerLoop() {
  std::vector<std::uint8_t> buf(kRecordBytes * 1024);
  Record r;
  while (true) {
    std::size_t n = 0;
    while (n < 1024 && ring_->tryPop(r)) encode(r, buf.data() + kRecordBytes * n++);
    if (n > 0 && std::fwrite(buf.data(), kRecordBytes, n, file_) != n) {
      write_failed_.store(true, std::memory_order_relaxed);
    }
    if (n == 0) {
      if (stop_.load(std::memory_order_acquire) && ring_->emptyApprox()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
}

Expected<void> Recorder::close() {
  if (closed_) return {};
  closed_ = true;
  stop_.store(true, std::memory_order_release);
  if (writer_.joinable()) writer_.join();
  const bool flushed = std::fflush(file_) == 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (write_failed_.load() || !flushed || !closed) {
    return fail(StatusCode::kIoError, "recording: writing " + path_ + " failed (disk full?)");
  }
  if (dropped() > 0) {
    return fail(StatusCode::kCapacityExceeded,
                "recording: " + std::to_string(dropped()) + " of " + std::to_string(pushed_) +
                    " records were lost (the writer fell behind): " + path_ +
                    " is incomplete and cannot be replayed");
  }
  return {};
}

// ---- the seams ----

std::size_t RecordingTransport::receive(std::span<hal::CanFrame> out) noexcept {
  const std::size_t n = inner_.receive(out);
  rec_.rx(port_, out.first(n));
  return n;
}

std::size_t RecordingTransport::send(std::span<const hal::CanFrame> frames) noexcept {
  const std::size_t n = inner_.send(frames);
  rec_.tx(port_, frames, n);
  return n;
}

hal::BusState RecordingTransport::state() const noexcept {
  const hal::BusState s = inner_.state();
  rec_.state(port_, s);
  return s;
}

LoopClock RecordingClock::clock() noexcept {
  LoopClock c;
  c.now_fn = [](void* u) noexcept {
    auto* self = static_cast<RecordingClock*>(u);
    return self->rec_->clock(self->inner_.now());
  };
  c.sleep_fn = [](void* u, std::int64_t t) noexcept {
    static_cast<RecordingClock*>(u)->inner_.sleepUntil(t);
  };
  c.user = this;
  return c;
}

// ---- Replay ----

class Replay::Port final : public hal::CanTransport {
 public:
  Port(Replay& r, std::uint8_t port) : r_(r), port_(port) {}

  std::size_t receive(std::span<hal::CanFrame> out) noexcept override {
    const Record* b = r_.expect(RecordKind::kRxBatch, port_, "receive");
    if (b == nullptr) return 0;
    std::size_t n = 0;
    for (std::size_t k = 0; k < b->count; ++k) {
      const Record* f = r_.expect(RecordKind::kRxFrame, port_, "received frame");
      if (f == nullptr) return n;
      if (n < out.size()) {
        out[n++] = f->frame;
      } else {
        r_.diverge("receive into a smaller buffer than recorded");
      }
    }
    return n;
  }
  std::size_t send(std::span<const hal::CanFrame> frames) noexcept override {
    const Record* b = r_.expect(RecordKind::kTxBatch, port_, "send");
    if (b == nullptr) return frames.size();
    if (b->count != frames.size()) r_.diverge("a send of another number of frames");
    for (std::size_t k = 0; k < b->count; ++k) {
      const Record* f = r_.expect(RecordKind::kTxFrame, port_, "sent frame");
      if (f == nullptr) break;
      if (k < frames.size() && !hal::sameFrame(frames[k], f->frame))
        r_.diverge("a frame sent differs");
    }
    return static_cast<std::size_t>(b->value);
  }
  hal::BusState state() const noexcept override {
    const Record* s = r_.expect(RecordKind::kState, port_, "state");
    return s == nullptr ? hal::BusState::kErrorActive : static_cast<hal::BusState>(s->value);
  }
  const hal::CanStats& stats() const noexcept override { return stats_; }
  bool fdCapable() const noexcept override { return true; }

 private:
  Replay& r_;
  std::uint8_t port_;
  hal::CanStats stats_;
};

Replay::~Replay() = default;

hal::CanTransport& Replay::transport(std::uint8_t port) noexcept {
  return *ports_[port < kMaxPorts ? port : 0];
}

void Replay::diverge(const char* what) noexcept {
  if (divergences_++ == 0) {
    first_divergence_ = next_;
    first_what_ = what;
  }
}

const Record* Replay::expect(RecordKind kind, std::uint8_t port, const char* what) noexcept {
  if (next_ >= records_.size()) {
    diverge(what);  // past the end of the recording
    return nullptr;
  }
  const Record& r = records_[next_];
  if (r.kind != kind || r.port != port) {
    diverge(what);
    return nullptr;  // the cursor stays: the replay has left the recorded path
  }
  ++next_;
  return &r;
}

LoopClock Replay::clock() noexcept {
  LoopClock c;
  c.now_fn = [](void* u) noexcept {
    auto* self = static_cast<Replay*>(u);
    const Record* r = self->expect(RecordKind::kClock, 0, "clock reading");
    if (r != nullptr) self->last_clock_ = r->value;
    return self->last_clock_;
  };
  c.sleep_fn = [](void*, std::int64_t) noexcept {};  // time is what was recorded
  c.user = this;
  return c;
}

Expected<std::unique_ptr<Replay>> Replay::load(const std::string& path) {
  auto bad = [&](const std::string& m) {
    return fail(StatusCode::kInvalidArgument, "replay: " + path + ": " + m);
  };
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    return fail(StatusCode::kIoError, "replay: cannot open " + path + ": " + std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode)) return bad("not a regular file");
  if (static_cast<std::uint64_t>(st.st_size) > kMaxFileBytes) return bad("larger than 4 GiB");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) {
    return fail(StatusCode::kIoError, "replay: cannot open " + path + ": " + std::strerror(errno));
  }
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> guard(f, &std::fclose);
  char magic[8];
  std::uint32_t n = 0;
  if (std::fread(magic, 1, 8, f) != 8 || std::memcmp(magic, kMagic, 8) != 0) {
    return bad("not a recording (no HCREC01 header)");
  }
  if (std::fread(&n, sizeof n, 1, f) != 1 || n > kMaxHeader) return bad("a broken header");
  std::unique_ptr<Replay> r(new Replay());
  r->header_.resize(n);
  if (n > 0 && std::fread(r->header_.data(), 1, n, f) != n) return bad("a truncated header");
  const std::uint64_t body = static_cast<std::uint64_t>(st.st_size) - 12 - n;
  if (body % Recorder::kRecordBytes != 0) {
    return bad("truncated: " + std::to_string(body % Recorder::kRecordBytes) +
               " bytes after the last whole record");
  }
  r->records_.resize(body / Recorder::kRecordBytes);
  std::array<std::uint8_t, Recorder::kRecordBytes> buf{};
  for (std::size_t i = 0; i < r->records_.size(); ++i) {
    if (std::fread(buf.data(), 1, buf.size(), f) != buf.size()) return bad("a short read");
    if (!decode(buf.data(), r->records_[i])) {
      return bad("record " + std::to_string(i) + " is malformed");
    }
  }
  for (std::uint8_t p = 0; p < kMaxPorts; ++p) {
    r->ports_.push_back(std::make_unique<Port>(*r, p));
  }
  return r;
}

namespace {

// one line in hal's candump format (hal/candump.hpp), the frame at time t_ns
void candumpLine(std::FILE* f, std::int64_t t_ns, const std::string& iface, hal::CanFrame fr) {
  fr.t_ns = t_ns;
  std::array<char, hal::kCandumpMaxLine + 1> line{};
  const std::size_t n = hal::formatCandump(fr, iface, line);
  if (n == 0) return;  // an interface name longer than IFNAMSIZ: never ours
  std::fwrite(line.data(), 1, n, f);
  std::fputc('\n', f);
}

}  // namespace

Expected<CandumpSummary> writeCandumpLog(std::span<const Record> records,
                                         std::span<const std::string> port_names,
                                         const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) {
    return fail(StatusCode::kIoError,
                "candump log: cannot create " + path + ": " + std::strerror(errno));
  }
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> guard(f, &std::fclose);
  auto name = [&](std::uint8_t port) {
    return port < port_names.size() && !port_names[port].empty() ? port_names[port]
                                                                 : "port" + std::to_string(port);
  };
  CandumpSummary sum;
  // frames sent before the first clock reading (a boot) take that first reading
  std::int64_t clock_ns = 0;
  for (const Record& r : records) {
    if (r.kind == RecordKind::kClock) {
      clock_ns = r.value;
      break;
    }
  }
  for (std::size_t i = 0; i < records.size(); ++i) {
    const Record& r = records[i];
    if (r.kind == RecordKind::kClock) {
      clock_ns = r.value;
    } else if (r.kind == RecordKind::kRxBatch || r.kind == RecordKind::kTxBatch) {
      const bool tx = r.kind == RecordKind::kTxBatch;
      const RecordKind each = tx ? RecordKind::kTxFrame : RecordKind::kRxFrame;
      const std::string iface = name(r.port);
      const std::size_t accepted =
          tx ? static_cast<std::size_t>(std::max<std::int64_t>(r.value, 0)) : r.count;
      for (std::size_t k = 0; k < r.count && i + 1 < records.size(); ++k) {
        if (records[i + 1].kind != each) break;  // a batch cut short: take what is there
        const hal::CanFrame& fr = records[++i].frame;
        if (tx && k >= accepted) continue;
        if (!tx && fr.error) {
          ++sum.error_frames;
          continue;
        }
        candumpLine(f, tx || fr.t_ns <= 0 ? clock_ns : fr.t_ns, iface, fr);
        ++(tx ? sum.sent : sum.received);
      }
    }
  }
  if (std::ferror(f) != 0 || std::fflush(f) != 0) {
    return fail(StatusCode::kIoError, "candump log: writing " + path + " failed");
  }
  return sum;
}

}  // namespace hc::coupling
