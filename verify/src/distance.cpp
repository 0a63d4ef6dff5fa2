#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/centroid.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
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
  std::size_t n = 0, at = 0;  // at: the sample of the maximum (the first, on ties)
};

/// Distance of every sample to the tree's triangles (its queries are read-only once the
/// distance search structure is built, so they run in parallel).
std::vector<double> distances(const std::vector<Point>& samples, const Tree& tree) {
  std::vector<double> d(samples.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, samples.size(), 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t i = range.begin(); i != range.end(); ++i)
                        d[i] = std::sqrt(tree.squared_distance(samples[i]));
                    });
  return d;
}

OneSided summarize(const std::vector<double>& d) {
  OneSided r;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (d[i] > r.max) r.max = d[i], r.at = i;
    r.sum += d[i];
  }
  r.n = d.size();
  return r;
}

std::vector<std::size_t> histogram(const std::vector<double>& d, int bins, double max) {
  std::vector<std::size_t> h(static_cast<std::size_t>(std::max(bins, 0)), 0);
  if (h.empty()) return h;
  for (double x : d) {
    const int b = max > 0 ? static_cast<int>(x / max * bins) : 0;
    ++h[static_cast<std::size_t>(std::clamp(b, 0, bins - 1))];
  }
  return h;
}

/// Samples of a side at `spacing`, or coarser until there are at most `max_samples`
/// (grid sampling of long thin triangles gives far more samples than area / spacing^2).
std::vector<Point> bounded_samples(const TriangleMesh& m, const std::vector<Point>& p, double& spacing,
                                   std::size_t max_samples) {
  // A grid over the area first gives about area / spacing^2 samples: start no finer than
  // max_samples allow (a fine spacing on a large part would not fit in memory).
  double area = 0;
  for (std::size_t f = 0; f < m.triangle_count(); ++f)
    area += std::sqrt(CGAL::squared_area(p[m.tri[3 * f]], p[m.tri[3 * f + 1]], p[m.tri[3 * f + 2]]));
  if (max_samples > 0) spacing = std::max(spacing, std::sqrt(area / static_cast<double>(max_samples)));
  std::vector<Point> s = samples_of(m, p, spacing);
  for (int round = 0; round < 8 && s.size() > max_samples; ++round) {
    spacing *= 1.05 * std::sqrt(static_cast<double>(s.size()) / static_cast<double>(max_samples));
    s = samples_of(m, p, spacing);
  }
  return s;
}

}  // namespace

