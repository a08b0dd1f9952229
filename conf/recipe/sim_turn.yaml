# Turn Faucet's turn stage (over conf/recipe/sim_pick.yaml): the policy predicts the opening
# direction as a fourth vector field. INTERIM: being tuned this session.
model:
  model_overrides:
    r1: 0.16
    r2: 0.03
    direction: true
    preprocess: {voxel_size: 0.01, max_points: 4096}
    translation: {radius: 0.08, max_neighbors: 48}
    orientation: {radius: 0.08, max_neighbors: 64}
data:
  stage: turn
