# hc_app_common: small helpers shared by the hc-* programs (not RT code).
add_library(hc_app_common STATIC src/args.cpp src/file.cpp src/gnuplot.cpp src/process.cpp
                                 src/text.cpp)
target_include_directories(hc_app_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(hc_app_common PUBLIC cxx_std_20)
target_link_libraries(hc_app_common PUBLIC hc::rt PRIVATE hc_warnings)
