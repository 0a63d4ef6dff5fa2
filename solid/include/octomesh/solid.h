// The inside/outside rule: shells oriented consistently, the generalized winding number
// (inside where it is at least 1/2) and the boxes around the input's holes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "octomesh/mesh.h"
#include "octomesh/qef.h"

namespace octomesh {

/// Each triangle corner replaced by the first vertex at its exact position (as downstream
/// tools weld, and as the checks read a mesh): a seam whose two sides hold their own
/// copies of its vertices is one surface, not two open ones. The copies are left unused
/// (detail::clean_triangles drops them); returns how many vertices were merged.
std::size_t weld_positions(TriangleMesh& mesh);

/// Total signed volume of the mesh (positive when it faces outward).
double signed_volume(const TriangleMesh& mesh);
/// Reverses every triangle when the signed volume is negative (an input that faces
/// inward as a whole); returns whether it did.
bool orient_outward(TriangleMesh& mesh);

struct OrientStats {
  std::size_t shells = 0;                     ///< connected across edges with exactly two faces
  std::size_t faces_flipped = 0;              ///< to agree with the rest of their shell
  std::size_t shells_without_orientation = 0; ///< no consistent orientation exists (Moebius-like)
  std::size_t open_edges = 0;                 ///< edges of an odd number of faces (holes, gaps)
  bool reversed = false;                      ///< the whole mesh faced inward and was reversed
};
/// Makes each shell (faces connected across edges shared by exactly two faces)
/// consistently oriented, keeping the orientation of the majority of its faces (on a
/// tie, the one with positive volume), then reverses the whole mesh when it faces inward
/// as a whole (orient_outward). A shell that faces inward inside an outward one stays a
/// cavity. Deterministic: shells are walked breadth-first from their lowest face.
OrientStats orient_shells(TriangleMesh& mesh);

/// Boxes around the input's holes: each loop of boundary edges (edges of one face, or of
/// an odd number of faces), its bounding box grown by a quarter of its diagonal plus
/// `margin`; a loop of no area (a slit, such as a dropped zero-area triangle leaves) is no
/// hole. The winding number passes 1/2 away from the triangles only on a hole's
/// closure, which these boxes are taken to contain.
std::vector<Box> hole_boxes(const TriangleMesh& mesh, double margin);

struct HoleOptions {
  /// A closed part whose volume is below half this times its area (thinner than this on
  /// average) bounds no solid: its patches are dropped (an open sheet is no hole to close).
  double min_thickness = 0;
  /// A loop within this fraction of its diagonal of its least-squares plane is patched in
  /// that plane (a 2D constrained Delaunay triangulation, when its projection is a simple
  /// polygon), whatever its length; other loops search CGAL's 3D Delaunay space.
  double flat_fraction = 0.02;
  /// Loops that are not flat and longer than this are left to the winding number: the 3D
  /// search grows with about the square of the loop's length (2,000 edges: 1.7 s).
  std::size_t max_loop_vertices = 2000;
  /// The pairs (f, g) of triangles of a mesh that intersect other than at shared vertices
  /// and edges, with at least one of them flagged (the caller passes verify/'s exact test).
  /// When given, a patch that crosses the input or another patch is dropped (its part
  /// stays open); when empty, patches are not checked.
  std::function<std::vector<std::pair<std::size_t, std::size_t>>(const TriangleMesh&, const std::vector<std::uint8_t>&)>
      intersections;
};
struct HoleStats {
  std::size_t loops = 0;            ///< loops of boundary edges (edges of one face)
  std::size_t filled = 0;           ///< closed by a patch
  std::size_t slits = 0;            ///< loops of no area (a dropped zero-area face's trace): closed as they are
  std::size_t tangled = 0;          ///< through a vertex with several boundary edges
  std::size_t too_long = 0;         ///< more than HoleOptions::max_loop_vertices
  std::size_t no_patch = 0;         ///< CGAL's hole filling found no triangulation
  std::size_t crossing = 0;         ///< patched, but the patch crosses the input or another patch
  std::size_t blocked = 0;          ///< patched, but another loop of the same part stays open
  std::size_t sheets = 0;           ///< patched, but the closed part is thinner than min_thickness
  std::size_t odd_edges = 0;        ///< edges of three, five, ... faces (no loop runs through them)
  std::size_t added_triangles = 0;  ///< the patches' triangles, appended after the input's
  std::size_t filled_edges = 0;     ///< boundary edges the patches close
  std::size_t unfilled_edges = 0;   ///< boundary and odd edges still open
  double filled_area = 0;           ///< the patches' area
  /// Parts (components by shared vertices) that bound no solid: their loops of boundary
  /// edges span at least half the part's area (each loop's span: the norm of its vector
  /// area, the least area a surface closing it can have), patched or not. An open sheet
  /// spans its own area (flat) or about it (curved), a hemisphere bowl half of it; a box
  /// missing a face a fifth. Their patches are not kept (counted in `sheets`).
  std::size_t sheet_parts = 0;
  std::size_t sheet_triangles = 0;  ///< their triangles
  std::size_t sheet_edges = 0;      ///< their boundary edges (counted in unfilled_edges too)
  double sheet_area = 0;            ///< their area
  double area = 0;                  ///< the whole input's area
};
/// Closes the input's holes: each loop of boundary edges that runs through vertices of one
/// boundary edge in and one out is triangulated by CGAL's hole filling (Liepa 2003, with
/// the faces along the loop guiding the patch; no new vertices, no degenerate triangles),
/// its triangles facing as the faces beside them, appended to the mesh. A part's patches
/// are kept only when every loop of the part is closed, no patch crosses the input or
/// another patch (HoleOptions::intersections), and the closed part is at least
/// min_thickness thick on average; the rest is left open (for the winding number).
/// Deterministic; the shells must be oriented first (orient_shells).
/// With `in_sheet`, each input triangle's flag: 1 where its part bounds no solid
/// (HoleStats::sheet_parts).
HoleStats fill_holes(TriangleMesh& mesh, const HoleOptions& options, std::vector<std::uint8_t>* in_sheet = nullptr);

/// The generalized winding number of the triangles (Jacobson et al. 2013): the signed
/// solid angle they subtend over 4 pi; 1 inside a closed outward mesh, 0 outside, and a
/// smooth value between them where the mesh has holes. Evaluated through a tree of
/// triangle clusters (Barill et al. 2018): a cluster seen from farther than `accuracy`
/// times its radius counts as its expansion to second order about its centroid (dipole,
/// first and second moments; at 2.5 radii within 0.0023 of the exact sum around a
/// sphere). Thread-safe; the same value for any thread count.
class WindingNumber {
 public:
  WindingNumber(const TriangleMesh& mesh, const Vec3& centre, double accuracy = 2.5);
  /// Memory it takes per input triangle (corners, order, about one node per 4 triangles):
  /// 212 bytes measured on 1.34M triangles (resident memory before and after).
  static constexpr double bytes_per_triangle = 220;
  ~WindingNumber();
  WindingNumber(const WindingNumber&) = delete;
  WindingNumber& operator=(const WindingNumber&) = delete;
  /// At a point in coordinates relative to `centre`.
  double operator()(const Vec3& local_point) const;
  /// Where the segment a -> b passes 1/2, as its parameter in (0, 1), by 20 bisection
  /// steps; the ends are taken to lie on opposite sides (a inside when a_inside). The
  /// points a + t (b - a) + shift are in local coordinates.
  double half_crossing(const Vec3& a, const Vec3& b, bool a_inside, const Vec3& shift = Vec3::Zero()) const;
  /// The sum over every triangle, without the tree (for tests).
  double exact(const Vec3& local_point) const;

 private:
  struct Node;
  Vec3 centre_;
  double beta2_;
  std::vector<Vec3> corners_;  // 3 per triangle, relative to centre_
  std::vector<std::uint32_t> order_;
  std::vector<Node> nodes_;
};

}  // namespace octomesh
