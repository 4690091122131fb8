# The simulated conveyor station: 12 types of screwdriver bit ride a belt at 100 mm/s under a
# 640 x 480 colour camera looking straight down (4 px/mm); picker's own detector and classifier
# find, name and orient each one, the tracker follows it by the belt's encoder, and the robot takes
# it off the moving belt and sorts it into its class's slot. Run it with
#   scripts/demo conveyor
# or look at one frame with
#   picker detect --image FRAME.png --config firmware_cfg/conveyor.yaml
# Every key: docs/configuration.md (the station's keys, then the conveyor section's).
station:
  name: sim-conveyor-1
  kind: conveyor
  tick_ms: 5

# A fast four-axis arm over the belt (a SCARA or delta): the planner times its moves from these.
robot:
  backend: sim
  max_speed_mm_s: 2000
  max_accel_mm_s2: 10000
  home: {position_mm: [450, -120, 200], rpy_deg: [180, 0, 0]}
  move_timeout_ms: 5000

# A small parallel gripper: jaws open 16 mm around a 1/4 inch hex shank. The fingers' footprint
# (width across the closing axis, thickness along it) is what the pick plan keeps off neighbours.
gripper:
  backend: sim
  stroke_mm: 16
  finger_width_mm: 8
  finger_thickness_mm: 3
  close_time_ms: 100
  command_timeout_ms: 2000

dio:
  backend: sim
  debounce_ms: 10
  inputs: {start: 0, stop: 1, reset: 2, estop: 3, gripper_open: 4, gripper_close: 5}
  outputs: {ready: 0, running: 1, fault: 2, part_in_gripper: 3, bin_empty: 4, heartbeat: 5}

plc:
  backend: modbus-tcp
  bind_address: 127.0.0.1
  port: 1502
  unit_id: 1
  heartbeat_timeout_ms: 1000
  heartbeat_loss_action: hold
  word_order: abcd

# The simulated belt: sim.part_count bits from sim.seed (conveyor.sim says how they lie).
sim:
  time_scale: 1
  part_count: 12
  seed: 1

# The sorting slots beside the belt: conveyor.sorting says which class goes where; the last is the
# reject slot. Each bit is laid down along its slot's x, tip first.
cycle:
  place_poses:
    - {position_mm: [300, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [330, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [360, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [390, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [420, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [450, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [480, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [510, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [540, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [570, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [600, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [630, -200, 110], rpy_deg: [180, 0, 0]}
    - {position_mm: [660, -200, 110], rpy_deg: [180, 0, 0]}
  approach_mm: 30
  lift_mm: 40
  target_count: 0
  step_timeout_ms: 5000

web:
  enabled: true
  bind_address: 127.0.0.1
  port: 8080
  token_file: /var/tmp/picker/web-token

diagnostics:
  scan_folder: /var/tmp/picker/scans
  max_scans: 50
  fault_log_size: 100

conveyor:
  camera:
    # sim: the simulated belt. A real camera: backend v4l2 with source /dev/video0 (a UVC webcam
    # such as a C922), gstreamer with a pipeline ending in appsink, file (a video) or folder (images).
    backend: sim
    image_size: [640, 480]
    fps: 10
    # Pixel to belt millimetres, origin at the image's centre, x along the belt, y across it (up in
    # the image). Made from the simulated camera's geometry with
    #   picker calib homography --points conveyor-calibration-points.csv --out conveyor-calibration.yaml
    # On a real belt: `picker calib twopoint` on two marks the robot touched.
    calibration_file: conveyor-calibration.yaml
  detector:
    # Trained from scratch on simulated images: the command, seeds and figures are in
    # models/conveyor-bits.md.
    model: models/conveyor-bits.onnx
    input_size: [640, 480]
    threads: 2
    min_score: 0.4
    nms_iou: 0.5
    cross_class_iou: 0.7
    classes:
      - {name: "1s"}
      - {name: "3s"}
      - {name: "2s"}
      - {name: "7s"}
      - {name: PH2s}
      - {name: PH1s}
      - {name: CIC8}
      - {name: CIC10}
      - {name: PH3}
      - {name: PH2}
      - {name: PH3L}
      - {name: PH2L}
  classifier:
    # Names each bit the orientation stage turned, from its cut along the axis; the detector then
    # only finds bits. Trained from scratch too (models/conveyor-bits.md).
    model: models/conveyor-bit-classes.onnx
    patch_px: [304, 48]
  orientation:
    blur_sigma_px: 1.2
    canny_low: 30
    canny_high: 90
    pad_px: 6

  belt:
    # sim: the simulated belt. A real one: backend modbus-tcp, with a modbus section naming the
    # drive's address, run coil, speed register, encoder count registers and fault input (every
    # key: docs/configuration.md, conveyor.belt.modbus).
    backend: sim
    speed_mm_s: 100

  # The belt frame (origin under the image's centre, on the belt) in the robot's base frame, and
  # the stretch of belt the robot reaches.
  pick:
    base_T_belt: {position_mm: [450, 0, 100], rpy_deg: [0, 0, 0]}
    window_mm: [-80, 180]
    grasp_height_mm: 3
    min_class_share: 0.6

  sorting:
    slots:
      - {class: "1s", slot: 0}
      - {class: "3s", slot: 1}
      - {class: "2s", slot: 2}
      - {class: "7s", slot: 3}
      - {class: PH2s, slot: 4}
      - {class: PH1s, slot: 5}
      - {class: CIC8, slot: 6}
      - {class: CIC10, slot: 7}
      - {class: PH3, slot: 8}
      - {class: PH2, slot: 9}
      - {class: PH3L, slot: 10}
      - {class: PH2L, slot: 11}
    reject_slot: 12

  sim:
    pitch_mm: 200

  empty_belt_s: 5