DistanceReport measure_distance(const TriangleMesh& mesh, const TriangleMesh& reference,
                                const DistanceOptions& options) {
  DistanceReport r;
  const std::vector<Point> mp = points_of(mesh), rp = points_of(reference);
  const std::vector<Triangle> mt = triangles_of(mesh, mp), rt = triangles_of(reference, rp);
  if (mt.empty() || rt.empty()) return r;
  r.reference_diagonal = bounds_of(reference).diagonal();
  r.spacing = options.sample_spacing > 0 ? options.sample_spacing : bounds_of(reference).diagonal() / 2000;

  Tree mesh_tree(mt.begin(), mt.end()), ref_tree(rt.begin(), rt.end());
  mesh_tree.accelerate_distance_queries();
  ref_tree.accelerate_distance_queries();

  double sm = r.spacing, sr = r.spacing;
  const ExactSurface* exact = options.exact;
  r.exact = exact != nullptr;
  std::vector<double> da, db;
  std::vector<Point> ms, es;  // the two sides' samples
  if (exact) {
    // Mesh samples against the exact surface, guided by the nearest reference triangle;
    // the exact surface's own samples against the mesh.
    ms = bounded_samples(mesh, mp, sm, options.max_samples);
    da.resize(ms.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ms.size(), 1024), [&](const tbb::blocked_range<std::size_t>& q) {
      for (std::size_t i = q.begin(); i < q.end(); ++i) {
        const auto hit = ref_tree.closest_point_and_primitive(ms[i]);
        const std::size_t near = static_cast<std::size_t>(hit.second - rt.begin());
        da[i] = exact->distance({ms[i].x(), ms[i].y(), ms[i].z()}, near);
      }
    });
    for (const auto& p : exact->samples(sr, options.max_samples)) es.emplace_back(p[0], p[1], p[2]);
    db = distances(es, mesh_tree);
  } else {
    ms = bounded_samples(mesh, mp, sm, options.max_samples);
    es = bounded_samples(reference, rp, sr, options.max_samples);
    da = distances(ms, ref_tree);
    db = distances(es, mesh_tree);
  }
  const OneSided a = summarize(da), b = summarize(db);
  if (!ms.empty()) r.mesh_to_ref_at = {ms[a.at].x(), ms[a.at].y(), ms[a.at].z()};
  if (!es.empty()) r.ref_to_mesh_at = {es[b.at].x(), es[b.at].y(), es[b.at].z()};
  r.spacing = std::max(sm, sr);
  r.mesh_to_ref = a.max;
  r.ref_to_mesh = b.max;
  r.hausdorff = std::max(a.max, b.max);
  r.mean = (a.sum + b.sum) / static_cast<double>(a.n + b.n);
  r.samples = a.n + b.n;
  r.histogram_max = r.hausdorff;
  r.mesh_to_ref_histogram = histogram(da, options.histogram_bins, r.histogram_max);
  r.ref_to_mesh_histogram = histogram(db, options.histogram_bins, r.histogram_max);

  // Sharp edges of the reference: two faces whose normals differ by more than the angle
  // (the exact surface's own sharp edges instead, when there is one).
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::size_t>> edge_faces;
  for (std::size_t f = 0; !exact && f < reference.triangle_count(); ++f)
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t u = reference.tri[3 * f + c], v = reference.tri[3 * f + (c + 1) % 3];
      edge_faces[{std::min(u, v), std::max(u, v)}].push_back(f);
    }
  const double cos_limit = std::cos(options.feature_angle * M_PI / 180);
  OneSided feature;
  if (exact) {
    const auto edge_points = exact->sharp_edge_samples(r.spacing, options.feature_angle, r.sharp_edges);
    std::vector<Point> ep;
    for (const auto& p : edge_points) ep.emplace_back(p[0], p[1], p[2]);
    for (double d : distances(ep, mesh_tree)) {
      feature.max = std::max(feature.max, d);
      feature.sum += d;
      ++feature.n;
    }
  }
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
  // Normals: each mesh triangle against the reference triangle nearest its centroid.
  std::vector<std::pair<double, double>> angle_area;  // (degrees, area)
  angle_area.reserve(mt.size());
  double total_area = 0;
  for (const Triangle& t : mt) {
    const double area = std::sqrt(t.squared_area());
    if (!(area > 0)) continue;
    const Point c = CGAL::centroid(t[0], t[1], t[2]);
    const auto hit = ref_tree.closest_point_and_primitive(c);
    const K::Vector_3 n = t.supporting_plane().orthogonal_vector();
    const K::Vector_3 m = hit.second->supporting_plane().orthogonal_vector();
    const double len = std::sqrt(n.squared_length() * m.squared_length());
    if (!(len > 0)) continue;
    const double cosine = std::clamp(n * m / len, -1.0, 1.0);
    angle_area.push_back({std::acos(cosine) * 180 / M_PI, area});
    total_area += area;
  }
  if (total_area > 0) {
    std::sort(angle_area.begin(), angle_area.end());
    double sum = 0, acc = 0;
    bool p95_set = false;
    for (const auto& [angle, area] : angle_area) {
      sum += angle * area;
      acc += area;
      if (!p95_set && acc >= 0.95 * total_area) {
        r.normal_p95 = angle;
        p95_set = true;
      }
    }
    r.normal_mean = sum / total_area;
  }

  r.feature_max = feature.max;
  r.feature_mean = feature.n ? feature.sum / static_cast<double>(feature.n) : 0;
  return r;
}

struct DistanceField::Impl {
  std::vector<Point> points;
  std::vector<Triangle> triangles;
  Tree tree;
};

DistanceField::DistanceField(const TriangleMesh& reference) : impl_(new Impl) {
  impl_->points = points_of(reference);
  impl_->triangles = triangles_of(reference, impl_->points);
  impl_->tree.insert(impl_->triangles.begin(), impl_->triangles.end());
  impl_->tree.build();
  impl_->tree.accelerate_distance_queries();
}

DistanceField::~DistanceField() = default;

double DistanceField::operator()(const std::array<double, 3>& p) const {
  if (impl_->triangles.empty()) return std::numeric_limits<double>::infinity();
  return std::sqrt(impl_->tree.squared_distance(Point(p[0], p[1], p[2])));
}

}  // namespace octomesh
