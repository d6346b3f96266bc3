# libFuzzer targets (clang only): configure with -DGAMEPLAN_BUILD_FUZZERS=ON and
# CMAKE_CXX_COMPILER=clang++; scripts/fuzz.sh does both and runs them.
foreach(target fuzz_scenario fuzz_result)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE gameplan)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
target_compile_definitions(fuzz_result PRIVATE
  GAMEPLAN_FUZZ_SCENARIO="${PROJECT_SOURCE_DIR}/examples/three_unicycles.yaml")
