# Cross toolchain for an ARM64 real-time host (Raspberry Pi 5, Jetson class) from
# Debian's cross compiler (g++-aarch64-linux-gnu). Binaries run here under
# qemu-user, so ctest works unchanged on the build machine.
#
#   cmake --preset aarch64 && cmake --build --preset aarch64 && ctest --preset aarch64
#
# Tune for a specific core with HC_AARCH64_CPU, e.g. -DHC_AARCH64_CPU=cortex-a76
# (Raspberry Pi 5) or cortex-a78ae (Jetson Orin). Default: generic armv8-a.
#
# Two places hold the target's files:
#  - /usr/aarch64-linux-gnu: the cross libc and libstdc++ (libc6-dev-arm64-cross,
#    pulled in by g++-aarch64-linux-gnu);
#  - Debian's multiarch tree, /usr/lib/aarch64-linux-gnu: the :arm64 library
#    packages toolchain/setup.sh installs (libtinyxml2-dev:arm64, libccd-dev:arm64)
#    after `dpkg --add-architecture arm64`. Their headers are in /usr/include,
#    shared with the native packages; Eigen and nlohmann-json are header-only
#    and found where the native build finds them (/usr/share).

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(HC_CROSS_TRIPLE aarch64-linux-gnu)
find_program(CMAKE_C_COMPILER ${HC_CROSS_TRIPLE}-gcc REQUIRED)
find_program(CMAKE_CXX_COMPILER ${HC_CROSS_TRIPLE}-g++ REQUIRED)

set(HC_CROSS_SYSROOT /usr/${HC_CROSS_TRIPLE})
set(HC_CROSS_MULTIARCH_LIBDIR /usr/lib/${HC_CROSS_TRIPLE})

# find_package/find_library look under both roots, in the lib/aarch64-linux-gnu
# subdirectories (CMAKE_LIBRARY_ARCHITECTURE): the native packages' files in
# lib/x86_64-linux-gnu are never searched, so an amd64 library cannot be found
# by mistake (it would fail at link time with "file in wrong format").
set(CMAKE_LIBRARY_ARCHITECTURE ${HC_CROSS_TRIPLE})
set(CMAKE_FIND_ROOT_PATH ${HC_CROSS_SYSROOT} /)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# libccd-dev:arm64 (2.1-2) exports its target with a link dependency on
# /usr/lib/aarch64-linux-gnu/libm.so, a file of libc6-dev:arm64, whose install
# would upgrade a dozen native packages to the arm64 versions (krb5, openssl,
# e2fsprogs, linux-libc-dev: multiarch packages must have equal versions). The
# shim in aarch64/ccd loads Debian's config and links the cross libc's libm instead.
set(ccd_DIR ${CMAKE_CURRENT_LIST_DIR}/aarch64/ccd CACHE PATH
    "libccd's CMake package for the cross build (a shim over Debian's libccd-dev:arm64)")

# pkg-config, should a find module use it: the target's .pc files only.
find_program(HC_CROSS_PKG_CONFIG NAMES ${HC_CROSS_TRIPLE}-pkg-config)
if(HC_CROSS_PKG_CONFIG)
  set(PKG_CONFIG_EXECUTABLE ${HC_CROSS_PKG_CONFIG} CACHE FILEPATH "pkg-config for the target")
else()
  set(ENV{PKG_CONFIG_LIBDIR} "${HC_CROSS_MULTIARCH_LIBDIR}/pkgconfig:/usr/share/pkgconfig")
  set(ENV{PKG_CONFIG_PATH} "")
endif()

set(HC_AARCH64_CPU "" CACHE STRING "-mcpu for the target (empty: generic armv8-a)")
if(HC_AARCH64_CPU)
  set(CMAKE_C_FLAGS_INIT "-mcpu=${HC_AARCH64_CPU}")
  set(CMAKE_CXX_FLAGS_INIT "-mcpu=${HC_AARCH64_CPU}")
endif()

# Run target binaries (tests, gtest discovery) under qemu-user. -L makes the
# dynamic loader come from the cross tree; the multiarch libraries
# (libtinyxml2.so.9, libccd.so.2) are not there, so the loader finds them in
# /lib/aarch64-linux-gnu (through /etc/ld.so.cache), which qemu opens outside the
# prefix, where the prefix has no such path. LD_LIBRARY_PATH keeps libc,
# libm, libstdc++ and libgcc_s those of the cross tree too: the :arm64 packages
# bring libc6:arm64, whose /etc/ld.so.conf.d entry would otherwise hand the cross
# loader (2.36-8cross1) the multiarch libc.so.6 (2.36-9+deb12u*), and with that
# mismatched pair every fork() hangs in the child (gtest's death tests ran into
# their 300 s timeout).
find_program(HC_QEMU_AARCH64 qemu-aarch64)
if(HC_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${HC_QEMU_AARCH64} -L ${HC_CROSS_SYSROOT}
                                    -E LD_LIBRARY_PATH=${HC_CROSS_SYSROOT}/lib)
endif()
