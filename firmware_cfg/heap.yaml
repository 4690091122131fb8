# The simulated heap: the station of station.yaml over a 600 x 420 mm bin with 250 mm walls into
# which 20 tower bobbins were dropped from random poses (sim.scenario: pile), touching each other
# and the walls, several layers deep. `bash scripts/demo heap` drives it as a PLC would.
# Every key: docs/configuration.md.
station:
  name: sim-heap-1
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
  # A pad meets a surface along its normal: bobbins tilted up to 50 deg from lying flat are taken
  # from their flank.
  approach_cone_deg: 50
  timeout_ms: 20000

robot:
  backend: sim
  max_speed_mm_s: 1000
  max_accel_mm_s2: 2000
  home: {position_mm: [250, -450, 450], rpy_deg: [180, 0, 0]}
  move_timeout_ms: 15000

# A suction (or needle) pad: in a heap two fingers find no room between touching parts, a pad
# needs only the part's top to be free. The parallel grasps below stay for gripper.kind parallel.
gripper:
  backend: sim
  kind: suction
  pad_diameter_mm: 30
  tool_length_mm: 150
  seal_depth_mm: 6
  # On the pad's axis, a mandrel for the bobbins' core tubes (36-40 mm inside): a bobbin standing
  # on its end shows no flank a pad could hold it by, only its tube's mouth.
  mandrel_diameter_mm: 26
  mandrel_length_mm: 50
  mandrel_expand_mm: 16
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
# Grasp frames: z is the approach direction. Parallel: x the fingers' closing axis, origin
# between the tips. Suction: origin where the pad's centre meets the surface, z along its inward
# normal (a tower's flank is tilted by its taper, 8.7 deg).
parts:
  - name: tower_bobbin
    mesh: models/tower_bobbin.ply
    symmetry: rotational_z
    mass_kg: 0.9
    grasps:
      - {name: side, part_T_grasp: {position_mm: [0, 0, -15.4], rpy_deg: [90, 0, 0]}}  # at the centre of mass
      - {name: top, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [180, 0, 0]}}
      - {name: bottom, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [0, 0, 0]}}
      # Where the flank's normal, the pad's axis, passes through the centre of mass (z -15.4, the
      # yarn's, towards the wide end): a pad pulling off that line turns the bobbin about its edge.
      - {name: flank, gripper: suction, part_T_grasp: {position_mm: [44.8, 0, -8.5], rpy_deg: [0, -98.7, 0]}}
      # The mandrel into the core tube, from either end: the tube's mouth, 80 mm from the middle.
      - {name: tube_narrow, gripper: mandrel, part_T_grasp: {position_mm: [0, 0, 80], rpy_deg: [180, 0, 0]}}
      - {name: tube_wide, gripper: mandrel, part_T_grasp: {position_mm: [0, 0, -80], rpy_deg: [0, 0, 0]}}
  - name: cheese_bobbin
    mesh: models/cheese_bobbin.ply
    symmetry: rotational_z
    mass_kg: 1.2
    grasps:
      - {name: side, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [90, 0, 0]}}
      - {name: top, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [180, 0, 0]}}
      - {name: bottom, part_T_grasp: {position_mm: [0, 0, 0], rpy_deg: [0, 0, 0]}}
      - {name: flank, gripper: suction, part_T_grasp: {position_mm: [60, 0, 0], rpy_deg: [0, -90, 0]}}
      - {name: tube_top, gripper: mandrel, part_T_grasp: {position_mm: [0, 0, 80], rpy_deg: [180, 0, 0]}}
      - {name: tube_bottom, gripper: mandrel, part_T_grasp: {position_mm: [0, 0, -80], rpy_deg: [0, 0, 0]}}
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
      - {name: pad_pz, gripper: suction, part_T_grasp: {position_mm: [0, 0, 25], rpy_deg: [180, 0, 0]}}
      - {name: pad_nz, gripper: suction, part_T_grasp: {position_mm: [0, 0, -25], rpy_deg: [0, 0, 0]}}
      - {name: pad_py, gripper: suction, part_T_grasp: {position_mm: [0, 25, 0], rpy_deg: [90, 0, 0]}}
      - {name: pad_ny, gripper: suction, part_T_grasp: {position_mm: [0, -25, 0], rpy_deg: [-90, 0, 0]}}
      - {name: pad_px, gripper: suction, part_T_grasp: {position_mm: [25, 0, 0], rpy_deg: [0, -90, 0]}}
      - {name: pad_nx, gripper: suction, part_T_grasp: {position_mm: [-25, 0, 0], rpy_deg: [0, 90, 0]}}

bin:
  inner_size_mm: [600, 420]
  wall_height_mm: 250
  wall_thickness_mm: 10
  base_T_bin: {position_mm: [500, 0, 0], rpy_deg: [0, 0, 0]}

sim:
  time_scale: 4
  scenario: pile
  part_count: 20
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
  # Bobbins that stand on end offer the pad no grasp (the end is the core tube and a ring of yarn
  # around it): the tool pushes the topmost over, and the bin is scanned again.
  push: {max_in_a_row: 3}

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
