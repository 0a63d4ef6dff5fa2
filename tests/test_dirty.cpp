// Dirty input (issue 8): the winding-number rule for inside and outside, shells made
// consistent before sampling, and open, flipped, duplicated, touching, overlapping and
// nested shapes, each meshed closed and within a cell of the solid it means.
#include <gtest/gtest.h>

#include <random>

#include "mesh_checks.h"
#include "octomesh/check.h"
#include "octomesh/contour.h"
#include "octomesh/solid.h"
#include "octomesh/mesher.h"
#include "octomesh/verify.h"
#include "shapes.h"

namespace octomesh {
namespace {

Eigen::Matrix3d rotation(double ax, double ay, double az) {
  return (Eigen::AngleAxisd(az, Vec3::UnitZ()) * Eigen::AngleAxisd(ay, Vec3::UnitY()) *
          Eigen::AngleAxisd(ax, Vec3::UnitX()))
      .toRotationMatrix();
}

/// The sphere of radius 1 at c with its +z pole cap removed, the hole turned by R.
TriangleMesh holed_sphere(const Vec3& c, const Eigen::Matrix3d& R) {
  TriangleMesh m = test::make_sphere(c, 1.0);
  m.tri.erase(m.tri.begin(), m.tri.begin() + 3 * 48);
  return test::rotated(m, R, c);
}

struct Meshed {
  TriangleMesh mesh;
  double cell = 0;
  Json stats;  ///< the run's statistics (the --stats JSON)
};

/// What `octomesh mesh` does (the pipeline call): clean, orient the shells, sample,
/// adaptive DC refined and repaired (or DMC).
Meshed mesh_as_the_cli(const TriangleMesh& soup, int resolution, SignMethod sign = SignMethod::automatic,
                       bool dmc = false, bool fill_holes = true) {
  MeshOptions o;
  o.frame.resolution = resolution;
  o.sampling.sign = sign;
  o.fill_holes = fill_holes;
  if (dmc) o.method = Method::dmc;
  MeshResult r = mesh(soup, o);
  return {std::move(r.mesh), r.cell, std::move(r.stats)};
}

/// Closed, 2-manifold, outward, with the given number of components' Euler
/// characteristic, and within `cells` of the intended solid's surface both ways.
void expect_means(const Meshed& m, const TriangleMesh& intended, long euler, double cells = 1.0) {
  const test::Topology t = test::topology(m.mesh);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), euler);
  EXPECT_GT(test::volume(m.mesh), 0);
  DistanceOptions o;
  o.sample_spacing = m.cell / 4;
  const DistanceReport d = measure_distance(m.mesh, intended, o);
  EXPECT_LE(d.hausdorff, cells * m.cell) << "mesh->solid " << d.mesh_to_ref / m.cell << " cells, solid->mesh "
                                         << d.ref_to_mesh / m.cell << " cells";
}

}  // namespace

TEST(WindingNumber, TreeMatchesTheExactSumAndIsOneInsideAClosedSphere) {
  const TriangleMesh s = test::make_sphere({0.2, -0.1, 0.3}, 1.0);
  const WindingNumber w(s, Vec3(0.2, -0.1, 0.3));
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-2, 2);
  double worst = 0;
  for (int i = 0; i < 2000; ++i) {
    const Vec3 p(u(rng), u(rng), u(rng));
    const double exact = w.exact(p);
    worst = std::max(worst, std::fabs(w(p) - exact));
    const double r = p.norm();
    if (r < 0.95) EXPECT_NEAR(exact, 1.0, 1e-9) << r;
    if (r > 1.05) EXPECT_NEAR(exact, 0.0, 1e-9) << r;
  }
  EXPECT_LT(worst, 3e-3);  // measured 0.0023 with the default accuracy (2.5 radii)
}

TEST(WindingNumber, IsOneHalfOnTheMissingFaceOfAnOpenBox) {
  // Seen from a point of the missing face's plane, that face subtends nothing: the other
  // five faces give exactly what the closed box gives on its surface.
  TriangleMesh open = test::make_box({0, 0, 0}, {1, 1, 1});
  open.tri.resize(open.tri.size() - 6);  // the +z face
  const WindingNumber w(open, Vec3::Zero());
  for (const Vec3& p : {Vec3(0.5, 0.5, 1), Vec3(0.2, 0.7, 1), Vec3(0.9, 0.1, 1)}) {
    EXPECT_NEAR(w.exact(p), 0.5, 1e-12);
    EXPECT_NEAR(w(p), 0.5, 2e-3);
  }
  EXPECT_GT(w(Vec3(0.5, 0.5, 0.95)), 0.5);
  EXPECT_LT(w(Vec3(0.5, 0.5, 1.05)), 0.5);
}

