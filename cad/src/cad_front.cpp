// CadModel and CadSurface in a build with OpenCASCADE: the work is done by the module
// that links it (cad.cpp), loaded on first use.
#include <mutex>

#include "octomesh/module.h"
#include "cad_backend.h"
#include "octomesh/io.h"

namespace octomesh {
namespace {

using ReadFn = void (*)(const std::filesystem::path&, CadModel::Impl&);

/// The module's read function, loaded once; null with `why` set where it cannot be loaded.
/// OCTOMESH_CAD_MODULE in the environment names another file than the one built here.
ReadFn module_read(std::string* why) {
  static std::once_flag once;
  static ReadFn read = nullptr;
  static std::string error;
  std::call_once(once, [] {
    read = reinterpret_cast<ReadFn>(
        detail::module_symbol("OCTOMESH_CAD_MODULE", OCTOMESH_CAD_MODULE_PATH, "octomesh_cad_read", error));
  });
  if (!read && why) *why = error;
  return read;
}

}  // namespace

bool cad_available() { return module_read(nullptr) != nullptr; }

CadModel::CadModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CadModel::CadModel(CadModel&&) noexcept = default;
CadModel& CadModel::operator=(CadModel&&) noexcept = default;
CadModel::~CadModel() = default;

CadModel CadModel::read(const std::filesystem::path& path) {
  std::string why;
  const ReadFn read = module_read(&why);
  if (!read) throw InputError(path, 0, "CAD input (STEP, IGES, BREP) is not available: " + why);
  auto impl = std::make_unique<Impl>();
  read(path, *impl);
  return CadModel(std::move(impl));
}

const std::filesystem::path& CadModel::path() const { return impl_->path; }
const std::string& CadModel::format() const { return impl_->format; }
const std::string& CadModel::unit() const { return impl_->unit; }
const std::string& CadModel::coordinates_unit() const { return impl_->coordinates_unit; }
const std::vector<CadBody>& CadModel::bodies() const { return impl_->bodies; }
std::size_t CadModel::face_count() const { return impl_->face_body.size(); }
std::size_t CadModel::body_of_face(std::size_t face) const { return impl_->face_body.at(face); }
double CadModel::face_area(std::size_t face) const { return impl_->face_area.at(face); }
Bounds CadModel::bounds() const { return impl_->bounds; }
const CadSewing& CadModel::sewing() const { return impl_->sewing; }
const CadFusion& CadModel::fusion() const { return impl_->fusion; }
std::size_t CadModel::predict_triangles(const TessellationOptions& options) const {
  return impl_->backend->predict_triangles(options);
}
Tessellation CadModel::tessellate(const TessellationOptions& options) const {
  return impl_->backend->tessellate(options);
}

struct CadSurface::Impl {
  std::unique_ptr<ExactSurface> surface;
};

CadSurface::CadSurface(const CadModel& model, const Tessellation& tessellation) {
  if (tessellation.face_of_triangle.size() != tessellation.mesh.triangle_count() ||
      tessellation.uv.size() != 6 * tessellation.mesh.triangle_count())
    throw Error(ErrorKind::internal, "CadSurface: the tessellation is not of this model");
  impl_.reset(new Impl{model.impl_->backend->surface(tessellation)});
}
CadSurface::~CadSurface() = default;
double CadSurface::distance(const std::array<double, 3>& p, std::size_t near) const {
  return impl_->surface->distance(p, near);
}
std::vector<std::array<double, 3>> CadSurface::samples(double& spacing, std::size_t max_samples) const {
  return impl_->surface->samples(spacing, max_samples);
}
std::vector<std::array<double, 3>> CadSurface::sharp_edge_samples(double spacing, double angle,
                                                                  std::size_t& edges) const {
  return impl_->surface->sharp_edge_samples(spacing, angle, edges);
}

}  // namespace octomesh
