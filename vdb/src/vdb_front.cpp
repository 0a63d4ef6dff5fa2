// LevelSet and its free functions: the work is done by the module that links OpenVDB
// (vdb.cpp), loaded on first use.
#include <mutex>

#include "octomesh/module.h"
#include "vdb_backend.h"

namespace octomesh {
namespace {

/// The module's entry points, loaded once; OCTOMESH_VDB_MODULE in the environment names
/// another file than the one built here. Throws VdbError (internal) where it cannot load.
const detail::VdbModule& vdb_module() {
  static std::once_flag once;
  static const detail::VdbModule* module = nullptr;
  static std::string error;
  std::call_once(once, [] {
    using EntryFn = const detail::VdbModule* (*)();
    const auto entry = reinterpret_cast<EntryFn>(
        detail::module_symbol("OCTOMESH_VDB_MODULE", OCTOMESH_VDB_MODULE_PATH, "octomesh_vdb_module", error));
    if (entry) module = entry();
  });
  if (!module) throw VdbError("level sets (OpenVDB) are not available: " + error, ErrorKind::internal);
  return *module;
}

}  // namespace

LevelSet::LevelSet() : impl_(new Impl) {}
LevelSet::~LevelSet() = default;
LevelSet::LevelSet(LevelSet&&) noexcept = default;
LevelSet& LevelSet::operator=(LevelSet&&) noexcept = default;

LevelSet LevelSet::of(std::unique_ptr<detail::LevelSetBackend> backend) {
  LevelSet ls;
  ls.impl_->backend = std::move(backend);
  return ls;
}

const detail::LevelSetBackend& LevelSet::backend() const {
  if (!impl_ || !impl_->backend) throw VdbError("the level set is empty (moved from)", ErrorKind::internal);
  return *impl_->backend;
}

LevelSet LevelSet::from_mesh(const Scene& scene, const HermiteGrid& grid, const LevelSetOptions& options,
                             LevelSetStats* stats) {
  return of(vdb_module().from_mesh(scene, grid, options, stats));
}
LevelSet LevelSet::openvdb_mesh_to_level_set(const TriangleMesh& mesh, const Frame& frame, double band) {
  return of(vdb_module().mesh_to_level_set(mesh, frame, band));
}
LevelSet LevelSet::read(const std::filesystem::path& path) { return of(vdb_module().read(path)); }

void LevelSet::write(const std::filesystem::path& path) const { backend().write(path); }
double LevelSet::voxel_size() const { return backend().voxel_size(); }
std::array<double, 3> LevelSet::origin() const { return backend().origin(); }
double LevelSet::background() const { return backend().background(); }
std::string LevelSet::name() const { return backend().name(); }
bool LevelSet::is_level_set() const { return backend().is_level_set(); }
std::size_t LevelSet::active_voxels() const { return backend().active_voxels(); }
std::size_t LevelSet::memory_bytes() const { return backend().memory_bytes(); }
float LevelSet::value(int i, int j, int k, bool* active) const { return backend().value(i, j, k, active); }
void LevelSet::for_each_active(const std::function<void(int, int, int, float)>& f) const {
  backend().for_each_active(f);
}
void LevelSet::active_bounds(std::array<int, 3>& lo, std::array<int, 3>& hi) const { backend().active_bounds(lo, hi); }
std::array<double, 3> LevelSet::gradient(int i, int j, int k) const { return backend().gradient(i, j, k); }

TriangleMesh openvdb_volume_to_mesh(const LevelSet& level_set, double adaptivity) {
  return level_set.backend().volume_to_mesh(adaptivity);
}
HermiteGrid hermite_from_level_set(const LevelSet& level_set) { return level_set.backend().hermite(); }

}  // namespace octomesh
