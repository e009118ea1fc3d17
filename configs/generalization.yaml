# Seed 002 §IV-B and §IV-C: the seven policies, then Table I (every policy on the six
# objects, 20 trials) and Table II (posture errors; the seed tested its best two policies
# along x; here y and yaw too). `gps sweep generalization` runs it; run it again to resume.
runs: [cylinder, cube, sphere, cylinder_cube, sphere_cylinder, sphere_cube, sphere_cylinder_cube]
seeds: [0]
# one torch thread per job: the sweep runs one job per core
set: [torch_threads=1]
generalization:
  objects: [cylinder, cube, sphere, duck, nut, mechanical_part]
  trials: 20
robustness:
  runs: [sphere_cylinder_cube, sphere_cube]
  axes: [x, y, yaw]
  offsets_cm: [0.5, 1.0, 1.5]
  offsets_deg: [5, 10, 15]
  trials: 5