TEST(OrientShells, KeepsTheMajorityOfEachShellAndLeavesCavities) {
  const TriangleMesh outer = test::make_sphere({0, 0, 0}, 1.0), inner = test::reversed(test::make_sphere({0, 0, 0}, 0.5));
  // Every third face of the outer sphere flipped, the inner (cavity) shell intact.
  TriangleMesh dirty = outer;
  std::size_t flipped = 0;
  for (std::size_t t = 0; t < dirty.triangle_count(); t += 3, ++flipped) std::swap(dirty.tri[3 * t + 1], dirty.tri[3 * t + 2]);
  dirty = test::joined(dirty, inner);
  const OrientStats st = orient_shells(dirty);
  EXPECT_EQ(st.shells, 2u);
  EXPECT_EQ(st.faces_flipped, flipped);
  EXPECT_FALSE(st.reversed);
  EXPECT_EQ(dirty.tri, test::joined(outer, inner).tri);
  // Two thirds flipped: the majority now faces inward, so the shell turns inward and the
  // whole mesh, inside out, is reversed.
  TriangleMesh most = outer;
  for (std::size_t t = 0; t < most.triangle_count(); ++t)
    if (t % 3 != 0) std::swap(most.tri[3 * t + 1], most.tri[3 * t + 2]);
  const OrientStats sm = orient_shells(most);
  EXPECT_TRUE(sm.reversed);
  EXPECT_EQ(most.tri, outer.tri);
  // A tie (the cube with one triangle of each face flipped) goes outward.
  TriangleMesh cube = test::make_box({0, 0, 0}, {1, 1, 1}), tie = cube;
  for (std::size_t t = 0; t < tie.triangle_count(); t += 2) std::swap(tie.tri[3 * t + 1], tie.tri[3 * t + 2]);
  const OrientStats stie = orient_shells(tie);
  EXPECT_EQ(stie.faces_flipped, 6u);
  EXPECT_FALSE(stie.reversed);
  EXPECT_EQ(tie.tri, cube.tri);
}

TEST(OrientShells, ReportsAShellWithNoOrientation) {
  // A Moebius strip: a band of quads whose last quad is glued back with a half twist.
  TriangleMesh m;
  const int n = 12;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n, tw = a / 2;
    for (int s : {-1, 1}) {
      const double r = 1 + 0.3 * s * std::cos(tw);
      m.xyz.insert(m.xyz.end(), {r * std::cos(a), r * std::sin(a), 0.3 * s * std::sin(tw)});
    }
  }
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::uint32_t a = 2 * i, b = 2 * i + 1;
    // The last quad joins the first one's vertices crosswise.
    const std::uint32_t c = i + 1 < n ? 2 * i + 2 : 1, d = i + 1 < n ? 2 * i + 3 : 0;
    m.tri.insert(m.tri.end(), {a, c, d, a, d, b});
  }
  const OrientStats st = orient_shells(m);
  EXPECT_EQ(st.shells, 1u);
  EXPECT_EQ(st.shells_without_orientation, 1u);
}

TEST(SignMethods, AgreeOnClosedInput) {
  for (const char* name : {"sphere.stl", "torus.stl", "bracket.stl", "nested_spheres.stl"}) {
    std::vector<SignEdge> edges[3];
    int k = 0;
    for (SignMethod m : {SignMethod::crossings, SignMethod::winding, SignMethod::automatic}) {
      SamplingOptions so;
      so.sign = m;
      const test::Sampled s = test::sample(test::model(name), FrameOptions{40, 0, 1}, so);
      if (m == SignMethod::winding) EXPECT_GT(s.grid.stats().vertices_by_winding, 0u) << name;
      if (m == SignMethod::automatic) EXPECT_EQ(s.grid.stats().vertices_by_winding, 0u) << name;
      edges[k++] = s.grid.sign_edges();
    }
    auto same = [](const std::vector<SignEdge>& a, const std::vector<SignEdge>& b) {
      return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](const SignEdge& x, const SignEdge& y) {
               return x.i == y.i && x.j == y.j && x.k == y.k && x.axis == y.axis && x.inside_first == y.inside_first;
             });
    };
    EXPECT_TRUE(same(edges[0], edges[1])) << name;
    EXPECT_TRUE(same(edges[0], edges[2])) << name;
  }
}

// Two unit squares stacked a tenth apart, both facing +z, beside a closed box: below the
// squares the winding number is nearly twice a half (0.7 a cell below, at the grid's
// bottom plane), so the winding number's solid there reaches beyond the grid. The grid's
// outermost vertices are outside whatever the winding number says: the surface stays
// within the grid and closes there. (They were inside: Marching Cubes read sign edges
// that were not listed, and crashed or came out open, and so did DC, on CGAL's boeing.)
TEST(SignMethods, TheGridsOutermostVerticesAreOutside) {
  TriangleMesh m = test::make_box({1.5, 0, 0}, {2, 0.5, 0.5});
  for (const double z : {0.0, 0.1}) {
    const auto v = static_cast<std::uint32_t>(m.vertex_count());
    m.xyz.insert(m.xyz.end(), {0, 0, z, 1, 0, z, 1, 1, z, 0, 1, z});
    m.tri.insert(m.tri.end(), {v, v + 1, v + 2, v, v + 2, v + 3});
  }
  SamplingOptions so;
  so.sign = SignMethod::winding;
  const test::Sampled s = test::sample(m, FrameOptions{16, 0, 1}, so);
  const Frame& f = s.frame;
  const std::uint32_t nx = f.plane_count(0), ny = f.plane_count(1), nz = f.plane_count(2);
  const WindingNumber w(m, f.centre());
  const auto near = [&](int a, double x) {
    return static_cast<std::uint32_t>(std::lround((x - f.plane(a, 0)) / f.min_spacing()));
  };
  EXPECT_GE(w(f.vertex(near(0, 0.5), near(1, 0.5), 0) - f.centre()), 0.5) << "the case the test is for";
  std::size_t outer = 0, inside = 0;
  for (std::uint32_t k = 0; k < nz; ++k)
    for (std::uint32_t j = 0; j < ny; ++j)
      for (std::uint32_t i = 0; i < nx; ++i) {
        const bool on = i == 0 || j == 0 || k == 0 || i + 1 == nx || j + 1 == ny || k + 1 == nz;
        if (!on) {
          inside += s.grid.inside(i, j, k);
          continue;
        }
        ++outer;
        EXPECT_FALSE(s.grid.inside(i, j, k)) << i << " " << j << " " << k;
      }
  EXPECT_GT(outer, 0u);
  EXPECT_GT(inside, 0u) << "the box is meshed";
  for (const TriangleMesh& out : {marching_cubes(s.grid), dual_contour(s.grid)}) {
    ASSERT_GT(out.triangle_count(), 0u);
    for (const std::uint32_t v : out.tri) ASSERT_LT(v, out.vertex_count());
    const MeshCheck c = check_mesh(out);
    EXPECT_TRUE(c.closed) << c.boundary_edges << " boundary edges";
  }
}

