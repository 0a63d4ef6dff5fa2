// OpenVDB level sets: the input as a narrow band of exact signed distances, signed by the
// mesher's own inside/outside classification. OpenVDB stays inside this library, in a
// module it loads the first time a level set is made, read or written.
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>

#include "octomesh/error.h"
#include "octomesh/mesh.h"
#include "octomesh/octree.h"

namespace octomesh {

namespace detail {
class LevelSetBackend;
}

/// A level set cannot be read, written or made (ErrorKind::output by default: a file
/// that cannot be written; reading a level set as input throws ErrorKind::invalid_input).
class VdbError : public Error {
 public:
  explicit VdbError(const std::string& what, ErrorKind kind = ErrorKind::output) : Error(kind, what) {}
};

struct LevelSetOptions {
  double band = 3;                 ///< half-width of the narrow band, in voxels
  std::string name = "surface";    ///< the grid's name in the file
};

struct LevelSetStats {
  std::size_t active_voxels = 0;   ///< voxels in the band (|distance| < band * voxel)
  std::size_t inside_voxels = 0;   ///< ... of them inside
  std::size_t candidates = 0;      ///< voxels whose distance was computed
  /// Band voxels on an x-line whose crossings do not pair up: their sign came from the
  /// y and z lines (a repair), so it is less certain.
  std::size_t uncertain_sign = 0;
  std::size_t bytes = 0;           ///< the tree's memory
};

/// A FloatGrid of class level set. Voxel (i, j, k) sits on the frame's grid vertex (i, j, k).
class LevelSet {
 public:
  LevelSet();
  ~LevelSet();
  LevelSet(LevelSet&&) noexcept;
  LevelSet& operator=(LevelSet&&) noexcept;

  /// The narrow band of the input's exact distance (Embree point queries, in double),
  /// signed by `grid`'s vertex states (outside beyond the grid). Only voxels near the
  /// input's crossings and vertices are visited; TBB over the tree's leaves.
  static LevelSet from_mesh(const Scene& scene, const HermiteGrid& grid, const LevelSetOptions& options = {},
                            LevelSetStats* stats = nullptr);
  /// OpenVDB's own meshToLevelSet of the same triangles on the same voxels (for comparison).
  static LevelSet openvdb_mesh_to_level_set(const TriangleMesh& mesh, const Frame& frame, double band);
  /// Reads the first float level set of a .vdb file; throws VdbError naming the file.
  static LevelSet read(const std::filesystem::path& path);

  /// Writes a .vdb file through a temporary file beside it and a rename.
  void write(const std::filesystem::path& path) const;

  double voxel_size() const;
  std::array<double, 3> origin() const;  ///< world position of voxel (0, 0, 0)
  double background() const;
  std::string name() const;
  bool is_level_set() const;
  std::size_t active_voxels() const;
  std::size_t memory_bytes() const;
  /// The value at a voxel (background with its sign where inactive), and whether active.
  float value(int i, int j, int k, bool* active = nullptr) const;
  /// Calls f(i, j, k, value) for every active voxel, in a fixed order.
  void for_each_active(const std::function<void(int, int, int, float)>& f) const;
  /// The index box of the active voxels.
  void active_bounds(std::array<int, 3>& lo, std::array<int, 3>& hi) const;
  /// The gradient (central differences, world units) at a voxel.
  std::array<double, 3> gradient(int i, int j, int k) const;

 private:
  friend TriangleMesh openvdb_volume_to_mesh(const LevelSet&, double);
  friend HermiteGrid hermite_from_level_set(const LevelSet&);
  struct Impl;
  static LevelSet of(std::unique_ptr<detail::LevelSetBackend> backend);
  /// The OpenVDB side (in the module vdb/ loads on first use); throws on an empty level set.
  const detail::LevelSetBackend& backend() const;
  std::unique_ptr<Impl> impl_;
};

/// OpenVDB's tools::volumeToMesh of the zero level set at an adaptivity in [0, 1], quads
/// split into two triangles each (for comparison with the mesher).
TriangleMesh openvdb_volume_to_mesh(const LevelSet& level_set, double adaptivity);

/// Hermite data of a level set, for the same octree and contouring as meshes: the frame is
/// the voxel grid around the band (one voxel of outside padding), crossings are the zero
/// crossings on voxel edges (linear interpolation), normals the normalized gradient
/// interpolated along the edge, signs those of the values.
HermiteGrid hermite_from_level_set(const LevelSet& level_set);

}  // namespace octomesh
