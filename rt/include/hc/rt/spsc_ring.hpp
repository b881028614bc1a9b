#pragma once
/// SpscRing<T, N>: a wait-free single-producer / single-consumer ring of N slots
/// (N a power of two; all N usable: 64-bit indices run freely and never wrap).
/// RT-safe on both sides: tryPush/tryPop never block, never allocate, and finish
/// in a constant number of steps. Exactly one thread may push and one may pop.
///
/// The producer's and the consumer's indices live on separate cache lines, and
/// each side keeps a cached copy of the other's index, so in steady state a push
/// or a pop touches only its own line.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <new>
#include <type_traits>
#include <utility>

namespace hc {

/// Cache-line size used to keep producer and consumer state apart.
inline constexpr std::size_t kCacheLine = 64;

template <class T, std::size_t N>
class SpscRing {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "SpscRing capacity must be a power of two >= 2");
  static_assert(std::is_nothrow_default_constructible_v<T>, "T must be default-constructible");
  static_assert(std::is_nothrow_copy_assignable_v<T> || std::is_nothrow_move_assignable_v<T>,
                "T must be nothrow assignable");

 public:
  SpscRing() noexcept = default;
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  static constexpr std::size_t capacity() noexcept { return N; }

  /// Producer: copies v in; false if the ring is full (v is not stored).
  [[nodiscard]] bool tryPush(const T& v) noexcept {
    const std::uint64_t head = prod_.head.load(std::memory_order_relaxed);
    if (head - prod_.cached_tail >= N) {
      prod_.cached_tail = cons_.tail.load(std::memory_order_acquire);
      if (head - prod_.cached_tail >= N) return false;
    }
    slots_[head & kMask] = v;
    prod_.head.store(head + 1, std::memory_order_release);
    return true;
  }

  /// Consumer: moves the oldest element into out; false if empty (out untouched).
  [[nodiscard]] bool tryPop(T& out) noexcept {
    const std::uint64_t tail = cons_.tail.load(std::memory_order_relaxed);
    if (tail == cons_.cached_head) {
      cons_.cached_head = prod_.head.load(std::memory_order_acquire);
      if (tail == cons_.cached_head) return false;
    }
    out = std::move(slots_[tail & kMask]);
    cons_.tail.store(tail + 1, std::memory_order_release);
    return true;
  }

  /// Either side: elements currently stored (exact only when the other side is idle).
  std::size_t sizeApprox() const noexcept {
    const std::uint64_t head = prod_.head.load(std::memory_order_acquire);
    const std::uint64_t tail = cons_.tail.load(std::memory_order_acquire);
    return head >= tail ? static_cast<std::size_t>(head - tail) : 0;
  }
  bool emptyApprox() const noexcept { return sizeApprox() == 0; }

 private:
  static constexpr std::uint64_t kMask = N - 1;

  struct alignas(kCacheLine) Producer {
    std::atomic<std::uint64_t> head{0};
    std::uint64_t cached_tail = 0;  // producer's last view of cons_.tail
  };
  struct alignas(kCacheLine) Consumer {
    std::atomic<std::uint64_t> tail{0};
    std::uint64_t cached_head = 0;  // consumer's last view of prod_.head
  };

  Producer prod_;
  Consumer cons_;
  alignas(kCacheLine) std::array<T, N> slots_{};
};

}  // namespace hc
