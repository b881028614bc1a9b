#pragma once
/// TripleBuffer<T>: hands the latest value from one writer thread to one reader
/// thread. Neither side ever blocks or waits for the other; the reader always
/// sees a complete value (never a torn mix of two writes), and may skip values
/// when the writer is faster. RT-safe on both sides.
///
/// Three slots: the writer owns one (back), the reader owns one (front), and the
/// third (middle) is exchanged atomically together with a "fresh" bit.

#include <array>
#include <atomic>
#include <cstdint>
#include <type_traits>

#include "hc/rt/spsc_ring.hpp"  // kCacheLine

namespace hc {

template <class T>
class TripleBuffer {
  static_assert(std::is_nothrow_default_constructible_v<T>);
  static_assert(std::is_nothrow_copy_assignable_v<T>);

 public:
  TripleBuffer() noexcept = default;
  explicit TripleBuffer(const T& initial) noexcept {
    for (auto& s : slots_) s.value = initial;
  }
  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;

  // ---- writer side (one thread) ----

  /// The slot to fill in place; publish() makes it visible.
  T& writeSlot() noexcept { return slots_[back_].value; }

  /// Makes the write slot the latest value; the writer gets a fresh slot.
  void publish() noexcept {
    const std::uint8_t prev =
        middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel);
    back_ = prev & kIndexMask;
  }

  /// Copies v in and publishes it.
  void write(const T& v) noexcept {
    writeSlot() = v;
    publish();
  }

  // ---- reader side (one thread) ----

  /// Takes the latest published value if there is a new one; returns whether it did.
  bool update() noexcept {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    const std::uint8_t prev = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = prev & kIndexMask;
    return true;
  }

  /// The value the reader holds (the latest one as of the last update()).
  const T& read() const noexcept { return slots_[front_].value; }

  /// update() then copy the held value out; returns whether it was new.
  bool readLatest(T& out) noexcept {
    const bool fresh = update();
    out = read();
    return fresh;
  }

 private:
  static constexpr std::uint8_t kIndexMask = 0x3;
  static constexpr std::uint8_t kFresh = 0x4;

  struct alignas(kCacheLine) Slot {
    T value{};
  };

  std::array<Slot, 3> slots_{};
  alignas(kCacheLine) std::atomic<std::uint8_t> middle_{1};
  alignas(kCacheLine) std::uint8_t back_ = 0;   // writer-owned
  alignas(kCacheLine) std::uint8_t front_ = 2;  // reader-owned
};

}  // namespace hc
