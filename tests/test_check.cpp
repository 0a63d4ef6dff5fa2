// verify/: the checks of `octomesh check` on hand-made meshes with known answers.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "mesh_checks.h"
#include "octomesh/check.h"
#include "octomesh/verify.h"
#include "shapes.h"

using namespace octomesh;

namespace {

/// Appends `b` to `a`, merging vertices at equal positions (so touching parts share them).
TriangleMesh merged(const TriangleMesh& a, const TriangleMesh& b) {
  TriangleMesh m;
  std::map<std::array<double, 3>, std::uint32_t> index;
  for (const TriangleMesh* part : {&a, &b})
    for (std::uint32_t v : part->tri) {
      const auto p = part->vertex(v);
      auto [it, fresh] = index.try_emplace(p, static_cast<std::uint32_t>(m.vertex_count()));
      if (fresh) m.xyz.insert(m.xyz.end(), p.begin(), p.end());
      m.tri.push_back(it->second);
    }
  return m;
}

TriangleMesh triangles(const std::vector<std::array<double, 3>>& corners) {
  TriangleMesh m;
  for (std::size_t i = 0; i < corners.size(); ++i) {
    m.xyz.insert(m.xyz.end(), corners[i].begin(), corners[i].end());
    m.tri.push_back(static_cast<std::uint32_t>(i));
  }
  return m;
}

TriangleMesh unit_cube() { return test::make_box({0, 0, 0}, {1, 1, 1}); }

/// A box with rounded edges and corners of radius r: the unit cube's surface, subdivided
/// n x n per face, mapped onto it (p -> clamp(p) + r * unit(p - clamp(p))).
TriangleMesh rounded_cube(double r, int n) {
  TriangleMesh m;
  const double h = 0.5, a = h - r;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const std::uint32_t base = static_cast<std::uint32_t>(m.vertex_count());
      for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) {
          double p[3];
          p[axis] = side ? h : -h;
          p[(axis + 1) % 3] = -h + 2 * h * i / n;
          p[(axis + 2) % 3] = -h + 2 * h * j / n;
          double q[3], d[3], len = 0;
          for (int k = 0; k < 3; ++k) {
            q[k] = std::clamp(p[k], -a, a);
            d[k] = p[k] - q[k];
            len += d[k] * d[k];
          }
          len = std::sqrt(len);
          for (int k = 0; k < 3; ++k) m.xyz.push_back(q[k] + r * d[k] / len);
        }
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const std::uint32_t v00 = base + i * (n + 1) + j, v10 = v00 + n + 1, v01 = v00 + 1, v11 = v10 + 1;
          // Outward on the + side with (axis+1, axis+2) a right-handed pair.
          if (side)
            m.tri.insert(m.tri.end(), {v00, v10, v11, v00, v11, v01});
          else
            m.tri.insert(m.tri.end(), {v00, v11, v10, v00, v01, v11});
        }
    }
  // Weld the seams between faces.
  return merged(m, TriangleMesh{});
}

}  // namespace

TEST(Check, ClosedCube) {
  const MeshCheck c = check_mesh(unit_cube());
  EXPECT_EQ(c.vertices, 8u);
  EXPECT_EQ(c.triangles, 12u);
  EXPECT_EQ(c.edges, 18u);
  EXPECT_EQ(c.components, 1u);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold);
  EXPECT_TRUE(c.orientable);
  EXPECT_TRUE(c.oriented);
  EXPECT_EQ(c.euler, 2);
  EXPECT_EQ(c.genus, 0);
  EXPECT_TRUE(c.self_intersections_checked);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  EXPECT_EQ(c.degenerate_faces, 0u);
  // Right isosceles triangles: 45, 45 and 90 degrees.
  EXPECT_NEAR(c.min_angle, 45, 1e-9);
  EXPECT_NEAR(c.max_angle, 90, 1e-9);
  EXPECT_NEAR(c.mean_angle, 60, 1e-9);
  ASSERT_EQ(c.angle_histogram.size(), 18u);
  EXPECT_EQ(c.angle_histogram[4], 24u);
  EXPECT_EQ(c.angle_histogram[9], 12u);
  EXPECT_EQ(c.min_angle_histogram[4], 12u);
}

