// The generalized winding number of a triangle soup (Jacobson et al. 2013), evaluated
// hierarchically as Barill et al. 2018 do: far from a cluster of triangles its solid
// angle is that of one dipole, the cluster's vector area at its area-weighted centroid;
// near it, the exact solid angle of each triangle (Van Oosterom and Strackee 1983).
#include <algorithm>
#include <cmath>

#include "octomesh/octree.h"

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
      // One dipole: the cluster's vector area at its centroid. (Its first-order correction
      // made curved patches worse: the dipole's two second-order errors, the shorter
      // vector area and the centroid sunk below the surface, nearly cancel there.)
      omega += node.vector_area.dot(d) / (d2 * std::sqrt(d2));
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

double WindingNumber::exact(const Vec3& local) const {
  double omega = 0;
  for (std::size_t t = 0; t < order_.size(); ++t)
    omega += solid_angle(corners_[3 * t] - local, corners_[3 * t + 1] - local, corners_[3 * t + 2] - local);
  return omega / (4 * M_PI);
}

}  // namespace octomesh
