# Tactile regrasping (seeds 001 and 000). Per-object masses piloted (40 grasps each, seed 99)
# for 40-60 % failures: box 0.4 kg 55 %, ball 0.1 kg 45 %, novel 0.2 kg 48 % failures.
episode:
  shake_cycles: 2
  # a length in metres: start the approach with every finger that far from the object, not
  # teleported to the pre-grasp pose (where a finger starts inside the cylinder or the box in
  # 38-46 % of grasps); harder and not re-based yet (docs/regrasp-rounds.md round 8)
  approach_clearance: null
objects:
  cylinder: {mass: 0.25, grip_force: 16.0, friction: 0.5}
  box: {mass: 0.4, grip_force: 16.0, friction: 0.5}
  ball: {mass: 0.1, grip_force: 16.0, friction: 0.5}
  novel: {mass: 0.2, grip_force: 16.0, friction: 0.5}
features:
  atoms: 100
  sparsity: 4
# REPS explores in the adjustment (contextual REPS; measured better than the seed's search
# over the 30 weights, "parameter": docs/regrasp-rounds.md round 3); 10 updates of 100 regrasps.
reps:
  epsilon: 1.0
  updates: 10
  samples_per_update: 100
  exploration: action
  # true: affine policy W [phi; 1] (36 weights), measured in docs/regrasp-rounds.md round 5 (box +7
  # points after one regrasp, cylinder -4); false is the seed's linear 30-weight map.
  bias: false
  # K > 1: a mixture of K maps refitted by EM (needs exploration: action). With bias: true it
  # learned the box's -46 deg turn but held 59-63 % after one regrasp (docs/regrasp-rounds.md round 6).
  modes: 1
  # L > 1: each update's fit also rereads the L-1 batches before it. reuse 3 held 79.0 % of
  # cylinder grasps after one regrasp by the mean, 75.7 % sampled (docs/regrasp-rounds.md round 14).
  reuse: 1
  # linear | quadratic: contextual REPS, each regrasp's reward measured against a value
  # baseline V(phi) fitted in the dual (Deisenroth et al. 2013 sec. 2.4.3); none: the seed's.
  # quadratic held 80.7 / 87.7 / 93.3 % of cylinder grasps after 1 / 2 / 3 regrasps by the
  # mean, against 79.3 / 85.3 / 89.0 % (docs/regrasp-rounds.md round 15). samples_per_update: 200
  # with min_std: 0.3 (a floor on the exploration) held 81.7 / 91.0 / 92.7 %, and 82.3 / 89.3 /
  # 92.0 % with seed: 1 (sampled, eval --act sample: 77.7 and 74.7 % after one regrasp); with
  # baseline: quadratic as well, 80.3 / 88.0 / 90.7 % (round 16). min_std: 0.3 for every
  # object, with samples_per_update: 200 or updates: 20, lifts the ball 5-10 points by the
  # mean and costs the combined policy 2.7-8.0 points on the box (round 17): off, but on for
  # the ball alone (object_reps below).
  baseline: none
  # rho > 0: each update's regression is the MAP fit under a Gaussian prior centred on the
  # old map (rho = 1 counts it as much as the batch), so a map of many weights gathers its
  # columns over several batches (action exploration, one mode); 0: the seed's fit. rho = 2
  # on the ball's 15 inputs lagged over 10 updates: 65.9 % after one regrasp over three draws
  # against 72.0 % (docs/regrasp-rounds.md round 25).
  mean_prior: 0.0
  # [fingers, wrench]: the policy also reads a whitened PCA (modality_components inputs) of the
  # pooled finger joints and wrist force-torque, still a linear map (docs/regrasp-rounds.md
  # round 24); []: the seed's 5 tactile inputs. distill.modalities does the same for the network.
  # With reuse: 3 and 20 updates the ball's teacher holds 72.7 % after one regrasp over three
  # draws, against 72.0 % shipped (10 updates) and 70.6 % shipped at 20 (round 26).
  modalities: []
  modality_components: 5
# Per object, reps values that differ from the ones above. The ball's search with 200 regrasps
# per update and the floor: over four distillations each, its combined policy holds 71.0 % of
# ball grasps against 66.2 % (Welch p = 0.010), the other objects within 1.1 points
# (docs/regrasp-rounds.md round 18).
object_reps:
  ball: {samples_per_update: 200, min_std: 0.3}
# < 1: the mirror-odd inputs read only that first share of the sensing window; 0.25 gave the
# cylinder 78.3 % after one regrasp against 80.0 % (round 6).
odd_window: 1.0
# distill.transfer_data {OBJECT: FOLDER} (more transfer grasps) and distill.teacher_inputs: true
# (the net also reads each teacher's 5 inputs) raise the fit's test R2 0.57 -> 0.67 and leave
# the combined policy within noise (docs/regrasp-rounds.md round 7): both left at their defaults.
# distill.targets: search fits the results of `gps regrasp search` (per-grasp tries around
# each teacher, paid by the REPS reward; docs/regrasp-rounds.md round 11) instead of the teachers.
# The shipped table keeps the seed's method, the teachers.
# gps regrasp mdgps: search-and-distil iterations from the teachers (MDGPS; iteration 2 held
# 85.0 / 66.7 / 70.3 % and 81.8 % on the novel object over four distillations, round 20).
mdgps:
  iterations: 2
seed: 0