// A box written with its own three vertices per triangle (as OFF, OBJ and PLY exports
// often repeat them per face): welded by position it is one closed shell, meshed top-down
// as the box with shared vertices is, to the byte. (Unwelded it was 12 open shells, left
// to the winding number and the bottom-up build; CGAL's boeing, 122 shells so: 18 s, 34
// intersecting pairs and 7 lost places at N = 256, now 0.3 s, none, genus 10 as welded.)
TEST(DirtyInput, VerticesRepeatedPerTriangleAreOneSurface) {
  const TriangleMesh box = test::make_box({0.013, -0.21, 0.37}, {1.029, 0.61, 1.11});
  TriangleMesh loose;
  for (const std::uint32_t v : box.tri) {
    loose.xyz.insert(loose.xyz.end(), box.xyz.begin() + 3 * v, box.xyz.begin() + 3 * v + 3);
    loose.tri.push_back(static_cast<std::uint32_t>(loose.tri.size()));
  }
  MeshOptions o;
  o.frame.resolution = 32;
  const MeshResult shared = mesh(box, o), split = mesh(loose, o);
  EXPECT_EQ(split.stats["input"]["vertices_welded"].get<std::size_t>(), loose.vertex_count() - box.vertex_count());
  EXPECT_EQ(split.stats["input"]["vertices"].get<std::size_t>(), box.vertex_count());
  EXPECT_EQ(split.stats["input"]["orientation"]["shells"].get<std::size_t>(), 1u);
  EXPECT_EQ(split.stats["input"]["orientation"]["open_edges"].get<std::size_t>(), 0u);
  EXPECT_EQ(split.stats["octree"]["build"]["method"], "top-down");
  EXPECT_EQ(split.mesh.xyz, shared.mesh.xyz);
  EXPECT_EQ(split.mesh.tri, shared.mesh.tri);
  EXPECT_TRUE(check_mesh(split.mesh).closed);
}

TEST(DirtyInput, OpenBoxIsClosedOverItsHole) {
  const TriangleMesh box = test::make_box({0.013, -0.21, 0.37}, {1.029, 0.61, 1.11});
  const Meshed closed = mesh_as_the_cli(box, 32);
  for (int face = 0; face < 6; ++face) {  // each face missing in turn
    TriangleMesh open = box;
    open.tri.erase(open.tri.begin() + 6 * face, open.tri.begin() + 6 * face + 6);
    SCOPED_TRACE(face);
    // Closed by a patch (the missing face itself: as many triangles as the closed box
    // makes), or by the winding number.
    const Meshed filled = mesh_as_the_cli(open, 32);
    expect_means(filled, box, 2);
    EXPECT_EQ(filled.mesh.triangle_count(), closed.mesh.triangle_count());
    EXPECT_EQ(filled.stats["input"]["holes"]["filled"].get<std::size_t>(), 1u);
    expect_means(mesh_as_the_cli(open, 32, SignMethod::automatic, false, false), box, 2);
  }
}

// The top-down build on open input (--build top-down): the rim of a hole (input pieces
// and the closing surface in one node) splits down to the cell, the closing surface's
// crossings join the pieces in a leaf's vertex, and the repair rounds do not count the
// closing surface as far from the input (it is far by nature). Before, an open box at
// N = 64 came out in 472,910 triangles, not 2-manifold, with 6 intersecting pairs. Not
// yet reliable (README, "Known limits"): axis-aligned open boxes keep intersecting pairs
// or stray more than a cell at the rim, so for the boxes only the output's size and
// closure are asserted; the holed spheres are held to what the bottom-up build gives.
TEST(DirtyInput, TopDownOnOpenInputStaysSmallAndClosed) {
  auto top_down = [](const TriangleMesh& soup, int resolution) {
    MeshOptions o;
    o.frame.resolution = resolution;
    o.build = MeshOptions::Build::top_down;
    o.fill_holes = false;  // the winding number closes the holes
    MeshResult r = mesh(soup, o);
    EXPECT_EQ(r.stats["octree"]["build"]["method"].get<std::string>(), "top-down");
    return Meshed{std::move(r.mesh), r.cell, std::move(r.stats)};
  };
  const TriangleMesh box = test::make_box({0.013, -0.21, 0.37}, {1.029, 0.61, 1.11});
  const Eigen::Matrix3d turn = rotation(0.5, 0.3, 0.2);
  for (int face = 0; face < 6; ++face) {
    TriangleMesh open = box;
    open.tri.erase(open.tri.begin() + 6 * face, open.tri.begin() + 6 * face + 6);
    SCOPED_TRACE(face);
    for (const Meshed& m : {top_down(open, 64), top_down(test::rotated(open, turn, Vec3(0.5, 0.2, 0.7)), 64)}) {
      EXPECT_TRUE(test::topology(m.mesh).closed_manifold());
      EXPECT_LT(m.mesh.triangle_count(), 20000u);
    }
  }
  const Vec3 c(0.03, -0.02, 0.01);
  const TriangleMesh whole = test::make_sphere(c, 1.0);
  for (const auto& R : {rotation(0, 0, 0), rotation(0, M_PI / 2, 0), rotation(M_PI / 2, 0, 0), rotation(0.7, 0.4, 0.2)}) {
    const Meshed m = top_down(holed_sphere(c, R), 48);
    expect_means(m, whole, 2);
    EXPECT_EQ(m.stats["octree"]["refinement"]["intersecting_pairs"].get<std::size_t>(), 0u);
    EXPECT_LT(m.mesh.triangle_count(), 20000u);
  }
}

