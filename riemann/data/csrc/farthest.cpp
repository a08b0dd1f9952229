// Farthest-point sampling (riemann/data/sampling.py) that stops at a spacing, at a count or
// at both, exact and in about O(n log n) instead of the O(n k) of a sampler that updates
// every point at every pick.
//
// Each pick p is the point farthest from those kept; a point q moves closer to the kept
// set only if |q - p| is below its own nearest distance, which is at most p's. So only
// the points within p's nearest distance of p are visited, through a grid (grid.h), and
// the farthest point is the top of a max-heap whose stale entries (a point's older, larger
// distances) are dropped when they surface. Ties go to the lower index, as numpy's argmax
// and open3d's sampler take them. The grid's cells are one spacing wide, or, for a count
// alone, about as wide as the count's points would lie apart on a surface: any width
// gives the same picks, and this one visits few points per pick.
//
// Squared distances are (dx dx + dy dy) + dz dz in double, without fused multiply-adds
// (built with -ffp-contract=off), as numpy and open3d compute them.

#include <torch/extension.h>

#include <queue>

#include "grid.h"

namespace {

struct Entry {
  double nearest;
  int64_t index;
  bool operator<(const Entry& o) const {  // the heap's top: largest distance, lowest index
    return nearest < o.nearest || (nearest == o.nearest && index > o.index);
  }
};

double cell_width(const double* pts, int64_t n, double spacing, int64_t count) {
  if (spacing > 0) return spacing;
  double lo[3], hi[3];
  for (int d = 0; d < 3; ++d) {
    lo[d] = std::numeric_limits<double>::infinity();
    hi[d] = -lo[d];
  }
  for (int64_t i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) {
      lo[d] = std::min(lo[d], pts[3 * i + d]);
      hi[d] = std::max(hi[d], pts[3 * i + d]);
    }
  const double diagonal = std::sqrt(riemann::squared_distance(lo, hi));
  return std::max(diagonal / std::sqrt(static_cast<double>(count)), 1e-9);
}

}  // namespace

// Sorted indices of the farthest-point sample of `xyz` (n, 3) from `start` that stops once
// every point lies within `spacing` of a kept one (spacing > 0) or once it holds `count`
// points (count > 0), whichever comes first.
torch::Tensor farthest_indices(torch::Tensor xyz, double spacing, int64_t count, int64_t start) {
  TORCH_CHECK(xyz.dim() == 2 && xyz.size(1) == 3, "farthest_indices: xyz must be (N, 3)");
  TORCH_CHECK(spacing > 0 || count > 0, "farthest_indices: give a positive spacing or count");
  const int64_t n = xyz.size(0);
  TORCH_CHECK(0 <= start && start < n, "farthest_indices: start must index one of the ", n,
              " points");
  auto points = xyz.to(torch::kDouble).contiguous();
  const double* pts = points.data_ptr<double>();
  const double limit = spacing > 0 ? spacing * spacing : 0.0;
  const int64_t budget = count > 0 ? std::min(count, n) : n;
  const riemann::Grid grid(pts, n, cell_width(pts, n, spacing, budget));
  std::vector<double> nearest(n, std::numeric_limits<double>::infinity());
  std::vector<char> kept(n, 0);
  std::vector<int64_t> picks;
  std::priority_queue<Entry> heap;
  int64_t pick = start;
  while (true) {
    picks.push_back(pick);
    kept[pick] = 1;
    if (static_cast<int64_t>(picks.size()) == budget) break;
    const double* p = pts + 3 * pick;
    auto visit = [&](int64_t q, const double* at) {
      const double d = riemann::squared_distance(at, p);
      if (d < nearest[q]) {
        nearest[q] = d;
        if (!kept[q] && d >= limit) heap.push({d, q});
      }
    };
    // Only points within the pick's own nearest distance (+inf at first) can come closer.
    if (std::isinf(nearest[pick])) {
      for (int64_t q = 0; q < n; ++q) visit(q, pts + 3 * q);
    } else {
      grid.around(p, std::sqrt(nearest[pick]), visit);
    }
    while (!heap.empty() &&
           (kept[heap.top().index] || heap.top().nearest != nearest[heap.top().index]))
      heap.pop();  // stale: kept since, or closer now
    if (heap.empty()) break;  // every point within the spacing
    pick = heap.top().index;
    heap.pop();
  }
  std::sort(picks.begin(), picks.end());
  return torch::tensor(picks, torch::kLong);
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("farthest_indices", &farthest_indices,
        "Farthest-point sample stopped at a spacing or a count");
}
