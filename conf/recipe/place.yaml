# Every stage that sets a held object down on a receiver (the mug on its rack, the plane
# on its shelf), over conf/recipe/grasp.yaml (riemann.fit's default; this file says what a
# place changes). The target lies in free space, ~13 cm from every cloud point, and phi and
# psi1 aim at an anchor on the receiver. What each choice is for, and what it measured:
# docs/recipes.md.
model:
  model_overrides:
    # phi tells the receiver's part (the rack's top peg, the shelf's front) from the rest
    # by shape: 4 layers of 10 cm, 40 cm of reach.
    saliency: {layers: 4, radius: 0.1, max_neighbors: 32}
    preprocess: {spacing: 0.01}  # 1 cm keeps the pegs' shape
  lr_step_epochs: 30
  pool_jitter: 0.0
trainer:
  max_epochs: 40
data:
  stage: place
  # the receiver is not what moves: its colour and pose stay
  color_augmentation: {target_hue: 0.0}
  target_motion: null
  # density tells no part of the receiver from another: a ball near the target thinned
  local_thinning: {probability: 1.0, min_radius: 0.04, max_radius: 0.15, min_keep: 0.2}
