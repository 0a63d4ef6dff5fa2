// Between cad/'s front (cad_front.cpp, in every build that has OpenCASCADE) and the
// module that holds OpenCASCADE (cad.cpp, loaded with dlopen the first time a CAD file is
// read, so runs on other input do not load its libraries: 35 MB of resident memory).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "octomesh/cad.h"
#include "octomesh/verify.h"

namespace octomesh {
namespace detail {

/// What works on the B-rep itself.
class CadBackend {
 public:
  virtual ~CadBackend() = default;
  virtual Tessellation tessellate(const TessellationOptions& options) const = 0;
  virtual std::size_t predict_triangles(const TessellationOptions& options) const = 0;
  /// CadSurface's distances, samples and sharp edges (the tessellation must outlive it).
  virtual std::unique_ptr<ExactSurface> surface(const Tessellation& tessellation) const = 0;
};

}  // namespace detail

/// The model's data, filled by the module's octomesh_cad_read, and the B-rep behind it.
struct CadModel::Impl {
  std::filesystem::path path;
  std::string format, unit, coordinates_unit;
  std::vector<CadBody> bodies;
  std::vector<std::uint32_t> face_body;
  std::vector<double> face_area;
  Bounds bounds;
  CadSewing sewing;
  CadFusion fusion;
  std::unique_ptr<detail::CadBackend> backend;
};

}  // namespace octomesh

/// The module's entry point: reads `path` into `out`; throws InputError naming the file.
extern "C" void octomesh_cad_read(const std::filesystem::path& path, octomesh::CadModel::Impl& out);
