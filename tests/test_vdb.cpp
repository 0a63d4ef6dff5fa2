// vdb/: level sets of the input (exact distances, the mesher's signs), OpenVDB files, and
// level sets meshed back with the same octree and contouring.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "mesh_checks.h"
#include "octomesh/verify.h"
#include "octomesh/vdb.h"
#include "shapes.h"
#include "test_support.h"

using namespace octomesh;

namespace {

/// Signed distance to the box lo..hi (negative inside).
double box_distance(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  Vec3 q;
  for (int a = 0; a < 3; ++a) q[a] = std::max(lo[a] - p[a], p[a] - hi[a]);
  const double outside = q.cwiseMax(0.0).norm();
  return outside > 0 ? outside : q.maxCoeff();
}

Vec3 world(const LevelSet& ls, int i, int j, int k) {
  const auto o = ls.origin();
  const double h = ls.voxel_size();
  return {o[0] + i * h, o[1] + j * h, o[2] + k * h};
}

double brute_force_distance(const TriangleMesh& m, const Vec3& p) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    Vec3 v[3];
    for (int c = 0; c < 3; ++c) {
      const auto x = m.vertex(m.tri[3 * t + c]);
      v[c] = {x[0], x[1], x[2]};
    }
    best = std::min(best, (closest_point_on_triangle(p, v[0], v[1], v[2]) - p).norm());
  }
  return best;
}

}  // namespace

TEST(LevelSet, CubeBandHoldsTheExactSignedDistanceAndIsComplete) {
  // An unaligned box, so voxels do not sit on its faces.
  const Vec3 lo{0.013, -0.21, 0.37}, hi{1.029, 0.61, 1.11};
  const auto s = test::sample(test::make_box(lo, hi), FrameOptions{24, 0, 1});
  LevelSetStats st;
  const LevelSet ls = LevelSet::from_mesh(*s.scene, s.grid, {}, &st);
  const double h = ls.voxel_size();
  EXPECT_NEAR(h, s.frame.min_spacing(), 0);
  EXPECT_NEAR(ls.background(), 3 * h, 1e-7);
  EXPECT_TRUE(ls.is_level_set());
  std::size_t n = 0;
  ls.for_each_active([&](int i, int j, int k, float v) {
    const double exact = box_distance(world(ls, i, j, k), lo, hi);
    ASSERT_NEAR(v, exact, 1e-4 * h) << i << " " << j << " " << k;
    ++n;
  });
  EXPECT_EQ(n, st.active_voxels);
  EXPECT_EQ(n, ls.active_voxels());
  EXPECT_EQ(st.uncertain_sign, 0u);
  // Complete: every voxel nearer the surface than the band is active; the rest carry the
  // background with the right sign.
  std::size_t near = 0;
  for (int k = -6; k < static_cast<int>(s.frame.plane_count(2)) + 6; ++k)
    for (int j = -6; j < static_cast<int>(s.frame.plane_count(1)) + 6; ++j)
      for (int i = -6; i < static_cast<int>(s.frame.plane_count(0)) + 6; ++i) {
        const double exact = box_distance(world(ls, i, j, k), lo, hi);
        bool active = false;
        const float v = ls.value(i, j, k, &active);
        if (std::abs(exact) < 0.999 * 3 * h) {
          ++near;
          EXPECT_TRUE(active) << i << " " << j << " " << k << " at " << exact / h << " voxels";
        } else if (std::abs(exact) > 1.001 * 3 * h) {
          EXPECT_FALSE(active) << i << " " << j << " " << k;
          EXPECT_EQ(v < 0, exact < 0) << i << " " << j << " " << k;
        }
      }
  EXPECT_GT(near, 1000u);
}

TEST(LevelSet, SphereBandMatchesBruteForceDistances) {
  const auto s = test::sample(test::model("sphere.stl"), FrameOptions{24, 0, 1});
  const LevelSet ls = LevelSet::from_mesh(*s.scene, s.grid);
  const double h = ls.voxel_size();
  const Bounds b = bounds_of(s.mesh);
  const Vec3 centre{(b.lo[0] + b.hi[0]) / 2, (b.lo[1] + b.hi[1]) / 2, (b.lo[2] + b.hi[2]) / 2};
  const double radius = (b.hi[0] - b.lo[0]) / 2;
  std::size_t checked = 0;
  ls.for_each_active([&](int i, int j, int k, float v) {
    const Vec3 p = world(ls, i, j, k);
    ASSERT_NEAR(std::abs(v), brute_force_distance(s.mesh, p), 1e-4 * h);
    const double r = (p - centre).norm();
    if (std::abs(r - radius) > 0.05 * radius) EXPECT_EQ(v < 0, r < radius);
    ++checked;
  });
  EXPECT_GT(checked, 3000u);
}

