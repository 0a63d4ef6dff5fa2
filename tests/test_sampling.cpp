#include <gtest/gtest.h>

#include <random>
#include <tuple>

#include <cmath>

#include "mesh_checks.h"
#include "shapes.h"

using namespace octomesh;
using octomesh::test::make_box;

namespace {

/// Number of planes p with lo <= p + delta < hi: the grid lines that pass through the
/// box's face range under the perturbation convention.
std::size_t planes_within(const Frame& f, int axis, double lo, double hi) {
  std::size_t n = 0;
  for (double p : f.planes(axis)) n += (p + f.perturbation() > lo && p + f.perturbation() < hi);
  return n;
}

void expect_box_crossings(const Vec3& lo, const Vec3& hi, const Frame& f, const HermiteGrid& g, double tol) {
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    const std::size_t lines = planes_within(f, au, lo[au], hi[au]) * planes_within(f, av, lo[av], hi[av]);
    EXPECT_EQ(g.stats().crossings[axis], 2 * lines) << "axis " << axis;
    EXPECT_EQ(g.stats().inconsistent_lines[axis], 0u);
    for (std::uint32_t u = 0; u < f.plane_count(au); ++u)
      for (std::uint32_t v = 0; v < f.plane_count(av); ++v) {
        const auto line = g.line(axis, u, v);
        if (line.empty()) continue;
        ASSERT_EQ(line.size(), 2u);
        EXPECT_NEAR(line[0].t, lo[axis], tol);  // recomputed in double from the face plane
        EXPECT_NEAR(line[1].t, hi[axis], tol);
        EXPECT_EQ(line[0].sign, 1);
        EXPECT_EQ(line[1].sign, -1);
        EXPECT_EQ(line[0].n[axis], -1.f);
        EXPECT_EQ(line[1].n[axis], 1.f);
      }
  }
}

}  // namespace

TEST(Sampling, GridAlignedCubeHasTheAnalyticCrossingCounts) {
  // Faces on grid planes, vertices on grid vertices; the diagonal of every face is hit
  // by rays too (two triangles at one point), and must merge into one crossing.
  const Vec3 lo(0, 0, 0), hi(2, 2, 2);
  const auto s = test::sample(make_box(lo, hi), FrameOptions{16, 0, 1});
  ASSERT_DOUBLE_EQ(s.frame.min_spacing(), 0.125);
  EXPECT_EQ(s.grid.stats().crossings[0], 2u * 16 * 16);
  expect_box_crossings(lo, hi, s.frame, s.grid, 0.0);  // exact on round coordinates
  EXPECT_GT(s.grid.stats().raw_hits[0], s.grid.stats().crossings[0]);  // the diagonals were hit twice
}

TEST(Sampling, UnalignedBoxHasTheAnalyticCrossingCounts) {
  const Vec3 lo(0.013, -0.21, 0.3), hi(0.91, 0.37, 1.123);
  const auto s = test::sample(make_box(lo, hi), FrameOptions{37, 0, 1});
  expect_box_crossings(lo, hi, s.frame, s.grid, 1e-14);
}

TEST(Sampling, VertexSignsOfTheAlignedCube) {
  // Grid vertices count as shifted by +delta: inside exactly when 0 <= x < 2 on every axis.
  const auto s = test::sample(make_box(Vec3(0, 0, 0), Vec3(2, 2, 2)), FrameOptions{16, 0, 1});
  const Frame& f = s.frame;
  std::size_t inside = 0;
  for (std::uint32_t k = 0; k < f.plane_count(2); ++k)
    for (std::uint32_t j = 0; j < f.plane_count(1); ++j)
      for (std::uint32_t i = 0; i < f.plane_count(0); ++i) {
        const Vec3 p = f.vertex(i, j, k);
        const bool expect = (p.array() >= 0).all() && (p.array() < 2).all();
        ASSERT_EQ(s.grid.inside(i, j, k), expect) << p.transpose();
        inside += expect;
      }
  EXPECT_EQ(inside, 16u * 16 * 16);
}

