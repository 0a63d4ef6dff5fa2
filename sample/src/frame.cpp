#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>

#include "octomesh/sample.h"

namespace octomesh {

Frame Frame::uniform(const Bounds& b, const FrameOptions& o) {
  if (o.padding < 1) throw GridError("padding must be at least one cell");
  const double longest = b.longest_side();
  double h = 0;
  if (o.voxel_size > 0) {
    h = o.voxel_size;
  } else {
    if (o.resolution < 1) throw GridError("resolution must be at least 1");
    h = longest / o.resolution;
  }
  if (!(longest > 0)) {
    // A flat or point-like input: only a given voxel size defines the spacing.
    if (!(o.voxel_size > 0))
      throw GridError("the input's bounding box has zero size; give --voxel-size");
  }
  if (!std::isfinite(h) || !(h > 0)) throw GridError("invalid voxel size");
  Frame f;
  for (int a = 0; a < 3; ++a) {
    const double extent = b.hi[a] - b.lo[a];
    const double ratio = extent / h;
    if (!(ratio < max_cells_per_axis)) throw GridError("too many cells along an axis for this voxel size");
    // Whole cells cover the extent (a rounding slack keeps exact fits exact), plus padding.
    const auto inner = static_cast<std::uint32_t>(std::max(1.0, std::ceil(ratio - 1e-9)));
    const std::uint32_t n = inner + 2u * static_cast<std::uint32_t>(o.padding);
    if (n > max_cells_per_axis) throw GridError("too many cells along an axis for this voxel size");
    f.planes_[a].resize(n + 1);
    const double start = b.lo[a] - o.padding * h;
    for (std::uint32_t i = 0; i <= n; ++i) f.planes_[a][i] = start + static_cast<double>(i) * h;
  }
  f.uniform_ = true;
  f.finish();
  return f;
}

Frame Frame::from_planes(std::array<std::vector<double>, 3> planes, const Bounds& b) {
  static const char* names[3] = {"x", "y", "z"};
  Frame f;
  for (int a = 0; a < 3; ++a) {
    const auto& p = planes[a];
    if (p.size() < 2) throw GridError(std::string("mesh lines: '") + names[a] + "' needs at least two planes");
    if (p.size() - 1 > max_cells_per_axis) throw GridError(std::string("mesh lines: too many planes in ") + names[a]);
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (!std::isfinite(p[i])) throw GridError(std::string("mesh lines: non-finite value in '") + names[a] + "'");
      if (i && !(p[i] > p[i - 1]))
        throw GridError(std::string("mesh lines: '") + names[a] + "' is not strictly increasing at index " +
                        std::to_string(i));
    }
    // The surface must stay strictly inside the outer cells so no crossing sits on the border.
    if (!(p.size() >= 3 && p[1] <= b.lo[a] && p[p.size() - 2] >= b.hi[a]))
      throw GridError(std::string("mesh lines: the planes in '") + names[a] +
                      "' must enclose the model's bounding box [" + std::to_string(b.lo[a]) + ", " +
                      std::to_string(b.hi[a]) + "] with at least one cell to spare on each side");
  }
  f.planes_ = std::move(planes);
  f.uniform_ = false;
  f.finish();
  return f;
}

void Frame::finish() {
  min_spacing_ = std::numeric_limits<double>::infinity();
  max_spacing_ = 0;
  double radius = 0;
  for (int a = 0; a < 3; ++a) {
    const auto& p = planes_[a];
    centre_[a] = 0.5 * (p.front() + p.back());
    radius = std::max(radius, 0.5 * (p.back() - p.front()));
    for (std::size_t i = 1; i < p.size(); ++i) {
      min_spacing_ = std::min(min_spacing_, p[i] - p[i - 1]);
      max_spacing_ = std::max(max_spacing_, p[i] - p[i - 1]);
    }
  }
  // Above the float rounding of Embree's local coordinates, far below a cell: the lines
  // are cast that far off the planes, while the nodes' boxes stay on them. 64 float steps
  // at the frame's radius where that is at most a 64th of a cell; beyond (cells of fewer
  // than 4096 steps: top-down from N = 256 with 16 levels below the cell, 2^12 cells per
  // side and more), a 64th of a cell, and never under 4 steps, which still keep a ray off
  // a face that lies on a plane. 64 steps were 6% of a cell at 2^14 cells per side and two
  // cells at 2^19: the leaves' vertices, kept in their boxes, no longer fit their lines'
  // crossings, and the mesh folded and opened there.
  const double step = static_cast<double>(FLT_EPSILON) * radius;
  perturbation_ = std::max(1e-3 * min_spacing_, std::min(64 * step, std::max(min_spacing_ / 64, 4 * step)));
}

Box Frame::cell_box(std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
  return {Vec3(planes_[0][i], planes_[1][j], planes_[2][k]),
          Vec3(planes_[0][i + 1], planes_[1][j + 1], planes_[2][k + 1])};
}

std::uint32_t Frame::plane_at_or_above(int axis, double x) const {
  const std::vector<double>& p = planes_[axis];
  const std::size_t n = p.size();
  const double step = n > 1 ? (p.back() - p.front()) / static_cast<double>(n - 1) : 0;
  if (step > 0) {
    const double guess = std::ceil((x - p.front()) / step);
    if (guess <= 0) {
      if (!(p.front() < x)) return 0;
    } else if (guess < static_cast<double>(n)) {
      auto i = static_cast<std::size_t>(guess);
      for (int k = 0; k < 4; ++k) {
        if (i > 0 && !(p[i - 1] < x)) --i;
        else if (i < n && p[i] < x) ++i;
        else return static_cast<std::uint32_t>(i);  // p[i - 1] < x <= p[i]
      }
    } else if (p.back() < x) {
      return static_cast<std::uint32_t>(n);
    }
  }
  return static_cast<std::uint32_t>(std::lower_bound(p.begin(), p.end(), x) - p.begin());
}

Bounds Frame::domain() const {
  Bounds b;
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = planes_[a].front();
    b.hi[a] = planes_[a].back();
  }
  return b;
}

}  // namespace octomesh
