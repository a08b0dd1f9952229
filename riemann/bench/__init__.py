"""``python -m riemann.bench``: where inference and training time goes, per backbone.

Tables (medians of repeated runs, both backbones measured in the same process so their
ratio is side by side):

1. one hidden->hidden layer, forward+backward (max degree 4, 8 channels);
2. one 4-layer network per backbone, max degree 2/3/4, 1k/4k/8192 points at ~1 cm
   spacing, 32 neighbours: forward, forward+backward and peak memory;
3. the whole policy's ``predict`` (pre-processing included) on a raw 8192-point scene
   at the paper and the CPU presets, and paper-preset training memory at batch size 4;
4. the other costs: crop, voxel grid, farthest-point sampling, radius graph, ROI crop,
   edge frames and edge blocks, data loading, the allocator setting, ``torch.compile`` of
   the so2 per-edge work, the fused so2 inference kernel against the PyTorch path (1 and
   ``--threads`` threads), and the size of the runs the so2 layers split their per-edge
   work into.

so2 inference (every forward without gradients: ``predict``, the forward column of the
network table) runs through the fused kernel (:mod:`riemann.nn.so2.kernel`); forward+backward
and training through the PyTorch path.

Peak memory is the peak resident set of a fresh subprocess (default allocator) above
its resident set just before the measured call. Configurations whose forward pass
exceeds ``--budget`` seconds are reported as skipped, and larger ones are not tried.
Writes ``results/bench/<machine>.md`` and prints it. ``--quick`` runs a small subset
(under a minute) as a smoke test.

Modules: :mod:`.timing` (medians, interleaved runs, the allocator setting), :mod:`.memory`
(peak memory in a fresh interpreter), :mod:`.workloads` (scenes, a layer, a network, a
training step), :mod:`.sections` (one function per table), :mod:`.report` (Markdown),
:mod:`.cli`; :mod:`.parity` is the learning check of so2 against tp on one local task.
"""

from riemann.bench.cli import main
from riemann.bench.timing import Timing, measure

__all__ = ["Timing", "main", "measure"]