TEST(Sampling, EveryLineThroughAClosedModelPairsUp) {
  for (const char* name : {"cube.stl", "sphere.stl", "torus.stl", "nested_spheres.stl", "bracket.stl", "rocket.stl",
                           "thin_room.stl"}) {
    for (int n : {64, 99}) {
      const auto s = test::sample(test::model(name), FrameOptions{n, 0, 1});
      for (int axis = 0; axis < 3; ++axis) {
        EXPECT_EQ(s.grid.stats().inconsistent_lines[axis], 0u) << name << " N=" << n << " axis " << axis;
        const int au = (axis + 1) % 3, av = (axis + 2) % 3;
        std::size_t odd = 0;
        for (std::uint32_t u = 0; u < s.frame.plane_count(au); ++u)
          for (std::uint32_t v = 0; v < s.frame.plane_count(av); ++v) odd += s.grid.line(axis, u, v).size() % 2;
        EXPECT_EQ(odd, 0u) << name << " N=" << n << " axis " << axis;
      }
      EXPECT_EQ(s.grid.stats().repaired_vertices, 0u);
    }
  }
}

TEST(Sampling, CrossingNormalsAreUnitAndPointsLieOnTheirEdges) {
  const auto s = test::sample(test::model("sphere.stl"), FrameOptions{50, 0, 1});
  const Frame& f = s.frame;
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    for (std::uint32_t u = 0; u < f.plane_count(au); ++u)
      for (std::uint32_t v = 0; v < f.plane_count(av); ++v)
        for (const Crossing& c : s.grid.line(axis, u, v)) {
          EXPECT_NEAR(std::sqrt(c.n[0] * c.n[0] + c.n[1] * c.n[1] + c.n[2] * c.n[2]), 1.0, 1e-6);
          // On the sphere's polygons: the distance to the centre is at most the radius.
          const Vec3 p = s.grid.point(axis, u, v, c);
          EXPECT_LE(p.norm(), 1.0 + 1e-9);
          EXPECT_GE(p.norm(), 0.99);
        }
  }
}

TEST(Sampling, MemoryGrowsWithTheSurfaceNotTheVolume) {
  // Hermite storage per doubling of N: about 4x (crossings and N^2 line offsets), never 8x.
  const auto a = test::sample(test::model("sphere.stl"), FrameOptions{64, 0, 1});
  const auto b = test::sample(test::model("sphere.stl"), FrameOptions{128, 0, 1});
  const auto c = test::sample(test::model("sphere.stl"), FrameOptions{256, 0, 1});
  const double r1 = double(b.grid.memory_bytes()) / a.grid.memory_bytes();
  const double r2 = double(c.grid.memory_bytes()) / b.grid.memory_bytes();
  EXPECT_LT(r1, 4.6);
  EXPECT_LT(r2, 4.6);
  EXPECT_GT(r2, 3.4);
}

TEST(Sampling, MeshLinesFrameKeepsCrossingsExact) {
  // Non-uniform planes (as FDTD solvers grade them) with the box faces on two of them.
  std::array<std::vector<double>, 3> planes;
  for (int a = 0; a < 3; ++a) {
    double x = -0.5;
    while (x < 2.6) {
      planes[a].push_back(x);
      x += (x < 0 || x > 1.5) ? 0.25 : 0.1 + 0.02 * a;
    }
    planes[a].push_back(1.0);  // a face lies on a plane in every axis
    std::sort(planes[a].begin(), planes[a].end());
    planes[a].erase(std::unique(planes[a].begin(), planes[a].end(),
                                [](double p, double q) { return std::fabs(p - q) < 1e-9; }),
                    planes[a].end());
  }
  const Vec3 lo(0.0, 0.05, 0.0), hi(1.0, 1.0, 2.0);
  const TriangleMesh box = make_box(lo, hi);
  const auto s = test::sample(box, Frame::from_planes(planes, bounds_of(box)));
  EXPECT_FALSE(s.frame.is_uniform());
  expect_box_crossings(lo, hi, s.frame, s.grid, 1e-14);
}

