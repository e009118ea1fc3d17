# Tactile regrasping (seeds 001 and 000). Per-object physics tuned for 40-60 % failures.
episode:
  shake_cycles: 2
objects:
  cylinder: {mass: 0.25, grip_force: 16.0, friction: 0.5}
  box: {mass: 0.4, grip_force: 16.0, friction: 0.5}
  ball: {mass: 0.2, grip_force: 16.0, friction: 0.5}
  novel: {mass: 0.3, grip_force: 16.0, friction: 0.5}
features:
  atoms: 100
  sparsity: 4
reps:
  epsilon: 1.0
  updates: 5
  samples_per_update: 100
seed: 0