TEST(Check, OpenBoxHasFourBoundaryEdges) {
  TriangleMesh m = unit_cube();
  m.tri.resize(m.tri.size() - 6);  // drop the top face
  const MeshCheck c = check_mesh(m);
  EXPECT_EQ(c.boundary_edges, 4u);
  EXPECT_FALSE(c.closed);
  EXPECT_TRUE(c.manifold);
  EXPECT_TRUE(c.oriented);
  EXPECT_EQ(c.euler, 1);  // a disk
  EXPECT_EQ(c.genus, -1);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
}

TEST(Check, TwoCubesSharingAnEdgeHaveOneNonManifoldEdge) {
  const TriangleMesh m = merged(unit_cube(), test::make_box({1, 1, 0}, {2, 2, 1}));
  ASSERT_EQ(m.vertex_count(), 14u);
  const MeshCheck c = check_mesh(m);
  EXPECT_EQ(c.nonmanifold_edges, 1u);
  EXPECT_EQ(c.nonmanifold_vertices, 0u);  // its two ends are reported through the edge
  EXPECT_FALSE(c.manifold);
  EXPECT_TRUE(c.closed);
  EXPECT_EQ(c.components, 1u);
  EXPECT_EQ(c.genus, -1);
  // Touching along an edge is not an intersection.
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
}

TEST(Check, TwoCubesSharingAVertexHaveOnePinch) {
  const TriangleMesh m = merged(unit_cube(), test::make_box({1, 1, 1}, {2, 2, 2}));
  ASSERT_EQ(m.vertex_count(), 15u);
  const MeshCheck c = check_mesh(m);
  EXPECT_EQ(c.nonmanifold_edges, 0u);
  EXPECT_EQ(c.nonmanifold_vertices, 1u);
  EXPECT_FALSE(c.manifold);
  EXPECT_EQ(c.components, 1u);
  EXPECT_EQ(c.euler, 15 - 36 + 24);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
}

TEST(Check, CrossingTrianglesAreOneIntersectingPair) {
  const MeshCheck c = check_mesh(triangles({{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0.5, -1}, {0.5, 0.5, 1}, {3, 3, 0.2}}));
  EXPECT_EQ(c.self_intersecting_pairs, 1u);
  ASSERT_EQ(c.intersecting_examples.size(), 1u);
  EXPECT_EQ(c.intersecting_examples[0], (std::pair<std::size_t, std::size_t>{0, 1}));
  EXPECT_EQ(c.components, 2u);
  EXPECT_EQ(c.boundary_edges, 6u);
}

TEST(Check, TrianglesSharingVerticesIntersectOnlyBeyondThem) {
  auto shared = [](std::vector<std::array<double, 3>> points, std::vector<std::uint32_t> tri) {
    TriangleMesh m;
    for (const auto& p : points) m.xyz.insert(m.xyz.end(), p.begin(), p.end());
    m.tri = std::move(tri);
    return check_mesh(m).self_intersecting_pairs;
  };
  // A common edge, folded at an angle: no intersection; folded flat onto itself: overlap.
  EXPECT_EQ(shared({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0.5, 1}}, {0, 1, 2, 1, 0, 3}), 0u);
  EXPECT_EQ(shared({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.2, 0.5, 0}}, {0, 1, 2, 1, 0, 3}), 1u);
  EXPECT_EQ(shared({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.2, -0.5, 0}}, {0, 1, 2, 1, 0, 3}), 0u);
  // A common vertex: the other triangle's far edge pierces this one, or passes by.
  EXPECT_EQ(shared({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.3, 0.3, -1}, {0.3, 0.3, 1}}, {0, 1, 2, 0, 3, 4}), 1u);
  EXPECT_EQ(shared({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 2, 1}, {2, -1, 1}}, {0, 1, 2, 0, 3, 4}), 0u);
  EXPECT_EQ(shared({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {2, 2, -1}, {2, 2, 1}}, {0, 1, 2, 0, 3, 4}), 1u);  // meet along x = y
  // Coplanar with a common vertex, one inside the other's angle.
  EXPECT_EQ(shared({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.2, 0.1, 0}, {0.1, 0.2, 0}}, {0, 1, 2, 0, 3, 4}), 1u);
}

