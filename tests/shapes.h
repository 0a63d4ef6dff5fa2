// Shapes built in code for exact tests, and the pipeline run on them.
#pragma once

#include <array>
#include <tbb/global_control.h>

#include "octomesh/contour.h"
#include "octomesh/io.h"
#include "octomesh/octree.h"

namespace octomesh::test {

/// An axis-aligned box, outward-facing, two triangles per face.
inline TriangleMesh make_box(const Vec3& lo, const Vec3& hi) {
  TriangleMesh m;
  for (int c = 0; c < 8; ++c)
    for (int a = 0; a < 3; ++a) m.xyz.push_back(((c >> a) & 1) ? hi[a] : lo[a]);
  // Faces as corner quads, counter-clockwise seen from outside.
  const int quads[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (const auto& q : quads) {
    m.tri.insert(m.tri.end(), {std::uint32_t(q[0]), std::uint32_t(q[1]), std::uint32_t(q[2])});
    m.tri.insert(m.tri.end(), {std::uint32_t(q[0]), std::uint32_t(q[2]), std::uint32_t(q[3])});
  }
  return m;
}

/// Frame, scene and Hermite data of a mesh, as `octomesh mesh` builds them.
struct Sampled {
  TriangleMesh mesh;
  Frame frame;
  std::unique_ptr<Scene> scene;
  HermiteGrid grid;
};

inline Sampled sample(TriangleMesh mesh, const FrameOptions& fo) {
  Sampled s;
  s.mesh = std::move(mesh);
  orient_outward(s.mesh);
  s.frame = Frame::uniform(bounds_of(s.mesh), fo);
  s.scene = std::make_unique<Scene>(s.mesh, s.frame.centre());
  s.grid = sample_hermite(*s.scene, s.frame);
  return s;
}

inline Sampled sample(TriangleMesh mesh, const Frame& frame) {
  Sampled s;
  s.mesh = std::move(mesh);
  orient_outward(s.mesh);
  s.frame = frame;
  s.scene = std::make_unique<Scene>(s.mesh, s.frame.centre());
  s.grid = sample_hermite(*s.scene, s.frame);
  return s;
}

inline TriangleMesh model(const std::string& name) { return read_mesh(std::string(OCTOMESH_MODELS_DIR) + "/" + name).mesh; }

}  // namespace octomesh::test
