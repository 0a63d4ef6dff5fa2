// The generalized winding number of a triangle soup (Jacobson et al. 2013), evaluated
// hierarchically as Barill et al. 2018 do: far from a cluster of triangles its solid
// angle is the kernel's Taylor expansion to second order about the cluster's
// area-weighted centroid (the dipole of its vector area, then its first and second
// moments, exact per triangle); near it, the exact solid angle of each triangle (Van
// Oosterom and Strackee 1983). Measured around a sphere: the dipole alone is off by 0.021
// at 2.5 radii, dipole and first moment by 0.039 (curved patches: the dipole's own
// second-order errors nearly cancel), all three terms by 0.0023.
#include <algorithm>
#include <array>
#include <cmath>

#include "octomesh/solid.h"

namespace octomesh {

namespace {

constexpr std::uint32_t leaf_size = 8;

/// Signed solid angle of triangle (a, b, c) seen from the origin: positive when the
/// origin is behind it (on the side its counter-clockwise normal points away from).
double solid_angle(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double num = a.dot(b.cross(c));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return 2 * std::atan2(num, den);
}

}  // namespace

struct WindingNumber::Node {
  Vec3 centroid = Vec3::Zero();     // area-weighted
  Vec3 vector_area = Vec3::Zero();  // sum of area * unit normal
  // The next two terms of the expansion about the centroid c: M = sum a (g - c)^T and, per
  // component i of the area vectors a, C_i = sum a_i ((g - c)(g - c)^T + S) with S the
  // triangle's own second moment over its area (g: the triangle's centroid).
  Eigen::Matrix3d first = Eigen::Matrix3d::Zero();
  std::array<Eigen::Matrix3d, 3> second{Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero()};
  double radius = 0;                // every vertex of the cluster lies within it of the centroid
  std::uint32_t begin = 0, end = 0;  // triangles in order_ (leaves)
  std::uint32_t child = 0;           // first of two children; 0 for a leaf
};

WindingNumber::WindingNumber(const TriangleMesh& mesh, const Vec3& centre, double accuracy)
    : centre_(centre), beta2_(accuracy * accuracy) {
  const std::size_t nt = mesh.triangle_count();
  corners_.resize(3 * nt);
  std::vector<Vec3> centroid(nt), area(nt);
  for (std::size_t t = 0; t < nt; ++t) {
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t k = mesh.tri[3 * t + c];
      corners_[3 * t + c] = Vec3(mesh.xyz[3 * k], mesh.xyz[3 * k + 1], mesh.xyz[3 * k + 2]) - centre;
    }
    const Vec3 &a = corners_[3 * t], &b = corners_[3 * t + 1], &c = corners_[3 * t + 2];
    centroid[t] = (a + b + c) / 3;
    area[t] = 0.5 * (b - a).cross(c - a);
  }
  order_.resize(nt);
  for (std::uint32_t t = 0; t < nt; ++t) order_[t] = t;
  nodes_.reserve(nt > 0 ? 2 * (nt / leaf_size + 1) : 1);
  nodes_.emplace_back();
  if (nt == 0) return;
  // Median splits along the longest side of the centroids' box; the tree depends only
  // on the input, so every evaluation is the same for any thread count.
  struct Task {
    std::uint32_t node, begin, end;
  };
  std::vector<Task> stack{{0, 0, static_cast<std::uint32_t>(nt)}};
  while (!stack.empty()) {
    const Task task = stack.back();
    stack.pop_back();
    nodes_[task.node].begin = task.begin;
    nodes_[task.node].end = task.end;
    if (task.end - task.begin <= leaf_size) continue;
    Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
    for (std::uint32_t i = task.begin; i < task.end; ++i) {
      lo = lo.cwiseMin(centroid[order_[i]]);
      hi = hi.cwiseMax(centroid[order_[i]]);
    }
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    const std::uint32_t mid = task.begin + (task.end - task.begin) / 2;
    std::nth_element(order_.begin() + task.begin, order_.begin() + mid, order_.begin() + task.end,
                     [&](std::uint32_t x, std::uint32_t y) {
                       return centroid[x][axis] < centroid[y][axis] || (centroid[x][axis] == centroid[y][axis] && x < y);
                     });
    const auto child = static_cast<std::uint32_t>(nodes_.size());
    nodes_[task.node].child = child;
    nodes_.emplace_back();
    nodes_.emplace_back();
    stack.push_back({child + 1, mid, task.end});
    stack.push_back({child, task.begin, mid});
  }
  // Moments bottom-up (children always come after their parent).
  for (std::size_t n = nodes_.size(); n-- > 0;) {
    Node& node = nodes_[n];
    double weight = 0;
    Vec3 sum = Vec3::Zero();
    for (std::uint32_t i = node.begin; i < node.end; ++i) {
      const std::uint32_t t = order_[i];
      const double w = area[t].norm();
      node.vector_area += area[t];
      sum += w * centroid[t];
      weight += w;
    }
    node.centroid = weight > 0 ? Vec3(sum / weight) : centroid[order_[node.begin]];
    for (std::uint32_t i = node.begin; i < node.end; ++i) {
      const std::uint32_t t = order_[i];
      const Vec3 g = centroid[t] - node.centroid;
      node.first += area[t] * g.transpose();
      Eigen::Matrix3d m = g * g.transpose();
      for (int c = 0; c < 3; ++c) {
        const Vec3 e = corners_[3 * t + c] - centroid[t];
        m += e * e.transpose() / 12;
      }
      for (int a = 0; a < 3; ++a) node.second[a] += area[t][a] * m;
    }

    double r2 = 0;
    for (std::uint32_t i = node.begin; i < node.end; ++i)
      for (int c = 0; c < 3; ++c) r2 = std::max(r2, (corners_[3 * order_[i] + c] - node.centroid).squaredNorm());
    node.radius = std::sqrt(r2);
  }
}