TEST(Sampling, FrameRejectsPlanesThatDoNotEncloseTheModel) {
  const TriangleMesh box = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  std::array<std::vector<double>, 3> planes{std::vector<double>{-1, 0.5, 2}, {-1, 0, 2}, {-1, 0, 1, 2}};
  EXPECT_THROW(Frame::from_planes(planes, bounds_of(box)), GridError);  // y: no spare cell below 0? (0 is the min)
  planes[1] = {-1, -0.5, 0.5, 1.5, 2};
  planes[0] = {-1, -0.5, 0.5, 0.4, 2};
  EXPECT_THROW(Frame::from_planes(planes, bounds_of(box)), GridError);  // not increasing
}

TEST(Sampling, CrossingCountIsPredictedFromTheSurfaceArea) {
  // The memory check predicts the crossings before casting a ray: projected areas / h^2.
  for (const char* name : {"sphere.stl", "torus.stl", "bracket.stl", "rocket.stl"})
    for (int n : {64, 160}) {
      const auto s = test::sample(test::model(name), FrameOptions{n, 0, 1});
      const double predicted = expected_crossings(s.mesh, s.frame);
      EXPECT_NEAR(predicted, static_cast<double>(s.grid.crossing_count()), 0.03 * predicted) << name << " N=" << n;
    }
}

TEST(Scene, AnyWithinAgreesWithTheDistance) {
  const TriangleMesh sphere = test::make_sphere(Vec3(0.1, -0.2, 0.3), 0.7);
  const Scene scene(sphere, Vec3(0.1, -0.2, 0.3));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.2, 1.2), r(0.001, 0.5);
  int near = 0;
  for (int i = 0; i < 4000; ++i) {
    const Vec3 p(u(rng), u(rng), u(rng));
    const double radius = r(rng);
    const double d = scene.distance_within(p, 2);
    if (std::abs(d - radius) < 1e-9) continue;
    std::uint32_t tri = 0xFFFFFFFFu;
    const bool any = scene.any_within(p, radius, &tri);
    EXPECT_EQ(any, d <= radius) << p.transpose() << " r " << radius << " d " << d;
    if (any) {
      ++near;
      ASSERT_LT(tri, sphere.triangle_count());
      const Vec3 x = closest_point_on_triangle(p, scene.local_vertex(tri, 0), scene.local_vertex(tri, 1),
                                               scene.local_vertex(tri, 2));
      EXPECT_LE((x - p).norm(), radius * (1 + 1e-9));
    }
  }
  EXPECT_GT(near, 500);
}

// A thickening's memory is predicted before it is made (the mesher checks it against the
// limit): the prediction counts what it then holds, bucket entries and all, for small
// triangles and large, near and far apart. Its distances are exact: a point's distance
// to the nearest of its triangles, and its lines' stretches end at the distance.
TEST(Thickening, PredictsItsMemoryAndMeasuresExactDistances) {
  const TriangleMesh sphere = test::make_sphere(Vec3(0.1, -0.2, 0.3), 0.7);
  const TriangleMesh parts = test::joined(test::make_box({0, 0, 0}, {1, 1, 1}), test::make_box({5, 0, 0}, {5.1, 0.1, 3}));
  for (const TriangleMesh* m : {&sphere, &parts}) {
    const Scene scene(*m, Vec3::Zero());
    std::vector<std::uint32_t> all(m->triangle_count());
    for (std::uint32_t t = 0; t < all.size(); ++t) all[t] = t;
    for (const double distance : {0.001, 0.05, 0.3}) {
      SCOPED_TRACE(distance);
      const double predicted = Thickening::bytes(scene, all, distance);
      const Thickening th(scene, all, distance);
      EXPECT_NEAR(predicted, static_cast<double>(th.memory_bytes()), 1e-9 * predicted);
      std::mt19937 rng(3);
      std::uniform_real_distribution<double> u(-1, 6);
      for (int i = 0; i < 200; ++i) {
        const Vec3 p(u(rng), u(rng) * 0.3, u(rng) * 0.5);
        const double d = scene.distance_within(p, 4 * distance);
        const double dt = th.distance_to(p, 4 * distance);
        if (d <= 4 * distance) EXPECT_NEAR(dt, d, 1e-12);
        else EXPECT_TRUE(std::isinf(dt));
      }
      std::vector<Thickening::Stretch> st;
      th.line_stretches(0, Vec3(0, 0.05, 0.05), st);
      for (const auto& s : st)
        for (const double x : {s.s0, s.s1}) EXPECT_NEAR(scene.distance_within(Vec3(x, 0.05, 0.05), 1), distance, 1e-9);
      EXPECT_FALSE(st.empty());
    }
  }
}

