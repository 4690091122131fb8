#include "services/device_factory.hpp"

#include "calibration/calibration_file.hpp"
#include "core/log.hpp"
#include "camera/file_camera.hpp"
#include "camera/openni2_camera.hpp"
#include "io/dio/modbus_remote_io.hpp"
#include "io/gripper/canopen_gripper.hpp"
#include "io/gripper/dio_gripper.hpp"
#include "motion/dds_robot.hpp"
#include "perception/scan_archive.hpp"
#include "sim/sim_devices.hpp"

namespace picker {

Expected<StationConfig> loadStation(const std::string& path) {
  auto config = loadStationConfig(path);
  if (!config) return config;
  if (auto s = calibration::applyCalibrationFile(config.value()); !s) return s.error();
  return config;
}

Expected<Station> buildStation(const StationConfig& config) {
  Station s;
  const bool any_sim = config.camera.backend == "sim" || config.robot.backend == "sim" ||
                       config.gripper.backend == "sim";
  if (any_sim)
    s.clock = std::make_unique<ScaledClock>(config.sim.time_scale);
  else
    s.clock = std::make_unique<SteadyClock>();
  if (any_sim) {
    try {
      s.cell = std::make_shared<sim::SimCell>(config);
    } catch (const std::exception& e) {
      return Error{std::string("simulated cell: ") + e.what()};
    }
    const auto report = s.cell->generate(config.sim.scenario, config.sim.part_count, config.sim.part_index,
                                         config.sim.seed);
    log::info("sim", "scene: " + std::to_string(s.cell->partsInBin()) + " " +
                         config.parts[static_cast<size_t>(config.sim.part_index)].name + " parts, " +
                         config.sim.scenario + ", seed " + std::to_string(config.sim.seed) + ", settled in " +
                         std::to_string(static_cast<int>(report.settle_wall_ms)) + " ms");
  }

  if (config.dio.backend == "modbus-remote-io")
    s.devices.dio = std::make_unique<ModbusRemoteIo>(config.dio);
  else
    s.devices.dio = std::make_unique<sim::SimDigitalIo>(config.dio);

  const auto& cam = config.camera;
  if (cam.backend == "file") {
    s.devices.camera = std::make_unique<FileCamera>(cam.file, *s.clock);
  } else if (cam.backend == "openni2") {
    // Intrinsics from the calibration file when it gave some (they are then in camera.intrinsics).
    const CameraIntrinsics* calibrated = cam.calibration_file.empty() ? nullptr : &cam.intrinsics;
    s.devices.camera = std::make_unique<OpenNi2Camera>(cam.openni2, cam.capture_timeout_ms, *s.clock, calibrated);
  } else {
    s.devices.camera = std::make_unique<sim::SimCamera>(cam, *s.clock, s.cell);
  }

  sim::SimRobot* sim_robot = nullptr;
  if (config.robot.backend == "dds") {
    s.devices.robot = std::make_unique<DdsRobot>(config.robot);
  } else {
    auto robot = std::make_unique<sim::SimRobot>(config.robot, *s.clock);
    sim_robot = robot.get();
    s.devices.robot = std::move(robot);
  }

  const auto& g = config.gripper;
  if (g.backend == "can") {
    std::unique_ptr<CanBus> bus;
    if (g.can.interface == "sim") {
      auto pipe = makeCanPipe("in-process CAN");
      if (!pipe) return Error{"gripper (can): " + pipe.error().message};
      s.can_gripper_sim = std::make_unique<sim::CanGripperSim>(sim::canGripperSimOptions(g), std::move(pipe->second));
      s.can_gripper_sim->start();
      bus = std::move(pipe->first);
    } else {
      auto b = openSocketCan(g.can.interface);
      if (!b) return Error{"gripper (can): " + b.error().message};
      bus = std::move(b.value());
    }
    s.devices.gripper = std::make_unique<CanopenGripper>(g, std::move(bus));
  } else if (g.backend == "dio") {
    s.devices.gripper = std::make_unique<DioGripper>(g, config.dio, *s.devices.dio, *s.clock);
  } else {
    if (!sim_robot) return Error{"gripper backend sim needs robot backend sim (it moves simulated parts with the TCP)"};
    s.devices.gripper = std::make_unique<sim::SimGripper>(g, config.cycle, *s.clock, s.cell, sim_robot);
  }

  if (s.cell) s.devices.bin = std::make_unique<sim::SimBinExchange>(config.sim, s.cell);

  auto pipeline = perception::Pipeline::create(perception::pipelineOptionsFrom(config), config.parts);
  if (!pipeline) return Error{"perception: " + pipeline.error().message};
  s.pipeline = pipeline.value().get();
  s.devices.archive = std::make_unique<perception::FolderScanArchive>(
      config.diagnostics.scan_folder, config.diagnostics.max_scans,
      &s.pipeline->models(), config.gripper.stroke_mm);
  s.devices.perception = std::move(pipeline.value());
  return s;
}

}  // namespace picker
