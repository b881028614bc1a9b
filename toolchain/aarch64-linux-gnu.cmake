# Cross toolchain for an ARM64 real-time host (Raspberry Pi 5, Jetson class) from
# Debian's cross compiler (g++-aarch64-linux-gnu). Binaries run here under
# qemu-user, so ctest works unchanged on the build machine.
#
#   cmake --preset aarch64 && cmake --build --preset aarch64 && ctest --preset aarch64
#
# Tune for a specific core with HC_AARCH64_CPU, e.g. -DHC_AARCH64_CPU=cortex-a76
# (Raspberry Pi 5) or cortex-a78ae (Jetson Orin). Default: generic armv8-a.

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(HC_CROSS_TRIPLE aarch64-linux-gnu)
find_program(CMAKE_C_COMPILER ${HC_CROSS_TRIPLE}-gcc REQUIRED)
find_program(CMAKE_CXX_COMPILER ${HC_CROSS_TRIPLE}-g++ REQUIRED)

# Debian's cross libc and libstdc++ live here.
set(HC_CROSS_SYSROOT /usr/${HC_CROSS_TRIPLE})
set(CMAKE_FIND_ROOT_PATH ${HC_CROSS_SYSROOT})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

set(HC_AARCH64_CPU "" CACHE STRING "-mcpu for the target (empty: generic armv8-a)")
if(HC_AARCH64_CPU)
  set(CMAKE_C_FLAGS_INIT "-mcpu=${HC_AARCH64_CPU}")
  set(CMAKE_CXX_FLAGS_INIT "-mcpu=${HC_AARCH64_CPU}")
endif()

# Run target binaries (tests, gtest discovery) under qemu-user with the cross libc.
find_program(HC_QEMU_AARCH64 qemu-aarch64)
if(HC_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${HC_QEMU_AARCH64} -L ${HC_CROSS_SYSROOT})
endif()
