# hal/dds: the Cyclone DDS bridge (hc::dds) with ROS 2-compatible types and topics.
# A separate target so the rest of the tree builds without Cyclone DDS: when the
# CMake package CycloneDDS (cyclonedds-dev) or idlc (cyclonedds-tools) is absent,
# hc::dds, its tests and its benchmark are not built.
find_package(CycloneDDS QUIET CONFIG)
if(NOT CycloneDDS_FOUND)
  message(STATUS "Cyclone DDS not found: the DDS bridge (hc::dds) is not built "
                 "(apt-get install cyclonedds-dev cyclonedds-tools)")
  return()
endif()
find_program(HC_IDLC idlc NO_CMAKE_FIND_ROOT_PATH)
if(NOT HC_IDLC)
  message(STATUS "idlc not found: the DDS bridge (hc::dds) is not built "
                 "(apt-get install cyclonedds-tools)")
  return()
endif()

# The ROS 2 message types, as rmw_cyclonedds maps them (module <pkg>::msg::dds_,
# struct <Msg>_, final extensibility, XCDR1), and the loop's telemetry. C types from
# idlc at build time (idlc has no C++ backend here), in a static library.
set(HC_DDS_IDL_DIR ${CMAKE_CURRENT_SOURCE_DIR}/idl)
set(HC_DDS_IDL_FILES
    ${HC_DDS_IDL_DIR}/builtin_interfaces/msg/Time.idl
    ${HC_DDS_IDL_DIR}/std_msgs/msg/Header.idl
    ${HC_DDS_IDL_DIR}/geometry_msgs/msg/Point.idl
    ${HC_DDS_IDL_DIR}/geometry_msgs/msg/Quaternion.idl
    ${HC_DDS_IDL_DIR}/geometry_msgs/msg/Pose.idl
    ${HC_DDS_IDL_DIR}/geometry_msgs/msg/PoseStamped.idl
    ${HC_DDS_IDL_DIR}/geometry_msgs/msg/Vector3.idl
    ${HC_DDS_IDL_DIR}/geometry_msgs/msg/Wrench.idl
    ${HC_DDS_IDL_DIR}/geometry_msgs/msg/WrenchStamped.idl
    ${HC_DDS_IDL_DIR}/sensor_msgs/msg/JointState.idl
    ${HC_DDS_IDL_DIR}/haptic_coupling/msg/LoopTelemetry.idl)
idlc_generate(TARGET hc_dds_idl FILES ${HC_DDS_IDL_FILES} BASE_DIR ${HC_DDS_IDL_DIR}
              INCLUDES ${HC_DDS_IDL_DIR} DEFAULT_EXTENSIBILITY final)
add_library(hc_dds_types STATIC)
target_link_libraries(hc_dds_types PRIVATE hc_dds_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(hc_dds_types PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(hc_dds_types PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The bridge. Not installed (not in the export set): its public header needs only
# hc::rt, but the library links Cyclone DDS, which the installed package does not
# look for yet.
add_library(hc_dds src/bridge.cpp)
add_library(hc::dds ALIAS hc_dds)
target_include_directories(hc_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(hc_dds PUBLIC cxx_std_20)
target_link_libraries(hc_dds PUBLIC hc::rt Threads::Threads PRIVATE hc_dds_types hc_warnings)
set_target_properties(hc_dds PROPERTIES POSITION_INDEPENDENT_CODE ON)
