# Benchmarks print figures; they are built with the project and run by hand (docs/benchmarks.md).
function(picker_bench name)
  add_executable(${name} ${ARGN})
  target_compile_options(${name} PRIVATE ${PICKER_WARNINGS})
  target_compile_definitions(${name} PRIVATE PICKER_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             PICKER_BUILD_DIR="${PROJECT_BINARY_DIR}")
  target_link_libraries(${name} PRIVATE picker_services)
endfunction()
picker_bench(bench_command_latency command_latency.cpp)
picker_bench(bench_sim sim_bench.cpp)
picker_bench(bench_perception perception_bench.cpp)
picker_bench(bench_face_fit_limit face_fit_limit.cpp)
picker_bench(bench_orientation orientation_bench.cpp)
picker_bench(bench_conveyor conveyor_bench.cpp)
picker_bench(bench_conveyor_track conveyor_track_bench.cpp)
picker_bench(bench_conveyor_station conveyor_station_bench.cpp)
# The soak's short variant runs in CI (the 10,000-pick run is by hand: docs/benchmarks.md).
add_test(NAME soak.short COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/soak.py 500)
set_tests_properties(soak.short PROPERTIES ENVIRONMENT "PICKER_SOURCE_DIR=${PROJECT_SOURCE_DIR};PICKER_BUILD_DIR=${PROJECT_BINARY_DIR}"
                     TIMEOUT 1500 RESOURCE_LOCK pickerd)
