# Beltran-Hernandez et al., "Learning to Grasp with Primitive Shaped Object Policies",
# §IV-B and §IV-C: the seven policies, then Table I (every
# policy on the six objects) and Table II (posture errors; the paper tested its best two
# policies along x; here the three-shape policy along x, y and yaw).
# `gps sweep generalization` runs it; run it again to resume.
runs: [cylinder, cube, sphere, cylinder_cube, sphere_cylinder, sphere_cube, sphere_cylinder_cube]
seeds: [0]
# one torch thread per job: the sweep runs one job per core
set: [torch_threads=1]
# Table I: every trial draws a posture error uniform within +-1 cm in x and y and +-10 deg
# in yaw, so that the image has to correct it; each policy is also evaluated blind (the
# empty scene in place of the camera frame).
generalization:
  objects: [cylinder, cube, sphere, duck, nut, mechanical_part]
  trials: 10
  posture_error: [0.01, 0.01]   # metres
  posture_error_yaw: 10         # degrees
  ablations: [image]
robustness:
  runs: [sphere_cylinder_cube]
  axes: [x, y, yaw]
  offsets: [0.005, 0.01, 0.015]  # metres, along x and y
  offsets_yaw: [5, 10, 15]       # degrees
  trials: 10
