#include <embree3/rtcore.h>

#include <string>

#include "octomesh/octree.h"

namespace octomesh {

struct Scene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::string error;  // first error reported by the device callback
  std::vector<Vec3> normals;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
  void check(const char* what) const {
    if (!error.empty()) throw SceneError(std::string("Embree: ") + what + ": " + error);
  }
};

namespace {

void on_error(void* user, RTCError code, const char* message) {
  auto* error = static_cast<std::string*>(user);
  if (error->empty())
    *error = std::string(message ? message : "error") + " (code " + std::to_string(static_cast<int>(code)) + ")";
}

/// Per-ray state: Embree passes the context to the filter, so no global buffer is needed.
struct RayContext {
  RTCIntersectContext ctx;  // must come first
  std::vector<RawHit>* hits;
};

void record_hit(const RTCFilterFunctionNArguments* args) {
  auto* rc = reinterpret_cast<RayContext*>(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    rc->hits->push_back({RTCRayN_tfar(args->ray, args->N, i), RTCHitN_primID(args->hit, args->N, i)});
    args->valid[i] = 0;  // reject, so the traversal goes on to the next hit
  }
}

}  // namespace

Scene::Scene(const TriangleMesh& mesh, const Vec3& centre) : mesh_(mesh), centre_(centre), impl_(new Impl) {
  impl_->device = rtcNewDevice("threads=0");
  if (!impl_->device) throw SceneError("Embree: cannot create a device (error " +
                                       std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  rtcSetDeviceErrorFunction(impl_->device, on_error, &impl_->error);
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  const std::size_t nv = mesh.vertex_count(), nt = mesh.triangle_count();
  auto* v = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
  auto* t = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), nt));
  impl_->check("allocating buffers");
  if (!v || !t) throw SceneError("Embree: cannot allocate geometry buffers");
  for (std::size_t i = 0; i < nv; ++i)
    for (int a = 0; a < 3; ++a) v[3 * i + a] = static_cast<float>(mesh.xyz[3 * i + a] - centre[a]);
  for (std::size_t i = 0; i < 3 * nt; ++i) t[i] = mesh.tri[i];
  rtcCommitGeometry(geom);
  rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(impl_->scene);
  impl_->check("building the BVH");

  impl_->normals.resize(nt);
  for (std::size_t i = 0; i < nt; ++i) {
    const Vec3 a = local_vertex(static_cast<std::uint32_t>(i), 0);
    const Vec3 n = (local_vertex(static_cast<std::uint32_t>(i), 1) - a).cross(local_vertex(static_cast<std::uint32_t>(i), 2) - a);
    const double len = n.norm();
    impl_->normals[i] = len > 0 ? Vec3(n / len) : Vec3::Zero();
  }
}

Scene::~Scene() = default;

Vec3 Scene::normal(std::uint32_t tri) const { return impl_->normals[tri]; }

Vec3 Scene::local_vertex(std::uint32_t tri, int corner) const {
  const std::uint32_t k = mesh_.tri[3 * tri + corner];
  return Vec3(mesh_.xyz[3 * k], mesh_.xyz[3 * k + 1], mesh_.xyz[3 * k + 2]) - centre_;
}

void Scene::line_hits(int axis, const Vec3& o, double length, std::vector<RawHit>& hits) const {
  RayContext rc;
  rtcInitIntersectContext(&rc.ctx);
  rc.ctx.filter = record_hit;
  rc.hits = &hits;
  RTCRayHit rh{};
  rh.ray.org_x = static_cast<float>(o[0]);
  rh.ray.org_y = static_cast<float>(o[1]);
  rh.ray.org_z = static_cast<float>(o[2]);
  rh.ray.dir_x = axis == 0 ? 1.f : 0.f;
  rh.ray.dir_y = axis == 1 ? 1.f : 0.f;
  rh.ray.dir_z = axis == 2 ? 1.f : 0.f;
  rh.ray.tnear = 0.f;
  rh.ray.tfar = static_cast<float>(length);
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.flags = 0;
  rh.ray.time = 0.f;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &rc.ctx, &rh);
}

}  // namespace octomesh
