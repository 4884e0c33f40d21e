# twin replay --calibration: scanner mounts on base_link and estimator settings (all optional)
scanners:
  - {name: scanner_front_left, mount: [1.2, 0.7, 0.785398]}     # [x_m, y_m, yaw_rad]
  - {name: scanner_rear_right, mount: [-1.2, -0.7, -2.356194]}
reflector_threshold: 1200   # echo amplitude at or above which a beam is a reflector
range_sigma_m: 0.005
repeat_count: 5
map_sigma_m: 0.02