TEST(LevelSet, BandGrowsWithTheSurfaceNotTheVolume) {
  std::size_t active[2];
  for (int r = 0; r < 2; ++r) {
    const auto s = test::sample(test::model("sphere.stl"), FrameOptions{32 << r, 0, 1});
    LevelSetStats st;
    LevelSet::from_mesh(*s.scene, s.grid, {}, &st);
    active[r] = st.active_voxels;
    EXPECT_LT(st.candidates, 3 * st.active_voxels);  // the work stays near the surface
  }
  const double ratio = static_cast<double>(active[1]) / static_cast<double>(active[0]);
  EXPECT_GT(ratio, 3.5);
  EXPECT_LT(ratio, 4.5);
}

TEST(LevelSet, ReadsBackWithOpenVdbAndVdbPrint) {
  test::TempDir d;
  const auto s = test::sample(test::model("rocket.stl"), FrameOptions{40, 0, 1});
  const LevelSet ls = LevelSet::from_mesh(*s.scene, s.grid);
  const auto path = d / "rocket.vdb";
  ls.write(path);
  const LevelSet back = LevelSet::read(path);
  EXPECT_EQ(back.active_voxels(), ls.active_voxels());
  EXPECT_EQ(back.voxel_size(), ls.voxel_size());
  EXPECT_EQ(back.origin(), ls.origin());
  EXPECT_EQ(back.name(), "surface");
  EXPECT_TRUE(back.is_level_set());
  std::size_t same = 0;
  ls.for_each_active([&](int i, int j, int k, float v) {
    bool active = false;
    same += back.value(i, j, k, &active) == v && active;
  });
  EXPECT_EQ(same, ls.active_voxels());
  // OpenVDB's own tool reads it too.
  FILE* p = popen(("vdb_print -l '" + path.string() + "' 2>&1").c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = pclose(p);
  if (WEXITSTATUS(status) == 127) GTEST_SKIP() << "vdb_print not installed (libopenvdb-tools)";
  EXPECT_EQ(WEXITSTATUS(status), 0) << out;
  EXPECT_NE(out.find("Name: surface"), std::string::npos) << out;
  std::string count = std::to_string(ls.active_voxels());
  for (int at = static_cast<int>(count.size()) - 3; at > 0; at -= 3) count.insert(static_cast<std::size_t>(at), ",");
  EXPECT_NE(out.find("Number of active voxels:"), std::string::npos) << out;
  EXPECT_NE(out.find(count), std::string::npos) << "expected " << count << " in\n" << out;
}

TEST(LevelSet, AgreesWithOpenVdbMeshToLevelSet) {
  // OpenVDB's meshToLevelSet is not exact everywhere: away from the surface it carries the
  // distance to a primitive handed on from a neighbouring voxel, not always the nearest
  // (measured at N = 64: up to 0.36 voxels off on the bracket, 0.21 on the torus), and
  // beside the rocket's fins, about a voxel thick, it has wrong signs and distances even
  // within a voxel of the surface (328 of 5,672 voxels, up to 1.0 voxel off). So: where
  // they differ by more than 0.1 voxels ours is the brute-force distance, and on the
  // bracket and the torus they agree within 0.1 voxels at 99% of the voxels within one
  // voxel of the surface.
  for (const auto& [name, thin] : {std::pair<const char*, bool>{"bracket.stl", false}, {"rocket.stl", true},
                                   {"torus.stl", false}}) {
    const auto s = test::sample(test::model(name), FrameOptions{64, 0, 1});
    const LevelSet ours = LevelSet::from_mesh(*s.scene, s.grid);
    const LevelSet theirs = LevelSet::openvdb_mesh_to_level_set(s.mesh, s.frame, 3);
    const double h = ours.voxel_size();
    std::size_t both = 0, near = 0, differ = 0, near_differ = 0;
    double worst_near = 0, worst = 0;
    ours.for_each_active([&](int i, int j, int k, float v) {
      bool active = false;
      const float w = theirs.value(i, j, k, &active);
      if (!active) return;
      ++both;
      const double diff = std::abs(double(v) - w) / h;
      worst = std::max(worst, diff);
      if (std::abs(v) <= h) {
        ++near;
        worst_near = std::max(worst_near, diff);
        near_differ += diff > 0.1;

      }
      if (diff > 0.1 && differ++ < 200)  // checking them all would be slow
        EXPECT_NEAR(std::abs(v), brute_force_distance(s.mesh, world(ours, i, j, k)), 1e-4 * h) << name;
    });
    EXPECT_GT(both, ours.active_voxels() / 2) << name;
    EXPECT_GT(near, 1000u) << name;
    if (!thin) EXPECT_LE(near_differ, near / 100) << name;
    std::printf("%s N=64: %zu voxels in both bands; of the %zu within one voxel of the surface %zu differ by more than "
                "0.1 voxels (at most %.3f); in all %zu differ by more (at most %.3f), where ours is exact\n",
                name, both, near, near_differ, worst_near, differ, worst);
  }
}

TEST(LevelSet, RoundTripMeshesBackWithinOneVoxel) {
  for (const auto& [name, n] : {std::pair<const char*, int>{"sphere.stl", 48}, {"cube.stl", 20}, {"torus.stl", 64}}) {
    const auto s = test::sample(test::model(name), FrameOptions{n, 0, 1});
    const LevelSet ls = LevelSet::from_mesh(*s.scene, s.grid);
    const HermiteGrid g = hermite_from_level_set(ls);
    EXPECT_NEAR(g.frame().min_spacing(), ls.voxel_size(), 1e-12 * ls.voxel_size());
    const TriangleMesh m = dual_contour(build_octree(g, {}), g);
    const auto t = test::topology(m);
    EXPECT_TRUE(t.closed_manifold()) << name;
    EXPECT_EQ(t.euler(), test::topology(s.mesh).euler()) << name;
    const double h = ls.voxel_size();
    const DistanceReport d = measure_distance(m, s.mesh, {h / 4, 30});
    EXPECT_LE(d.hausdorff + d.spacing, h) << name << ": " << d.hausdorff / h << " voxels";
    std::printf("%s N=%d: mesh -> vdb -> mesh, %zu triangles, Hausdorff %.3f voxels\n", name, n, m.triangle_count(),
                d.hausdorff / h);
  }
}

TEST(LevelSet, OpenVdbVolumeToMeshFacesOutward) {
  const auto s = test::sample(test::model("sphere.stl"), FrameOptions{32, 0, 1});
  const LevelSet ls = LevelSet::openvdb_mesh_to_level_set(s.mesh, s.frame, 3);
  const TriangleMesh m = openvdb_volume_to_mesh(ls, 0);
  EXPECT_NEAR(test::volume(m), test::volume(s.mesh), 0.05 * test::volume(s.mesh));
  EXPECT_TRUE(test::topology(m).closed_manifold());
}

TEST(LevelSet, OpenInputGivesTheSolidTheMesherSees) {
  // A box without its top face: the level set takes the mesher's signs, so it describes a
  // solid and meshes back closed. Away from the hole its zero level is the input within a
  // voxel. Across the hole the values jump from -d to +d (d is the distance to the input's
  // triangles, which the hole lacks), so there the surface lies where the interpolation
  // puts it: measured 5 voxels from the mesher's own DC closure on this box at N = 24.
  const double top = 1.11;
  TriangleMesh open = test::make_box({0.013, -0.21, 0.37}, {1.029, 0.61, top});
  open.tri.resize(open.tri.size() - 6);
  const auto s = test::sample(open, FrameOptions{24, 0, 1});
  LevelSetStats st;
  const LevelSet ls = LevelSet::from_mesh(*s.scene, s.grid, {}, &st);
  EXPECT_GT(st.inside_voxels, 1000u);
  const HermiteGrid g = hermite_from_level_set(ls);
  const TriangleMesh back = dual_contour(build_octree(g, {}), g);
  EXPECT_TRUE(test::topology(back).closed_manifold());
  const double h = ls.voxel_size();
  const DistanceField to_input(open);
  std::size_t below = 0;
  for (std::size_t v = 0; v < back.vertex_count(); ++v) {
    const auto p = back.vertex(v);
    if (p[2] > top - 4 * h) continue;
    ++below;
    EXPECT_LE(to_input(p), h) << p[0] << " " << p[1] << " " << p[2];
  }
  EXPECT_GT(below, 100u);
}