// Whether a thickening's triangles come within a distance of a triangle, exactly: a
// corner over the other's face, and two skew edges (closest between their interiors).
TEST(Thickening, WithinIsTheExactDistanceBetweenTriangles) {
  TriangleMesh one;
  one.xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  one.tri = {0, 1, 2};
  const Scene scene(one, Vec3::Zero());
  const Thickening th(scene, {0}, 0.01);
  // A corner 0.3 over the face.
  const Vec3 a(0.2, 0.2, 0.3), b(0.2, 0.2, 2), c(0.5, 0.3, 2);
  EXPECT_TRUE(th.within(a, b, c, 0.3 + 1e-12));
  EXPECT_FALSE(th.within(a, b, c, 0.3 - 1e-9));
  // An edge above the hypotenuse x + y = 1, across it at height 0.25, its corners far off.
  const Vec3 p(0.5 - 2, 0.5 - 2, 0.25), q(0.5 + 2, 0.5 + 2, 0.25), r(0.5, 0.5, 3);
  EXPECT_TRUE(th.within(p, q, r, 0.25 + 1e-12));
  EXPECT_FALSE(th.within(p, q, r, 0.25 - 1e-9));
}

TEST(Sampling, SurfaceCellsAreTheCellsAroundCrossingsAndSignChanges) {
  // Every cell with an edge that holds a crossing or changes sign, flagged when one of its
  // sign-changing edges holds none; from the bitmap per slab and from sorting alike.
  std::array<std::vector<double>, 3> planes;
  for (int a = 0; a < 3; ++a)
    for (double x = -1.8; x < 1.85; x += (std::fabs(x) < 0.4 ? 0.05 : 0.11) + 0.01 * a) planes[a].push_back(x);
  TriangleMesh open = test::make_sphere(Vec3::Zero(), 1.0);
  open.tri.resize(open.tri.size() - 3 * 48);  // one ring of the cap off: a hole
  std::vector<std::pair<std::string, test::Sampled>> cases;
  cases.emplace_back("bracket", test::sample(test::model("bracket.stl"), FrameOptions{40, 0, 1}));
  const TriangleMesh torus = test::model("torus.stl");
  cases.emplace_back("torus graded", test::sample(torus, Frame::from_planes(planes, bounds_of(torus))));
  cases.emplace_back("open sphere", test::sample(open, FrameOptions{30, 0, 1}));
  // Signs by the crossings' vote: across the hole they change where no crossing is.
  cases.emplace_back("open sphere voted", test::sample(open, FrameOptions{30, 0, 1}, SamplingOptions{SignMethod::crossings, 0.25, {}}));
  for (const auto& [name, s] : cases) {
    const HermiteGrid& g = s.grid;
    const std::uint32_t n[3] = {s.frame.plane_count(0), s.frame.plane_count(1), s.frame.plane_count(2)};
    std::vector<std::vector<std::uint64_t>> expected(n[2]);
    std::size_t flagged = 0;
    for (std::uint32_t k = 0; k < n[2]; ++k)
      for (std::uint32_t j = 0; j < n[1]; ++j)
        for (std::uint32_t i = 0; i < n[0]; ++i) {
          bool any = false, no_data = false;
          for (int axis = 0; axis < 3; ++axis)
            for (int e = 0; e < 4; ++e) {
              const int au = (axis + 1) % 3, av = (axis + 2) % 3;
              std::uint32_t v[3] = {i, j, k};
              v[au] += e & 1;
              v[av] += e >> 1;
              if (v[axis] + 1 >= n[axis] || v[au] >= n[au] || v[av] >= n[av]) continue;
              std::uint32_t w[3] = {v[0], v[1], v[2]};
              ++w[axis];
              const bool crossing = !g.edge(axis, v[0], v[1], v[2]).empty();
              const bool change = g.inside_or_outer(v[0], v[1], v[2]) != g.inside_or_outer(w[0], w[1], w[2]);
              any = any || crossing || change;
              no_data = no_data || (change && !crossing);
            }
          if (any) expected[k].push_back((std::uint64_t(j) << 22 | i) << 1 | std::uint64_t(no_data));
          flagged += no_data;
        }
    std::size_t cells = 0;
    for (const auto& slab : expected) cells += slab.size();
    EXPECT_GT(cells, 1000u) << name;
    if (name == "open sphere voted") {
      EXPECT_GT(flagged, 0u);
    }
    EXPECT_EQ(g.surface_cells(), expected) << name << " (bitmap)";
    EXPECT_EQ(g.surface_cells(0), expected) << name << " (sorted)";
    std::printf("%s: %zu surface cells, %zu around a sign change without a crossing\n", name.c_str(), cells, flagged);
  }
}