TEST(DirtyInput, SphereWithAHoleFacingAnyWay) {
  const Vec3 c(0.03, -0.02, 0.01);
  const TriangleMesh whole = test::make_sphere(c, 1.0);
  for (const auto& R : {rotation(0, 0, 0), rotation(0, M_PI / 2, 0), rotation(M_PI / 2, 0, 0), rotation(0.7, 0.4, 0.2)}) {
    // By default the hole is closed by a patch, and the closed sphere is sampled as such.
    const Meshed m = mesh_as_the_cli(holed_sphere(c, R), 48);
    expect_means(m, whole, 2);
    EXPECT_EQ(m.stats["input"]["holes"]["filled"].get<std::size_t>(), 1u);
    EXPECT_EQ(m.stats["sampling"]["vertex_signs"]["by_winding_number"].get<std::size_t>(), 0u);
    expect_means(mesh_as_the_cli(holed_sphere(c, R), 48, SignMethod::automatic, false, false), whole, 2);
  }
  // Without the patch (--no-fill-holes), with the hole facing +x, the x-lines through it
  // do not pair up: the winding number decides their vertices, and closes the hole with
  // crossings where it is 1/2.
  const Meshed x = mesh_as_the_cli(holed_sphere(c, rotation(0, M_PI / 2, 0)), 48, SignMethod::automatic, false, false);
  const Json& signs = x.stats["sampling"]["vertex_signs"];
  EXPECT_GT(signs["by_winding_number"].get<std::size_t>(), 0u);
  EXPECT_GT(signs["closure_crossings"].get<std::size_t>(), 0u);
  EXPECT_EQ(signs["closure_missed"].get<std::size_t>(), 0u);
  // DMC asks the same rule at its dual vertices and on its dual edges.
  for (const auto& R : {rotation(0, 0, 0), rotation(0, M_PI / 2, 0), rotation(0.7, 0.4, 0.2)}) {
    expect_means(mesh_as_the_cli(holed_sphere(c, R), 48, SignMethod::automatic, true), whole, 2);
    expect_means(mesh_as_the_cli(holed_sphere(c, R), 48, SignMethod::automatic, true, false), whole, 2);
  }
}

// Holes closed by patches before sampling (fill_holes): each loop of boundary edges
// triangulated by CGAL's hole filling from the input's own vertices.
namespace {

/// Closed, 2-manifold and oriented after welding by position, no intersecting pair
/// (exact predicates), no degenerate or duplicate face.
void expect_clean_solid(const TriangleMesh& m) {
  const MeshCheck c = check_mesh(m);
  EXPECT_TRUE(c.closed) << c.boundary_edges << " boundary edges";
  EXPECT_TRUE(c.manifold) << c.nonmanifold_edges << " non-manifold edges, " << c.nonmanifold_vertices << " pinched";
  EXPECT_TRUE(c.oriented);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  EXPECT_EQ(c.degenerate_faces, 0u);
  EXPECT_EQ(c.duplicate_faces, 0u);
}

}  // namespace

