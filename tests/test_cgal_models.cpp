// Real CAD parts from CGAL's data archive (scripts/fetch-cgal-data); skipped without it.
#include <gtest/gtest.h>

#include <filesystem>

#include "mesh_checks.h"
#include "octomesh/check.h"
#include "octomesh/mesher.h"
#include "octomesh/verify.h"
#include "shapes.h"

using namespace octomesh;

namespace {

std::filesystem::path cgal_mesh(const std::string& name) {
  return std::filesystem::path(OCTOMESH_SOURCE_DIR) / ".cache" / "cgal-data" / "meshes" / name;
}

#define REQUIRE_CGAL_MESH(path)                                                                         \
  if (!std::filesystem::exists(path))                                                                  \
    GTEST_SKIP() << path << " is missing: run scripts/fetch-cgal-data (it downloads Debian's libcgal-demo)";

/// One line with the distances of a mesh to its input, in finest cells.
void print_distance(const char* what, const TriangleMesh& m, const DistanceReport& d, double h) {
  std::printf("%s: %zu triangles, Hausdorff %.3f cells (mesh->ref %.3f, ref->mesh %.3f, sampled every %.3f cells),"
              " mean %.4f cells, feature error mean %.4f max %.4f cells\n",
              what, m.triangle_count(), d.hausdorff / h, d.mesh_to_ref / h, d.ref_to_mesh / h, d.spacing / h,
              d.mean / h, d.feature_mean / h, d.feature_max / h);
}

TriangleMesh dmc(const test::Sampled& s) {
  return dual_marching_cubes(build_dmc_octree(s.grid, *s.scene, {}), s.grid, *s.scene);
}

}  // namespace

TEST(Fandisk, DualContourAt256IsClosedManifoldSharpAndWithinOneCell) {
  const auto path = cgal_mesh("fandisk.off");
  REQUIRE_CGAL_MESH(path);
  const auto s = test::sample(read_mesh(path).mesh, FrameOptions{256, 0, 1});
  const TriangleMesh m = dual_contour(s.grid);
  const auto t = test::topology(m);
  EXPECT_TRUE(t.closed_manifold()) << "boundary " << t.boundary_edges << " non-manifold edges " << t.nonmanifold_edges
                                   << " vertices " << t.nonmanifold_vertices;
  EXPECT_EQ(t.euler(), 2);
  const double h = s.frame.min_spacing();
  const DistanceReport d = measure_distance(m, s.mesh, DistanceOptions{h / 4, 30});
  RecordProperty("hausdorff_cells", std::to_string(d.hausdorff / h));
  RecordProperty("feature_mean_cells", std::to_string(d.feature_mean / h));
  std::printf("fandisk DC N=256: %zu triangles, Hausdorff %.4f cells (mesh->ref %.4f, ref->mesh %.4f), mean %.5f cells,"
              " sharp edges %zu: feature error mean %.4f max %.4f cells\n",
              m.triangle_count(), d.hausdorff / h, d.mesh_to_ref / h, d.ref_to_mesh / h, d.mean / h, d.sharp_edges,
              d.feature_mean / h, d.feature_max / h);
  EXPECT_GT(d.sharp_edges, 100u);
  // Every surface point is within one sample spacing of a sample, so the true symmetric
  // Hausdorff distance is at most the sampled one plus the spacing.
  EXPECT_LE(d.hausdorff + d.spacing, h);
  EXPECT_LE(d.feature_mean, 0.1 * h);
}

TEST(Fandisk, MarchingCubesAt256IsClosedManifoldButRoundsTheEdges) {
  const auto path = cgal_mesh("fandisk.off");
  REQUIRE_CGAL_MESH(path);
  const auto s = test::sample(read_mesh(path).mesh, FrameOptions{256, 0, 1});
  const TriangleMesh m = marching_cubes(s.grid);
  const auto t = test::topology(m);
  EXPECT_EQ(t.boundary_edges + t.nonmanifold_edges + t.misoriented_edges, 0u);
  const double h = s.frame.min_spacing();
  const DistanceReport d = measure_distance(m, s.mesh, DistanceOptions{h / 4, 30});
  std::printf("fandisk MC N=256: %zu triangles, Hausdorff %.4f cells, feature error mean %.4f max %.4f cells\n",
              m.triangle_count(), d.hausdorff / h, d.feature_mean / h, d.feature_max / h);
  // Its triangles stay in the cells the surface crosses: within a cell diagonal.
  EXPECT_LE(d.hausdorff + d.spacing, std::sqrt(3.0) * h);
  // The baseline cuts sharp edges: its feature error is well above DC's bound.
  EXPECT_GT(d.feature_mean, 0.1 * h);
}