namespace {
/// A grid of n x n vertices in the plane through c spanned by u and v, jittered in the
/// plane by up to `in` spacings and off it by up to `off` (relative), with every 7th
/// vertex thrown 1.6 spacings away so that the triangles around it fold over others.
TriangleMesh jittered_sheet(int n, const Vec3& c, const Vec3& u, const Vec3& v, double in, double off, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> r(-1, 1);
  const Vec3 w = u.cross(v).normalized();
  TriangleMesh m;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      double a = i + in * r(rng), b = j + in * r(rng);
      if ((i * n + j) % 7 == 3) a += 1.6;
      const Vec3 p = c + a * u + b * v + off * r(rng) * w;
      m.xyz.insert(m.xyz.end(), {p[0], p[1], p[2]});
    }
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const auto k = static_cast<std::uint32_t>(j * n + i), up = k + static_cast<std::uint32_t>(n);
      m.tri.insert(m.tri.end(), {k, k + 1, up + 1, k, up + 1, up});
    }
  return m;
}
}  // namespace

TEST(Check, QuickRejectionNeverChangesTheAnswer) {
  // Flat faces are where the quick test in doubles does its work (neighbours coplanar up
  // to rounding); folds put pairs on either side of every decision. The exact test of
  // every candidate pair must give the same list.
  const Vec3 u = Vec3(0.3, 0.1, -0.2) / 7, v = Vec3(-0.1, 0.25, 0.15) / 7;
  const std::vector<TriangleMesh> meshes = {
      jittered_sheet(30, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 0.3, 0, 1),         // exactly planar
      jittered_sheet(30, {0.1, 0.2, 0.3}, u, v, 0.3, 1e-15, 2),              // coplanar up to rounding
      jittered_sheet(30, {0.1, 0.2, 0.3}, u, v, 0.3, 1e-3, 3),               // bumpy
      jittered_sheet(30, {1e3, -2e3, 5e2}, u * 1e3, v * 1e3, 0.45, 1e-12, 4)  // far from the origin
  };
  std::size_t total = 0;
  for (std::size_t k = 0; k < meshes.size(); ++k) {
    const auto quick = self_intersecting_pairs(meshes[k]);
    const auto exact = self_intersecting_pairs(meshes[k], nullptr, false);
    EXPECT_EQ(quick, exact) << "sheet " << k;
    EXPECT_GT(exact.size(), 0u) << "sheet " << k;
    total += exact.size();
    // Only the pairs with a flagged triangle: exactly those of the full list.
    std::vector<std::uint8_t> flag(meshes[k].triangle_count(), 0);
    for (std::size_t t = 0; t < flag.size(); t += 5) flag[t] = 1;
    std::vector<std::pair<std::size_t, std::size_t>> expected;
    for (const auto& p : exact)
      if (flag[p.first] || flag[p.second]) expected.push_back(p);
    EXPECT_EQ(self_intersecting_pairs(meshes[k], &flag), expected) << "sheet " << k;
  }
  std::printf("%zu intersecting pairs over the four sheets\n", total);
  // And the pairs agree with check_mesh's count.
  EXPECT_EQ(check_mesh(meshes[1]).self_intersecting_pairs, self_intersecting_pairs(meshes[1]).size());
}

TEST(Check, OverlappingCubesIntersectOnlyAcrossParts) {
  const TriangleMesh a = unit_cube(), b = test::make_box({0.5, 0.25, 0.25}, {1.5, 0.75, 0.75});
  TriangleMesh m = a;
  const std::uint32_t offset = static_cast<std::uint32_t>(a.vertex_count());
  m.xyz.insert(m.xyz.end(), b.xyz.begin(), b.xyz.end());
  for (std::uint32_t v : b.tri) m.tri.push_back(v + offset);
  CheckOptions o;
  o.max_examples = 1000;
  const MeshCheck c = check_mesh(m, o);
  EXPECT_GT(c.self_intersecting_pairs, 0u);
  ASSERT_EQ(c.intersecting_examples.size(), c.self_intersecting_pairs);
  for (const auto& [f, g] : c.intersecting_examples) {
    EXPECT_LT(f, 12u) << "pair " << f << " " << g;  // one face of each cube
    EXPECT_GE(g, 12u) << "pair " << f << " " << g;
  }
  // b pierces a's face x = 1 only: its 8 side triangles cross a's 2 triangles there, in
  // the pairs whose boxes meet. Every reported pair involves a's face x = 1 (triangles 2, 3).
  for (const auto& [f, g] : c.intersecting_examples) EXPECT_TRUE(f == 2 || f == 3) << f;
  EXPECT_EQ(c.components, 2u);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold);
}

