#include <openvdb/openvdb.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/enumerable_thread_specific.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <unistd.h>

#include "vdb_backend.h"

namespace octomesh {

using openvdb::Coord;
using openvdb::FloatGrid;

namespace {

/// A level set's grid, and what LevelSet does on it.
class OpenVdbLevelSet final : public detail::LevelSetBackend {
 public:
  explicit OpenVdbLevelSet(FloatGrid::Ptr grid) : grid_(std::move(grid)) {}
  void write(const std::filesystem::path& path) const override;
  double voxel_size() const override { return grid_->voxelSize()[0]; }
  std::array<double, 3> origin() const override {
    const openvdb::Vec3d o = grid_->indexToWorld(openvdb::Vec3d(0, 0, 0));
    return {o[0], o[1], o[2]};
  }
  double background() const override { return grid_->background(); }
  std::string name() const override { return grid_->getName(); }
  bool is_level_set() const override { return grid_->getGridClass() == openvdb::GRID_LEVEL_SET; }
  std::size_t active_voxels() const override { return grid_->activeVoxelCount(); }
  std::size_t memory_bytes() const override { return grid_->memUsage(); }
  float value(int i, int j, int k, bool* active) const override;
  void for_each_active(const std::function<void(int, int, int, float)>& f) const override;
  void active_bounds(std::array<int, 3>& lo, std::array<int, 3>& hi) const override;
  std::array<double, 3> gradient(int i, int j, int k) const override;
  TriangleMesh volume_to_mesh(double adaptivity) const override;
  HermiteGrid hermite() const override;