TEST(Fandisk, AdaptiveDualContourAt256IsClosedManifoldSharpAndSmall) {
  const auto path = cgal_mesh("fandisk.off");
  REQUIRE_CGAL_MESH(path);
  const auto s = test::sample(read_mesh(path).mesh, FrameOptions{256, 0, 1});
  Octree tree = build_octree(s.grid);
  const double h = s.frame.min_spacing();
  // Without refinement a few big triangles on the top face cut across its curved
  // outline (4.4 cells measured); refined to half a cell they do not.
  const DistanceReport unrefined = measure_distance(dual_contour(tree, s.grid), s.mesh, DistanceOptions{h / 4, 30});
  EXPECT_GT(unrefined.mesh_to_ref, 2 * h);
  const TriangleMesh m = refined_dual_contour(tree, s.grid, *s.scene, {});
  const auto t = test::topology(m);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), 2);
  const DistanceReport d = measure_distance(m, s.mesh, DistanceOptions{h / 4, 30});
  print_distance("fandisk adaptive DC N=256", m, d, h);
  EXPECT_LE(m.triangle_count(), dual_contour(s.grid).triangle_count() / 20);
  EXPECT_LE(d.ref_to_mesh + d.spacing, h);  // the whole part is covered within a cell
  EXPECT_LE(d.mesh_to_ref, 0.75 * h);       // the refinement's half cell, sampled every 2 cells
  EXPECT_LE(d.mean, 0.05 * h);
  EXPECT_LE(d.feature_mean, 0.1 * h);
}

// couplingdown at N = 512 is closed (every edge has two faces) but one z-line grazes an
// edge and does not pair up: the signs stay with the crossings (asking the winding number
// on every x-line took 3.3 s instead of 0.2), and the mesh is as on any closed part.
TEST(ClosedInput, ALineThatGrazesAnEdgeKeepsTheCrossings) {
  const auto path = cgal_mesh("couplingdown.off");
  REQUIRE_CGAL_MESH(path);
  const auto s = test::sample(read_mesh(path).mesh, FrameOptions{512, 0, 1});
  const SamplingStats& st = s.grid.stats();
  EXPECT_GE(st.inconsistent_lines[0] + st.inconsistent_lines[1] + st.inconsistent_lines[2], 1u);
  EXPECT_EQ(s.grid.winding(), nullptr);
  EXPECT_EQ(st.vertices_by_winding, 0u);
  const TriangleMesh m = dual_contour(build_octree(s.grid), s.grid);
  const auto t = test::topology(m);
  EXPECT_TRUE(t.closed_manifold());
  const auto uniform = test::topology(dual_contour(s.grid));
  EXPECT_TRUE(uniform.closed_manifold());
  EXPECT_EQ(t.euler(), uniform.euler());
}

// Schaefer & Warren's thin-walled room (models/thin_room.stl, walls 0.02 thick, half a
// cell at N = 256): Dual Marching Cubes keeps every wall, closed and 2-manifold, near the
// input everywhere (uniform DC on the same grid loses the walls no grid vertex lies in:
// see Dmc.ThinRoomSurvivesWhereDualContouringLosesItsWalls).
TEST(ThinRoom, DualMarchingCubesAt256KeepsEveryWallWithinOneCell) {
  const auto s = test::sample(test::model("thin_room.stl"), FrameOptions{256, 0, 1});
  const TriangleMesh m = dmc(s);
  const auto t = test::topology(m);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), 4);
  const double h = s.frame.min_spacing();
  const DistanceReport d = measure_distance(m, s.mesh, DistanceOptions{h / 2, 30});
  print_distance("thin room DMC N=256", m, d, h);
  EXPECT_LE(d.hausdorff, h);
}

