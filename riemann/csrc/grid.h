// Points bucketed by the cells of a dense cubic grid: the neighbourhood searches of the
// C++ extensions (riemann/data/csrc/spacing.cpp, riemann/nn/csrc/radius_graph.cpp) visit
// only the cells that a ball around a point meets.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace riemann {

inline double squared_distance(const double* a, const double* b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return dx * dx + dy * dy + dz * dz;
}

// A grid of cells `cell` wide over the points' bounding box (at most kMaxCells cells: the
// cells grow where the box is large against `cell`). A cell's points run on into the next
// cell's along the last axis, so a row of cells is one contiguous range of `order`, and
// `coords` holds the points' coordinates in that order, so that a search reads them from
// contiguous memory.
struct Grid {
  static constexpr int64_t kMaxCells = 1 << 22;
  double cell;
  double origin[3];
  int64_t dims[3];
  std::vector<int64_t> start;  // first entry of each cell in `order` (cells + 1)
  std::vector<int64_t> order;  // point indices, cell by cell
  std::vector<double> coords;  // (n, 3) in the order of `order`

  int64_t axis(double x, int d) const {
    const int64_t i = static_cast<int64_t>(std::floor((x - origin[d]) / cell));
    return std::min(std::max<int64_t>(i, 0), dims[d] - 1);
  }

  int64_t flat(const double* p) const {
    return (axis(p[0], 0) * dims[1] + axis(p[1], 1)) * dims[2] + axis(p[2], 2);
  }

  Grid(const double* pts, int64_t n, double width) : cell(width), order(n), coords(3 * n) {
    double extent[3];
    for (int d = 0; d < 3; ++d) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (int64_t i = 0; i < n; ++i) {
        lo = std::min(lo, pts[3 * i + d]);
        hi = std::max(hi, pts[3 * i + d]);
      }
      origin[d] = n ? lo : 0.0;
      extent[d] = n ? hi - lo : 0.0;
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
    for (int64_t s = 0; s < n; ++s) std::copy_n(pts + 3 * order[s], 3, coords.data() + 3 * s);
  }

  // How far x lies outside cell i along axis d (0 inside).
  double gap(double x, int64_t i, int d) const {
    const double lo = origin[d] + i * cell;
    return std::max({0.0, lo - x, x - (lo + cell)});
  }

  // Calls rows(begin, end) for the ranges [begin, end) of `order` (and `coords`) of the
  // cells that a ball of radius r around p meets: rows of cells along the last axis, each
  // cut to the ball's extent there.
  template <typename F>
  void around_rows(const double* p, double r, F&& rows) const {
    const double r2 = r * r;
    for (int64_t i = axis(p[0] - r, 0), i_end = axis(p[0] + r, 0); i <= i_end; ++i) {
      const double gx = gap(p[0], i, 0);
      for (int64_t j = axis(p[1] - r, 1), j_end = axis(p[1] + r, 1); j <= j_end; ++j) {
        const double gy = gap(p[1], j, 1), rest = r2 - gx * gx - gy * gy;
        if (rest < 0) continue;
        const double half = std::sqrt(rest);
        const int64_t row = (i * dims[1] + j) * dims[2];
        rows(start[row + axis(p[2] - half, 2)], start[row + axis(p[2] + half, 2) + 1]);
      }
    }
  }

  // Calls visit(q, xyz of q) for every point q of those cells.
  template <typename F>
  void around(const double* p, double r, F&& visit) const {
    around_rows(p, r, [&](int64_t begin, int64_t end) {
      for (int64_t s = begin; s < end; ++s) visit(order[s], coords.data() + 3 * s);
    });
  }
};

}  // namespace riemann