TEST(FillHoles, AMissingFaceIsClosedByThatFace) {
  const Vec3 lo(0.013, -0.21, 0.37), hi(1.029, 0.61, 1.11);
  const TriangleMesh box = test::make_box(lo, hi);
  const double sides[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
  for (int face = 0; face < 6; ++face) {
    SCOPED_TRACE(face);
    TriangleMesh open = box;
    open.tri.erase(open.tri.begin() + 6 * face, open.tri.begin() + 6 * face + 6);
    orient_shells(open);
    const HoleStats s = fill_holes(open, {});
    EXPECT_EQ(s.loops, 1u);
    EXPECT_EQ(s.filled, 1u);
    EXPECT_EQ(s.added_triangles, 2u);
    EXPECT_EQ(s.filled_edges, 4u);
    EXPECT_EQ(s.unfilled_edges, 0u);
    const int a = face / 2;  // faces 0, 1 are normal to x; 2, 3 to y; 4, 5 to z
    EXPECT_NEAR(s.filled_area, sides[(a + 1) % 3] * sides[(a + 2) % 3], 1e-12);
    EXPECT_NEAR(test::volume(open), sides[0] * sides[1] * sides[2], 1e-12);
    expect_clean_solid(open);
  }
}

TEST(FillHoles, HolesThatTouchAtAVertexAreTwoPatches) {
  // Two triangles of a sphere that share one vertex and no edge, removed: two holes that
  // touch at that vertex. Each is a loop of three edges through it once, and its patch is
  // the triangle that was removed. Then the same with the vertex given a second index on
  // one side (as CGAL's elephant-with-holes has it): the loops are traced welded by position.
  const TriangleMesh sphere = test::make_sphere({0.1, 0.2, -0.3}, 1.0, 16, 8);
  std::size_t first = 0, second = 0;
  std::uint32_t shared = 0;
  for (std::size_t t = 40; t < sphere.triangle_count() && !second; ++t)
    for (std::size_t u = t + 1; u < sphere.triangle_count() && !second; ++u) {
      int common = 0;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          if (sphere.tri[3 * t + i] == sphere.tri[3 * u + j]) ++common, shared = sphere.tri[3 * t + i];
      if (common == 1) first = t, second = u;
    }
  ASSERT_GT(second, 0u);
  for (bool split : {false, true}) {
    SCOPED_TRACE(split);
    TriangleMesh open;
    open.xyz = sphere.xyz;
    std::vector<std::array<std::uint32_t, 3>> removed;
    for (std::size_t t = 0; t < sphere.triangle_count(); ++t)
      if (t == first || t == second)
        removed.push_back({sphere.tri[3 * t], sphere.tri[3 * t + 1], sphere.tri[3 * t + 2]});
      else
        open.tri.insert(open.tri.end(), sphere.tri.begin() + 3 * t, sphere.tri.begin() + 3 * t + 3);
    if (split) {
      // The faces on one side of the pinch (the fan walked from the first hole's edge
      // out of the vertex) get a copy of it: a face is on that side when it shares an
      // edge chain around the vertex with the face after the first removed one.
      const std::uint32_t copy = static_cast<std::uint32_t>(open.vertex_count());
      open.xyz.insert(open.xyz.end(), {sphere.xyz[3 * shared], sphere.xyz[3 * shared + 1], sphere.xyz[3 * shared + 2]});
      std::vector<std::size_t> around;
      for (std::size_t t = 0; t < open.triangle_count(); ++t)
        for (int c = 0; c < 3; ++c)
          if (open.tri[3 * t + c] == shared) around.push_back(3 * t + c);
      // Grow one fan from the first face around the vertex across shared edges.
      std::vector<char> in_fan(around.size(), 0);
      in_fan[0] = 1;
      for (bool grew = true; grew;) {
        grew = false;
        for (std::size_t i = 0; i < around.size(); ++i)
          for (std::size_t j = 0; j < around.size(); ++j) {
            if (!in_fan[i] || in_fan[j]) continue;
            const std::size_t ti = around[i] / 3, tj = around[j] / 3;
            int common = 0;
            for (int a = 0; a < 3; ++a)
              for (int b = 0; b < 3; ++b) common += open.tri[3 * ti + a] == open.tri[3 * tj + b];
            if (common == 2) in_fan[j] = 1, grew = true;
          }
      }
      ASSERT_LT(std::count(in_fan.begin(), in_fan.end(), 1), static_cast<long>(around.size()));
      for (std::size_t i = 0; i < around.size(); ++i)
        if (in_fan[i]) open.tri[around[i]] = copy;
    }
    orient_shells(open);
    const HoleStats s = fill_holes(open, {});
    EXPECT_EQ(s.loops, 2u);
    EXPECT_EQ(s.filled, 2u);
    EXPECT_EQ(s.added_triangles, 2u);
    EXPECT_EQ(s.unfilled_edges, 0u);
    // The patches are the removed triangles, facing as they did.
    for (std::size_t k = 0; k < 2; ++k) {
      std::array<std::uint32_t, 3> patch;
      std::copy(open.tri.end() - 3 * (2 - k), open.tri.end() - 3 * (1 - k), patch.begin());
      bool found = false;
      for (const auto& r : removed)
        for (int turn = 0; turn < 3; ++turn)
          found = found || (patch[0] == r[turn] && patch[1] == r[(turn + 1) % 3] && patch[2] == r[(turn + 2) % 3]);
      EXPECT_TRUE(found) << patch[0] << " " << patch[1] << " " << patch[2];
    }
    expect_clean_solid(open);
  }
}

TEST(FillHoles, APatchThatWouldCrossTheInputIsDropped) {
  // A box missing its top, and a rod (a thin closed box) through the plane of the top:
  // the top's patch would cut the rod, so it is dropped and the box stays open.
  TriangleMesh open = test::make_box({0, 0, 0}, {1, 1, 1});
  open.tri.erase(open.tri.begin() + 6 * 5, open.tri.begin() + 6 * 5 + 6);  // face 5: z = 1
  const TriangleMesh rod = test::make_box({0.4, 0.4, 0.5}, {0.6, 0.6, 1.5});
  for (bool crossed : {false, true}) {
    SCOPED_TRACE(crossed);
    TriangleMesh m = crossed ? test::joined(open, rod) : open;
    orient_shells(m);
    const std::size_t before = m.triangle_count();
    HoleOptions o;
    o.intersections = [](const TriangleMesh& mesh, const std::vector<std::uint8_t>& only) {
      return self_intersecting_pairs(mesh, &only);
    };
    const HoleStats s = fill_holes(m, o);
    EXPECT_EQ(s.loops, 1u);
    EXPECT_EQ(s.filled, crossed ? 0u : 1u);
    EXPECT_EQ(s.crossing, crossed ? 1u : 0u);
    EXPECT_EQ(m.triangle_count(), before + (crossed ? 0u : 2u));
  }
}

TEST(FillHoles, SheetsSlitsAndTangledLoopsAreLeftOpen) {
  // An open sheet (a square in a plane): its patch would lie on it, a solid of no volume.
  TriangleMesh sheet;
  sheet.xyz = {0, 0, 0, 1, 0, 0.2, 1, 1, 0.3, 0, 1, 0.1};
  sheet.tri = {0, 1, 2, 0, 2, 3};
  TriangleMesh m = sheet;
  HoleOptions o;
  o.min_thickness = 0.01;
  HoleStats s = fill_holes(m, o);
  EXPECT_EQ(s.loops, 1u);
  EXPECT_EQ(s.filled, 0u);
  EXPECT_EQ(s.sheets, 1u);
  EXPECT_EQ(s.unfilled_edges, 4u);
  EXPECT_EQ(m.tri, sheet.tri);
  // A slit: a box face split on one side of its diagonal by a vertex at the diagonal's
  // midpoint (a T-junction, the trace of a dropped zero-area face) is closed as it is.
  TriangleMesh box = test::make_box({0, 0, 0}, {1, 1, 1});
  const std::uint32_t a = box.tri[0], c = box.tri[2], b = box.tri[1];
  const std::uint32_t mid = static_cast<std::uint32_t>(box.vertex_count());
  for (int k = 0; k < 3; ++k) box.xyz.push_back(0.5 * (box.xyz[3 * a + k] + box.xyz[3 * c + k]));
  box.tri.erase(box.tri.begin(), box.tri.begin() + 3);
  box.tri.insert(box.tri.end(), {a, b, mid, mid, b, c});
  const std::vector<std::uint32_t> slit = box.tri;
  s = fill_holes(box, {});
  EXPECT_EQ(s.loops, 1u);
  EXPECT_EQ(s.slits, 1u);
  EXPECT_EQ(s.filled, 0u);
  EXPECT_EQ(s.unfilled_edges, 0u);
  EXPECT_EQ(box.tri, slit);
  // Two sheets that share an edge with a third (an edge of three faces): no loop runs
  // through it, the part stays open, and no patch is kept on it.
  TriangleMesh fin = test::make_box({0, 0, 0}, {1, 1, 1});
  fin.tri.erase(fin.tri.begin() + 6 * 5, fin.tri.begin() + 6 * 5 + 6);  // open top
  const std::uint32_t e0 = fin.tri[0], e1 = fin.tri[1];
  fin.xyz.insert(fin.xyz.end(), {-1, -1, -1});
  fin.tri.insert(fin.tri.end(), {e0, e1, static_cast<std::uint32_t>(fin.vertex_count() - 1)});
  const std::vector<std::uint32_t> before = fin.tri;
  s = fill_holes(fin, {});
  EXPECT_EQ(s.odd_edges, 1u);
  EXPECT_EQ(s.filled, 0u);
  EXPECT_GT(s.unfilled_edges, 0u);
  EXPECT_EQ(fin.tri, before);
}

// Parts that bound no solid: an open sheet spans its own area with its boundary loop, a
// single triangle too; a box missing a face spans a fifth of its area, also where its
// hole cannot be patched.
TEST(FillHoles, OpenSheetsAreToldFromSolidsWithHoles) {
  TriangleMesh box = test::make_box({0, 0, 0}, {1, 1, 1});
  box.tri.erase(box.tri.end() - 6, box.tri.end());  // no top: patched
  TriangleMesh sheet;  // a bent square sheet of two triangles, far from the box
  sheet.xyz = {3, 0, 0, 4, 0, 0.2, 4, 1, 0.3, 3, 1, 0.1};
  sheet.tri = {0, 1, 2, 0, 2, 3};
  TriangleMesh triangle;
  triangle.xyz = {0, 3, 0, 1, 3, 0, 0, 4, 0};
  triangle.tri = {0, 1, 2};
  const TriangleMesh input = test::joined(test::joined(box, sheet), triangle);
  double sheet_area = 0, area = 0;
  for (std::size_t t = 0; t < input.triangle_count(); ++t) {
    Vec3 p[3];
    for (int c = 0; c < 3; ++c) p[c] = Vec3(input.xyz[3 * input.tri[3 * t + c]], input.xyz[3 * input.tri[3 * t + c] + 1],
                                            input.xyz[3 * input.tri[3 * t + c] + 2]);
    const double a = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).norm();
    area += a;
    if (t >= 10) sheet_area += a;
  }
  TriangleMesh m = input;
  std::vector<std::uint8_t> in_sheet;
  HoleOptions o;
  o.min_thickness = 0.01;
  const HoleStats s = fill_holes(m, o, &in_sheet);
  EXPECT_EQ(s.loops, 3u);
  EXPECT_EQ(s.filled, 1u);  // the box's top
  EXPECT_EQ(s.sheet_parts, 2u);
  EXPECT_EQ(s.sheet_triangles, 3u);
  EXPECT_EQ(s.sheet_edges, 7u);
  EXPECT_NEAR(s.sheet_area, sheet_area, 1e-12);
  EXPECT_NEAR(s.area, area, 1e-12);
  ASSERT_EQ(in_sheet.size(), input.triangle_count());
  for (std::size_t t = 0; t < in_sheet.size(); ++t) EXPECT_EQ(in_sheet[t], t >= 10 ? 1 : 0) << t;
  // The box alone, its hole unpatchable (every patch taken to cross): open, yet a solid.
  TriangleMesh open = box;
  HoleOptions crossing;
  crossing.intersections = [](const TriangleMesh& mesh, const std::vector<std::uint8_t>& fresh) {
    std::vector<std::pair<std::size_t, std::size_t>> pairs;
    for (std::size_t t = 0; t < fresh.size(); ++t)
      if (fresh[t]) pairs.push_back({0, t});
    (void)mesh;
    return pairs;
  };
  const HoleStats u = fill_holes(open, crossing, &in_sheet);
  EXPECT_EQ(u.filled, 0u);
  EXPECT_EQ(u.crossing, 1u);
  EXPECT_EQ(u.sheet_parts, 0u);
  EXPECT_EQ(u.unfilled_edges, 4u);
  EXPECT_EQ(std::count(in_sheet.begin(), in_sheet.end(), 1), 0);
  // A sheet whose patch would cross: its loop counts as a sheet's, not as a crossing.
  TriangleMesh bent = sheet;
  const HoleStats v = fill_holes(bent, crossing, &in_sheet);
  EXPECT_EQ(v.loops, 1u);
  EXPECT_EQ(v.sheets, 1u);
  EXPECT_EQ(v.crossing, 0u);
  EXPECT_EQ(v.sheet_parts, 1u);
}

