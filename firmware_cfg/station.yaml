# The simulated station: a Kinect-V2-like camera 1 m above a bin of cheese yarn bobbins, a UR5-like
# robot, a parallel gripper, PLC on Modbus TCP 127.0.0.1:1502. Every key: docs/configuration.md.
station:
  name: sim-cell-1
  tick_ms: 5

camera:
  backend: sim
  intrinsics: {width: 512, height: 424, fx: 365.5, fy: 365.5, cx: 254.9, cy: 205.4, depth_unit_mm: 1.0}
  min_range_mm: 500
  max_range_mm: 4500
  # Eye-to-hand, looking straight down from 1 m above the bin floor.
  base_T_camera: {position_mm: [500, 0, 1000], rpy_deg: [180, 0, 0]}
  noise: {axial: true, lateral: true, grazing_dropout: true, flying_pixels: true, random_dropouts: true, seed: 1}
  capture_timeout_ms: 2000

perception:
  method: pca_icp
  voxel_mm: 3.0
  plane_threshold_mm: 3.0
  above_plane_mm: 5.0
  cluster_tolerance_mm: 6.0
  min_cluster_points: 60
  icp_max_correspondence_mm: 8.0
  icp_iterations: 30
  min_fitness: 0.6
  max_rmse_mm: 3.0
  grasp_order: topmost
  approach_cone_deg: 35
  timeout_ms: 10000

robot:
  backend: sim
  max_speed_mm_s: 1000
  max_accel_mm_s2: 2000
  home: {position_mm: [250, -450, 450], rpy_deg: [180, 0, 0]}
  move_timeout_ms: 15000

gripper:
  backend: sim
  stroke_mm: 140
  finger_length_mm: 70
  finger_width_mm: 20
  finger_thickness_mm: 10
  close_time_ms: 300
  tolerance_mm: 10
  command_timeout_ms: 3000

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
  max_clients: 4
  idle_timeout_ms: 60000
  byte_timeout_ms: 500
  heartbeat_timeout_ms: 1000
  heartbeat_loss_action: hold
  word_order: abcd
  # Who may connect (empty: anyone) and whose writes, the commands, are taken (empty: this machine
  # only). Commissioning: name the PLC, e.g. writers: [192.168.10.20] or [192.168.10.0/24].
  allow_clients: []
  writers: []

# Part recipes (PartId indexes this list). Part frame = mesh frame; z is the bobbin axis.
# Grasp frames: z is the approach direction, x the fingers' closing axis, origin between the tips.
parts:
  - name: cheese_bobbin
    mesh: models/cheese_bobbin.ply
    symmetry: rotational_z
    mass_kg: 1.2
    grasps:
      - {name: side, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [90, 0, 0]}}
      - {name: top, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [180, 0, 0]}}
      - {name: bottom, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [0, 0, 0]}}
  - name: tower_bobbin
    mesh: models/tower_bobbin.ply
    symmetry: rotational_z
    mass_kg: 0.9
    grasps:
      - {name: side, part_T_grasp: {position_mm: [0, 0, -15.4], rpy_deg: [90, 0, 0]}}  # at the centre of mass
      - {name: top, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [180, 0, 0]}}
      - {name: bottom, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [0, 0, 0]}}
  - name: cube_block
    mesh: models/cube_block.ply
    symmetry: none
    mass_kg: 0.3
    grasps:
      - {name: from_pz, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [180, 0, 0]}}
      - {name: from_nz, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [0, 0, 0]}}
      - {name: from_py, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [90, 0, 0]}}
      - {name: from_ny, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [-90, 0, 0]}}
      - {name: from_nx, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [0, 90, 0]}}
      - {name: from_px, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [0, -90, 0]}}

bin:
  inner_size_mm: [1000, 700]
  wall_height_mm: 150
  wall_thickness_mm: 10
  base_T_bin: {position_mm: [500, 0, 0], rpy_deg: [0, 0, 0]}

sim:
  time_scale: 4
  scenario: separated
  part_count: 9
  seed: 1
  part_index: 0

cycle:
  place_poses:
    - {position_mm: [300, -480, 250], rpy_deg: [180, 0, 0]}
    - {position_mm: [450, -480, 250], rpy_deg: [180, 0, 0]}
  approach_mm: 80
  lift_mm: 200
  target_count: 0
  max_retries: 3
  step_timeout_ms: 15000
  empty_scans_before_suspend: 2

# The web view (docs/web.md): http://<bind_address>:<port>/. Commands from it need Maintenance or Manual
# mode and the token in token_file.
web:
  enabled: true
  bind_address: 127.0.0.1
  port: 8080
  token_file: /var/tmp/picker/web-token
diagnostics:
  scan_folder: /var/tmp/picker/scans
  max_scans: 50
  fault_log_size: 100