TEST(LazySampling, AgreesWithTheFullSamplingOnEveryLineAndVertex) {
  // The top-down build's lines are cast when asked for, in any order and from any thread:
  // each must be the line the full sampling casts, and each vertex's state the same.
  for (const char* name : {"bracket.stl", "rocket.stl", "nested_spheres.stl"}) {
    const auto s = test::sample(test::model(name), FrameOptions{24, 0, 1});
    const Frame& f = s.frame;
    const LazyHermite lazy(*s.scene, f);
    std::size_t lines = 0, crossings = 0, vertices = 0;
    for (int axis = 0; axis < 3; ++axis) {
      const int au = (axis + 1) % 3, av = (axis + 2) % 3;
      // Backwards, so the order of the queries differs from the sampling's.
      for (std::uint32_t v = f.plane_count(av); v-- > 0;)
        for (std::uint32_t u = f.plane_count(au); u-- > 0;) {
          const auto a = s.grid.line(axis, u, v), b = lazy.line(axis, u, v);
          ASSERT_EQ(a.size(), b.size()) << name << " axis " << axis << " line " << u << " " << v;
          for (std::size_t c = 0; c < a.size(); ++c) {
            EXPECT_EQ(a[c].t, b[c].t);
            EXPECT_EQ(a[c].sign, b[c].sign);
            for (int k = 0; k < 3; ++k) EXPECT_EQ(a[c].n[k], b[c].n[k]);
          }
          EXPECT_EQ(s.grid.line_consistent(axis, u, v), lazy.line_consistent(axis, u, v));
          ++lines;
          crossings += a.size();
        }
    }
    for (std::uint32_t k = 0; k < f.plane_count(2); ++k)
      for (std::uint32_t j = 0; j < f.plane_count(1); ++j)
        for (std::uint32_t i = 0; i < f.plane_count(0); ++i) {
          ASSERT_EQ(s.grid.inside(i, j, k), lazy.inside(i, j, k)) << name << " vertex " << i << " " << j << " " << k;
          vertices += s.grid.inside(i, j, k);
        }
    EXPECT_EQ(lazy.line_count(), lines);
    EXPECT_EQ(lazy.stats().crossings[0] + lazy.stats().crossings[1] + lazy.stats().crossings[2], crossings);
    EXPECT_GT(crossings, 0u) << name;
    EXPECT_GT(vertices, 0u) << name;
  }
}

