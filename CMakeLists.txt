cmake_minimum_required(VERSION 3.25)
project(haptic_coupling VERSION 0.1.0 DESCRIPTION "Passive haptic coupling to a virtual manikin"
        LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HC_BUILD_TESTS "Build the unit and integration tests" ON)
option(HC_BUILD_BENCH "Build the Google Benchmark benchmarks" ON)
option(HC_BUILD_APPS "Build the hc-* programs" ON)
option(HC_WITH_LIBCCD "Use libccd (needed by contact/ and the guard's libccd test)" ON)
option(HC_WITH_SIM "Build sim/ (needs Eigen and tinyxml2)" ON)
option(HC_GTEST_FROM_SOURCE "Build GoogleTest from /usr/src/googletest (cross builds)" OFF)

include(GNUInstallDirs)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)

# Warnings are errors, for our own targets only.
add_library(hc_warnings INTERFACE)
target_compile_options(hc_warnings INTERFACE -Wall -Wextra -Wpedantic -Werror -Wshadow
                                             -Wnon-virtual-dtor -Wcast-align)
# g++ 12 at -O3 reports std::string concatenation as overlapping memcpy (GCC bug
# 105329) and Eigen's fixed-size product evaluators as maybe-uninitialized (GCC
# bug 105562 and relatives): false positives inside libstdc++/Eigen. Keep the
# warnings, not as errors.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(hc_warnings INTERFACE -Wno-error=restrict -Wno-error=maybe-uninitialized)
endif()

# hc_add_module(NAME SOURCES ... DEPS ...): library hc_<name>, alias hc::<name>.
function(hc_add_module name)
  cmake_parse_arguments(M "" "" "SOURCES;DEPS" ${ARGN})
  add_library(hc_${name} ${M_SOURCES})
  add_library(hc::${name} ALIAS hc_${name})
  set_target_properties(hc_${name} PROPERTIES EXPORT_NAME ${name} POSITION_INDEPENDENT_CODE ON)
  target_include_directories(hc_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(hc_${name} PUBLIC cxx_std_20)
  target_link_libraries(hc_${name} PUBLIC ${M_DEPS} PRIVATE $<BUILD_INTERFACE:hc_warnings>)
  install(TARGETS hc_${name} EXPORT haptic_coupling-targets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()

find_package(Threads REQUIRED)

# Eigen's own heap check in Debug builds (the debug and asan presets): with
# EIGEN_RUNTIME_NO_MALLOC, an Eigen allocation inside a region that forbids it
# (the tests' AllocGuard) fails an eigen_assert at the allocating line. Defined
# for the whole tree, so in Debug every translation unit that includes Eigen
# (libraries, tests, programs) sees the same inline functions. With NDEBUG the
# check compiles to nothing either way (the tests' support object defines it in
# every configuration; the libraries only in Debug). Installed headers never need it.
add_compile_definitions($<$<CONFIG:Debug>:EIGEN_RUNTIME_NO_MALLOC>)

add_subdirectory(rt)
add_subdirectory(hal)
if(HC_WITH_SIM)
  add_subdirectory(sim)
  add_subdirectory(contact)
  add_subdirectory(control)
  add_subdirectory(guides)
  add_subdirectory(coupling)
endif()

if(HC_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(HC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# find_package(haptic_coupling) for users: hc::rt, ...
include(CMakePackageConfigHelpers)
set(HC_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/haptic_coupling)
install(EXPORT haptic_coupling-targets NAMESPACE hc:: DESTINATION ${HC_CMAKE_DIR})
configure_package_config_file(cmake/haptic_couplingConfig.cmake.in
  ${PROJECT_BINARY_DIR}/haptic_couplingConfig.cmake INSTALL_DESTINATION ${HC_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/haptic_couplingConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/haptic_couplingConfig.cmake
              ${PROJECT_BINARY_DIR}/haptic_couplingConfigVersion.cmake
        DESTINATION ${HC_CMAKE_DIR})
