find_package(GTest REQUIRED)
include(GoogleTest)

# One test binary, built once; each file is its own translation unit.
add_executable(gameplan_tests
  test_dynamics.cpp
  test_costs_constraints.cpp
  test_weights_potential.cpp
  test_ilqr.cpp
  test_lq.cpp
  test_altro.cpp
  test_certificate.cpp
  test_stationarity.cpp
  test_algames.cpp
  test_game_riccati.cpp
  test_properties.cpp
  test_scenario.cpp
  test_ipopt.cpp
  test_mpc.cpp
  test_decompose.cpp
  test_sparse_kkt.cpp
  test_search.cpp
  test_pair_culling.cpp
  test_sensitivity.cpp
  test_fit.cpp
  test_replay.cpp)

# Counts heap allocations through its own operator new, so it is a binary of its own.
add_executable(gameplan_alloc_tests test_allocations.cpp)
target_link_libraries(gameplan_alloc_tests PRIVATE gameplan GTest::gtest_main)
target_compile_options(gameplan_alloc_tests PRIVATE ${GAMEPLAN_WARNINGS})
target_compile_definitions(gameplan_alloc_tests PRIVATE GAMEPLAN_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
gtest_discover_tests(gameplan_alloc_tests DISCOVERY_TIMEOUT 60)
# test_ipopt.cpp evaluates the library's internal IPOPT transcription.
target_link_libraries(gameplan_tests PRIVATE gameplan GTest::gtest_main PkgConfig::IPOPT)
target_include_directories(gameplan_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(gameplan_tests PRIVATE ${GAMEPLAN_WARNINGS})
target_compile_definitions(gameplan_tests PRIVATE
  GAMEPLAN_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
gtest_discover_tests(gameplan_tests DISCOVERY_TIMEOUT 60)

# The command-line tool on the shipped example files.
add_test(NAME cli COMMAND ${CMAKE_COMMAND}
  -DGAMEPLAN=$<TARGET_FILE:gameplan_cli> -DEXAMPLES=${PROJECT_SOURCE_DIR}/examples
  -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_work -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.cmake)
set_tests_properties(cli PROPERTIES TIMEOUT 900)  # the sanitizer build: 250-360 s

# The documentation against the program: the generated references and every command shown.
if(GAMEPLAN_BUILD_PYTHON)
  add_test(NAME docs COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/docs_test.py ${PROJECT_SOURCE_DIR}
    $<TARGET_FILE:gameplan_cli> ${GAMEPLAN_PYTHON_DIR} ${CMAKE_CURRENT_BINARY_DIR}/docs_work)
  set_tests_properties(docs PROPERTIES TIMEOUT 900)
endif()

# find_package(gameplan) from a user's project: install into a staging prefix, build the
# consumer example against it and run it.
add_test(NAME consumer_find_package COMMAND ${CMAKE_COMMAND}
  -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
  "-DCXX_FLAGS=${CMAKE_CXX_FLAGS}" "-DLINKER_FLAGS=${CMAKE_EXE_LINKER_FLAGS}"
  "-DPYTHON=$<$<BOOL:${GAMEPLAN_BUILD_PYTHON}>:${Python_EXECUTABLE}>" "-DPYTHON_INSTALL_DIR=${GAMEPLAN_PYTHON_INSTALL_DIR}"
  -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_work -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer_test.cmake)
set_tests_properties(consumer_find_package PROPERTIES TIMEOUT 600)

# gameplan bench, solve and verify over 2 MPI ranks report what one process reports (when
# built with MPI).
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  add_test(NAME mpi_ranks COMMAND ${CMAKE_COMMAND}
    -DGAMEPLAN=$<TARGET_FILE:gameplan_cli> -DEXAMPLES=${PROJECT_SOURCE_DIR}/examples
    -DMPIEXEC=${MPIEXEC_EXECUTABLE} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/mpi_work
    -P ${CMAKE_CURRENT_SOURCE_DIR}/mpi_test.cmake)
  set_tests_properties(mpi_ranks PROPERTIES TIMEOUT 600)
endif()

# The Python module with pytest (Debian's python3-pytest), on the shipped examples.
if(GAMEPLAN_BUILD_PYTHON)
  add_test(NAME python COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${GAMEPLAN_PYTHON_DIR};GAMEPLAN_EXAMPLES=${PROJECT_SOURCE_DIR}/examples;GAMEPLAN_CLI=$<TARGET_FILE:gameplan_cli>")
endif()
