# The version of Debian's libccd-dev:arm64 (see ccd-config.cmake next to this file).
if(EXISTS /usr/lib/aarch64-linux-gnu/ccd/ccd-config-version.cmake)
  include(/usr/lib/aarch64-linux-gnu/ccd/ccd-config-version.cmake)
else()
  # accepted, so that ccd-config.cmake can say how to install it
  set(PACKAGE_VERSION 0)
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
endif()
