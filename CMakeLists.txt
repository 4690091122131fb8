cmake_minimum_required(VERSION 3.25)
# C is needed: PCL 1.13's config pulls VTK, which needs MPI's C target.
project(picker VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
find_program(CCACHE ccache)
if(CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE})
endif()

find_package(PkgConfig REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(assimp REQUIRED)
find_package(embree 3 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco)
find_package(PCL 1.13 REQUIRED COMPONENTS common io kdtree search filters sample_consensus segmentation features registration keypoints recognition)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(OPENNI2 REQUIRED IMPORTED_TARGET libopenni2)
find_package(CycloneDDS REQUIRED)
# Debian builds cpp-httplib as a library; its .pc file carries the feature macros its ABI needs.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(LIBARCHIVE REQUIRED IMPORTED_TARGET libarchive)
pkg_check_modules(LIBCRYPTO REQUIRED IMPORTED_TARGET libcrypto)

# Project code is warning-clean; third-party headers are included as system headers. Warnings stop
# the build only where asked (scripts/build, hence the tests and CI): a packager's or a user's newer
# compiler may warn where GCC 12 does not, and that must not stop their build.
option(PICKER_WERROR "treat compiler warnings in picker's code as errors" OFF)
set(PICKER_WARNINGS -Wall -Wextra $<$<BOOL:${PICKER_WERROR}>:-Werror>)
# Hardening as Debian builds its packages (PIE is GCC's default here).
add_compile_options(-fstack-protector-strong $<$<NOT:$<CONFIG:Debug>>:-D_FORTIFY_SOURCE=2>)
add_link_options(-Wl,-z,relro -Wl,-z,now)

function(picker_library name)
  cmake_parse_arguments(A "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${A_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${PICKER_WARNINGS})
  target_link_libraries(${name} PUBLIC ${A_DEPS})
endfunction()

picker_library(picker_core
  SOURCES src/core/log.cpp src/core/config_reader.cpp src/core/config.cpp src/core/mesh.cpp src/core/camera_yaml.cpp
          src/core/plc_codes.cpp
  DEPS Eigen3::Eigen yaml-cpp assimp::assimp Threads::Threads)

# Robot paths and their timing, and the pick sequence (src/motion): no device, no library but core.
picker_library(picker_motion
  SOURCES src/motion/path_profile.cpp src/motion/pick_sequence.cpp
  DEPS picker_core)

# Field-bus device backends: CAN transport, the CANopen and pneumatic grippers.
picker_library(picker_devices
  SOURCES io/can/can_bus.cpp io/gripper/canopen_gripper.cpp io/gripper/dio_gripper.cpp
  DEPS picker_core)

# The DDS robot link: IDL types compiled by idlc at build time, the RAII layer, both ends.
idlc_generate(TARGET picker_msgs FILES io/dds/picker_msgs.idl DEFAULT_EXTENSIBILITY final)
picker_library(picker_dds
  SOURCES io/dds/dds_link.cpp src/motion/robot_link_messages.cpp src/motion/dds_robot.cpp src/motion/robot_link_server.cpp
  DEPS picker_core picker_motion picker_msgs CycloneDDS::ddsc)

picker_library(picker_sim
  SOURCES src/sim/physics.cpp src/sim/depth_renderer.cpp src/sim/sim_cell.cpp src/sim/sim_devices.cpp
          src/sim/scene_io.cpp src/sim/can_gripper_sim.cpp src/sim/conveyor.cpp src/sim/conveyor_cell.cpp
          src/sim/conveyor_devices.cpp
  DEPS picker_core picker_motion picker_devices embree PkgConfig::BULLET opencv_core opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
target_include_directories(picker_sim SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

picker_library(picker_supervisor
  SOURCES src/supervisor/packml.cpp src/supervisor/fault_matrix.cpp src/supervisor/supervisor.cpp
          src/supervisor/supervisor_cycle.cpp src/supervisor/supervisor_plc.cpp src/supervisor/supervisor_conveyor.cpp
  DEPS picker_core picker_motion picker_conveyor picker_modbus)

# PCL templates are slow to build on two cores: all PCL code lives in few translation units.
picker_library(picker_perception
  SOURCES src/perception/cloud_stages.cpp src/perception/registration.cpp src/perception/part_model.cpp
          src/perception/grasp_selection.cpp src/perception/pipeline.cpp src/perception/cluster_recognition.cpp
          src/perception/face_fit.cpp src/perception/verification.cpp src/perception/cluster_split.cpp
          src/perception/feature_recognition.cpp
          src/perception/result_io.cpp src/perception/folder_scan_archive.cpp
  DEPS picker_core picker_camera ${PCL_LIBRARIES} opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d nlohmann_json::nlohmann_json)
target_include_directories(picker_perception SYSTEM PUBLIC ${PCL_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(picker_perception PUBLIC ${PCL_DEFINITIONS})
# GCC 12 reports a false array-bounds error inside Eigen's SSE loads of Vector3f (GCC PR 106247).
# At -O3 it also reports use-after-free in PCL 1.13's TransformationEstimationSVD: the debug-only
# loss line (transformation_estimation_svd.hpp:222, `cloud_tgt_demean - R * cloud_src_demean`)
# multiplies a 3x3 by a 4xN matrix. The code runs only at PCL's L_DEBUG verbosity, which picker
# never sets; no expression of ours is involved.
target_compile_options(picker_perception PRIVATE -Wno-array-bounds $<$<CONFIG:Release>:-Wno-use-after-free>)

# Camera backends over real devices and recordings (the simulated camera lives in picker_sim).
picker_library(picker_camera
  SOURCES src/camera/file_camera.cpp src/camera/openni2_camera.cpp
  DEPS picker_core pcl_io pcl_common opencv_core opencv_imgcodecs PkgConfig::OPENNI2)
target_include_directories(picker_camera SYSTEM PRIVATE ${PCL_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(picker_camera PRIVATE ${PCL_DEFINITIONS})

picker_library(picker_calibration
  SOURCES src/calibration/intrinsics.cpp src/calibration/hand_eye.cpp src/calibration/pixel_to_world.cpp
          src/calibration/calibration_file.cpp src/calibration/pose_io.cpp src/calibration/report.cpp
  DEPS picker_core opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d opencv_aruco)
target_include_directories(picker_calibration SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

# The conveyor station's 2D vision: the detector (OpenCV DNN), orientation, pixel to belt, the
# tracker and the line's worker; and the 2D cameras through OpenCV's VideoCapture. No PCL.
picker_library(picker_conveyor
  SOURCES src/conveyor/bit_detector.cpp src/conveyor/bit_classifier.cpp src/conveyor/onnx_net.cpp src/conveyor/bit_orientation.cpp src/conveyor/bit_tracker.cpp src/conveyor/conveyor_config.cpp
          src/conveyor/conveyor_vision.cpp src/conveyor/conveyor_line.cpp src/camera/video_camera.cpp
  DEPS picker_core picker_calibration opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio opencv_dnn)

picker_library(picker_modbus
  SOURCES io/modbus/register_map.cpp io/modbus/plc_adapter.cpp io/modbus/server.cpp io/modbus/frame_validator.cpp io/dio/modbus_remote_io.cpp
          io/belt/modbus_belt.cpp
  DEPS picker_core PkgConfig::MODBUS)

picker_library(picker_services
  SOURCES services/device_factory.cpp services/sd_notify.cpp services/telemetry.cpp
  DEPS picker_sim picker_supervisor picker_perception picker_modbus picker_calibration picker_camera picker_devices
       picker_dds picker_conveyor)

# The web view (pickerd's HTTP threads), its pages compiled in.
file(GLOB PICKER_WEB_ASSETS RELATIVE ${PROJECT_SOURCE_DIR}/services/web/assets CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/services/web/assets/*)
list(SORT PICKER_WEB_ASSETS)
list(TRANSFORM PICKER_WEB_ASSETS PREPEND ${PROJECT_SOURCE_DIR}/services/web/assets/ OUTPUT_VARIABLE PICKER_WEB_ASSET_PATHS)
add_custom_command(
  OUTPUT ${PROJECT_BINARY_DIR}/generated/web_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DOUT=${PROJECT_BINARY_DIR}/generated/web_assets.cpp
          -DROOT=${PROJECT_SOURCE_DIR}/services/web/assets "-DFILES=${PICKER_WEB_ASSETS}"
          -P ${PROJECT_SOURCE_DIR}/services/web/embed_assets.cmake
  DEPENDS ${PICKER_WEB_ASSET_PATHS} ${PROJECT_SOURCE_DIR}/services/web/embed_assets.cmake
  COMMENT "Embedding the web view's pages" VERBATIM)
picker_library(picker_web
  SOURCES services/web/web_view.cpp services/web/web_json.cpp services/web/snapshot.cpp ${PROJECT_BINARY_DIR}/generated/web_assets.cpp
  DEPS picker_supervisor picker_perception picker_calibration PkgConfig::HTTPLIB PkgConfig::LIBARCHIVE PkgConfig::LIBCRYPTO
       nlohmann_json::nlohmann_json)
target_compile_definitions(picker_web PRIVATE PICKER_VERSION="${PROJECT_VERSION}")

function(picker_executable name)
  add_executable(${name} ${ARGN})
  target_compile_options(${name} PRIVATE ${PICKER_WARNINGS})
  target_link_libraries(${name} PRIVATE picker_services picker_web)
  target_compile_definitions(${name} PRIVATE PICKER_VERSION="${PROJECT_VERSION}"
                                             PICKER_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/firmware_cfg/station.yaml")
endfunction()

picker_executable(pickerd services/pickerd.cpp)
picker_executable(picker-robot-sim services/picker_robot_sim.cpp)
picker_executable(picker services/picker_cli.cpp services/cmd_sim.cpp services/cmd_perceive.cpp services/cmd_detect.cpp
                  services/cmd_plc.cpp services/cmd_docs.cpp services/cmd_calib.cpp services/cmd_devices.cpp)

add_subdirectory(packaging)

enable_testing()
add_subdirectory(tests)
