cmake_minimum_required(VERSION 3.20)
project(gameplan VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GAMEPLAN_BUILD_TESTS "Build the test suite" ON)
option(GAMEPLAN_BUILD_BENCHMARKS "Build the Google Benchmark suite" ON)
option(GAMEPLAN_WITH_MPI "gameplan bench shards its samples over MPI ranks (OpenMPI, if found)" ON)
option(GAMEPLAN_BUILD_PYTHON "Build the Python module gameplan (pybind11-dev, python3-dev, python3-numpy)" ON)
option(GAMEPLAN_BUILD_FUZZERS "Build the libFuzzer targets (clang only; see scripts/fuzz.sh)" OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
find_package(CHOLMOD REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)  # the runtime CHOLMOD runs on (its threads: sparse_kkt.cpp)

set(GAMEPLAN_WARNINGS -Wall -Wextra -Wpedantic)

# Instruction set: with AVX2 and FMA (x86-64-v3) Eigen's kernels and ours ran 1.06-1.4x faster
# (crossing 3.0 -> 2.8 ms, circle swap N = 32 5.4 -> 3.9 s). Every translation unit that passes
# Eigen objects to or from gameplan must be built for the same instruction set (Eigen's
# alignment), so the flag is PUBLIC: it reaches this project's tools and tests and the users of
# find_package(gameplan). auto: x86-64-v3 when this machine runs it, else the compiler default.
set(GAMEPLAN_ARCH "auto" CACHE STRING "-march for gameplan and its users: auto, none, or a -march value")
set(GAMEPLAN_MARCH "")
if(GAMEPLAN_ARCH STREQUAL "auto")
  include(CheckCXXSourceRuns)
  set(CMAKE_REQUIRED_FLAGS "-march=x86-64-v3")
  check_cxx_source_runs("int main() { __builtin_cpu_init();
    return __builtin_cpu_supports(\"avx2\") && __builtin_cpu_supports(\"fma\") ? 0 : 1; }"
    GAMEPLAN_HOST_RUNS_X86_64_V3)
  unset(CMAKE_REQUIRED_FLAGS)
  if(GAMEPLAN_HOST_RUNS_X86_64_V3)
    set(GAMEPLAN_MARCH "x86-64-v3")
  endif()
elseif(NOT GAMEPLAN_ARCH STREQUAL "none")
  set(GAMEPLAN_MARCH "${GAMEPLAN_ARCH}")
endif()
message(STATUS "gameplan: -march=${GAMEPLAN_MARCH} (GAMEPLAN_ARCH=${GAMEPLAN_ARCH})")

# ---- library -------------------------------------------------------------
add_library(gameplan
  src/model/dynamics.cpp
  src/model/costs.cpp
  src/model/constraints.cpp
  src/ocp/ocp.cpp
  src/ocp/pair_culling.cpp
  src/solvers/status.cpp
  src/solvers/ilqr.cpp
  src/solvers/sparse_kkt.cpp
  src/solvers/altro.cpp
  src/solvers/augmented_lagrangian.cpp
  src/solvers/algames.cpp
  src/solvers/game_kkt.cpp
  src/solvers/game_riccati.cpp
  src/solvers/game_newton.cpp
  src/solvers/mcp.cpp
  src/solvers/mcp_ipopt.cpp
  src/solvers/mcp_rows.cpp
  src/solvers/mcp_stagewise.cpp
  src/solvers/ipopt.cpp
  src/game/game.cpp
  src/game/weights.cpp
  src/game/potential.cpp
  src/game/lemma1.cpp
  src/game/decompose.cpp
  src/games/lq_nash.cpp
  src/verify/lq_check.cpp
  src/verify/stationarity.cpp
  src/verify/certificate.cpp
  src/verify/verify.cpp
  src/equilibrium.cpp
  src/search/modes.cpp
  src/search/queue.cpp
  src/search/workers.cpp
  src/search/starts.cpp
  src/search/search.cpp
  src/grouped_potential.cpp
  src/restart.cpp
  src/io/scenario.cpp
  src/io/scenario_checks.cpp
  src/io/schema.cpp
  src/io/result.cpp
  src/io/solve_options.cpp
  src/io/generate.cpp
  src/io/parameters.cpp
  src/io/sensitivity_json.cpp
  src/io/observations.cpp
  src/io/tracks.cpp
  src/fit/sensitivity.cpp
  src/fit/stagewise_kkt.cpp
  src/fit/fit.cpp
  src/fit/residual_fit.cpp
  src/fit/sparse_ldl.cpp
  src/fit/scenario_fit.cpp
  src/fit/pedestrians.cpp
  src/bench/bench.cpp
  src/mpc/crowd.cpp
  src/mpc/replay.cpp
  src/mpc/replay_run.cpp
  src/mpc/receding_horizon.cpp
)
add_library(gameplan::gameplan ALIAS gameplan)
target_include_directories(gameplan PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(gameplan PUBLIC Eigen3::Eigen Threads::Threads PRIVATE yaml-cpp nlohmann_json::nlohmann_json fmt::fmt PkgConfig::IPOPT SuiteSparse::CHOLMOD OpenMP::OpenMP_CXX)
target_compile_options(gameplan PRIVATE ${GAMEPLAN_WARNINGS})
if(GAMEPLAN_MARCH)
  target_compile_options(gameplan PUBLIC -march=${GAMEPLAN_MARCH})
endif()
set_target_properties(gameplan PROPERTIES POSITION_INDEPENDENT_CODE ON)

# ---- command-line tool ---------------------------------------------------
add_executable(gameplan_cli
  apps/main.cpp
  apps/cmd_lq_check.cpp
  apps/cmd_solve.cpp
  apps/cmd_equilibria.cpp
  apps/solve_options.cpp
  apps/cmd_analyze.cpp
  apps/cmd_plot.cpp
  apps/cmd_generate.cpp
  apps/cmd_bench.cpp
  apps/cmd_mpc.cpp
  apps/cmd_fit.cpp
  apps/cmd_predict.cpp
  apps/cmd_reference.cpp
  apps/mpc_replay.cpp
  apps/cli_common.cpp
  apps/mpi_session.cpp)
set_target_properties(gameplan_cli PROPERTIES OUTPUT_NAME gameplan)
target_link_libraries(gameplan_cli PRIVATE gameplan CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json)
target_compile_options(gameplan_cli PRIVATE ${GAMEPLAN_WARNINGS})
if(GAMEPLAN_WITH_MPI)
  find_package(MPI COMPONENTS CXX)
endif()
if(MPI_CXX_FOUND)
  target_link_libraries(gameplan_cli PRIVATE MPI::MPI_CXX)
  target_compile_definitions(gameplan_cli PRIVATE GAMEPLAN_WITH_MPI)
endif()
# The plot script is found next to the sources in a build tree and under share/ once installed.
target_compile_definitions(gameplan_cli PRIVATE
  GAMEPLAN_SOURCE_PYTHON_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python"
  GAMEPLAN_INSTALL_PYTHON_DIR="${CMAKE_INSTALL_PREFIX}/share/gameplan/python")

# ---- Python module -------------------------------------------------------
# build/python/gameplan: the package (python/gameplan), its compiled core and the plot script;
# PYTHONPATH=build/python makes it importable (scripts/setup.sh prints the line).
if(GAMEPLAN_BUILD_PYTHON)
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)  # Debian's, with numpy (not the first python3 on PATH)
  endif()
  find_package(Python 3 COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.6 CONFIG)
  if(NOT Python_FOUND OR NOT pybind11_FOUND)
    message(FATAL_ERROR "the Python module needs python3-dev and pybind11-dev (bash scripts/setup.sh "
                        "installs them), or configure with -DGAMEPLAN_BUILD_PYTHON=OFF")
  endif()
  set(GAMEPLAN_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
  pybind11_add_module(gameplan_python NO_EXTRAS python/bindings/module.cpp python/bindings/fit.cpp python/bindings/replay.cpp)
  set_target_properties(gameplan_python PROPERTIES OUTPUT_NAME _core
    LIBRARY_OUTPUT_DIRECTORY ${GAMEPLAN_PYTHON_DIR}/gameplan)
  target_link_libraries(gameplan_python PRIVATE gameplan)
  target_compile_options(gameplan_python PRIVATE ${GAMEPLAN_WARNINGS})
  # The package's Python files beside the core (a copy is cheap: every build makes it).
  add_custom_target(gameplan_python_files ALL
    COMMAND ${CMAKE_COMMAND} -E make_directory ${GAMEPLAN_PYTHON_DIR}/gameplan
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/python/gameplan/__init__.py
            ${CMAKE_CURRENT_SOURCE_DIR}/python/gameplan/torch.py
            ${CMAKE_CURRENT_SOURCE_DIR}/python/gameplan_plot.py ${GAMEPLAN_PYTHON_DIR}/gameplan/
    VERBATIM)
  add_dependencies(gameplan_python gameplan_python_files)
  # On Debian's python3 path for a /usr/local prefix (and for /usr, with python3's own modules).
  set(GAMEPLAN_PYTHON_INSTALL_DIR "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages"
      CACHE STRING "where make install puts the Python package (relative to the prefix)")
  install(TARGETS gameplan_python LIBRARY DESTINATION ${GAMEPLAN_PYTHON_INSTALL_DIR}/gameplan)
  install(FILES python/gameplan/__init__.py python/gameplan/torch.py python/gameplan_plot.py
          DESTINATION ${GAMEPLAN_PYTHON_INSTALL_DIR}/gameplan)
endif()

# ---- install / find_package(gameplan) -----------------------------------
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS gameplan EXPORT gameplanTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS gameplan_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/gameplan DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES python/gameplan_plot.py DESTINATION share/gameplan/python)
install(EXPORT gameplanTargets NAMESPACE gameplan:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gameplan)
configure_package_config_file(cmake/gameplanConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/gameplanConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gameplan)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/gameplanConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gameplanConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/gameplanConfigVersion.cmake
              cmake/FindCHOLMOD.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gameplan)

# ---- tests and benchmarks ------------------------------------------------
if(GAMEPLAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GAMEPLAN_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
if(GAMEPLAN_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(gameplan_bench bench/bench_main.cpp)
  target_link_libraries(gameplan_bench PRIVATE gameplan benchmark::benchmark)
  target_compile_definitions(gameplan_bench PRIVATE GAMEPLAN_EXAMPLES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/examples")
endif()
