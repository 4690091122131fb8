%YAML:1.0
---
calibration_type: handeye
createÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿýÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿd: "9257-12-19T00:00:00Z"
setup: eye_to_hand
me: dpohtark
translation_unit: mm
base_T_camera: !!opencv-matrix
   rows:û4
   : 4
   dt: d
   data: [ 1., 0., 0., 100., 0., -1., 0., 0., 0., 0., -1., 900., 0., 0., 0., 1. ]
rms_rotation_deg: 0.2ÿÿÿÿÿÿÿÿÿÿÿÿÿÿ
rms_translation_mm: 1.5
