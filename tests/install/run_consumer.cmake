# Installs the build tree into a scratch prefix, then configures, builds and runs
# the consumer project against it. Fails on any step.
# Inputs: HC_BUILD_DIR, HC_CONSUMER_SRC, HC_WORK_DIR, HC_GENERATOR, HC_CXX_FLAGS,
# HC_LINKER_FLAGS.
file(REMOVE_RECURSE ${HC_WORK_DIR})
set(prefix ${HC_WORK_DIR}/prefix)

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()

run(${CMAKE_COMMAND} --install ${HC_BUILD_DIR} --prefix ${prefix})
if(NOT EXISTS ${prefix}/lib/cmake/haptic_coupling/haptic_couplingConfig.cmake
   AND NOT EXISTS ${prefix}/lib64/cmake/haptic_coupling/haptic_couplingConfig.cmake)
  message(FATAL_ERROR "no haptic_couplingConfig.cmake under ${prefix}")
endif()
run(${CMAKE_COMMAND} -S ${HC_CONSUMER_SRC} -B ${HC_WORK_DIR}/build -G ${HC_GENERATOR}
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=Release
    # the same instrumentation as the library (sanitizer builds)
    "-DCMAKE_CXX_FLAGS=${HC_CXX_FLAGS}" "-DCMAKE_EXE_LINKER_FLAGS=${HC_LINKER_FLAGS}")
run(${CMAKE_COMMAND} --build ${HC_WORK_DIR}/build)
set(models ${prefix}/share/haptic_coupling/models)
if(NOT EXISTS ${models}/humanoid.urdf)
  message(FATAL_ERROR "the models were not installed to ${models}")
endif()
run(${CMAKE_COMMAND} -E env HC_MODELS_DIR=${models} ${HC_WORK_DIR}/build/consumer)