// A solid with an open sheet beside it: the sheet is left out and counted, the solid meshed
// as alone (closed, within a cell, nothing reported lost); sheets alone are no solid.
TEST(DirtyInput, OpenSheetsBesideASolidAreLeftOutAndSheetsAloneAreAnError) {
  const TriangleMesh sphere = test::make_sphere({0, 0, 0}, 1.0);
  TriangleMesh sheet;  // a flat square beside the sphere
  sheet.xyz = {1.5, -0.5, -0.5, 1.5, 0.5, -0.5, 1.5, 0.5, 0.5, 1.5, -0.5, 0.5};
  sheet.tri = {0, 1, 2, 0, 2, 3};
  const Meshed r = mesh_as_the_cli(test::joined(sphere, sheet), 48);
  const Json& left = r.stats["input"]["holes"]["sheets_left_out"];
  EXPECT_EQ(left["parts"].get<int>(), 1);
  EXPECT_EQ(left["triangles"].get<int>(), 2);
  EXPECT_NEAR(left["area"].get<double>(), 1.0, 1e-12);
  EXPECT_EQ(r.stats["coverage"]["lost_places"].get<int>(), 0);
  const test::Topology t = test::topology(r.mesh);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), 2);
  for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v) {
    const double radius = Vec3(r.mesh.xyz[3 * v], r.mesh.xyz[3 * v + 1], r.mesh.xyz[3 * v + 2]).norm();
    EXPECT_NEAR(radius, 1.0, r.cell) << v;
  }
  // A strip of a cylinder (an open curved sheet) and a triangle: no solid, a clear error.
  TriangleMesh strip;
  for (int i = 0; i <= 16; ++i) {
    const double a = 1.5 * i / 16.0;
    for (double z : {0.0, 2.0}) strip.xyz.insert(strip.xyz.end(), {std::cos(a), std::sin(a), z});
  }
  for (std::uint32_t i = 0; i < 16; ++i) strip.tri.insert(strip.tri.end(), {2 * i, 2 * i + 2, 2 * i + 3, 2 * i, 2 * i + 3, 2 * i + 1});
  MeshOptions o;
  o.frame.resolution = 48;
  try {
    mesh(test::joined(strip, sheet), o);
    ADD_FAILURE() << "open sheets meshed";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::invalid_input);
    const std::string m = e.what();
    EXPECT_NE(m.find("encloses no solid: most of it is open sheets (2 parts, 34 of 34 triangles, 100% of the area"),
              std::string::npos)
        << m;
  }
}

