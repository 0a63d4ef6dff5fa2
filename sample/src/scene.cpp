#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "octomesh/sample.h"

namespace octomesh {

struct Scene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::string error;  // first error reported by the device callback
  std::vector<Vec3> normals;
  // The bounds of the vertices, less the centre, in double (as local_vertex gives them).
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 hi = Vec3::Constant(-std::numeric_limits<double>::infinity());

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

/// Closest-point search state, passed to the point-query callback as its user pointer.
struct NearestQuery {
  const Scene* scene;
  Vec3 p;        // query point, local coordinates, double
  double best2;  // squared distance of the nearest triangle found so far
  bool found = false;
  std::uint32_t triangle = 0;  // the (nearest) triangle found
  Vec3 closest = Vec3::Zero();  // nearest_triangle: the closest point found
  const Vec3* facing = nullptr;  // when set: only triangles whose unit normal has facing . n >= 0
  bool skip(std::uint32_t t) const { return facing && scene->normal(t).dot(*facing) < 0; }
};

bool nearest_triangle(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<NearestQuery*>(args->userPtr);
  const std::uint32_t t = args->primID;
  if (q->skip(t)) return false;
  const Vec3 x = closest_point_on_triangle(q->p, q->scene->local_vertex(t, 0), q->scene->local_vertex(t, 1),
                                           q->scene->local_vertex(t, 2));
  const double d2 = (x - q->p).squaredNorm();
  if (d2 > q->best2) return false;
  q->best2 = d2;
  q->found = true;
  q->triangle = t;
  q->closest = x;
  // Shrink the search, with a margin for the float bounds of the BVH.
  args->query->radius = std::min(args->query->radius, static_cast<float>(std::sqrt(d2) * (1 + 1e-6) + 1e-30));
  return true;
}

/// The nearest triangle, the lowest index at equal distances.
bool nearest_lowest(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<NearestQuery*>(args->userPtr);
  const std::uint32_t t = args->primID;
  const Vec3 x = closest_point_on_triangle(q->p, q->scene->local_vertex(t, 0), q->scene->local_vertex(t, 1),
                                           q->scene->local_vertex(t, 2));
  const double d2 = (x - q->p).squaredNorm();
  if (d2 > q->best2 || (q->found && d2 == q->best2 && t > q->triangle)) return false;
  q->best2 = d2;
  q->found = true;
  q->triangle = t;
  args->query->radius = std::min(args->query->radius, static_cast<float>(std::sqrt(d2) * (1 + 1e-6) + 1e-30));
  return true;
}

/// Any triangle within the query's radius: the first found ends the search.
bool any_triangle(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<NearestQuery*>(args->userPtr);
  if (q->found) return false;
  const std::uint32_t t = args->primID;
  if (q->skip(t)) return false;
  const Vec3 x = closest_point_on_triangle(q->p, q->scene->local_vertex(t, 0), q->scene->local_vertex(t, 1),
                                           q->scene->local_vertex(t, 2));
  if ((x - q->p).squaredNorm() > q->best2) return false;
  q->found = true;
  q->triangle = t;
  args->query->radius = 0;
  return true;
}

/// Every candidate triangle (the BVH's float bounds within reach of the query sphere).
bool collect_triangle(RTCPointQueryFunctionArguments* args) {
  static_cast<std::vector<std::uint32_t>*>(args->userPtr)->push_back(args->primID);
  return false;
}

/// Embree's point query around p (local coordinates) within radius, calling back per
/// triangle in reach with query_data as its user pointer.
void point_query(RTCScene scene, const Vec3& p, double radius, RTCPointQueryFunction callback, void* query_data) {
  RTCPointQuery query;
  query.x = static_cast<float>(p[0]);
  query.y = static_cast<float>(p[1]);
  query.z = static_cast<float>(p[2]);
  query.time = 0.f;
  query.radius = static_cast<float>(radius) * (1 + 1e-6f);
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(scene, &query, &ctx, callback, query_data);
}

}  // namespace

Vec3 closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Regions of the triangle's plane by barycentric signs: the three vertex regions, the
  // three edge regions, then the face itself.
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double sum = va + vb + vc;
  if (!(sum > 0)) return a;  // a degenerate triangle: any vertex is as near as the rest
  return a + ab * (vb / sum) + ac * (vc / sum);
}

