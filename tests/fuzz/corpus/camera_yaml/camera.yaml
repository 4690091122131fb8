width: 512
height: 424
fx: 365.5
fy: 365.5
cx: 254.9
cy: 205.4
depth_unit_mm: 1
