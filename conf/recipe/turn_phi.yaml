# Over conf/recipe/sim_turn.yaml, for the faucet's turn: phi of 3 layers of 8 cm (24 cm of
# reach; sim.yaml's 2 of 6 cm: 12 cm), as the anchor recipes have, so that it finds the
# hand beside the lever at every control step of the closed loop. With 12 cm its point
# jumped to a distractor 28-42 cm away in some steps of a DO episode, and the direction
# read there was 60-125 degrees off, so the turn ran out of its 14 steps (turn: not turned
# in 6 of 20 DO episodes and 7 of 20 ALL; a throwaway probe of seed 100013).
model:
  model_overrides:
    saliency: {layers: 3, radius: 0.08, max_neighbors: 32}