TEST(DirtyInput, FlippedDuplicatedAndDegenerateFacesChangeNothing) {
  const TriangleMesh sphere = test::make_sphere({0, 0, 0}, 1.0);
  const Meshed clean = mesh_as_the_cli(sphere, 40);
  TriangleMesh dirty = sphere;
  for (std::size_t t = 0; t < dirty.triangle_count(); t += 2) std::swap(dirty.tri[3 * t + 1], dirty.tri[3 * t + 2]);
  const std::size_t n = dirty.tri.size();
  for (std::size_t i = 0; i < n; i += 30) dirty.tri.insert(dirty.tri.end(), {dirty.tri[i], dirty.tri[i + 2], dirty.tri[i + 1]});
  dirty.tri.insert(dirty.tri.end(), {0, 0, 5, 1, 2, 1});  // repeated vertices
  const Meshed m = mesh_as_the_cli(dirty, 40);
  EXPECT_EQ(m.mesh.tri, clean.mesh.tri);
  EXPECT_EQ(m.mesh.xyz, clean.mesh.xyz);
}

TEST(DirtyInput, TouchingAndOverlappingCubesAreTheirUnion) {
  const TriangleMesh a = test::make_box({0, 0, 0}, {1, 1, 1});
  // Touching along a whole face: one box 2 x 1 x 1.
  expect_means(mesh_as_the_cli(test::joined(a, test::make_box({1, 0, 0}, {2, 1, 1})), 40),
               test::make_box({0, 0, 0}, {2, 1, 1}), 2);
  // Overlapping: the union, whose boundary is the parts of each box's faces outside the
  // other box. Every output vertex lies within a cell of it (its signed distance), and
  // every point of it within a cell of the output.
  const Vec3 lo(0.5, 0.5, 0.5), hi(1.5, 1.5, 1.5);
  const TriangleMesh b = test::make_box(lo, hi);
  const Meshed m = mesh_as_the_cli(test::joined(a, b), 40);
  const test::Topology t = test::topology(m.mesh);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), 2);
  EXPECT_NEAR(test::volume(m.mesh), 2 - 0.125, 0.02);
  auto box_sdf = [](const Vec3& p, const Vec3& l, const Vec3& u) {
    const Vec3 c = (l + u) / 2, r = (u - l) / 2, q = (p - c).cwiseAbs() - r;
    return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
  };
  auto union_sdf = [&](const Vec3& p) { return std::min(box_sdf(p, Vec3(0, 0, 0), Vec3(1, 1, 1)), box_sdf(p, lo, hi)); };
  for (std::size_t v = 0; v < m.mesh.vertex_count(); ++v) {
    const auto p = m.mesh.vertex(v);
    EXPECT_LE(std::fabs(union_sdf(Vec3(p[0], p[1], p[2]))), m.cell) << p[0] << " " << p[1] << " " << p[2];
  }
  const DistanceField to_output(m.mesh);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.1, 1.6);
  std::size_t samples = 0;
  for (int i = 0; i < 200000 && samples < 2000; ++i) {
    Vec3 p(u(rng), u(rng), u(rng));
    const int axis = i % 3;
    p[axis] = (i / 3) % 2 ? (i % 4 < 2 ? 1.0 : 1.5) : (i % 4 < 2 ? 0.0 : 0.5);  // a face plane of either box
    if (std::fabs(union_sdf(p)) > 1e-12) continue;                          // not on the union's boundary
    ++samples;
    EXPECT_LE(to_output({p[0], p[1], p[2]}), m.cell) << p[0] << " " << p[1] << " " << p[2];
  }
  EXPECT_GE(samples, 2000u);
}

