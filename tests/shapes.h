// Shapes built in code for exact tests, and the pipeline run on them.
#pragma once

#include <array>
#include <cmath>
#include <vector>
#include <tbb/global_control.h>

#include "octomesh/contour.h"
#include "octomesh/io.h"
#include "octomesh/octree.h"
#include "octomesh/solid.h"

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

/// The prism over a profile in xz (counter-clockwise seen from -y: x right, z up) from
/// y = 0 to 1, outward-facing; its caps the given triangles of profile points
/// (counter-clockwise in the profile).
inline TriangleMesh prism(const std::vector<std::array<double, 2>>& profile,
                          const std::vector<std::array<std::uint32_t, 3>>& caps) {
  TriangleMesh m;
  const auto k = static_cast<std::uint32_t>(profile.size());
  for (const double y : {0.0, 1.0})
    for (const auto& p : profile) m.xyz.insert(m.xyz.end(), {p[0], y, p[1]});
  for (std::uint32_t i = 0; i < k; ++i) {
    const std::uint32_t j = (i + 1) % k;
    m.tri.insert(m.tri.end(), {i, k + j, j, i, k + i, k + j});
  }
  for (const auto& c : caps) m.tri.insert(m.tri.end(), {c[0], c[1], c[2], k + c[0], k + c[2], k + c[1]});
  return m;
}

/// The block [0, 1]^3 with a slot `width` wide across it: x from `at` to at + width, every
/// y, z from `bottom` to the top face.
inline TriangleMesh slotted_block(double width, double at = 0.4537, double bottom = 0.3) {
  return prism({{0, 0}, {1, 0}, {1, 1}, {at + width, 1}, {at + width, bottom}, {at, bottom}, {at, 1}, {0, 1}},
               {{0, 1, 4}, {0, 4, 5}, {1, 2, 3}, {1, 3, 4}, {0, 5, 6}, {0, 6, 7}});
}

/// The same block with two slots `width` wide and a plate as thick between them, from x =
/// `at` on.
inline TriangleMesh comb_block(double width, double at = 0.4537, double bottom = 0.3) {
  const double a1 = at, a2 = at + width, a3 = at + 2 * width, a4 = at + 3 * width;
  return prism({{0, 0}, {1, 0}, {1, 1}, {a4, 1}, {a4, bottom}, {a3, bottom}, {a3, 1}, {a2, 1}, {a2, bottom},
                {a1, bottom}, {a1, 1}, {0, 1}},
               {{0, 1, 4}, {0, 4, 5}, {0, 5, 8}, {0, 8, 9}, {1, 2, 3}, {1, 3, 4}, {0, 9, 10}, {0, 10, 11}, {5, 6, 7},
                {5, 7, 8}});
}

/// A latitude-longitude sphere, outward-facing: nu segments around, nv rows from pole
/// to pole. Its first nu triangles are the fan around the +z pole (drop them for a hole).
inline TriangleMesh make_sphere(const Vec3& c, double r, int nu = 48, int nv = 24) {
  TriangleMesh m;
  auto add = [&](double th, double ph) {
    m.xyz.insert(m.xyz.end(), {c[0] + r * std::sin(th) * std::cos(ph), c[1] + r * std::sin(th) * std::sin(ph),
                               c[2] + r * std::cos(th)});
  };
  add(0, 0);
  for (int i = 1; i < nv; ++i)
    for (int j = 0; j < nu; ++j) add(M_PI * i / nv, 2 * M_PI * j / nu);
  add(M_PI, 0);
  auto idx = [&](int i, int j) { return static_cast<std::uint32_t>(1 + (i - 1) * nu + (j % nu)); };
  for (int j = 0; j < nu; ++j) m.tri.insert(m.tri.end(), {0u, idx(1, j), idx(1, j + 1)});
  for (int i = 1; i + 1 < nv; ++i)
    for (int j = 0; j < nu; ++j) {
      m.tri.insert(m.tri.end(), {idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)});
      m.tri.insert(m.tri.end(), {idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)});
    }
  const auto south = static_cast<std::uint32_t>(m.vertex_count() - 1);
  for (int j = 0; j < nu; ++j) m.tri.insert(m.tri.end(), {south, idx(nv - 1, j + 1), idx(nv - 1, j)});
  return m;
}

/// The mesh with every vertex mapped by p -> R (p - c) + c.
inline TriangleMesh rotated(TriangleMesh m, const Eigen::Matrix3d& R, const Vec3& c) {
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    const Vec3 p = R * (Vec3(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]) - c) + c;
    for (int a = 0; a < 3; ++a) m.xyz[3 * v + a] = p[a];
  }
  return m;
}

/// Both meshes in one soup.
inline TriangleMesh joined(TriangleMesh a, const TriangleMesh& b) {
  const auto base = static_cast<std::uint32_t>(a.vertex_count());
  a.xyz.insert(a.xyz.end(), b.xyz.begin(), b.xyz.end());
  for (std::uint32_t v : b.tri) a.tri.push_back(v + base);
  return a;
}

/// Every triangle reversed.
inline TriangleMesh reversed(TriangleMesh m) {
  for (std::size_t t = 0; t < m.triangle_count(); ++t) std::swap(m.tri[3 * t + 1], m.tri[3 * t + 2]);
  return m;
}

/// Frame, scene and Hermite data of a mesh, as `octomesh mesh` builds them.
struct Sampled {
  TriangleMesh mesh;
  Frame frame;
  std::unique_ptr<Scene> scene;
  HermiteGrid grid;
};

inline Sampled sample(TriangleMesh mesh, const FrameOptions& fo, const SamplingOptions& so = {}) {
  Sampled s;
  s.mesh = std::move(mesh);
  orient_shells(s.mesh);
  s.frame = Frame::uniform(bounds_of(s.mesh), fo);
  s.scene = std::make_unique<Scene>(s.mesh, s.frame.centre());
  s.grid = sample_hermite(*s.scene, s.frame, so);
  return s;
}

inline Sampled sample(TriangleMesh mesh, const Frame& frame) {
  Sampled s;
  s.mesh = std::move(mesh);
  orient_shells(s.mesh);
  s.frame = frame;
  s.scene = std::make_unique<Scene>(s.mesh, s.frame.centre());
  s.grid = sample_hermite(*s.scene, s.frame);
  return s;
}

inline TriangleMesh model(const std::string& name) { return read_mesh(std::string(OCTOMESH_MODELS_DIR) + "/" + name).mesh; }

}  // namespace octomesh::test
