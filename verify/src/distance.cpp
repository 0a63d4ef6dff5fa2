#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/Simple_cartesian.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include "octomesh/verify.h"

namespace octomesh {
namespace {

using K = CGAL::Simple_cartesian<double>;
using Point = K::Point_3;
using Triangle = K::Triangle_3;
using Primitive = CGAL::AABB_triangle_primitive<K, std::vector<Triangle>::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;

std::vector<Point> points_of(const TriangleMesh& m) {
  std::vector<Point> p(m.vertex_count());
  for (std::size_t v = 0; v < p.size(); ++v) p[v] = Point(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]);
  return p;
}

std::vector<Triangle> triangles_of(const TriangleMesh& m, const std::vector<Point>& p) {
  std::vector<Triangle> t(m.triangle_count());
  for (std::size_t f = 0; f < t.size(); ++f) t[f] = Triangle(p[m.tri[3 * f]], p[m.tri[3 * f + 1]], p[m.tri[3 * f + 2]]);
  return t;
}

/// Grid samples of a soup's triangles, plus its vertices.
std::vector<Point> samples_of(const TriangleMesh& m, const std::vector<Point>& p, double spacing) {
  std::vector<std::array<std::size_t, 3>> faces(m.triangle_count());
  for (std::size_t f = 0; f < faces.size(); ++f) faces[f] = {m.tri[3 * f], m.tri[3 * f + 1], m.tri[3 * f + 2]};
  std::vector<Point> out(p.begin(), p.end());
  namespace PMP = CGAL::Polygon_mesh_processing;
  PMP::sample_triangle_soup(p, faces, std::back_inserter(out),
                            CGAL::parameters::use_grid_sampling(true).grid_spacing(spacing));
  return out;
}

struct OneSided {
  double max = 0, sum = 0;
  std::size_t n = 0;
};

OneSided distances(const std::vector<Point>& samples, const Tree& tree) {
  OneSided r;
  for (const Point& s : samples) {
    const double d = std::sqrt(tree.squared_distance(s));
    r.max = std::max(r.max, d);
    r.sum += d;
    ++r.n;
  }
  return r;
}

}  // namespace

DistanceReport measure_distance(const TriangleMesh& mesh, const TriangleMesh& reference,
                                const DistanceOptions& options) {
  DistanceReport r;
  const std::vector<Point> mp = points_of(mesh), rp = points_of(reference);
  const std::vector<Triangle> mt = triangles_of(mesh, mp), rt = triangles_of(reference, rp);
  if (mt.empty() || rt.empty()) return r;
  r.spacing = options.sample_spacing > 0 ? options.sample_spacing : bounds_of(reference).diagonal() / 2000;

  Tree mesh_tree(mt.begin(), mt.end()), ref_tree(rt.begin(), rt.end());
  mesh_tree.accelerate_distance_queries();
  ref_tree.accelerate_distance_queries();

  // A grid of spacing s puts about 2 area / (sqrt(3) s^2) samples on a surface.
  auto spacing_for = [&](const std::vector<Triangle>& t) {
    double area = 0;
    for (const Triangle& x : t) area += std::sqrt(x.squared_area());
    const double needed = std::sqrt(2 * area / (std::sqrt(3.0) * static_cast<double>(options.max_samples)));
    return std::max(r.spacing, needed);
  };
  const double sm = spacing_for(mt), sr = spacing_for(rt);
  const OneSided a = distances(samples_of(mesh, mp, sm), ref_tree);
  const OneSided b = distances(samples_of(reference, rp, sr), mesh_tree);
  r.spacing = std::max(sm, sr);
  r.mesh_to_ref = a.max;
  r.ref_to_mesh = b.max;
  r.hausdorff = std::max(a.max, b.max);
  r.mean = (a.sum + b.sum) / static_cast<double>(a.n + b.n);
  r.samples = a.n + b.n;

  // Sharp edges of the reference: two faces whose normals differ by more than the angle.
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::size_t>> edge_faces;
  for (std::size_t f = 0; f < reference.triangle_count(); ++f)
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t u = reference.tri[3 * f + c], v = reference.tri[3 * f + (c + 1) % 3];
      edge_faces[{std::min(u, v), std::max(u, v)}].push_back(f);
    }
  const double cos_limit = std::cos(options.feature_angle * M_PI / 180);
  OneSided feature;
  for (const auto& [e, fs] : edge_faces) {
    if (fs.size() != 2) continue;
    const K::Vector_3 n0 = rt[fs[0]].supporting_plane().orthogonal_vector();
    const K::Vector_3 n1 = rt[fs[1]].supporting_plane().orthogonal_vector();
    const double c = n0 * n1 / std::sqrt(n0.squared_length() * n1.squared_length());
    if (c >= cos_limit) continue;
    ++r.sharp_edges;
    const Point& p = rp[e.first];
    const Point& q = rp[e.second];
    const int steps = std::max(1, static_cast<int>(std::ceil(std::sqrt(CGAL::squared_distance(p, q)) / r.spacing)));
    for (int s = 0; s <= steps; ++s) {
      const double t = static_cast<double>(s) / steps;
      const Point x = p + t * (q - p);
      const double d = std::sqrt(mesh_tree.squared_distance(x));
      feature.max = std::max(feature.max, d);
      feature.sum += d;
      ++feature.n;
    }
  }
  r.feature_max = feature.max;
  r.feature_mean = feature.n ? feature.sum / static_cast<double>(feature.n) : 0;
  return r;
}

}  // namespace octomesh