Scene::Scene(const TriangleMesh& mesh, const Vec3& centre) : mesh_(mesh), centre_(centre), impl_(new Impl) {
  impl_->device = rtcNewDevice("threads=0");
  if (!impl_->device) throw SceneError("Embree: cannot create a device (error " +
                                       std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  rtcSetDeviceErrorFunction(impl_->device, on_error, &impl_->error);
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION | RTC_SCENE_FLAG_COMPACT);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  const std::size_t nv = mesh.vertex_count(), nt = mesh.triangle_count();
  auto* v = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
  // The indices are the mesh's own (the scene keeps a reference to it): shared, not
  // copied (16 MB on 1.3M triangles).
  static_assert(sizeof(unsigned) == sizeof(std::uint32_t));
  rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, mesh.tri.data(), 0,
                             3 * sizeof(unsigned), nt);
  impl_->check("allocating buffers");
  if (!v) throw SceneError("Embree: cannot allocate geometry buffers");
  // The vertices as floats, and their bounds (minima and maxima: the same in any order).
  tbb::combinable<std::pair<Vec3, Vec3>> bounds([&] { return std::pair<Vec3, Vec3>(impl_->lo, impl_->hi); });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nv), [&](const tbb::blocked_range<std::size_t>& r) {
    auto& [lo, hi] = bounds.local();
    for (std::size_t i = r.begin(); i < r.end(); ++i)
      for (int a = 0; a < 3; ++a) {
        const double x = mesh.xyz[3 * i + a] - centre[a];
        v[3 * i + a] = static_cast<float>(x);
        lo[a] = std::min(lo[a], x);
        hi[a] = std::max(hi[a], x);
      }
  });
  bounds.combine_each([&](const std::pair<Vec3, Vec3>& b) {
    impl_->lo = impl_->lo.cwiseMin(b.first);
    impl_->hi = impl_->hi.cwiseMax(b.second);
  });
  rtcCommitGeometry(geom);
  rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(impl_->scene);
  impl_->check("building the BVH");

  impl_->normals.resize(nt);
  tbb::parallel_for(std::size_t(0), nt, [&](std::size_t i) {
    const Vec3 a = local_vertex(static_cast<std::uint32_t>(i), 0);
    const Vec3 n = (local_vertex(static_cast<std::uint32_t>(i), 1) - a).cross(local_vertex(static_cast<std::uint32_t>(i), 2) - a);
    const double len = n.norm();
    impl_->normals[i] = len > 0 ? Vec3(n / len) : Vec3::Zero();
  });
}

Scene::~Scene() = default;

Vec3 Scene::normal(std::uint32_t tri) const { return impl_->normals[tri]; }

