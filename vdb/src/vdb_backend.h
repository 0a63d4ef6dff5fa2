// Between vdb/'s front (vdb_front.cpp, linked into every program) and the module that
// holds OpenVDB (vdb.cpp, loaded with dlopen the first time a level set is made, read or
// written): OpenVDB and what it loads take 31 MB of resident memory and 70 ms at start-up,
// which runs that make no level set do not pay.
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "octomesh/vdb.h"

namespace octomesh {
namespace detail {

/// A level set's OpenVDB side: what LevelSet and its free functions do on the grid.
class LevelSetBackend {
 public:
  virtual ~LevelSetBackend() = default;
  virtual void write(const std::filesystem::path& path) const = 0;
  virtual double voxel_size() const = 0;
  virtual std::array<double, 3> origin() const = 0;
  virtual double background() const = 0;
  virtual std::string name() const = 0;
  virtual bool is_level_set() const = 0;
  virtual std::size_t active_voxels() const = 0;
  virtual std::size_t memory_bytes() const = 0;
  virtual float value(int i, int j, int k, bool* active) const = 0;
  virtual void for_each_active(const std::function<void(int, int, int, float)>& f) const = 0;
  virtual void active_bounds(std::array<int, 3>& lo, std::array<int, 3>& hi) const = 0;
  virtual std::array<double, 3> gradient(int i, int j, int k) const = 0;
  virtual TriangleMesh volume_to_mesh(double adaptivity) const = 0;
  virtual HermiteGrid hermite() const = 0;
};

/// The module's entry points: LevelSet's three ways to make one.
struct VdbModule {
  std::unique_ptr<LevelSetBackend> (*from_mesh)(const Scene& scene, const HermiteGrid& grid,
                                                const LevelSetOptions& options, LevelSetStats* stats);
  std::unique_ptr<LevelSetBackend> (*mesh_to_level_set)(const TriangleMesh& mesh, const Frame& frame, double band);
  std::unique_ptr<LevelSetBackend> (*read)(const std::filesystem::path& path);
};

}  // namespace detail

struct LevelSet::Impl {
  std::unique_ptr<detail::LevelSetBackend> backend;  ///< null in a LevelSet made empty
};

}  // namespace octomesh

/// The module's one symbol: its entry points (static, never null).
extern "C" const octomesh::detail::VdbModule* octomesh_vdb_module();
