# Installs gameplan into a staging prefix, then configures, builds and runs examples/consumer
# against it with find_package(gameplan).
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}")
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(LAST_OUTPUT "${out}" PARENT_SCOPE)
endfunction()
run(${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${WORK}/prefix")
# The consumer is compiled the way gameplan was (a sanitizer build needs the same flags).
run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/examples/consumer" -B "${WORK}/build"
    -DCMAKE_PREFIX_PATH=${WORK}/prefix -DCMAKE_BUILD_TYPE=Release
    "-DCMAKE_CXX_FLAGS=${CXX_FLAGS}" "-DCMAKE_EXE_LINKER_FLAGS=${LINKER_FLAGS}")
run(${CMAKE_COMMAND} --build "${WORK}/build")
run("${WORK}/build/consumer")
message(STATUS "${LAST_OUTPUT}")
if(NOT LAST_OUTPUT MATCHES "certified: yes")
  message(FATAL_ERROR "the consumer example did not certify its equilibrium: ${LAST_OUTPUT}")
endif()
# The installed Python package imports and solves from the prefix alone.
if(PYTHON)
  set(ENV{PYTHONPATH} "${WORK}/prefix/${PYTHON_INSTALL_DIR}")
  file(WRITE "${WORK}/installed.py" "import os\nimport gameplan\n"
       "assert gameplan.__file__.startswith('${WORK}/prefix'), gameplan.__file__\n"
       "r = gameplan.solve(gameplan.load('${SOURCE_DIR}/examples/four_unicycles.yaml'))\n"
       "print('python certified:', r.certified)\n")
  run(${PYTHON} "${WORK}/installed.py")
  message(STATUS "${LAST_OUTPUT}")
  if(NOT LAST_OUTPUT MATCHES "python certified: True")
    message(FATAL_ERROR "the installed Python package did not certify the crossing: ${LAST_OUTPUT}")
  endif()
endif()
