# hc-dds: echo the loop's DDS topics, publish control-point targets (a person at a
# terminal, or a test). Only with Cyclone DDS (hal/dds defines hc::dds).
add_executable(hc-dds main.cpp)
target_link_libraries(hc-dds PRIVATE hc::dds hc_dds_types hc_warnings)
install(TARGETS hc-dds RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