TEST(Check, FlippedTriangleIsOrientableButNotOriented) {
  TriangleMesh m = unit_cube();
  std::swap(m.tri[1], m.tri[2]);
  const MeshCheck c = check_mesh(m);
  EXPECT_EQ(c.misoriented_edges, 3u);
  EXPECT_TRUE(c.orientable);
  EXPECT_FALSE(c.oriented);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold);
  EXPECT_EQ(c.genus, 0);
}

TEST(Check, MoebiusStripIsNotOrientable) {
  // Two rails around a circle, the strip turning half a turn on the way.
  const int n = 24;
  TriangleMesh m;
  for (int i = 0; i < n; ++i) {
    const double t = 2 * M_PI * i / n, twist = t / 2;
    for (int s : {-1, 1}) {
      const double w = 0.3 * s;
      const double radius = 1 + w * std::cos(twist);
      m.xyz.insert(m.xyz.end(), {radius * std::cos(t), radius * std::sin(t), w * std::sin(twist)});
    }
  }
  for (int i = 0; i < n; ++i) {
    const std::uint32_t a = 2 * i, b = 2 * i + 1;
    // The last quad joins rail 0 to rail 1: the half turn.
    const std::uint32_t c = i + 1 < n ? 2 * (i + 1) : 1, d = i + 1 < n ? 2 * (i + 1) + 1 : 0;
    m.tri.insert(m.tri.end(), {a, c, d, a, d, b});
  }
  const MeshCheck c = check_mesh(m);
  EXPECT_FALSE(c.orientable);
  EXPECT_FALSE(c.oriented);
  EXPECT_TRUE(c.manifold);
  EXPECT_EQ(c.boundary_edges, static_cast<std::size_t>(2 * n));  // one boundary loop, twice around
  EXPECT_EQ(c.euler, 0);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
}

TEST(Check, TorusHasGenusOne) {
  const MeshCheck c = check_mesh(test::model("torus.stl"));
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold);
  EXPECT_TRUE(c.oriented);
  EXPECT_EQ(c.euler, 0);
  EXPECT_EQ(c.genus, 1);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
}

TEST(Check, DegenerateAndDuplicateFacesAreCounted) {
  TriangleMesh m = unit_cube();
  m.xyz.insert(m.xyz.end(), {0.5, 0, 0});           // vertex 8, on the edge 0-1
  m.tri.insert(m.tri.end(), {0, 1, 8});              // collinear corners
  m.tri.insert(m.tri.end(), {2, 2, 3});              // a repeated vertex
  m.tri.insert(m.tri.end(), {m.tri[0], m.tri[2], m.tri[1]});  // the first triangle again, reversed
  m.xyz.insert(m.xyz.end(), {5, 5, 5});              // vertex 9, used by nothing
  const MeshCheck c = check_mesh(m);
  EXPECT_EQ(c.degenerate_faces, 2u);
  EXPECT_EQ(c.duplicate_faces, 1u);
  EXPECT_EQ(c.isolated_vertices, 1u);
  EXPECT_EQ(c.vertices, 9u);
  EXPECT_EQ(c.triangles, 15u);
  EXPECT_GE(c.self_intersecting_pairs, 1u);  // the duplicate overlaps its original
}

TEST(Check, AgreesWithTheTestsOwnTopologyOnMeshedModels) {
  for (const char* name : {"rocket.stl", "bracket.stl", "thin_room.stl"}) {
    const auto s = test::sample(test::model(name), FrameOptions{64, 0, 1});
    const TriangleMesh m = dual_contour(build_octree(s.grid, {}), s.grid);
    const auto t = test::topology(m);
    CheckOptions o;
    o.self_intersections = false;
    o.weld = false;  // the test's own topology reads the index triples as they are
    const MeshCheck c = check_mesh(m, o);
    EXPECT_EQ(c.boundary_edges, t.boundary_edges) << name;
    EXPECT_EQ(c.nonmanifold_edges, t.nonmanifold_edges) << name;
    EXPECT_EQ(c.edges, t.edges) << name;
    EXPECT_EQ(c.vertices, t.vertices) << name;
    EXPECT_EQ(c.euler, t.euler()) << name;
    EXPECT_EQ(c.closed && c.manifold && c.oriented, t.closed_manifold()) << name;
    EXPECT_FALSE(c.self_intersections_checked);
  }
}