TEST(LazySampling, PiecesInABoxHaveTheAreaOfTheSurfaceInIt) {
  // A unit cube's six faces clipped to boxes of the grid: the pieces in a box straddling
  // one face have that face's area in the box, exactly (up to rounding).
  const auto s = test::sample(make_box(Vec3(0.1, 0.1, 0.1), Vec3(0.9, 0.9, 0.9)), FrameOptions{16, 0, 1});
  const LazyHermite lazy(*s.scene, s.frame);
  std::vector<SurfacePiece> pieces;
  std::vector<std::uint32_t> scratch;
  // The whole domain holds all six faces: area 6 * 0.8^2.
  lazy.pieces({0, 0, 0}, 32, pieces, scratch);
  double total = 0;
  for (const SurfacePiece& p : pieces) total += p.area;
  EXPECT_NEAR(total, 6 * 0.64, 1e-9);
  // A box of 2 cells around the face x = 0.1 (cells of 0.05, padding one: plane 0 is
  // x = 0.05, plane 1 the face), away from the edges: only that face, 0.1 x 0.1 of it,
  // facing -x.
  lazy.pieces({0, 6, 6}, 2, pieces, scratch);
  total = 0;
  for (const SurfacePiece& p : pieces) {
    total += p.area;
    EXPECT_NEAR(p.normal[0], -1, 1e-12);
  }
  EXPECT_NEAR(total, 0.01, 1e-9);
  EXPECT_EQ(pieces.size(), 2u);  // the face's two triangles
  EXPECT_TRUE(lazy.holds_input({0, 6, 6}, 2, scratch));
  EXPECT_FALSE(lazy.holds_input({6, 6, 6}, 2, scratch));  // inside the cube, no face
}

namespace octomesh {
namespace {

/// The distance from p to the nearest triangle of m (brute force, in double), its closest
/// point into `at`.
double nearest_distance(const TriangleMesh& m, const Vec3& p, Vec3& at) {
  double best = 1e300;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    Vec3 c[3];
    for (int k = 0; k < 3; ++k) c[k] = Vec3(&m.xyz[3 * m.tri[3 * t + k]]);
    Vec3 q;
    if ((c[1] - c[0]).cross(c[2] - c[0]).squaredNorm() > 1e-24) {
      q = closest_point_on_triangle(p, c[0], c[1], c[2]);
    } else {  // no area: the nearest of its edges' points
      q = c[0];
      for (int k = 0; k < 3; ++k) {
        const Vec3 e = c[(k + 1) % 3] - c[k];
        const double l2 = e.squaredNorm();
        const Vec3 r = l2 > 0 ? Vec3(c[k] + std::clamp((p - c[k]).dot(e) / l2, 0.0, 1.0) * e) : c[k];
        if ((r - p).squaredNorm() < (q - p).squaredNorm()) q = r;
      }
    }
    if ((q - p).norm() < best) best = (q - p).norm(), at = q;
  }
  return best;
}

/// Checks every line of an offset's grid against brute force: each crossing lies at the
/// distance D from the nearest triangle to 1e-9 of it, its normal points from that
/// triangle's closest point, and `samples` points evenly spread over each stretch between
/// two crossings (and before the first, after the last, within 2 D of them) lie within
/// the distance where the line is inside and beyond it where outside. Counts into
/// `crossings` and `stretches`.
void expect_exact_offset(const TriangleMesh& m, const Frame& frame, const HermiteGrid& grid, double D, int samples,
                         std::size_t& crossings, std::size_t& stretches) {
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    for (std::uint32_t i = 0; i < frame.plane_count(au); ++i)
      for (std::uint32_t j = 0; j < frame.plane_count(av); ++j) {
        const auto line = grid.line(axis, i, j);
        for (std::size_t k = 0; k < line.size(); ++k) {
          const Vec3 p = grid.point(axis, i, j, line[k]);
          Vec3 at;
          EXPECT_NEAR(nearest_distance(m, p, at), D, 1e-9 * D);
          const Vec3 n(line[k].n[0], line[k].n[1], line[k].n[2]);
          EXPECT_GT(n.dot((p - at).normalized()), 1 - 1e-5);
          ++crossings;
          // The stretch after crossing k (entered: inside), and the one before the first.
          const double from = line[k].t, to = k + 1 < line.size() ? line[k + 1].t : from + 2 * D;
          for (const auto& [a, b, in] : {std::tuple(from, to, line[k].sign > 0),
                                         std::tuple(k == 0 ? from - 2 * D : from, from, false)}) {
            if (!(b > a)) continue;
            for (int s = 1; s <= samples; ++s) {
              Vec3 q = p;
              q[axis] = a + (b - a) * s / (samples + 1);
              const double dq = nearest_distance(m, q, at);
              if (in) EXPECT_LT(dq, D) << "axis " << axis << " line " << i << ", " << j;
              else EXPECT_GT(dq, D) << "axis " << axis << " line " << i << ", " << j;
            }
            ++stretches;
          }
        }
      }
  }
}

