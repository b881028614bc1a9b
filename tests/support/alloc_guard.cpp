// Allocation counting for the no-allocation tests. See alloc_guard.hpp.
//
// Linked into each test executable as an object (not from an archive), so the
// replacements below always take effect, whether or not a test uses the guard.

#include "alloc_guard.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <new>

#ifdef EIGEN_RUNTIME_NO_MALLOC
#include <Eigen/Core>
#endif

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define HC_GUARD_SANITIZER_HOOKS 1
#else
#define HC_GUARD_SANITIZER_HOOKS 0
#endif

namespace {
// Plain counters in static TLS: safe to touch from inside malloc.
thread_local hc::test::AllocCounts t_counts;
}  // namespace

namespace hc::test {

const bool kPerKindCounts = HC_GUARD_SANITIZER_HOOKS == 0;

AllocCounts threadAllocCounts() noexcept { return t_counts; }

AllocGuard::AllocGuard() noexcept : start_(t_counts) {
#ifdef EIGEN_RUNTIME_NO_MALLOC
  eigen_was_allowed_ = Eigen::internal::is_malloc_allowed();
  Eigen::internal::set_is_malloc_allowed(false);
#endif
}

AllocGuard::~AllocGuard() {
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(eigen_was_allowed_);
#endif
}

AllocCounts AllocGuard::counts() const noexcept {
  const AllocCounts now = t_counts;
  AllocCounts d;
  d.malloc = now.malloc - start_.malloc;
  d.calloc = now.calloc - start_.calloc;
  d.realloc = now.realloc - start_.realloc;
  d.free = now.free - start_.free;
  d.news = now.news - start_.news;
  d.deletes = now.deletes - start_.deletes;
  d.any_alloc = now.any_alloc - start_.any_alloc;
  return d;
}

}  // namespace hc::test

#if HC_GUARD_SANITIZER_HOOKS

// The sanitizer runtimes own malloc and operator new; they call these hooks on
// every allocation and release, whichever function made it.
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*,
                                                                             std::size_t),
                                                         void (*free_hook)(const volatile void*));

namespace {
void onMalloc(const volatile void* /*p*/, std::size_t /*n*/) {
  ++t_counts.malloc;
  ++t_counts.any_alloc;
}
void onFree(const volatile void* p) {
  if (p != nullptr) ++t_counts.free;
}
const int kHooksInstalled = __sanitizer_install_malloc_and_free_hooks(onMalloc, onFree);
}  // namespace

#else  // replace glibc's malloc family and the global operator new/delete

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) {
  ++t_counts.malloc;
  ++t_counts.any_alloc;
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  ++t_counts.malloc;
  ++t_counts.calloc;
  ++t_counts.any_alloc;
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  ++t_counts.realloc;
  ++t_counts.any_alloc;
  return __libc_realloc(p, n);
}
void* reallocarray(void* p, std::size_t n, std::size_t size) {
  ++t_counts.realloc;
  ++t_counts.any_alloc;
  std::size_t total = 0;
  if (__builtin_mul_overflow(n, size, &total)) {
    errno = ENOMEM;
    return nullptr;
  }
  return __libc_realloc(p, total);
}
void free(void* p) {
  if (p != nullptr) ++t_counts.free;
  __libc_free(p);
}
void* memalign(std::size_t alignment, std::size_t n) {
  ++t_counts.malloc;
  ++t_counts.any_alloc;
  return __libc_memalign(alignment, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) { return memalign(alignment, n); }
int posix_memalign(void** out, std::size_t alignment, std::size_t n) {
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
  void* p = memalign(alignment, n);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
void* valloc(std::size_t n) { return memalign(static_cast<std::size_t>(sysconf(_SC_PAGESIZE)), n); }
void* pvalloc(std::size_t n) {
  const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
  return memalign(page, (n + page - 1) / page * page);
}
}  // extern "C"

namespace {
void* countedNew(std::size_t n) noexcept {
  ++t_counts.news;
  ++t_counts.any_alloc;
  return __libc_malloc(n == 0 ? 1 : n);
}
void* countedNewAligned(std::size_t n, std::align_val_t al) noexcept {
  ++t_counts.news;
  ++t_counts.any_alloc;
  return __libc_memalign(static_cast<std::size_t>(al), n == 0 ? 1 : n);
}
void countedDelete(void* p) noexcept {
  if (p == nullptr) return;
  ++t_counts.deletes;
  __libc_free(p);
}
void* orThrow(void* p) {
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return orThrow(countedNew(n)); }
void* operator new[](std::size_t n) { return orThrow(countedNew(n)); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return countedNew(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return countedNew(n); }
void* operator new(std::size_t n, std::align_val_t al) { return orThrow(countedNewAligned(n, al)); }
void* operator new[](std::size_t n, std::align_val_t al) {
  return orThrow(countedNewAligned(n, al));
}
void* operator new(std::size_t n, std::align_val_t al, const std::nothrow_t&) noexcept {
  return countedNewAligned(n, al);
}
void* operator new[](std::size_t n, std::align_val_t al, const std::nothrow_t&) noexcept {
  return countedNewAligned(n, al);
}
void operator delete(void* p) noexcept { countedDelete(p); }
void operator delete[](void* p) noexcept { countedDelete(p); }
void operator delete(void* p, std::size_t) noexcept { countedDelete(p); }
void operator delete[](void* p, std::size_t) noexcept { countedDelete(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { countedDelete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { countedDelete(p); }
void operator delete(void* p, std::align_val_t) noexcept { countedDelete(p); }
void operator delete[](void* p, std::align_val_t) noexcept { countedDelete(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { countedDelete(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { countedDelete(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  countedDelete(p);
}
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  countedDelete(p);
}

#endif
