# A stage that moves a grasped part along a direction (the faucet's turn), over
# conf/recipe/grasp.yaml: the target is the hand where the grasp left it, and the policy
# predicts the opening direction as a fourth vector field; the runner re-predicts it from
# a fresh cloud at every control step.
model:
  model_overrides:
    direction: true
data:
  stage: turn