WindingNumber::~WindingNumber() = default;

double WindingNumber::operator()(const Vec3& local) const {
  if (order_.empty()) return 0;
  double omega = 0;
  std::uint32_t stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    const Vec3 d = node.centroid - local;
    const double d2 = d.squaredNorm();
    if (d2 > beta2_ * node.radius * node.radius) {
      // The kernel a . y / |y|^3 (y = x - p) expanded about the centroid to second order
      // in x - c (Barill et al. 2018): the dipole, then the first and second moments.
      const double r2 = d2, r = std::sqrt(r2), inv3 = 1 / (r2 * r), inv5 = inv3 / r2, inv7 = inv5 / r2;
      double second = 0, u_y = 0, v_y = 0;
      for (int a = 0; a < 3; ++a) {
        second += d[a] * d.dot(node.second[a] * d);
        u_y += node.second[a].row(a).dot(d);
        v_y += node.second[a].trace() * d[a];
      }
      omega += node.vector_area.dot(d) * inv3 + node.first.trace() * inv3 - 3 * d.dot(node.first * d) * inv5 +
               0.5 * (-3 * (2 * u_y + v_y) * inv5 + 15 * second * inv7);
      continue;
    }
    if (node.child == 0) {
      for (std::uint32_t i = node.begin; i < node.end; ++i) {
        const std::uint32_t t = order_[i];
        omega += solid_angle(corners_[3 * t] - local, corners_[3 * t + 1] - local, corners_[3 * t + 2] - local);
      }
      continue;
    }
    stack[top++] = node.child;
    stack[top++] = node.child + 1;
  }
  return omega / (4 * M_PI);
}

double WindingNumber::half_crossing(const Vec3& a, const Vec3& b, bool a_inside, const Vec3& shift) const {
  double lo = 0, hi = 1;
  for (int it = 0; it < 20; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (((*this)(a + mid * (b - a) + shift) >= 0.5) == a_inside) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

double WindingNumber::exact(const Vec3& local) const {
  double omega = 0;
  for (std::size_t t = 0; t < order_.size(); ++t)
    omega += solid_angle(corners_[3 * t] - local, corners_[3 * t + 1] - local, corners_[3 * t + 2] - local);
  return omega / (4 * M_PI);
}

}  // namespace octomesh
