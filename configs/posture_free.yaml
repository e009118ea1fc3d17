# Beyond Beltran-Hernandez et al.: the three-shape policy without a grasp posture. The policy sees
# only the camera image and the robot state and must find the object anywhere in the placement
# region; the local controllers and the cost still use the true posture.
# The image reaches the fully connected layers only through the object estimate (not the raw
# feature points), which carries over to shapes the policy was not trained on. One MDGPS
# iteration: later C-steps let the local controllers drift from what they grasped with towards
# a policy that cannot follow them yet, and this policy imitates them as they are.
objects: [sphere, cylinder, cube]
policy: {observe_posture: false, network: {fc_feature_points: false}}
stage1: {iterations: 15, samples_per_iteration: 30, target_success: 0.5}
stage2: {algorithm: mdgps, iterations: 1, samples_per_iteration: 30}
