#pragma once
/// AllocGuard: counts, per thread, every heap allocation and release made while
/// a guard is alive: malloc / calloc / realloc / aligned allocations / free, and
/// every operator new / delete (all overloads). Test support only.
///
/// How: in a normal build this object file replaces malloc & co. (forwarding to
/// glibc's __libc_* functions) and the global operator new/delete; under ASan or
/// TSan, whose runtimes own the allocator, it installs the sanitizer malloc/free
/// hooks instead, which see every allocation but cannot tell malloc from new, so
/// there only `allocations()` and `frees` are filled in (`kPerKindCounts` says which).
/// With EIGEN_RUNTIME_NO_MALLOC the guard also forbids Eigen's heap use for its scope.
///
///   hc::test::AllocGuard g;
///   cycle();                        // the code under test
///   EXPECT_EQ(g.allocations(), 0u);

#include <cstdint>

namespace hc::test {

struct AllocCounts {
  std::uint64_t malloc = 0;     ///< malloc, calloc, aligned_alloc, posix_memalign, memalign, valloc
  std::uint64_t calloc = 0;     ///< calloc alone (also counted in malloc)
  std::uint64_t realloc = 0;    ///< realloc and reallocarray
  std::uint64_t free = 0;       ///< free (non-null)
  std::uint64_t news = 0;       ///< every operator new / new[]
  std::uint64_t deletes = 0;    ///< every operator delete / delete[] (non-null)
  std::uint64_t any_alloc = 0;  ///< all of the above allocations (the only one under sanitizers)

  std::uint64_t allocations() const noexcept { return any_alloc; }
};

/// True where malloc/new are counted apart (no sanitizer).
extern const bool kPerKindCounts;

class AllocGuard {
 public:
  AllocGuard() noexcept;
  ~AllocGuard();
  AllocGuard(const AllocGuard&) = delete;
  AllocGuard& operator=(const AllocGuard&) = delete;

  /// Counts on this thread since the guard was created.
  AllocCounts counts() const noexcept;
  std::uint64_t allocations() const noexcept { return counts().allocations(); }
  std::uint64_t frees() const noexcept { return counts().free + counts().deletes; }

 private:
  AllocCounts start_;
  bool eigen_was_allowed_ = true;
};

/// The calling thread's running totals (for code that wants to diff by hand).
AllocCounts threadAllocCounts() noexcept;

}  // namespace hc::test
