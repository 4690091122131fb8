include(GoogleTest)

# The reference recordings the tests read live in the repository: a lone clone runs every test.
set(PICKER_DATA_DIR "${PROJECT_SOURCE_DIR}/tests/data")

function(picker_test name)
  cmake_parse_arguments(A "SERIAL" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_compile_options(${name} PRIVATE ${PICKER_WARNINGS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${A_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    PICKER_SOURCE_DIR="${PROJECT_SOURCE_DIR}" PICKER_DATA_DIR="${PICKER_DATA_DIR}")
  if(A_SERIAL)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
  endif()
endfunction()

picker_test(core_test SOURCES unit/core/config_test.cpp unit/core/ipv4_net_test.cpp unit/core/pose_test.cpp unit/core/mesh_test.cpp unit/core/log_test.cpp
            unit/core/guarded_test.cpp
            DEPS picker_core)
picker_test(motion_test SOURCES unit/motion/path_profile_test.cpp unit/motion/pick_sequence_test.cpp
            DEPS picker_motion)
picker_test(supervisor_test SOURCES unit/supervisor/packml_test.cpp unit/supervisor/supervisor_test.cpp
            DEPS picker_supervisor)
picker_test(fault_matrix_test SOURCES unit/supervisor/fault_matrix_test.cpp
            DEPS picker_supervisor picker_modbus picker_dds)
picker_test(modbus_test SOURCES unit/modbus/word_codec_test.cpp unit/modbus/frame_validator_test.cpp
            unit/modbus/server_test.cpp unit/modbus/plc_adapter_test.cpp unit/dio/modbus_remote_io_test.cpp unit/belt/modbus_belt_test.cpp
            DEPS picker_modbus)
picker_test(sim_test SOURCES unit/sim/renderer_test.cpp unit/sim/sim_cell_test.cpp unit/sim/sim_robot_test.cpp unit/sim/conveyor_test.cpp
            unit/sim/conveyor_cell_test.cpp
            DEPS picker_sim opencv_calib3d)
picker_test(perception_test SOURCES unit/perception/reference_data_test.cpp unit/perception/pipeline_test.cpp
            unit/perception/scan_archive_test.cpp unit/perception/feature_recognition_test.cpp
            unit/perception/recognition_test.cpp unit/perception/face_fit_test.cpp
            DEPS picker_perception picker_sim)
picker_test(conveyor_test SOURCES unit/conveyor/bit_orientation_test.cpp unit/conveyor/conveyor_vision_test.cpp unit/conveyor/bit_tracker_test.cpp
            unit/conveyor/grasp_offset_test.cpp
            DEPS picker_conveyor picker_sim)
# The conveyor station end to end on the simulated belt, as pickerd builds it. Alone: the grasps on
# a moving belt are timed by the supervisor's tick, which a loaded machine delays.
picker_test(conveyor_station_test SERIAL SOURCES unit/conveyor/conveyor_station_test.cpp unit/conveyor/conveyor_fault_matrix_test.cpp
            DEPS picker_services)
picker_test(calibration_test SOURCES unit/calibration/hand_eye_test.cpp unit/calibration/intrinsics_test.cpp
            unit/calibration/pixel_to_world_test.cpp unit/calibration/calibration_file_test.cpp
            DEPS picker_calibration picker_sim)
picker_test(web_test SOURCES unit/web/web_view_test.cpp DEPS picker_web)
picker_test(devices_test SOURCES unit/devices/file_camera_test.cpp unit/devices/openni2_camera_test.cpp
            unit/devices/can_gripper_test.cpp unit/devices/dio_gripper_test.cpp unit/devices/dds_robot_test.cpp
            unit/devices/video_camera_test.cpp
            DEPS picker_camera picker_devices picker_dds picker_sim picker_conveyor opencv_videoio)
# DDS tests use a domain of their own per process; the camera tests read tests/data.

# The folders include each other one way (scripts/check-layers); the check itself must catch an
# upward include.
add_test(NAME layers.includes COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check-layers)
add_test(NAME layers.catches_upward
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/catches_upward.sh ${PROJECT_SOURCE_DIR}/scripts/check-layers)

add_subdirectory(integration)
add_subdirectory(bench)

# Fuzzing, 60 s in all in CI: the Modbus request path, the YAML loaders of our own and the DDS
# samples explore; the loaders over OpenCV, PCL and assimp replay their corpus (every past finding)
# only: OpenCV's FileStorage has a known hang (tests/fuzz/KNOWN.md) that a short run finds or not
# by chance, and their long runs are for the note (docs/benchmarks.md).
foreach(pair "modbus_request:30" "config:10" "camera_yaml:10" "dds:10" "calibration:0" "mesh:0" "depth:0")
  string(REPLACE ":" ";" pair "${pair}")
  list(GET pair 0 target)
  list(GET pair 1 seconds)
  add_test(NAME fuzz.${target} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run.sh ${target} ${seconds})
  set_tests_properties(fuzz.${target} PROPERTIES ENVIRONMENT "PICKER_SOURCE_DIR=${PROJECT_SOURCE_DIR}" TIMEOUT 600
                       RESOURCE_LOCK fuzz)
endforeach()

# The PLC server's hostile-client tests and the fault matrix under valgrind.
find_program(VALGRIND valgrind)
if(VALGRIND)
  add_test(NAME valgrind.modbus_server
           COMMAND ${VALGRIND} --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect
                   $<TARGET_FILE:modbus_test> --gtest_filter=ServerTest.*:ModbusRemoteIo.*:ModbusBelt.*)
  set_tests_properties(valgrind.modbus_server PROPERTIES TIMEOUT 600)
  # Every row of the fault matrix: no leak, no invalid access, in any fault or its recovery.
  add_test(NAME valgrind.fault_matrix
           COMMAND ${VALGRIND} --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect
                   $<TARGET_FILE:fault_matrix_test>)
  set_tests_properties(valgrind.fault_matrix PROPERTIES TIMEOUT 900)
endif()
