# Over a stage's recipe (conf/tasks/plane_on_shelf.yaml's place): every training sample is
# voxelised on a grid laid in a random frame (riemann/data/datamodule.py, DemoDataset), so
# that the network learns the scene, not one discretisation of it. A stage that keeps
# every voxel (deep_phi.yaml: no point budget) otherwise sees the same points of each demo
# in every epoch. The plane place trained without it read 1 of 40 held-out T shelves the
# wrong way round once the whole scene was turned (D_geo 2.05); with it none, the gap
# between the turned scene's prediction and the turned prediction fell from 0.138 to 0.060
# (networks alone) and 0.113 to 0.015 (refined), and physics success was the same in every
# setting (49 / 50 / 44 / 49 / 40 of 50; python -m riemann.bench.rigid, results/tables/).
data:
  random_grid: true
