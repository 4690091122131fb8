#include "services/device_factory.hpp"

#include "calibration/calibration_file.hpp"
#include "core/log.hpp"
#include "io/dio/modbus_remote_io.hpp"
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

  s.devices.camera = std::make_unique<sim::SimCamera>(config.camera, *s.clock, s.cell);
  auto robot = std::make_unique<sim::SimRobot>(config.robot, *s.clock);
  s.devices.gripper = std::make_unique<sim::SimGripper>(config.gripper, config.cycle, *s.clock, s.cell, robot.get());
  s.devices.robot = std::move(robot);
  if (config.dio.backend == "modbus-remote-io")
    s.devices.dio = std::make_unique<ModbusRemoteIo>(config.dio);
  else
    s.devices.dio = std::make_unique<sim::SimDigitalIo>(config.dio);

  auto pipeline = perception::Pipeline::create(perception::pipelineOptionsFrom(config), config.parts);
  if (!pipeline) return Error{"perception: " + pipeline.error().message};
  s.pipeline = pipeline.value().get();
  s.devices.archive = std::make_unique<perception::FolderScanArchive>(
      config.diagnostics.scan_folder, config.diagnostics.max_scans,
      &s.pipeline->models()[static_cast<size_t>(config.sim.part_index)], config.gripper.stroke_mm);
  s.devices.perception = std::move(pipeline.value());
  return s;
}

}  // namespace picker