TEST(Check, WeldsVerticesByPositionBeforeItsVerdicts) {
  // Two unit cubes sharing the edge x = 1, y = 1 through vertices of their own: by index
  // two closed manifolds, by position (as every downstream tool sees them) four triangles
  // on one edge.
  const TriangleMesh a = unit_cube();
  TriangleMesh two = test::joined(a, test::make_box({1, 1, 0}, {2, 2, 1}));
  const MeshCheck welded = check_mesh(two);
  EXPECT_EQ(welded.welded_vertices, 2u);  // the two ends of the shared edge
  EXPECT_EQ(welded.vertices, 14u);
  EXPECT_EQ(welded.nonmanifold_edges, 1u);
  EXPECT_FALSE(welded.manifold);
  EXPECT_TRUE(welded.closed);
  CheckOptions raw;
  raw.weld = false;
  const MeshCheck by_index = check_mesh(two, raw);
  EXPECT_EQ(by_index.welded_vertices, 0u);
  EXPECT_EQ(by_index.vertices, 16u);
  EXPECT_TRUE(by_index.manifold);
  // Sharing only a vertex: a pinch after welding.
  const MeshCheck corner = check_mesh(test::joined(a, test::make_box({1, 1, 1}, {2, 2, 2})));
  EXPECT_EQ(corner.welded_vertices, 1u);
  EXPECT_EQ(corner.nonmanifold_edges, 0u);
  EXPECT_EQ(corner.nonmanifold_vertices, 1u);
  EXPECT_FALSE(corner.manifold);
}

TEST(Distance, MeshAgainstItselfIsZero) {
  const TriangleMesh m = test::model("rocket.stl");
  DistanceOptions o;
  o.sample_spacing = 0.1;
  const DistanceReport d = measure_distance(m, m, o);
  // Zero up to the rounding of point-to-triangle distances.
  const double eps = 1e-12 * bounds_of(m).diagonal();
  EXPECT_LE(d.hausdorff, eps);
  EXPECT_LE(d.mean, eps);
  EXPECT_LE(d.feature_max, eps);
  EXPECT_NEAR(d.spacing, 0.1, 0);
  EXPECT_GT(d.sharp_edges, 0u);
  EXPECT_NEAR(d.normal_mean, 0, 1e-6);
  EXPECT_NEAR(d.normal_p95, 0, 1e-6);
}

TEST(Distance, CubeAgainstItsOffset) {
  // The unit cube against the cube 0.1 larger on every side: every point of the small
  // cube is 0.1 from the big one; the big one's corners are 0.1 sqrt(3) from the small.
  const TriangleMesh small = unit_cube(), big = test::make_box({-0.1, -0.1, -0.1}, {1.1, 1.1, 1.1});
  DistanceOptions o;
  o.sample_spacing = 0.005;
  const DistanceReport d = measure_distance(small, big, o);
  EXPECT_NEAR(d.mesh_to_ref, 0.1, 1e-9);
  EXPECT_NEAR(d.ref_to_mesh, 0.1 * std::sqrt(3.0), 1e-9);  // corners are samples
  EXPECT_NEAR(d.hausdorff, d.ref_to_mesh, 0);
  // The mean over both sides: 0.1 on the small cube; on a big face, sqrt(0.01 + dx^2 + dy^2)
  // with dx, dy the distances past the small face's square. Midpoint rule, area-weighted.
  const int n = 1200;
  double sum = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double x = -0.1 + 1.2 * (i + 0.5) / n, y = -0.1 + 1.2 * (j + 0.5) / n;
      const double dx = std::max({0.0, -x, x - 1}), dy = std::max({0.0, -y, y - 1});
      sum += std::sqrt(0.01 + dx * dx + dy * dy);
    }
  const double big_mean = sum / (n * n), small_area = 6, big_area = 6 * 1.44;
  const double expected = (0.1 * small_area + big_mean * big_area) / (small_area + big_area);
  EXPECT_NEAR(d.mean, expected, 0.01 * expected);
  EXPECT_NEAR(d.normal_mean, 0, 1e-9);  // the faces are parallel
  EXPECT_EQ(d.sharp_edges, 12u);
  EXPECT_NEAR(d.feature_max, 0.1 * std::sqrt(3.0), 1e-9);
}