TEST(Fandisk, DualMarchingCubesAt256IsClosedManifoldAndSharp) {
  const auto path = cgal_mesh("fandisk.off");
  REQUIRE_CGAL_MESH(path);
  const auto s = test::sample(read_mesh(path).mesh, FrameOptions{256, 0, 1});
  const TriangleMesh m = dmc(s);
  const auto t = test::topology(m);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), 2);
  const double h = s.frame.min_spacing();
  const DistanceReport d = measure_distance(m, s.mesh, DistanceOptions{h / 4, 30});
  print_distance("fandisk DMC N=256", m, d, h);
  // The sharp edges survive: crease vertices the polygons passed by join the surface
  // (0.053 cells on average before, a chamfer along creases parallel to an axis).
  EXPECT_LE(d.feature_mean, 0.05 * h);
  // Leaves whose triangles stray more than half a cell split (DmcOptions::max_error; at a
  // cell, 30.1K triangles instead of 33.6K, 1.32 cells from the input; 2.57 without).
  EXPECT_LE(m.triangle_count(), dual_contour(s.grid).triangle_count() / 8);
  EXPECT_LE(d.hausdorff, h);
}

// The bracket (models/, no download needed): bolt holes through plates 8 units thick,
// fillets and the sharp edges between them.
TEST(Bracket, DualMarchingCubesAt256IsClosedManifoldAndSharp) {
  const auto s = test::sample(test::model("bracket.stl"), FrameOptions{256, 0, 1});
  const TriangleMesh m = dmc(s);
  const auto t = test::topology(m);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), -4);  // genus 3: the three bolt holes
  const double h = s.frame.min_spacing();
  const DistanceReport d = measure_distance(m, s.mesh, DistanceOptions{h / 2, 30});
  print_distance("bracket DMC N=256", m, d, h);
  EXPECT_LE(d.feature_mean, 0.05 * h);  // the sharp edges survive
  EXPECT_LE(d.mean, 0.05 * h);
  // Within a cell: leaves whose triangles stray farther split (2.07 cells without).
  EXPECT_LE(d.hausdorff, h);
}

TEST(CheckOnCgalData, VerdictsOnKnownMeshes) {
  struct Case {
    const char* name;
    bool closed;
    int genus;
    std::size_t components, boundary_edges, intersecting;
  };
  // Genus from the names (a triple and a double torus); the open cube lacks one face; the
  // tetrahedron is pierced by a triangle through one face.
  for (const Case& k : {Case{"3torus.off", true, 3, 1, 0, 0}, Case{"double-torus-example.off", true, 2, 1, 0, 0},
                        Case{"cube-ouvert.off", false, -1, 1, 4, 0},
                        Case{"tetra_intersected_by_triangle.off", false, -1, 2, 3, 1},
                        Case{"fandisk.off", true, 0, 1, 0, 0}}) {
    const auto path = cgal_mesh(k.name);
    REQUIRE_CGAL_MESH(path);
    ReadOptions keep;
    keep.keep_all = true;
    const MeshCheck c = check_mesh(read_mesh(path, keep).mesh);
    EXPECT_EQ(c.closed, k.closed) << k.name;
    EXPECT_TRUE(c.manifold) << k.name;
    EXPECT_TRUE(c.oriented) << k.name;
    EXPECT_EQ(c.genus, k.genus) << k.name;
    EXPECT_EQ(c.components, k.components) << k.name;
    EXPECT_EQ(c.boundary_edges, k.boundary_edges) << k.name;
    EXPECT_EQ(c.self_intersecting_pairs, k.intersecting) << k.name;
  }
  const auto tetra = check_mesh(read_mesh(cgal_mesh("tetra_intersected_by_triangle.off")).mesh);
  ASSERT_EQ(tetra.intersecting_examples.size(), 1u);
  EXPECT_EQ(tetra.intersecting_examples[0], (std::pair<std::size_t, std::size_t>{2, 4}));
}

