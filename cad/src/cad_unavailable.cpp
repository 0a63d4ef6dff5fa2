// CadModel in a build without OpenCASCADE: every read says so.
#include "octomesh/cad.h"
#include "octomesh/io.h"

namespace octomesh {

struct CadModel::Impl {};

bool cad_available() { return false; }

CadModel::CadModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CadModel::CadModel(CadModel&&) noexcept = default;
CadModel& CadModel::operator=(CadModel&&) noexcept = default;
CadModel::~CadModel() = default;

CadModel CadModel::read(const std::filesystem::path& path) {
  throw InputError(path, 0,
                   "CAD input (STEP, IGES, BREP) is not available: this "
                   "octomesh was built without OpenCASCADE "
                   "(install libocct-data-exchange-dev and rebuild, or "
                   "tessellate the part elsewhere)");
}

namespace {
[[noreturn]] void unavailable() { throw Error(ErrorKind::internal, "CAD input is not available in this build"); }
}  // namespace

const std::filesystem::path& CadModel::path() const { unavailable(); }
const std::string& CadModel::format() const { unavailable(); }
const std::string& CadModel::unit() const { unavailable(); }
const std::string& CadModel::coordinates_unit() const { unavailable(); }
const std::vector<CadBody>& CadModel::bodies() const { unavailable(); }
std::size_t CadModel::face_count() const { unavailable(); }
std::size_t CadModel::body_of_face(std::size_t) const { unavailable(); }
double CadModel::face_area(std::size_t) const { unavailable(); }
Bounds CadModel::bounds() const { unavailable(); }
const CadSewing& CadModel::sewing() const { unavailable(); }
const CadFusion& CadModel::fusion() const { unavailable(); }
Tessellation CadModel::tessellate(const TessellationOptions&) const { unavailable(); }
std::size_t CadModel::predict_triangles(const TessellationOptions&) const { unavailable(); }

struct CadSurface::Impl {};
CadSurface::CadSurface(const CadModel&, const Tessellation&) { unavailable(); }
CadSurface::~CadSurface() = default;
double CadSurface::distance(const std::array<double, 3>&, std::size_t) const { unavailable(); }
std::vector<std::array<double, 3>> CadSurface::samples(double&, std::size_t) const { unavailable(); }
std::vector<std::array<double, 3>> CadSurface::sharp_edge_samples(double, double, std::size_t&) const { unavailable(); }

}  // namespace octomesh