// The offset's crossings are exact (expect_exact_offset, the midpoint of each stretch).
// Random triangles, slivers, a segment and a point, which meet every piece of a
// triangle's offset (prism, edge cylinders, corner balls), from every axis.
TEST(Sampling, OffsetCrossingsLieExactlyAtTheDistance) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  TriangleMesh m;
  auto add = [&](const Vec3& a, const Vec3& b, const Vec3& c) {
    const auto base = static_cast<std::uint32_t>(m.vertex_count());
    for (const Vec3& p : {a, b, c}) m.xyz.insert(m.xyz.end(), {p.x(), p.y(), p.z()});
    m.tri.insert(m.tri.end(), {base, base + 1, base + 2});
  };
  for (int i = 0; i < 12; ++i) {
    const Vec3 a(u(rng), u(rng), u(rng)), b = a + 0.4 * Vec3(u(rng), u(rng), u(rng)), c = a + 0.4 * Vec3(u(rng), u(rng), u(rng));
    add(a, b, c);
  }
  add(Vec3(0, 0, 0), Vec3(0.5, 0.1, 0), Vec3(0.25, 0.05 + 1e-7, 1e-7));  // a sliver
  add(Vec3(-0.5, 0.5, 0.5), Vec3(0, 0.6, 0.5), Vec3(0.5, 0.7, 0.5));     // a segment (no area)
  add(Vec3(0.7, -0.7, 0.1), Vec3(0.7, -0.7, 0.1), Vec3(0.7, -0.7, 0.1)); // a point
  FrameOptions fo{48, 0, 4};
  const Frame frame = Frame::uniform(bounds_of(m), fo);
  const double D = 1.5 * frame.min_spacing();
  const HermiteGrid grid = offset_hermite(m, frame, D);
  std::size_t crossings = 0, stretches = 0;
  expect_exact_offset(m, frame, grid, D, 1, crossings, stretches);
  EXPECT_GT(crossings, 1000u);
  EXPECT_GT(stretches, 1000u);
}

// Where many triangles reach a line (a finely cut sheet, seen from along it and across
// it), many of their intervals lie inside the union of the nearest ones' and are left out
// (OffsetStats): the crossings are as exact, and the stretches between them (three points
// each) as right, as with every interval computed.
TEST(Sampling, OffsetIntervalsLeftOutChangeNoCrossing) {
  // A wavy sheet over [-1, 1]^2, 2 x 36 x 36 triangles (two thirds of a cell a side),
  // tilted against the axes.
  const int n = 36;
  TriangleMesh m;
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(0.3, Vec3::UnitX()) * Eigen::AngleAxisd(0.2, Vec3::UnitY())).toRotationMatrix();
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const double x = -1 + 2.0 * i / n, y = -1 + 2.0 * j / n;
      const Vec3 p = r * Vec3(x, y, 0.15 * std::sin(3 * x) * std::cos(2 * y));
      m.xyz.insert(m.xyz.end(), {p.x(), p.y(), p.z()});
    }
  for (std::uint32_t j = 0; j < n; ++j)
    for (std::uint32_t i = 0; i < n; ++i) {
      const std::uint32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      m.tri.insert(m.tri.end(), {a, b, d, a, d, c});
    }
  FrameOptions fo{24, 0, 4};
  const Frame frame = Frame::uniform(bounds_of(m), fo);
  const double D = 1.2 * frame.min_spacing();
  OffsetStats stats;
  const HermiteGrid grid = offset_hermite(m, frame, D, &stats);
  EXPECT_GT(2 * stats.intervals_left_out, stats.intervals) << "a third of the pairs or more left out";
  std::size_t crossings = 0, stretches = 0;
  expect_exact_offset(m, frame, grid, D, 3, crossings, stretches);
  EXPECT_GT(crossings, 1000u);
  EXPECT_GT(stretches, 1000u);
}

}  // namespace
}  // namespace octomesh
