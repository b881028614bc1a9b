# A user's project: finds the installed library and links hc::rt and hc::sim.
cmake_minimum_required(VERSION 3.25)
project(hc_consumer LANGUAGES CXX)
find_package(haptic_coupling 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE hc::rt hc::sim)
