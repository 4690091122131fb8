# The simulated conveyor cell's vision: a 640 x 480 colour camera looking straight down at the belt
# (4 px/mm), the 12 screwdriver-bit classes, picker's own detector and classifier. Run it on an image with
#   picker detect --image FRAME.png --config firmware_cfg/conveyor.yaml
# Every key: docs/configuration.md (the conveyor section).
station:
  name: sim-conveyor-1

conveyor:
  camera:
    image_size: [640, 480]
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
