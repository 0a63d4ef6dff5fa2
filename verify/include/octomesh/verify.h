// Geometric verification of a mesh against a reference, with CGAL.
#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <vector>

#include "octomesh/mesh.h"

namespace octomesh {

/// The exact surface a reference tessellates (a B-rep: cad/'s CadSurface), for distances
/// measured against it rather than against the reference's triangles. Must be safe to
/// call from several threads at once.
class ExactSurface {
 public:
  virtual ~ExactSurface() = default;
  /// Distance from p to the exact surface; `near` is the reference triangle nearest to p
  /// (a guide to the part of the surface to look at). At least the true distance.
  virtual double distance(const std::array<double, 3>& p, std::size_t near) const = 0;
  /// Points on the exact surface about `spacing` apart, covering all of it; the spacing
  /// grows (and says so) until there are at most `max_samples` (0: no bound).
  virtual std::vector<std::array<double, 3>> samples(double& spacing, std::size_t max_samples) const = 0;
  /// Points about `spacing` apart along the exact sharp edges: where two faces meet at
  /// more than `angle` degrees (their number goes to `edges`).
  virtual std::vector<std::array<double, 3>> sharp_edge_samples(double spacing, double angle,
                                                                std::size_t& edges) const = 0;
};

struct DistanceOptions {
  /// Spacing of the sample grid on both surfaces and along the sharp edges, absolute;
  /// 0 means 1/2000 of the reference's bounding-box diagonal.
  double sample_spacing = 0;
  /// Reference edges whose two faces meet at more than this angle (degrees) are sharp.
  double feature_angle = 30;
  /// Most surface samples per side: a side whose area needs more at sample_spacing is
  /// sampled more coarsely (the spacing used is reported).
  std::size_t max_samples = 4'000'000;
  /// Bins of the histograms of sample distances over [0, Hausdorff] (0: none).
  int histogram_bins = 0;
  /// When set: distances to this exact surface (the reference then only guides the
  /// queries), its own samples for the reference's side, its own sharp edges.
  const ExactSurface* exact = nullptr;
};

struct DistanceReport {
  double hausdorff = 0;       ///< symmetric: max of the two one-sided maxima
  double mesh_to_ref = 0;     ///< max distance from the mesh's samples to the reference
  double ref_to_mesh = 0;     ///< max distance from the reference's samples to the mesh
  /// Where each maximum is: the mesh's sample farthest from the reference, and the
  /// reference's sample (on the exact surface, where measured against it) farthest from
  /// the mesh.
  std::array<double, 3> mesh_to_ref_at{}, ref_to_mesh_at{};
  double mean = 0;            ///< mean over the samples of both sides
  double feature_max = 0;     ///< max distance from the reference's sharp edges to the mesh
  double feature_mean = 0;    ///< mean of the same
  /// Angle (degrees) between each mesh triangle's normal and the normal of the reference
  /// triangle nearest its centroid, weighted by area: mean and 95th percentile. Oriented:
  /// a flipped triangle counts 180.
  double normal_mean = 0;
  double normal_p95 = 0;
  std::size_t sharp_edges = 0;
  std::size_t samples = 0;
  double reference_diagonal = 0;  ///< of the reference's bounding box, for relative figures
  double spacing = 0;         ///< the coarsest sample spacing used: the true distances exceed the sampled ones by at most this
  bool exact = false;         ///< measured against DistanceOptions::exact
  double histogram_max = 0;       ///< the histograms' range is [0, this]
  std::vector<std::size_t> mesh_to_ref_histogram, ref_to_mesh_histogram;
};

/// Distances between a mesh and its reference by dense grid sampling of both surfaces
/// (CGAL PMP::sample_triangle_soup) and exact point-to-triangle queries (CGAL AABB tree).
/// Either mesh may be a non-manifold soup.
DistanceReport measure_distance(const TriangleMesh& mesh, const TriangleMesh& reference,
                                const DistanceOptions& options = {});

/// Exact distance from any point to a reference's triangles (CGAL AABB tree); safe to
/// query from several threads at once.
class DistanceField {
 public:
  explicit DistanceField(const TriangleMesh& reference);
  ~DistanceField();
  DistanceField(const DistanceField&) = delete;
  DistanceField& operator=(const DistanceField&) = delete;
  double operator()(const std::array<double, 3>& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace octomesh
