// Holes closed by patches before sampling: each simple loop of boundary edges is
// triangulated by CGAL's hole filling (Liepa 2003: the triangulation of least dihedral
// angle, then area, searched in the loop's 3D Delaunay triangulation). CGAL stays in this
// translation unit.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <numeric>
#include <optional>

#include "octomesh/solid.h"

namespace octomesh {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

struct Loop {
  std::vector<std::uint32_t> vertices;  // in the direction the input's faces run along it
  std::vector<std::uint32_t> thirds;    // the third corner of the face on each edge
  bool tangled = false;                 // passes through a vertex with several boundary edges
};

Vec3 vertex(const TriangleMesh& m, std::uint32_t v) { return Vec3(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]); }

/// The boundary half-edges (edges of exactly one face, as that face runs) traced into
/// loops, in a canonical order (by the lowest half-edge a loop holds). At a vertex left by
/// one boundary half-edge the loop goes on along it. Where two holes touch at a vertex
/// (two fans of faces around it, each between the two holes) it goes on along the edge
/// that bounds the same hole: the one not met turning around the vertex through the faces
/// of the arriving edge's own fan, so each hole is a loop through the vertex once. A loop
/// is tangled where that fails: three or more fans, an edge of three or more faces or of
/// two that run the same way, or a hole that touches itself.
std::vector<Loop> boundary_loops(const TriangleMesh& m, std::vector<std::uint32_t>* odd_edges) {
  using Half = std::array<std::uint32_t, 3>;  // from, to, face
  const std::size_t nh = 3 * m.triangle_count();
  auto half = [&](std::size_t h) -> Half {
    const std::size_t t = h / 3;
    const int c = static_cast<int>(h % 3);
    return {m.tri[3 * t + c], m.tri[3 * t + (c + 1) % 3], static_cast<std::uint32_t>(t)};
  };
  // The half-edges by their undirected edge: an edge of one face is a boundary edge, one
  // of three, five, ... faces an odd edge.
  std::vector<std::pair<std::uint64_t, std::uint32_t>> undirected(nh);
  tbb::parallel_for(std::size_t(0), nh, [&](std::size_t h) {
    const Half e = half(h);
    undirected[h] = {std::uint64_t(std::min(e[0], e[1])) << 32 | std::max(e[0], e[1]), static_cast<std::uint32_t>(h)};
  });
  tbb::parallel_sort(undirected.begin(), undirected.end());
  std::vector<Half> boundary;
  odd_edges->clear();
  for (std::size_t i = 0; i < nh;) {
    std::size_t j = i + 1;
    while (j < nh && undirected[j].first == undirected[i].first) ++j;
    if (j - i == 1)
      boundary.push_back(half(undirected[i].second));
    else if ((j - i) % 2 == 1)
      odd_edges->push_back(static_cast<std::uint32_t>(undirected[i].first >> 32));
    i = j;
  }
  undirected = {};
  std::sort(boundary.begin(), boundary.end());
  // The half-edges in order, for turning around a vertex where two holes touch (made only
  // when some vertex has two boundary edges out).
  std::vector<Half> halves;
  auto range = [&](std::uint32_t from, std::uint32_t to) {
    return std::equal_range(halves.begin(), halves.end(), Half{from, to, 0},
                            [](const Half& x, const Half& y) { return x[0] != y[0] ? x[0] < y[0] : x[1] < y[1]; });
  };
  auto count = [&](std::uint32_t from, std::uint32_t to) {
    const auto r = range(from, to);
    return static_cast<std::size_t>(r.second - r.first);
  };
  for (std::size_t i = 1; i < boundary.size() && halves.empty(); ++i)
    if (boundary[i][0] == boundary[i - 1][0]) {
      halves.resize(nh);
      tbb::parallel_for(std::size_t(0), nh, [&](std::size_t h) { halves[h] = half(h); });
      tbb::parallel_sort(halves.begin(), halves.end());
    }
  auto third = [&](std::uint32_t face, std::uint32_t a, std::uint32_t b) {
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t v = m.tri[3 * face + c];
      if (v != a && v != b) return v;
    }
    return a;
  };
  auto out_of = [&](std::uint32_t v) {
    return std::equal_range(boundary.begin(), boundary.end(), Half{v, 0, 0},
                            [](const Half& x, const Half& y) { return x[0] < y[0]; });
  };
  // The boundary half-edge out of v at the far end of the fan of the arriving edge's face.
  auto fan_end = [&](const Half& h) -> std::optional<Half> {
    std::uint32_t face = h[2], v = h[1], c = third(face, h[0], v);
    for (std::size_t turns = 0; turns < 4096; ++turns) {
      // face runs ... -> v -> c: its edge out of v is v -> c.
      const std::size_t same = count(v, c), back = count(c, v);
      if (same != 1 || back > 1) return std::nullopt;
      if (back == 0) return Half{v, c, face};
      face = (*range(c, v).first)[2];
      c = third(face, c, v);
    }
    return std::nullopt;
  };
  // The next boundary half-edge of the same hole after from -> v, or none.
  auto next = [&](const Half& h) -> std::optional<Half> {
    const auto [lo, hi] = out_of(h[1]);
    if (hi - lo == 1) return *lo;
    if (hi - lo != 2) return std::nullopt;
    const std::optional<Half> end = fan_end(h);
    if (!end) return std::nullopt;
    if (*end == *lo) return *(lo + 1);
    if (*end == *(lo + 1)) return *lo;
    return std::nullopt;
  };
  std::vector<char> used(boundary.size(), 0);
  std::vector<Loop> loops;
  std::vector<std::uint32_t> seen;
  for (std::size_t s = 0; s < boundary.size(); ++s) {
    if (used[s]) continue;
    Loop loop;
    std::size_t e = s;
    while (!used[e]) {
      used[e] = 1;
      const Half& h = boundary[e];
      loop.vertices.push_back(h[0]);
      loop.thirds.push_back(third(h[2], h[0], h[1]));
      const std::optional<Half> n = next(h);
      if (!n) {
        loop.tangled = true;
        break;
      }
      e = static_cast<std::size_t>(std::lower_bound(boundary.begin(), boundary.end(), *n) - boundary.begin());
    }
    if (!loop.tangled && e != s) loop.tangled = true;  // ran into another loop's edges
    seen = loop.vertices;
    std::sort(seen.begin(), seen.end());
    if (std::adjacent_find(seen.begin(), seen.end()) != seen.end()) loop.tangled = true;
    loops.push_back(std::move(loop));
  }
  return loops;
}

