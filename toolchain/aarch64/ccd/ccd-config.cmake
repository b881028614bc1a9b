# libccd for the aarch64 cross build (toolchain/aarch64-linux-gnu.cmake sets ccd_DIR
# here): Debian's libccd-dev:arm64 config, with one fix. Its exported target links
# /usr/lib/aarch64-linux-gnu/libm.so, which only libc6-dev:arm64 provides; where
# that file is missing, the target links `m`, the cross libc's libm, instead.
set(_hc_ccd_real_dir /usr/lib/aarch64-linux-gnu/ccd)
if(NOT EXISTS ${_hc_ccd_real_dir}/ccd-config.cmake)
  set(ccd_FOUND FALSE)
  set(ccd_NOT_FOUND_MESSAGE
      "libccd for arm64 is not installed (${_hc_ccd_real_dir}/ccd-config.cmake): run "
      "`bash toolchain/setup.sh` as root (it adds the arm64 architecture and installs "
      "libccd-dev:arm64), or configure with -DHC_WITH_LIBCCD=OFF")
  return()
endif()
include(${_hc_ccd_real_dir}/ccd-config.cmake)

if(TARGET ccd)
  foreach(_hc_ccd_prop INTERFACE_LINK_LIBRARIES IMPORTED_LINK_INTERFACE_LIBRARIES
                       IMPORTED_LINK_INTERFACE_LIBRARIES_NONE)
    get_target_property(_hc_ccd_libs ccd ${_hc_ccd_prop})
    if(_hc_ccd_libs)
      set(_hc_ccd_fixed "")
      foreach(_hc_ccd_lib IN LISTS _hc_ccd_libs)
        if(_hc_ccd_lib MATCHES "/libm\\.so$" AND NOT EXISTS "${_hc_ccd_lib}")
          set(_hc_ccd_lib m)
        endif()
        list(APPEND _hc_ccd_fixed ${_hc_ccd_lib})
      endforeach()
      set_target_properties(ccd PROPERTIES ${_hc_ccd_prop} "${_hc_ccd_fixed}")
    endif()
  endforeach()
endif()
unset(_hc_ccd_real_dir)
unset(_hc_ccd_prop)
unset(_hc_ccd_libs)
unset(_hc_ccd_fixed)
unset(_hc_ccd_lib)
