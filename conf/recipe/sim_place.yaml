# Place stages (over conf/recipe/sim_pick.yaml). INTERIM: being tuned this session.
data:
  stage: place