 private:
  FloatGrid::Ptr grid_;
};

void init_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

openvdb::math::Transform::Ptr transform_of(const Frame& frame) {
  auto t = openvdb::math::Transform::createLinearTransform(frame.min_spacing());
  t->postTranslate(openvdb::Vec3d(frame.plane(0, 0), frame.plane(1, 0), frame.plane(2, 0)));
  return t;
}

std::unique_ptr<detail::LevelSetBackend> from_mesh(const Scene& scene, const HermiteGrid& grid, const LevelSetOptions& options,
                             LevelSetStats* stats) {
  init_openvdb();
  const Frame& frame = grid.frame();
  if (!frame.is_uniform()) throw VdbError("a level set needs a uniform grid (not --mesh-lines)", ErrorKind::invalid_options);
  const double h = frame.min_spacing();
  const double width = options.band * h;
  const float background = static_cast<float>(width);

  // Seeds: the ends of every grid edge with a crossing, and the voxel of every input
  // vertex (small parts between grid lines); dilated so every voxel within the band of a
  // surface point is among the candidates.
  openvdb::MaskGrid::Ptr mask = openvdb::MaskGrid::create(false);
  {
    auto acc = mask->getAccessor();
    for (const SignEdge& e : grid.crossing_edges()) {
      const Coord c(static_cast<int>(e.i), static_cast<int>(e.j), static_cast<int>(e.k));
      acc.setValueOn(c);
      Coord d = c;
      d[e.axis] += 1;
      acc.setValueOn(d);
    }
    const TriangleMesh& m = scene.mesh();
    for (std::size_t v = 0; v < m.vertex_count(); ++v) {
      Coord c;
      for (int a = 0; a < 3; ++a) c[a] = static_cast<int>(std::floor((m.xyz[3 * v + a] - frame.plane(a, 0)) / h));
      acc.setValueOn(c);
    }
  }
  openvdb::tools::dilateActiveValues(mask->tree(), static_cast<int>(std::ceil(options.band)) + 1,
                                     openvdb::tools::NN_FACE_EDGE_VERTEX, openvdb::tools::IGNORE_TILES);

  FloatGrid::Ptr out = FloatGrid::create(background);
  out->setTransform(transform_of(frame));
  out->setGridClass(openvdb::GRID_LEVEL_SET);
  out->setName(options.name);
  out->tree().topologyUnion(mask->tree());
  mask.reset();

  std::atomic<std::size_t> candidates{0}, active{0}, inside_count{0}, uncertain{0};
  const Vec3 centre = frame.centre();
  openvdb::tree::LeafManager<openvdb::FloatTree> leaves(out->tree());
  leaves.foreach([&](openvdb::FloatTree::LeafNodeType& leaf, std::size_t) {
    std::size_t n_cand = 0, n_active = 0, n_inside = 0, n_uncertain = 0;
    for (auto it = leaf.beginValueOn(); it; ++it) {
      const Coord c = it.getCoord();
      ++n_cand;
      const bool in_grid = c.x() >= 0 && c.y() >= 0 && c.z() >= 0 &&
                           static_cast<std::uint32_t>(c.x()) < frame.plane_count(0) &&
                           static_cast<std::uint32_t>(c.y()) < frame.plane_count(1) &&
                           static_cast<std::uint32_t>(c.z()) < frame.plane_count(2);
      const auto ui = static_cast<std::uint32_t>(c.x()), uj = static_cast<std::uint32_t>(c.y()),
                 uk = static_cast<std::uint32_t>(c.z());
      const bool inside = in_grid && grid.inside(ui, uj, uk);
      const Vec3 p(frame.plane(0, 0) + c.x() * h, frame.plane(1, 0) + c.y() * h, frame.plane(2, 0) + c.z() * h);
      const double d = scene.distance_within(p - centre, width);
      if (!(d < width)) {
        it.setValue(inside ? -background : background);
        it.setValueOff();
        continue;
      }
      it.setValue(static_cast<float>(inside ? -d : d));
      ++n_active;
      n_inside += inside;
      n_uncertain += in_grid && !grid.line_consistent(0, uj, uk);
    }
    candidates += n_cand;
    active += n_active;
    inside_count += n_inside;
    uncertain += n_uncertain;
  });
  // Leaves left without an active voxel go (signedFloodFill signs a leaf from its active
  // voxels), then the inactive space inside takes the negative background.
  openvdb::tools::pruneInactive(out->tree());
  openvdb::tools::signedFloodFill(out->tree());
  openvdb::tools::pruneLevelSet(out->tree());
  if (stats) {
    stats->candidates = candidates;
    stats->active_voxels = active;
    stats->inside_voxels = inside_count;
    stats->uncertain_sign = uncertain;
    stats->bytes = out->memUsage();
  }
  return std::make_unique<OpenVdbLevelSet>(out);
}

std::unique_ptr<detail::LevelSetBackend> mesh_to_level_set(const TriangleMesh& mesh, const Frame& frame, double band) {
  init_openvdb();
  const auto xform = transform_of(frame);
  std::vector<openvdb::Vec3s> points(mesh.vertex_count());
  for (std::size_t v = 0; v < points.size(); ++v) {
    // World positions: meshToLevelSet maps them to index space with the transform.
    points[v] = openvdb::Vec3s(static_cast<float>(mesh.xyz[3 * v]), static_cast<float>(mesh.xyz[3 * v + 1]),
                               static_cast<float>(mesh.xyz[3 * v + 2]));
  }
  std::vector<openvdb::Vec3I> tris(mesh.triangle_count());
  for (std::size_t t = 0; t < tris.size(); ++t) tris[t] = openvdb::Vec3I(mesh.tri[3 * t], mesh.tri[3 * t + 1], mesh.tri[3 * t + 2]);
  return std::make_unique<OpenVdbLevelSet>(
      openvdb::tools::meshToLevelSet<FloatGrid>(*xform, points, tris, static_cast<float>(band)));
}

std::unique_ptr<detail::LevelSetBackend> read(const std::filesystem::path& path) {
  init_openvdb();
  try {
    openvdb::io::File file(path.string());
    file.open();
    openvdb::GridBase::Ptr found;
    for (auto it = file.beginName(); it != file.endName(); ++it) {
      openvdb::GridBase::Ptr g = file.readGrid(it.gridName());
      if (g->isType<FloatGrid>() && g->getGridClass() == openvdb::GRID_LEVEL_SET) {
        found = g;
        break;
      }
    }
    file.close();
    if (!found) throw VdbError(path.string() + ": no float grid of class level set in the file", ErrorKind::invalid_input);
    if (!found->transform().isLinear() || !found->transform().hasUniformScale())
      throw VdbError(path.string() + ": the level set's transform is not a uniform linear scale",
                     ErrorKind::invalid_input);
    return std::make_unique<OpenVdbLevelSet>(openvdb::gridPtrCast<FloatGrid>(found));
  } catch (const openvdb::Exception& e) {
    throw VdbError(path.string() + ": " + e.what(), ErrorKind::invalid_input);
  }
}

void OpenVdbLevelSet::write(const std::filesystem::path& path) const {
  init_openvdb();
  const std::filesystem::path tmp =
      (path.has_parent_path() ? path.parent_path() : std::filesystem::path(".")) /
      ("." + path.filename().string() + ".tmp." + std::to_string(::getpid()));
  try {
    openvdb::io::File file(tmp.string());
    file.write({grid_});
    file.close();
    std::filesystem::rename(tmp, path);
  } catch (const std::exception& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw VdbError(path.string() + ": cannot write: " + e.what());
  }
}

float OpenVdbLevelSet::value(int i, int j, int k, bool* active) const {
  const auto acc = grid_->getConstAccessor();
  const Coord c(i, j, k);
  if (active) *active = acc.isValueOn(c);
  return acc.getValue(c);
}

void OpenVdbLevelSet::for_each_active(const std::function<void(int, int, int, float)>& f) const {
  for (auto it = grid_->cbeginValueOn(); it; ++it) {
    if (it.isVoxelValue()) {
      const Coord c = it.getCoord();
      f(c.x(), c.y(), c.z(), *it);
    } else {
      openvdb::CoordBBox box;
      it.getBoundingBox(box);
      for (auto c = box.begin(); c; ++c) f((*c).x(), (*c).y(), (*c).z(), *it);
    }
  }
}

void OpenVdbLevelSet::active_bounds(std::array<int, 3>& lo, std::array<int, 3>& hi) const {
  const openvdb::CoordBBox b = grid_->evalActiveVoxelBoundingBox();
  for (int a = 0; a < 3; ++a) {
    lo[a] = b.min()[a];
    hi[a] = b.max()[a];
  }
}

std::array<double, 3> OpenVdbLevelSet::gradient(int i, int j, int k) const {
  const auto acc = grid_->getConstAccessor();
  const double h = voxel_size();
  std::array<double, 3> g{};
  for (int a = 0; a < 3; ++a) {
    Coord p(i, j, k), m(i, j, k);
    p[a] += 1;
    m[a] -= 1;
    g[a] = (acc.getValue(p) - acc.getValue(m)) / (2 * h);
  }
  return g;
}

TriangleMesh OpenVdbLevelSet::volume_to_mesh(double adaptivity) const {
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(*grid_, points, triangles, quads, 0.0, adaptivity);
  TriangleMesh m;
  m.xyz.reserve(3 * points.size());
  for (const auto& p : points) m.xyz.insert(m.xyz.end(), {double(p[0]), double(p[1]), double(p[2])});
  // OpenVDB's polygons face inward (clockwise seen from outside): reverse them.
  for (const auto& t : triangles) m.tri.insert(m.tri.end(), {t[0], t[2], t[1]});
  for (const auto& q : quads) m.tri.insert(m.tri.end(), {q[0], q[2], q[1], q[0], q[3], q[2]});
  return m;
}

HermiteGrid OpenVdbLevelSet::hermite() const {
  if (active_voxels() == 0) throw VdbError("the level set has no active voxels", ErrorKind::invalid_input);
  std::array<int, 3> lo{}, hi{};
  active_bounds(lo, hi);
  // Planes at the voxels, one voxel of outside padding beyond the band on every side.
  const double h = voxel_size();
  const auto o = origin();
  std::array<std::vector<double>, 3> planes;
  Bounds inner;
  for (int a = 0; a < 3; ++a) {
    for (int i = lo[a] - 1; i <= hi[a] + 1; ++i) planes[a].push_back(o[a] + i * h);
    inner.lo[a] = o[a] + lo[a] * h;
    inner.hi[a] = o[a] + hi[a] * h;
  }
  const Frame frame = Frame::from_planes(planes, inner);
  const double delta = frame.perturbation();
  // Zero crossings on voxel edges whose lower end is active (or whose upper end is and the
  // lower is not). Inside: value <= 0. One accessor per thread, over the tree's leaves.
  using Pairs = std::array<std::vector<std::pair<std::uint64_t, Crossing>>, 3>;
  tbb::enumerable_thread_specific<Pairs> per_thread;
  const FloatGrid& g = *grid_;
  openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(g.tree());
  leaves.foreach([&](const openvdb::FloatTree::LeafNodeType& leaf, std::size_t) {
    auto acc = g.getConstAccessor();
    Pairs& out = per_thread.local();
    auto gradient = [&](const Coord& c) {
      openvdb::Vec3d d;
      for (int a = 0; a < 3; ++a) {
        Coord p = c, m = c;
        p[a] += 1;
        m[a] -= 1;
        d[a] = (acc.getValue(p) - acc.getValue(m)) / (2 * h);
      }
      return d;
    };
    auto edge = [&](int axis, const Coord& c0, float v0) {
      Coord c1 = c0;
      c1[axis] += 1;
      const float v1 = acc.getValue(c1);
      if ((v0 <= 0) == (v1 <= 0)) return;
      const double f = v0 / static_cast<double>(v0 - v1);  // zero of the linear interpolation
      const int idx[3] = {c0.x() - (lo[0] - 1), c0.y() - (lo[1] - 1), c0.z() - (lo[2] - 1)};
      const double x0 = frame.plane(axis, static_cast<std::uint32_t>(idx[axis]));
      // On the edge as the perturbed vertices define it.
      const double t = std::clamp(x0 + f * h, x0 + 2 * delta, x0 + h + delta);
      const openvdb::Vec3d n = (1 - f) * gradient(c0) + f * gradient(c1);
      const double len = n.length();
      Crossing c{t, {0, 0, 0}, static_cast<std::int8_t>(v0 > 0 ? 1 : -1)};
      for (int a = 0; a < 3; ++a) c.n[a] = len > 0 ? static_cast<float>(n[a] / len) : (a == axis ? -c.sign : 0.f);
      const int au = (axis + 1) % 3, av = (axis + 2) % 3;
      const std::uint64_t line = static_cast<std::uint64_t>(idx[au]) +
                                 static_cast<std::uint64_t>(frame.plane_count(au)) * static_cast<std::uint64_t>(idx[av]);
      out[axis].push_back({line, c});
    };
    for (auto it = leaf.cbeginValueOn(); it; ++it) {
      const Coord c = it.getCoord();
      for (int axis = 0; axis < 3; ++axis) {
        edge(axis, c, *it);
        Coord m = c;
        m[axis] -= 1;
        if (!acc.isValueOn(m)) edge(axis, m, acc.getValue(m));
      }
    }
  });
  Pairs crossings;
  for (Pairs& p : per_thread)
    for (int a = 0; a < 3; ++a) {
      crossings[a].insert(crossings[a].end(), p[a].begin(), p[a].end());
      std::vector<std::pair<std::uint64_t, Crossing>>().swap(p[a]);
    }
  return hermite_from_crossings(frame, std::move(crossings));
}

}  // namespace
}  // namespace octomesh

extern "C" const octomesh::detail::VdbModule* octomesh_vdb_module() {
  static const octomesh::detail::VdbModule module{octomesh::from_mesh, octomesh::mesh_to_level_set, octomesh::read};
  return &module;
}