TEST(CheckOnCgalData, FandiskAgainstItself) {
  const auto path = cgal_mesh("fandisk.off");
  REQUIRE_CGAL_MESH(path);
  const TriangleMesh m = read_mesh(path).mesh;
  const DistanceReport d = measure_distance(m, m);
  const double eps = 1e-12 * bounds_of(m).diagonal();
  EXPECT_LE(d.hausdorff, eps);
  EXPECT_LE(d.mean, eps);
  EXPECT_LE(d.feature_max, eps);
  EXPECT_GT(d.sharp_edges, 500u);
  EXPECT_LE(d.normal_p95, 1e-6);
  // Diagonal / 2000 by default, coarser where a side would need more than 4M samples.
  EXPECT_GE(d.spacing, bounds_of(m).diagonal() / 2000);
  EXPECT_LE(d.samples, 2 * DistanceOptions{}.max_samples);
}

TEST(OpenModels, ComeOutClosedAndCoverTheirInput) {
  // Open parts of CGAL's archive: a cube without a face, a polyhedron with a hole, a
  // corner with a hole, and organic models with 7 and 106 holes. The winding number
  // closes each hole; the input is covered within a cell (where it is thicker than one).
  struct Case {
    const char* name;
    long euler;       // 2 for one closed sphere-like solid; 0 means not checked
    bool covered;     // ref -> mesh within a cell
  };
  for (const Case c : {Case{"cube-ouvert.off", 2, true}, Case{"hedra_open.off", 2, true},
                       Case{"corner_with_hole.off", 2, true}, Case{"holes.off", 0, true},
                       Case{"elephant-with-holes.off", 0, true}}) {
    const auto path = cgal_mesh(c.name);
    REQUIRE_CGAL_MESH(path);
    const auto s = test::sample(read_mesh(path).mesh, FrameOptions{128, 0, 1});
    EXPECT_GT(s.grid.stats().inconsistent_lines[0] + s.grid.stats().inconsistent_lines[1] +
                  s.grid.stats().inconsistent_lines[2],
              0u)
        << c.name;
    const TriangleMesh m = dual_contour(build_octree(s.grid, {}), s.grid);
    const auto t = test::topology(m);
    EXPECT_TRUE(t.closed_manifold()) << c.name;
    if (c.euler != 0) {
      EXPECT_EQ(t.euler(), c.euler) << c.name;
    }
    const double h = s.frame.min_spacing();
    DistanceOptions o;
    o.sample_spacing = h / 2;
    const DistanceReport d = measure_distance(m, s.mesh, o);
    std::printf("%s N=128: %zu triangles, Euler %ld, ref->mesh %.2f cells, %zu winding evaluations, %zu closure "
                "crossings\n",
                c.name, m.triangle_count(), t.euler(), d.ref_to_mesh / h, s.grid.stats().winding_evaluations,
                s.grid.stats().closure_crossings);
    if (c.covered) {
      EXPECT_LE(d.ref_to_mesh, 1.5 * h) << c.name;
    }
  }
}

namespace {

/// The default run (top-down octree, repair rounds) at a deep resolution, judged as a
/// user's tools judge it: welded by position, intersections by exact predicates.
void expect_deep_run_clean(const char* name, int resolution) {
  const auto path = cgal_mesh(name);
  REQUIRE_CGAL_MESH(path);
  MeshOptions o;
  o.frame.resolution = resolution;
  const MeshResult r = mesh(read_mesh(path).mesh, o);
  const MeshCheck c = check_mesh(r.mesh);
  std::printf("%s N=%d: %zu triangles, %d repair rounds\n", name, resolution, c.triangles,
              r.stats["octree"]["refinement"]["rounds"].get<int>());
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold) << c.nonmanifold_edges << " non-manifold edges, " << c.nonmanifold_vertices << " pinched";
  EXPECT_EQ(c.welded_vertices, 0u);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  EXPECT_EQ(r.stats["octree"]["refinement"]["intersecting_pairs"].get<std::size_t>(), 0u);
}

}  // namespace

// Leaves below the cell whose vertices clamp to one place on a shared face (fandisk from
// N = 8192: 9 pairs and a coincident vertex after 8 rounds) and finest leaves whose
// vertices cannot move (the pinion at 2048: 3 pairs) are now repaired: such a vertex first
// moves to the input, and a finest leaf's vertex that still cannot goes to its box's centre.
TEST(DeepTopDown, FandiskAt8192IsClosedManifoldAndFreeOfIntersections) { expect_deep_run_clean("fandisk.off", 8192); }

