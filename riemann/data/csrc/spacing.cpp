// Farthest-point sampling that stops at a spacing (riemann/data/sampling.py,
// spaced_indices), exact and in about O(n log n) instead of the O(n k) of a sampler that
// updates every point at every pick.
//
// Each pick p is the point farthest from those kept; a point q moves closer to the kept
// set only if |q - p| is below its own nearest distance, which is at most p's. So only
// the points within p's nearest distance of p are visited, through a grid of cells one
// spacing wide, and the farthest point is the top of a max-heap whose stale entries (a
// point's older, larger distances) are dropped when they surface. Ties go to the lower
// index, as numpy's argmax and open3d's sampler take them. A cell's points run on into
// the next cell's along the last axis, so a row of cells is one contiguous range.
//
// Squared distances are (dx dx + dy dy) + dz dz in double, without fused multiply-adds
// (built with -ffp-contract=off), as the numpy loop computes them.

#include <torch/extension.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <vector>

namespace {

struct Entry {
  double nearest;
  int64_t index;
  bool operator<(const Entry& o) const {  // the heap's top: largest distance, lowest index
    return nearest < o.nearest || (nearest == o.nearest && index > o.index);
  }
};

inline double squared_distance(const double* a, const double* b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return dx * dx + dy * dy + dz * dz;
}

// Points bucketed by cell of a dense cubic grid over their bounding box (at most
// kMaxCells cells: the cells grow where the box is large against the spacing).
struct Grid {
  static constexpr int64_t kMaxCells = 1 << 22;
  double cell;
  double origin[3];
  int64_t dims[3];
  std::vector<int64_t> start;  // first entry of each cell in `order` (cells + 1)
  std::vector<int64_t> order;  // point indices, cell by cell

  int64_t axis(double x, int d) const {
    const int64_t i = static_cast<int64_t>(std::floor((x - origin[d]) / cell));
    return std::min(std::max<int64_t>(i, 0), dims[d] - 1);
  }

  int64_t flat(const double* p) const {
    return (axis(p[0], 0) * dims[1] + axis(p[1], 1)) * dims[2] + axis(p[2], 2);
  }

  Grid(const double* pts, int64_t n, double spacing) : cell(spacing), order(n) {
    double extent[3];
    for (int d = 0; d < 3; ++d) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (int64_t i = 0; i < n; ++i) {
        lo = std::min(lo, pts[3 * i + d]);
        hi = std::max(hi, pts[3 * i + d]);
      }
      origin[d] = lo;
      extent[d] = hi - lo;
    }
    auto cells = [&] {
      int64_t total = 1;
      for (int d = 0; d < 3; ++d) total *= (dims[d] = static_cast<int64_t>(extent[d] / cell) + 1);
      return total;
    };
    while (cells() > kMaxCells) cell *= 2;
    const int64_t total = cells();
    start.assign(total + 1, 0);
    std::vector<int64_t> of(n);
    for (int64_t i = 0; i < n; ++i) ++start[(of[i] = flat(pts + 3 * i)) + 1];
    for (int64_t c = 0; c < total; ++c) start[c + 1] += start[c];
    std::vector<int64_t> fill(start.begin(), start.end() - 1);
    for (int64_t i = 0; i < n; ++i) order[fill[of[i]]++] = i;
  }

  // Calls visit(q) for every point q in the cells that a ball of radius r around p meets.
  template <typename F>
  void around(const double* p, double r, F&& visit) const {
    int64_t lo[3], hi[3];
    for (int d = 0; d < 3; ++d) {
      lo[d] = axis(p[d] - r, d);
      hi[d] = axis(p[d] + r, d);
    }
    for (int64_t i = lo[0]; i <= hi[0]; ++i)
      for (int64_t j = lo[1]; j <= hi[1]; ++j) {
        const int64_t row = (i * dims[1] + j) * dims[2];
        for (int64_t s = start[row + lo[2]]; s < start[row + hi[2] + 1]; ++s) visit(order[s]);
      }
  }
};

}  // namespace

// Sorted indices of the farthest-point sample of `xyz` (n, 3) from `start` that stops once
// every point lies within `spacing` of a kept one.
torch::Tensor spaced_indices(torch::Tensor xyz, double spacing, int64_t start) {
  TORCH_CHECK(xyz.dim() == 2 && xyz.size(1) == 3, "spaced_indices: xyz must be (N, 3)");
  TORCH_CHECK(spacing > 0, "spaced_indices: spacing must be positive");
  const int64_t n = xyz.size(0);
  TORCH_CHECK(0 <= start && start < n, "spaced_indices: start must index one of the ", n,
              " points");
  auto points = xyz.to(torch::kDouble).contiguous();
  const double* pts = points.data_ptr<double>();
  const double limit = spacing * spacing;
  const Grid grid(pts, n, spacing);
  std::vector<double> nearest(n, std::numeric_limits<double>::infinity());
  std::vector<char> kept(n, 0);
  std::vector<int64_t> picks;
  std::priority_queue<Entry> heap;
  int64_t pick = start;
  while (true) {
    picks.push_back(pick);
    kept[pick] = 1;
    const double* p = pts + 3 * pick;
    auto visit = [&](int64_t q) {
      const double d = squared_distance(pts + 3 * q, p);
      if (d < nearest[q]) {
        nearest[q] = d;
        if (!kept[q] && d >= limit) heap.push({d, q});
      }
    };
    // Only points within the pick's own nearest distance (+inf at first) can come closer.
    if (std::isinf(nearest[pick])) {
      for (int64_t q = 0; q < n; ++q) visit(q);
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
  m.def("spaced_indices", &spaced_indices, "Farthest-point sample stopped at a spacing");
}
