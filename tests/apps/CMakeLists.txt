# Tests of the hc-* programs: unit tests of their libraries, and integration
# tests that run the built programs. Timing is never asserted.
find_package(nlohmann_json 3 REQUIRED)

if(TARGET hc-bench)
  hc_add_test(hc_bench_tests
    SOURCES hc_bench_test.cpp
    DEPS hc_bench_lib hc_app_common nlohmann_json::nlohmann_json)
  target_compile_definitions(hc_bench_tests PRIVATE HC_BENCH_EXE="$<TARGET_FILE:hc-bench>")
  add_dependencies(hc_bench_tests hc-bench)
endif()

# hc-bench doctor: each item's verdicts on fake /proc, /sys and /dev trees, and the program
if(TARGET hc-bench)
  hc_add_test(hc_doctor_tests
    SOURCES doctor_test.cpp
    DEPS hc_bench_lib hc_app_common nlohmann_json::nlohmann_json)
  target_compile_definitions(hc_doctor_tests PRIVATE HC_BENCH_EXE="$<TARGET_FILE:hc-bench>")
  add_dependencies(hc_doctor_tests hc-bench)
endif()

# hc-model: the fixtures are in data/; the shipped models are read from the source tree.
if(TARGET hc-model)
  hc_add_test(hc_model_tests
    SOURCES hc_model_test.cpp
    DEPS hc_model_lib hc_app_common hc::sim nlohmann_json::nlohmann_json)
  target_compile_definitions(hc_model_tests PRIVATE
    HC_MODEL_EXE="$<TARGET_FILE:hc-model>"
    HC_MODEL_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    HC_SOURCE_MODELS_DIR="${PROJECT_SOURCE_DIR}/sim/models")
  add_dependencies(hc_model_tests hc-model)
endif()

# hc-scenario's scenes: the example scenes are read from the source tree, the models
# from the shipped ones.
if(TARGET hc_scenario_lib)
  hc_add_test(hc_scenario_tests
    SOURCES scene_test.cpp
    DEPS hc_scenario_lib hc_app_common hc::control hc::sim)
  target_compile_definitions(hc_scenario_tests PRIVATE
    HC_SCENARIO_SCENES_DIR="${PROJECT_SOURCE_DIR}/apps/hc_scenario/scenes"
    HC_SOURCE_MODELS_DIR="${PROJECT_SOURCE_DIR}/sim/models")
endif()

# hc-scenario's scenarios and the program itself
if(TARGET hc-scenario)
  hc_add_test(hc_scenario_run_tests
    SOURCES hc_scenario_test.cpp
    DEPS hc_scenario_lib hc_app_common nlohmann_json::nlohmann_json)
  target_compile_definitions(hc_scenario_run_tests PRIVATE
    HC_SCENARIO_EXE="$<TARGET_FILE:hc-scenario>"
    HC_SCENES_DIR="${PROJECT_SOURCE_DIR}/apps/hc_scenario/scenes")
  add_dependencies(hc_scenario_run_tests hc-scenario)
endif()

# Hostile and careless input to every program, as a table (hostile_input_test.cpp);
# HC_HOSTILE_BIN_DIR=<dir> at run time runs it against other binaries (the landed ones).
if(TARGET hc-scenario AND TARGET hc-model AND TARGET hc-bench AND TARGET hc-busload
   AND TARGET hc-couple)
  hc_add_test(hc_hostile_input_tests SOURCES hostile_input_test.cpp DEPS hc_app_common)
  target_compile_definitions(hc_hostile_input_tests PRIVATE
    HC_SCENARIO_EXE="$<TARGET_FILE:hc-scenario>"
    HC_MODEL_EXE="$<TARGET_FILE:hc-model>"
    HC_BENCH_EXE="$<TARGET_FILE:hc-bench>"
    HC_BUSLOAD_EXE="$<TARGET_FILE:hc-busload>"
    HC_COUPLE_EXE="$<TARGET_FILE:hc-couple>")
  add_dependencies(hc_hostile_input_tests hc-scenario hc-model hc-bench hc-busload hc-couple)
endif()

# hc-couple: the coupling loop on the simulated exoskeleton
if(TARGET hc_couple_lib)
  hc_add_test(hc_couple_tests SOURCES hc_couple_test.cpp DEPS hc_couple_lib)
  target_compile_definitions(hc_couple_tests PRIVATE HC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# The device a device file describes, opened (simulated drives, or SocketCAN buses).
if(TARGET hc_app_device)
  hc_add_test(hc_device_open_tests SOURCES device_open_test.cpp DEPS hc_app_device hc::hal)
  target_compile_definitions(hc_device_open_tests PRIVATE HC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# The coupling loop's report helpers (hc/app/loop_report.hpp): the fault log.
if(TARGET hc_app_loop)
  hc_add_test(hc_loop_report_tests SOURCES loop_report_test.cpp DEPS hc_app_loop)
endif()

# The device file (apps/DEVICES.md): the shipped ones in apps/devices/ load, validate
# and build their device; bad files name the file, the line and the field.
if(TARGET hc_app_device)
  hc_add_test(hc_device_file_tests SOURCES device_file_test.cpp DEPS hc_app_device hc::hal)
  target_compile_definitions(hc_device_file_tests PRIVATE
    HC_DEVICES_DIR="${PROJECT_SOURCE_DIR}/apps/devices")
endif()

# The coupling scene (apps/hc_couple/SCENE.md): the shipped one is hc-couple's set-up.
if(TARGET hc_app_scene)
  hc_add_test(hc_couple_scene_tests SOURCES couple_scene_test.cpp DEPS hc_app_scene)
  # its targets: section (coupling::TargetGate's limits)
  target_sources(hc_couple_scene_tests PRIVATE targets_section_test.cpp)
  target_compile_definitions(hc_couple_scene_tests PRIVATE
    HC_COUPLE_SCENES_DIR="${PROJECT_SOURCE_DIR}/apps/hc_couple/scenes")
endif()

# What the programs share from apps/common: CAN arguments, numbers, main()'s helpers.
hc_add_test(hc_app_common_tests SOURCES app_common_test.cpp DEPS hc_app_common)

if(TARGET hc_scenario_lib)
  # issue 13: hc-scenario zwidth against the z-domain analysis
  hc_add_test(hc_zwidth_tests SOURCES zwidth_test.cpp DEPS hc_scenario_lib)
endif()