TEST(DirtyInput, NestedSpheresFacingOutAreOneSolidAndReversedACavity) {
  const TriangleMesh outer = test::make_sphere({0, 0, 0}, 1.0), inner = test::make_sphere({0.1, 0, 0}, 0.5);
  expect_means(mesh_as_the_cli(test::joined(outer, inner), 48), outer, 2);
  expect_means(mesh_as_the_cli(test::joined(outer, test::reversed(inner)), 48),
               test::joined(outer, test::reversed(inner)), 4);
}

TEST(DirtyInput, CubeOnGridPlanesAndLines) {
  // Faces exactly on grid planes, edges on grid lines, corners on grid vertices.
  const TriangleMesh cube = test::make_box({0, 0, 0}, {1, 1, 1});
  for (SignMethod sign : {SignMethod::automatic, SignMethod::winding}) {
    const Meshed m = mesh_as_the_cli(cube, 16, sign);
    expect_means(m, cube, 2, 0.01);
  }
}

TEST(DirtyInput, ASinglePlaneBoundsNothing) {
  TriangleMesh plane;
  plane.xyz = {0, 0, 0, 1, 0, 0.2, 1, 1, 0.3, 0, 1, 0.1};
  plane.tri = {0, 1, 2, 0, 2, 3};
  const test::Sampled s = test::sample(plane, FrameOptions{32, 0, 1});
  EXPECT_FALSE(s.grid.any_inside());
  EXPECT_GT(s.grid.stats().vertices_by_winding, 0u);
}

// A zero-area triangle the reader drops leaves a slit: three boundary edges along one
// line. It changes no winding number, so it is no hole, and the mesh stays on the fast
// path (fandisk remeshed by uniform DC has 77 such triangles: at N = 1024 sampling took
// 7.3 s through the winding number, 1.1 s without it).
TEST(DirtyInput, ASlitIsNoHole) {
  TriangleMesh box = test::make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  // The face x = 0 is (0, 4, 6) + (0, 6, 2); a vertex on the diagonal 0-6 splits the first
  // triangle only: a T-junction, the slit 0-8-6.
  box.xyz.insert(box.xyz.end(), {0.0, 0.5, 0.5});
  ASSERT_EQ(box.tri[0], 0u);
  box.tri.erase(box.tri.begin(), box.tri.begin() + 3);
  box.tri.insert(box.tri.end(), {0, 4, 8, 8, 4, 6});
  TriangleMesh oriented = box;
  EXPECT_EQ(orient_shells(oriented).open_edges, 3u);
  EXPECT_TRUE(hole_boxes(box, 0).empty());
  // A real hole: one triangle less.
  TriangleMesh holed = box;
  holed.tri.resize(holed.tri.size() - 3);
  EXPECT_EQ(hole_boxes(holed, 0).size(), 1u);
  const auto s = test::sample(box, FrameOptions{40, 0, 1});
  EXPECT_EQ(s.grid.winding(), nullptr);
  const TriangleMesh m = dual_contour(build_octree(s.grid), s.grid);
  EXPECT_TRUE(test::topology(m).closed_manifold());
  EXPECT_NEAR(test::volume(m), 1.0, 1e-9);
}

}  // namespace octomesh
