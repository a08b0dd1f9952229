// The capped radius graph of one cloud (riemann/nn/graph.py): each point's `k` nearest
// other points within `radius`, through a grid of cells half a radius wide (grid.h), so
// each point looks only at the points of the cells its ball meets.
//
// Ties at the cap go to the lower index (nearer first, then lower index), so the edge set
// is a function of the distances alone: the same under any rigid motion of the cloud up
// to the rounding of its coordinates. Squared distances are (dx dx + dy dy) + dz dz in
// double without fused multiply-adds (-ffp-contract=off), as scipy's cKDTree computes
// them, and an edge is kept where the root of that is at most `radius`.

#include <ATen/Parallel.h>
#include <torch/extension.h>

#include <utility>

#include "grid.h"

// (src, dst) of the graph, sorted by dst and, within each dst, nearest first.
std::vector<torch::Tensor> radius_graph(torch::Tensor xyz, double radius, int64_t k) {
  TORCH_CHECK(xyz.dim() == 2 && xyz.size(1) == 3, "radius_graph: xyz must be (N, 3)");
  TORCH_CHECK(radius > 0 && k > 0, "radius_graph: radius and the cap must be positive");
  const int64_t n = xyz.size(0);
  auto points = xyz.to(torch::kDouble).contiguous();
  const double* pts = points.data_ptr<double>();
  const riemann::Grid grid(pts, n, radius / 2);
  const double limit = radius * radius * (1 + 1e-12);  // the root decides at the boundary
  auto neighbours = torch::empty({n, k}, torch::kLong);
  auto counts = torch::empty({n}, torch::kLong);
  int64_t* nbr = neighbours.data_ptr<int64_t>();
  int64_t* count = counts.data_ptr<int64_t>();
  at::parallel_for(0, n, 64, [&](int64_t begin, int64_t end) {
    std::vector<std::pair<double, int64_t>> near;
    std::vector<double> d(n);
    for (int64_t i = begin; i < end; ++i) {
      near.clear();
      const double* p = pts + 3 * i;
      grid.around_rows(p, radius, [&](int64_t first, int64_t last) {
        const double* at = grid.coords.data();
#pragma omp simd
        for (int64_t s = first; s < last; ++s)
          d[s - first] = riemann::squared_distance(at + 3 * s, p);
        for (int64_t s = first; s < last; ++s) {
          const double ds = d[s - first];
          if (ds <= limit && grid.order[s] != i && std::sqrt(ds) <= radius)
            near.emplace_back(ds, grid.order[s]);
        }
      });
      const int64_t m = std::min<int64_t>(k, near.size());
      if (m < static_cast<int64_t>(near.size()))
        std::nth_element(near.begin(), near.begin() + m, near.end());
      std::sort(near.begin(), near.begin() + m);
      for (int64_t j = 0; j < m; ++j) nbr[i * k + j] = near[j].second;
      count[i] = m;
    }
  });
  auto slots = torch::arange(k, torch::kLong).unsqueeze(0) < counts.unsqueeze(1);
  auto src = neighbours.masked_select(slots);
  auto dst = torch::arange(n, torch::kLong).repeat_interleave(counts);
  return {src, dst};
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("radius_graph", &radius_graph, "Capped radius graph of one cloud");
}