namespace {

RTCRayHit ray_of(const Vec3& origin, const Vec3& dir, double t0, double t1) {
  RTCRayHit rh{};
  rh.ray.org_x = static_cast<float>(origin[0]);
  rh.ray.org_y = static_cast<float>(origin[1]);
  rh.ray.org_z = static_cast<float>(origin[2]);
  rh.ray.dir_x = static_cast<float>(dir[0]);
  rh.ray.dir_y = static_cast<float>(dir[1]);
  rh.ray.dir_z = static_cast<float>(dir[2]);
  rh.ray.tnear = static_cast<float>(t0);
  rh.ray.tfar = static_cast<float>(t1);
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.flags = 0;
  rh.ray.time = 0.f;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

}  // namespace

void Scene::line_hits(int axis, const Vec3& o, double length, std::vector<RawHit>& hits) const {
  RayContext rc;
  rtcInitIntersectContext(&rc.ctx);
  rc.ctx.filter = record_hit;
  rc.hits = &hits;
  RTCRayHit rh = ray_of(o, Vec3::Unit(axis), 0, length);
  rtcIntersect1(impl_->scene, &rc.ctx, &rh);
}

void Scene::segment_hits(const Vec3& from, const Vec3& to, double t0, double t1, std::vector<RawHit>& hits) const {
  RayContext rc;
  rtcInitIntersectContext(&rc.ctx);
  rc.ctx.filter = record_hit;
  rc.hits = &hits;
  RTCRayHit rh = ray_of(from, to - from, t0, t1);
  rtcIntersect1(impl_->scene, &rc.ctx, &rh);
}

bool Scene::first_hit(const Vec3& origin, const Vec3& dir, RawHit& hit) const {
  RTCIntersectContext ctx;  // no filter: Embree's nearest hit
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh = ray_of(origin, dir, 0, std::numeric_limits<float>::infinity());
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  hit = {rh.ray.tfar, rh.hit.primID};
  return true;
}

double Scene::distance_within(const Vec3& p, double radius) const {
  NearestQuery q{this, p, radius * radius};
  point_query(impl_->scene, p, radius, nearest_triangle, &q);
  return q.found ? std::sqrt(q.best2) : std::numeric_limits<double>::infinity();
}

bool Scene::closest_within(const Vec3& p, double radius, Vec3& closest) const {
  NearestQuery q{this, p, radius * radius};
  point_query(impl_->scene, p, radius, nearest_triangle, &q);
  if (q.found) closest = q.closest;
  return q.found;
}

bool Scene::onto_offset(const Vec3& p, double distance, double radius, Vec3& on) const {
  Vec3 closest;
  if (!closest_within(p, radius, closest)) return false;
  const Vec3 out = p - closest;
  const double n = out.norm();
  if (!(n > 1e-12 * distance)) return false;  // on the input: no way out
  on = closest + out * (distance / n);
  return true;
}

std::uint32_t Scene::nearest_index(const Vec3& p, double radius) const {
  NearestQuery q{this, p, radius * radius};
  point_query(impl_->scene, p, radius, nearest_lowest, &q);
  return q.found ? q.triangle : none;
}

double Scene::distance_facing(const Vec3& p, double radius, const Vec3& normal) const {
  NearestQuery q{this, p, radius * radius};
  q.facing = &normal;
  point_query(impl_->scene, p, radius, nearest_triangle, &q);
  return q.found ? std::sqrt(q.best2) : std::numeric_limits<double>::infinity();
}

bool Scene::any_facing_within(const Vec3& p, double radius, const Vec3& normal, std::uint32_t* triangle) const {
  NearestQuery q{this, p, radius * radius};
  q.facing = &normal;
  point_query(impl_->scene, p, radius, any_triangle, &q);
  if (q.found && triangle) *triangle = q.triangle;
  return q.found;
}

bool Scene::any_within(const Vec3& p, double radius, std::uint32_t* triangle) const {
  NearestQuery q{this, p, radius * radius};
  point_query(impl_->scene, p, radius, any_triangle, &q);
  if (q.found && triangle) *triangle = q.triangle;
  return q.found;
}

void Scene::triangles_near(const Vec3& p, double radius, std::vector<std::uint32_t>& out) const {
  point_query(impl_->scene, p, radius * (1 + 1e-5) + 1e-7 * radius, collect_triangle, &out);
}

namespace {

struct BoxQuery {
  const Scene* scene;
  Vec3 lo, hi;
  std::vector<std::uint32_t>* out;
};

bool collect_in_box(RTCPointQueryFunctionArguments* args) {
  const auto* q = static_cast<const BoxQuery*>(args->userPtr);
  const std::uint32_t t = args->primID;
  const Vec3 a = q->scene->local_vertex(t, 0), b = q->scene->local_vertex(t, 1), c = q->scene->local_vertex(t, 2);
  for (int k = 0; k < 3; ++k)
    if (std::max({a[k], b[k], c[k]}) < q->lo[k] || std::min({a[k], b[k], c[k]}) > q->hi[k]) return false;
  q->out->push_back(t);
  return false;
}

}  // namespace

void Scene::triangles_in_box(const Vec3& lo, const Vec3& hi, std::vector<std::uint32_t>& out) const {
  if ((lo.array() <= impl_->lo.array()).all() && (hi.array() >= impl_->hi.array()).all()) {
    // Every triangle lies in the box (the root of an octree): all of them, in order,
    // without walking the BVH.
    const std::size_t at = out.size();
    out.resize(at + mesh_.triangle_count());
    std::iota(out.begin() + static_cast<std::ptrdiff_t>(at), out.end(), std::uint32_t(0));
    return;
  }
  BoxQuery q{this, lo, hi, &out};
  const double radius = 0.5 * (hi - lo).norm();
  point_query(impl_->scene, 0.5 * (lo + hi), radius * (1 + 1e-5) + 1e-7 * radius, collect_in_box, &q);
}

}  // namespace octomesh