/// The loop's vector area (half the sum of its edges' cross products about its first
/// vertex): its norm is the least area a surface closing the loop can have.
Vec3 vector_area(const TriangleMesh& m, const Loop& loop) {
  const Vec3 o = vertex(m, loop.vertices[0]);
  Vec3 area = Vec3::Zero();
  for (std::size_t i = 0; i < loop.vertices.size(); ++i)
    area += (vertex(m, loop.vertices[i]) - o).cross(vertex(m, loop.vertices[(i + 1) % loop.vertices.size()]) - o);
  return 0.5 * area;
}

/// The loop's vector area over its size squared: 0 for a slit.
bool is_slit(const TriangleMesh& m, const Loop& loop) {
  Vec3 lo = vertex(m, loop.vertices[0]), hi = lo;
  for (const std::uint32_t v : loop.vertices) {
    lo = lo.cwiseMin(vertex(m, v));
    hi = hi.cwiseMax(vertex(m, v));
  }
  const double size = (hi - lo).norm();
  return vector_area(m, loop).norm() <= 1e-9 * size * size;
}

/// The mesh with each vertex replaced by the first vertex at its exact position: a seam
/// whose two sides hold their own copies of its vertices is closed, not a hole.
TriangleMesh welded(const TriangleMesh& mesh) {
  TriangleMesh out = mesh;
  weld_positions(out);
  std::size_t kept = 0;  // without the triangles the weld made degenerate
  for (std::size_t t = 0; t < out.triangle_count(); ++t) {
    const std::uint32_t a = out.tri[3 * t], b = out.tri[3 * t + 1], c = out.tri[3 * t + 2];
    if (a != b && b != c && c != a) out.tri[kept++] = a, out.tri[kept++] = b, out.tri[kept++] = c;
  }
  out.tri.resize(kept);
  return out;
}

}  // namespace