TEST(DeepTopDown, PinionAt2048IsClosedManifoldAndFreeOfIntersections) { expect_deep_run_clean("pinion.off", 2048); }

// Open models closed by patches of their own vertices (MeshOptions::fill_holes, the
// default): CGAL's blade (two open ends of 120 edges) and elephant-with-holes (171 holes,
// 65 of its vertices where two holes touch, each given two indices), at N = 256, 512 and
// 1024. Before (the winding number closing the holes): the blade at 512 had 148
// intersecting pairs and was not 2-manifold; the elephant at 256 had 65 pairs, was not
// 2-manifold and left 3 places of the input uncovered.
TEST(OpenModels, HolesClosedByPatchesAreCleanSolidsCoveringTheInput) {
  for (const char* name : {"blade.off", "elephant-with-holes.off"}) {
    const auto path = cgal_mesh(name);
    REQUIRE_CGAL_MESH(path);
    const TriangleMesh input = read_mesh(path).mesh;
    for (int resolution : {256, 512, 1024}) {
      SCOPED_TRACE(std::string(name) + " N=" + std::to_string(resolution));
      MeshOptions o;
      o.frame.resolution = resolution;
      const MeshResult r = mesh(input, o);
      const Json& holes = r.stats["input"]["holes"];
      EXPECT_GT(holes["filled"].get<std::size_t>(), 0u);
      EXPECT_EQ(holes["unfilled_edges"].get<std::size_t>(), 0u);
      EXPECT_EQ(r.stats["octree"]["build"]["method"].get<std::string>(), "top-down");
      const MeshCheck c = check_mesh(r.mesh);
      EXPECT_TRUE(c.closed);
      EXPECT_TRUE(c.manifold) << c.nonmanifold_edges << " non-manifold edges, " << c.nonmanifold_vertices << " pinched";
      EXPECT_EQ(c.welded_vertices, 0u);
      EXPECT_EQ(c.self_intersecting_pairs, 0u);
      EXPECT_EQ(c.components, 1u);
      // Every part of the input within a cell of the output (the coverage check samples
      // it two cells apart and at every vertex) ...
      EXPECT_EQ(r.stats["coverage"]["lost_places"].get<std::size_t>(), 0u);
      // ... and, measured densely at 256, within a cell everywhere.
      if (resolution == 256) {
        DistanceOptions d;
        d.sample_spacing = r.cell / 2;
        const DistanceReport dist = measure_distance(r.mesh, input, d);
        EXPECT_LE(dist.ref_to_mesh, r.cell);
        std::printf("%s N=256: %zu triangles, input -> output %.2f cells\n", name, c.triangles, dist.ref_to_mesh / r.cell);
        // The loops are patched in parallel: the same output on one thread.
        MeshOptions one = o;
        one.threads = 1;
        const MeshResult serial = mesh(input, one);
        EXPECT_EQ(serial.mesh.xyz, r.mesh.xyz);
        EXPECT_EQ(serial.mesh.tri, r.mesh.tri);
      }
    }
  }
}

// Runs in bricks on a real CAD part: fandisk at N = 128 in 1, 8 and 64 bricks (level 0,
// 1, 2) stitches into the bytes of the one-process run.
TEST(Fandisk, BricksStitchIntoTheMeshOfOneProcess) {
  const auto path = cgal_mesh("fandisk.off");
  REQUIRE_CGAL_MESH(path);
  const TriangleMesh m = read_mesh(path).mesh;
  MeshOptions o;
  o.frame.resolution = 128;
  const MeshResult one = mesh(m, o);
  for (const int level : {0, 1, 2}) {
    SCOPED_TRACE(level);
    BrickInput prepared;
    const std::vector<std::uint64_t> codes = plan_bricks(m, o, level, {}, &prepared);
    ASSERT_FALSE(codes.empty());
    std::vector<std::string> parts;
    for (const std::uint64_t c : codes) parts.push_back(mesh_brick(prepared, o, level, c));
    const MeshResult stitched = stitch_bricks(m, o, level, std::move(parts));
    EXPECT_EQ(one.mesh.xyz, stitched.mesh.xyz);
    EXPECT_EQ(one.mesh.tri, stitched.mesh.tri);
    EXPECT_GT(one.mesh.triangle_count(), 1000u);
  }
}
