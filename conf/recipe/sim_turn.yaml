# Turn Faucet's turn stage (over conf/recipe/sim_pick.yaml): the target is the hand where
# the grasp left it, beside the lever, and the policy predicts the opening direction as a
# fourth vector field; the runner re-predicts it from a fresh cloud at every control step.
model:
  model_overrides:
    direction: true
data:
  stage: turn