HoleStats fill_holes(TriangleMesh& input, const HoleOptions& options, std::vector<std::uint8_t>* in_sheet) {
  HoleStats stats;
  // Loops are traced on the mesh welded by position; the patches use the first vertex at
  // each position, which the input has at the same place.
  const TriangleMesh mesh = welded(input);
  std::vector<std::uint32_t> odd;  // a vertex of each edge of three, five, ... faces
  std::vector<Loop> loops = boundary_loops(mesh, &odd);
  stats.loops = loops.size();
  // Each loop's patch, as triangles of input vertices (empty: not filled).
  std::vector<std::vector<std::array<std::uint32_t, 3>>> patches(loops.size());
  enum class Why : char { filled, slit, tangled, too_long, no_patch, crossing, blocked, sheet };
  std::vector<Why> why(loops.size(), Why::filled);
  tbb::parallel_for(std::size_t(0), loops.size(), [&](std::size_t i) {
    const Loop& loop = loops[i];
    if (loop.tangled) {
      why[i] = Why::tangled;
      return;
    }
    if (is_slit(mesh, loop)) {
      why[i] = Why::slit;
      return;
    }
    std::vector<Kernel::Point_3> points, thirds;
    for (std::size_t k = 0; k < loop.vertices.size(); ++k) {
      const Vec3 p = vertex(mesh, loop.vertices[k]), q = vertex(mesh, loop.thirds[k]);
      points.emplace_back(p.x(), p.y(), p.z());
      thirds.emplace_back(q.x(), q.y(), q.z());
    }
    // How far the loop strays from its least-squares plane: a loop close to a plane is
    // patched by a 2D constrained Delaunay triangulation in that plane (n log n); CGAL
    // falls back to the search in the 3D Delaunay triangulation, whose cost grows with
    // about the square of the loop's length (a wavy loop of 2,000 edges: 1.7 s), where the
    // projection is not a simple polygon or the loop is not flat enough.
    Vec3 mean = Vec3::Zero();
    for (std::uint32_t v : loop.vertices) mean += vertex(mesh, v);
    mean /= static_cast<double>(loop.vertices.size());
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    Vec3 lo = vertex(mesh, loop.vertices[0]), hi = lo;
    for (std::uint32_t v : loop.vertices) {
      const Vec3 p = vertex(mesh, v), d = p - mean;
      scatter += d * d.transpose();
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const Vec3 normal = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors().col(0);
    double off_plane = 0;
    for (std::uint32_t v : loop.vertices) off_plane = std::max(off_plane, std::abs((vertex(mesh, v) - mean).dot(normal)));
    const bool flat = off_plane <= options.flat_fraction * (hi - lo).norm();
    if (!flat && loop.vertices.size() > options.max_loop_vertices) {
      why[i] = Why::too_long;
      return;
    }
    std::vector<CGAL::Triple<int, int, int>> out;
    try {
      CGAL::Polygon_mesh_processing::triangulate_hole_polyline(
          points, thirds, std::back_inserter(out),
          CGAL::parameters::use_2d_constrained_delaunay_triangulation(true).threshold_distance(
              flat ? 1.01 * off_plane + 1e-300 : 0.0));
    } catch (const std::exception&) {
      out.clear();  // a failed precondition on a degenerate loop: no patch, the loop stays open
    }
    if (out.size() + 2 != loop.vertices.size()) {
      why[i] = Why::no_patch;
      return;
    }
    // A triangulation of a polygon by its own corners: with its indices in loop order, each
    // triangle runs as the loop does. The patch runs against it, as the faces beyond it do.
    for (const auto& t : out) {
      std::array<int, 3> k{t.first, t.second, t.third};
      std::sort(k.begin(), k.end());
      patches[i].push_back({loop.vertices[k[2]], loop.vertices[k[1]], loop.vertices[k[0]]});
    }
  });
  // Patches that cross the input or each other (exact predicates, on the mesh welded as
  // the loops were traced) are dropped.
  if (options.intersections) {
    TriangleMesh trial = mesh;
    std::vector<std::size_t> loop_of;  // per patch triangle
    for (std::size_t i = 0; i < loops.size(); ++i)
      for (const auto& t : patches[i]) {
        trial.tri.insert(trial.tri.end(), t.begin(), t.end());
        loop_of.push_back(i);
      }
    if (!loop_of.empty()) {
      const std::size_t first = mesh.triangle_count();
      std::vector<std::uint8_t> fresh(trial.triangle_count(), 0);
      std::fill(fresh.begin() + static_cast<std::ptrdiff_t>(first), fresh.end(), 1);
      for (const auto& [f, g] : options.intersections(trial, fresh))
        for (const std::size_t t : {f, g})
          if (t >= first && why[loop_of[t - first]] == Why::filled) why[loop_of[t - first]] = Why::crossing;
    }
  }
  // Components (by shared vertices) with their patches: kept only where every loop of the
  // component is closed and the closed part has the thickness of a solid.
  const std::vector<std::uint32_t> root = vertex_components(mesh);
  std::vector<char> open(mesh.vertex_count(), 0);
  for (std::size_t i = 0; i < loops.size(); ++i)
    if (why[i] != Why::filled && why[i] != Why::slit) open[root[loops[i].vertices[0]]] = 1;
  for (std::uint32_t v : odd) open[root[v]] = 1;
  // Area and volume per component, the patches included (volume against the component's
  // root vertex, so the terms stay small).
  std::vector<double> area(mesh.vertex_count(), 0), volume(mesh.vertex_count(), 0);
  // Adds a triangle to its component's sums; returns its area.
  auto add = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    const std::uint32_t r = root[a];
    const Vec3 o = vertex(mesh, r), p = vertex(mesh, a) - o, q = vertex(mesh, b) - o, s = vertex(mesh, c) - o;
    const double da = 0.5 * (q - p).cross(s - p).norm();
    area[r] += da;
    volume[r] += p.dot(q.cross(s)) / 6;
    return da;
  };
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) add(mesh.tri[3 * t], mesh.tri[3 * t + 1], mesh.tri[3 * t + 2]);
  const std::vector<double> input_area = area;  // per component, before the patches
  std::vector<double> patch_area(loops.size(), 0);
  for (std::size_t i = 0; i < loops.size(); ++i)
    for (const auto& t : patches[i]) patch_area[i] += add(t[0], t[1], t[2]);
  for (std::size_t i = 0; i < loops.size(); ++i) {
    if (why[i] != Why::filled) continue;
    const std::uint32_t r = root[loops[i].vertices[0]];
    if (open[r]) {
      why[i] = Why::blocked;  // another loop of its component stays open: the winding number closes both
      continue;
    }
    if (std::abs(volume[r]) < 0.5 * options.min_thickness * area[r]) why[i] = Why::sheet;
  }
  // Parts that bound no solid: what their loops span (the norms of the loops' vector areas:
  // the least area a surface closing them can have, patched or not) against the part's
  // own area. Their patches are not kept (a bent sheet and its patch would enclose a
  // volume, the patch as large as the sheet).
  std::vector<double> span(mesh.vertex_count(), 0);
  for (std::size_t i = 0; i < loops.size(); ++i)
    if (why[i] != Why::slit) span[root[loops[i].vertices[0]]] += vector_area(mesh, loops[i]).norm();
  std::vector<char> sheet(mesh.vertex_count(), 0);
  for (std::size_t r = 0; r < mesh.vertex_count(); ++r)
    if (root[r] == r && input_area[r] > 0 && span[r] >= 0.5 * input_area[r]) {
      sheet[r] = 1;
      ++stats.sheet_parts;
      stats.sheet_area += input_area[r];
    }
  for (std::size_t r = 0; r < mesh.vertex_count(); ++r)
    if (root[r] == r) stats.area += input_area[r];
  if (in_sheet) in_sheet->assign(mesh.triangle_count(), 0);
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t)
    if (sheet[root[mesh.tri[3 * t]]]) {
      ++stats.sheet_triangles;
      if (in_sheet) (*in_sheet)[t] = 1;
    }
  // A sheet's loops are a sheet's, whatever else kept them open (a patch that would cross
  // the sheet, a tangled loop): the part bounds no solid.
  for (std::size_t i = 0; i < loops.size(); ++i)
    if (why[i] != Why::slit && sheet[root[loops[i].vertices[0]]]) {
      stats.sheet_edges += loops[i].vertices.size();
      why[i] = Why::sheet;
    }
  for (std::size_t i = 0; i < loops.size(); ++i) {
    if (why[i] == Why::filled) {
      ++stats.filled;
      stats.added_triangles += patches[i].size();
      stats.filled_area += patch_area[i];
      stats.filled_edges += loops[i].vertices.size();
      for (const auto& t : patches[i]) input.tri.insert(input.tri.end(), t.begin(), t.end());
      continue;
    }
    if (why[i] == Why::slit) {
      ++stats.slits;
      continue;
    }
    stats.unfilled_edges += loops[i].vertices.size();
    switch (why[i]) {
      case Why::tangled: ++stats.tangled; break;
      case Why::too_long: ++stats.too_long; break;
      case Why::no_patch: ++stats.no_patch; break;
      case Why::crossing: ++stats.crossing; break;
      case Why::blocked: ++stats.blocked; break;
      case Why::sheet: ++stats.sheets; break;
      default: break;
    }
  }
  stats.odd_edges = odd.size();
  stats.unfilled_edges += stats.odd_edges;
  return stats;
}

}  // namespace octomesh
