#include "services/device_factory.hpp"

#include "io/belt/modbus_belt.hpp"

#include "calibration/calibration_file.hpp"
#include "core/log.hpp"
#include "camera/file_camera.hpp"
#include "camera/openni2_camera.hpp"
#include "camera/video_camera.hpp"
#include "conveyor/conveyor_line.hpp"
#include "io/belt/modbus_belt.hpp"
#include "io/dio/modbus_remote_io.hpp"
#include "io/gripper/canopen_gripper.hpp"
#include "io/gripper/dio_gripper.hpp"
#include "motion/dds_robot.hpp"
#include "perception/folder_scan_archive.hpp"
#include "sim/conveyor_devices.hpp"
#include "sim/sim_devices.hpp"

namespace picker {

Expected<StationConfig> loadStation(const std::string& path) {
  auto config = loadStationConfig(path);
  if (!config) return config;
  if (auto s = calibration::applyCalibrationFile(config.value()); !s) return s.error();
  // A conveyor station's own section, checked with the rest (pickerd --check).
  if (config->kind == StationKind::kConveyor)
    if (auto c = conveyor::loadConveyorConfig(path, nullptr, static_cast<int>(config->cycle.place_poses.size())); !c)
      return c.error();
  return config;
}

namespace {

// Robot, gripper and digital I/O: the same on both kinds of station. `world` is what a simulated
// gripper closes on.
// `contact`: what a simulated robot's tool pushes (none on a belt).
Status buildArm(const StationConfig& config, Station& s, std::shared_ptr<sim::GraspWorld> world,
                std::shared_ptr<sim::ContactWorld> contact = nullptr) {
  // Switches without a default: a backend added to an enum and not built here is a compiler warning,
  // which the project's builds treat as an error.
  switch (config.dio.backend) {
    case DioBackend::kModbusRemoteIo:
      s.devices.dio = std::make_unique<ModbusRemoteIo>(config.dio);
      break;
    case DioBackend::kSim:
      s.devices.dio = std::make_unique<sim::SimDigitalIo>(config.dio);
      break;
  }
  sim::SimRobot* sim_robot = nullptr;
  switch (config.robot.backend) {
    case RobotBackend::kDds:
      s.devices.robot = std::make_unique<DdsRobot>(config.robot);
      break;
    case RobotBackend::kSim: {
      auto robot = std::make_unique<sim::SimRobot>(config.robot, *s.clock);
      sim_robot = robot.get();
      robot->touches(std::move(contact));
      s.devices.robot = std::move(robot);
      break;
    }
  }
  const auto& g = config.gripper;
  switch (g.backend) {
    case GripperBackend::kCan: {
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
      break;
    }
    case GripperBackend::kDio:
      s.devices.gripper = std::make_unique<DioGripper>(g, config.dio, *s.devices.dio, *s.clock);
      break;
    case GripperBackend::kSim:
      if (!sim_robot) return Error{"gripper backend sim needs robot backend sim (it moves simulated parts with the TCP)"};
      s.devices.gripper = std::make_unique<sim::SimGripper>(g, config.cycle, *s.clock, std::move(world), sim_robot);
      break;
  }
  return success();
}

Expected<Station> buildConveyorStation(const StationConfig& config) {
  auto cc = conveyor::loadConveyorConfig(config.source_file, nullptr, static_cast<int>(config.cycle.place_poses.size()));
  if (!cc) return cc.error();
  const auto& c = cc.value();
  Station s;
  const bool any_sim = c.camera.backend == Camera2dConfig::Backend::kSim || c.belt.backend == BeltConfig::Backend::kSim ||
                       config.robot.backend == RobotBackend::kSim || config.gripper.backend == GripperBackend::kSim;
  if (any_sim)
    s.clock = std::make_unique<ScaledClock>(config.sim.time_scale);
  else
    s.clock = std::make_unique<SteadyClock>();
  if (any_sim) {
    sim::ConveyorCellOptions o;
    o.seed = config.sim.seed;
    o.bits = config.sim.part_count;
    o.pitch_mm = c.sim.pitch_mm;
    o.in_view = c.belt.speed_mm_s == 0;
    o.camera.width_px = c.image_size.width;
    o.camera.height_px = c.image_size.height;
    o.camera.px_per_mm = c.sim.px_per_mm;
    o.camera.exposure_ms = c.sim.exposure_ms;
    o.camera.noise_sigma = c.sim.noise_sigma;
    o.camera.min_gap_mm = c.sim.min_gap_mm;
    o.base_T_belt = c.pick.base_T_belt;
    o.jaws = {config.gripper.stroke_mm, config.gripper.finger_width_mm, config.gripper.finger_thickness_mm};
    s.conveyor_cell = std::make_shared<sim::ConveyorCell>(o, *s.clock);
    log::info("sim", "belt: " + std::to_string(s.conveyor_cell->bits().size()) + " bits, seed " +
                         std::to_string(config.sim.seed) + (o.in_view ? ", under the camera (stopped belt)" : ", upstream of the camera"));
  }
  conveyor::LineDevices line;
  if (c.camera.backend == Camera2dConfig::Backend::kSim)
    line.camera = std::make_unique<sim::SimCamera2D>(c.camera_fault, *s.clock, s.conveyor_cell);
  else
    line.camera = std::make_unique<VideoCamera>(c.camera, *s.clock);
  if (c.belt.backend == BeltConfig::Backend::kModbusTcp)
    line.belt = std::make_unique<ModbusBelt>(c.belt.modbus);
  else
    line.belt = std::make_unique<sim::SimBeltDrive>(c.belt.fault, *s.clock, s.conveyor_cell);
  auto vision = conveyor::ConveyorVision::create(c);
  if (!vision) return Error{"conveyor vision: " + vision.error().message};
  line.vision = std::move(vision.value());
  if (auto a = buildArm(config, s, s.conveyor_cell); !a) return a.error();
  const motion::Jaws jaws{config.gripper.stroke_mm, config.gripper.finger_width_mm, config.gripper.finger_thickness_mm};
  s.devices.line = std::make_unique<conveyor::ConveyorLine>(c, std::move(line), *s.clock, jaws);
  return s;
}

}  // namespace

Expected<Station> buildStation(const StationConfig& config) {
  if (config.kind == StationKind::kConveyor) return buildConveyorStation(config);
  Station s;
  const bool any_sim = config.camera.backend == CameraBackend::kSim || config.robot.backend == RobotBackend::kSim ||
                       config.gripper.backend == GripperBackend::kSim;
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
                         name(config.sim.scenario) + std::string(", seed ") + std::to_string(config.sim.seed) + ", settled in " +
                         std::to_string(static_cast<int>(report.settle_wall_ms)) + " ms");
  }

  const auto& cam = config.camera;
  switch (cam.backend) {
    case CameraBackend::kFile:
      s.devices.camera = std::make_unique<FileCamera>(cam.file, *s.clock);
      break;
    case CameraBackend::kOpenNi2: {
      // Intrinsics from the calibration file when it gave some (they are then in camera.intrinsics).
      const CameraIntrinsics* calibrated = cam.calibration_file.empty() ? nullptr : &cam.intrinsics;
      s.devices.camera = std::make_unique<OpenNi2Camera>(cam.openni2, cam.capture_timeout_ms, *s.clock, calibrated);
      break;
    }
    case CameraBackend::kSim:
      s.devices.camera = std::make_unique<sim::SimCamera>(cam, *s.clock, s.cell);
      break;
  }

  if (auto a = buildArm(config, s, s.cell, s.cell); !a) return a.error();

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