TEST(Distance, RoundedCubeAgainstSharpOneHasKnownFeatureError) {
  // Edges rounded with radius r: a sharp edge is r (sqrt 2 - 1) from the rounding, and
  // within r of a corner it is farther, up to r (sqrt 3 - 1) at the corner itself.
  const double r = 0.1;
  const TriangleMesh sharp = test::make_box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5}), round = rounded_cube(r, 100);
  const MeshCheck c = check_mesh(round);
  ASSERT_TRUE(c.closed && c.manifold && c.oriented);
  DistanceOptions o;
  o.sample_spacing = 0.004;
  const DistanceReport d = measure_distance(round, sharp, o);
  EXPECT_EQ(d.sharp_edges, 12u);
  EXPECT_NEAR(d.feature_max, r * (std::sqrt(3.0) - 1), 1e-3);
  // Mean along an edge: r (sqrt 2 - 1) over the middle, sqrt(2 r^2 + t^2) - r over the
  // r at each end (t from the corner's sphere centre).
  const int n = 100000;
  double ends = 0;
  for (int i = 0; i < n; ++i) {
    const double t = r * (i + 0.5) / n;
    ends += std::sqrt(2 * r * r + t * t) - r;
  }
  const double expected = (1 - 2 * r) * r * (std::sqrt(2.0) - 1) + 2 * r * ends / n;
  EXPECT_NEAR(d.feature_mean, expected, 0.01 * expected);
  // The rounded cube lies inside the sharp one, touching its faces: farthest at the
  // middle of a rounded corner, r (1 - 1/sqrt 3) from the faces.
  EXPECT_NEAR(d.mesh_to_ref, r * (1 - 1 / std::sqrt(3.0)), 1e-4);
  EXPECT_NEAR(d.ref_to_mesh, r * (std::sqrt(3.0) - 1), 1e-4);
  // ... and where: the middle of a rounded corner (each coordinate 0.5 - r + r / sqrt 3 from
  // the centre), and a corner of the sharp cube.
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(std::abs(d.mesh_to_ref_at[a]), 0.5 - r + r / std::sqrt(3.0), 0.01) << a;
    EXPECT_NEAR(std::abs(d.ref_to_mesh_at[a]), 0.5, 1e-9) << a;
  }
}

namespace octomesh {
namespace {

TEST(Check, FlaggedTrianglesMeetTrianglesOfAnySize) {
  // Tiny flagged triangles (1e-6) and huge unflagged ones (1e3), as an adaptive mesh at a
  // deep level has them side by side: the pair that crosses is found, the one apart is not.
  const TriangleMesh m = triangles({{0, 0, 0}, {1e-6, 0, 0}, {0, 1e-6, 0},                  // tiny, flagged
                                    {2e-7, 2e-7, -1e3}, {2e-7, 2e-7, 1e3}, {1e3, -1e3, 0.1},  // huge, through it
                                    {5, 5, 5}, {5 + 1e-6, 5, 5}, {5, 5 + 1e-6, 5},              // tiny, flagged, apart
                                    {3e3, -1e3, 7}, {5e3, -1e3, 7}, {4e3, 1e3, 7}});            // huge, apart
  const std::vector<std::uint8_t> only{1, 0, 1, 0};
  const auto pairs = self_intersecting_pairs(m, &only);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0], (std::pair<std::size_t, std::size_t>{0, 1}));
  EXPECT_EQ(self_intersecting_pairs(m), pairs);
}

TEST(Distance, ASpacingTooFineForTheAreaIsCoarsenedBeforeSampling) {
  // A 1000-wide box at a spacing of 1e-4 would be 6e14 samples: the spacing grows to what
  // max_samples allow before any is made, and is reported.
  const TriangleMesh big = test::make_box({0, 0, 0}, {1000, 1000, 1000});
  DistanceOptions o;
  o.sample_spacing = 1e-4;
  o.max_samples = 100000;
  const DistanceReport d = measure_distance(big, big, o);
  EXPECT_GE(d.spacing, std::sqrt(6e6 / 1e5));
  EXPECT_LE(d.samples, 4 * o.max_samples);
  EXPECT_LT(d.hausdorff, 1e-9);
}

}  // namespace
}  // namespace octomesh
