#pragma once
/// FixedVector<T, N>: a vector with inline storage for N elements that never
/// allocates, and FixedVectorBase<T>, its capacity-erased interface (take a
/// `FixedVectorBase<T>&` to accept a FixedVector of any capacity). RT-safe.
///
/// A full vector refuses: push_back/emplace_back return false and leave the
/// vector unchanged; they are [[nodiscard]] so the caller decides (count it,
/// latch a fault) instead of dropping the element silently.

#include <cstddef>
#include <initializer_list>
#include <new>
#include <type_traits>
#include <utility>

namespace hc {

template <class T>
class FixedVectorBase {
 public:
  using value_type = T;
  using size_type = std::size_t;
  using iterator = T*;
  using const_iterator = const T*;

  FixedVectorBase(const FixedVectorBase&) = delete;
  FixedVectorBase& operator=(const FixedVectorBase& other) noexcept(
      std::is_nothrow_copy_constructible_v<T>) {
    if (this != &other) assignFrom(other.begin(), other.end());
    return *this;
  }

  size_type size() const noexcept { return size_; }
  size_type capacity() const noexcept { return capacity_; }
  bool empty() const noexcept { return size_ == 0; }
  bool full() const noexcept { return size_ == capacity_; }

  T* data() noexcept { return data_; }
  const T* data() const noexcept { return data_; }
  T* begin() noexcept { return data_; }
  T* end() noexcept { return data_ + size_; }
  const T* begin() const noexcept { return data_; }
  const T* end() const noexcept { return data_ + size_; }

  /// Unchecked access (like std::vector::operator[]).
  T& operator[](size_type i) noexcept { return data_[i]; }
  const T& operator[](size_type i) const noexcept { return data_[i]; }
  T& front() noexcept { return data_[0]; }
  T& back() noexcept { return data_[size_ - 1]; }
  const T& front() const noexcept { return data_[0]; }
  const T& back() const noexcept { return data_[size_ - 1]; }

  /// Appends a copy; false (and no change) when full.
  [[nodiscard]] bool push_back(const T& v) noexcept(std::is_nothrow_copy_constructible_v<T>) {
    return emplace_back(v);
  }
  [[nodiscard]] bool push_back(T&& v) noexcept(std::is_nothrow_move_constructible_v<T>) {
    return emplace_back(std::move(v));
  }
  template <class... Args>
  [[nodiscard]] bool emplace_back(Args&&... args) noexcept(
      std::is_nothrow_constructible_v<T, Args...>) {
    if (size_ == capacity_) return false;
    ::new (static_cast<void*>(data_ + size_)) T(std::forward<Args>(args)...);
    ++size_;
    return true;
  }

  void pop_back() noexcept {
    if (size_ == 0) return;
    --size_;
    data_[size_].~T();
  }

  void clear() noexcept {
    while (size_ > 0) pop_back();
  }

  /// Removes element i by moving the last one into its place (O(1), order not kept).
  void swapRemove(size_type i) noexcept {
    if (i >= size_) return;
    if (i != size_ - 1) data_[i] = std::move(data_[size_ - 1]);
    pop_back();
  }

  /// Grows with default-constructed elements or shrinks; false if n > capacity.
  [[nodiscard]] bool resize(size_type n) noexcept(std::is_nothrow_default_constructible_v<T>) {
    if (n > capacity_) return false;
    while (size_ > n) pop_back();
    while (size_ < n) {
      ::new (static_cast<void*>(data_ + size_)) T();
      ++size_;
    }
    return true;
  }

 protected:
  FixedVectorBase(T* storage, size_type capacity) noexcept : data_(storage), capacity_(capacity) {}
  ~FixedVectorBase() = default;  // the owner (FixedVector) destroys the elements

  /// Copies [first, last) in, truncating to capacity; returns false if truncated.
  bool assignFrom(const T* first, const T* last) noexcept(std::is_nothrow_copy_constructible_v<T>) {
    clear();
    bool all = true;
    for (; first != last; ++first) {
      if (!emplace_back(*first)) {
        all = false;
        break;
      }
    }
    return all;
  }

 private:
  T* data_;
  size_type size_ = 0;
  size_type capacity_;
};

template <class T, std::size_t N>
class FixedVector : public FixedVectorBase<T> {
  static_assert(N > 0, "FixedVector needs a capacity of at least 1");

 public:
  FixedVector() noexcept : FixedVectorBase<T>(storagePtr(), N) {}
  /// Copies at most N elements of `init` (the rest is dropped: check size()).
  FixedVector(std::initializer_list<T> init) : FixedVectorBase<T>(storagePtr(), N) {
    (void)this->assignFrom(init.begin(), init.end());
  }
  FixedVector(const FixedVector& other) : FixedVectorBase<T>(storagePtr(), N) {
    (void)this->assignFrom(other.begin(), other.end());
  }
  FixedVector& operator=(const FixedVector& other) {
    if (this != &other) (void)this->assignFrom(other.begin(), other.end());
    return *this;
  }
  ~FixedVector() { this->clear(); }

  static constexpr std::size_t kCapacity = N;

  /// The capacity-erased interface.
  FixedVectorBase<T>& view() noexcept { return *this; }
  const FixedVectorBase<T>& view() const noexcept { return *this; }

 private:
  T* storagePtr() noexcept { return reinterpret_cast<T*>(storage_); }
  alignas(T) unsigned char storage_[sizeof(T) * N];
};

}  // namespace hc
