#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "octomesh/octree.h"
#include "octomesh/report.h"

namespace octomesh::report {
namespace {

using V3 = std::array<double, 3>;

V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
V3 add(const V3& a, const V3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
V3 scale(const V3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
V3 unit(const V3& a) {
  const double n = std::sqrt(dot(a, a));
  return n > 0 ? scale(a, 1 / n) : a;
}

/// Distance in pixels from p to the segment ab (2D).
double segment_distance(double px, double py, double ax, double ay, double bx, double by) {
  const double ux = bx - ax, uy = by - ay, wx = px - ax, wy = py - ay;
  const double len2 = ux * ux + uy * uy;
  const double t = len2 > 0 ? std::clamp((wx * ux + wy * uy) / len2, 0.0, 1.0) : 0.0;
  const double dx = wx - t * ux, dy = wy - t * uy;
  return std::sqrt(dx * dx + dy * dy);
}

}  // namespace

const std::vector<View>& standard_views() {
  static const std::vector<View> views = {
      {"front", {0, 1, 0}, {0, 0, 1}},
      {"side", {-1, 0, 0}, {0, 0, 1}},
      {"oblique", {-0.5773502691896258, 0.5773502691896258, -0.5773502691896258}, {0, 0, 1}},
  };
  return views;
}

std::array<std::uint8_t, 3> category_colour(std::size_t k) {
  // Hues a golden angle apart, at two saturations, so neighbouring indices differ.
  const double h = std::fmod(static_cast<double>(k) * 0.6180339887498949, 1.0) * 6;
  const double s = k % 2 ? 0.45 : 0.65, v = 0.92;
  const int sector = static_cast<int>(h) % 6;
  const double f = h - std::floor(h);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  const double rgb[6][3] = {{v, t, p}, {q, v, p}, {p, v, t}, {p, q, v}, {t, p, v}, {v, p, q}};
  return {static_cast<std::uint8_t>(255 * rgb[sector][0]), static_cast<std::uint8_t>(255 * rgb[sector][1]),
          static_cast<std::uint8_t>(255 * rgb[sector][2])};
}

std::array<std::uint8_t, 3> ramp(double t) {
  // Pale blue-grey (on the input) through cyan, green and yellow to orange (one scale
  // away); the shading stays readable on the near-zero colour most of a good mesh has.
  static const double stops[5][3] = {{186, 198, 214}, {96, 182, 222}, {92, 190, 110}, {240, 204, 64}, {232, 120, 36}};
  t = std::clamp(t, 0.0, 1.0) * 4;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  std::array<std::uint8_t, 3> c{};
  for (int k = 0; k < 3; ++k) c[k] = static_cast<std::uint8_t>(std::lround(stops[i][k] * (1 - f) + stops[i + 1][k] * f));
  return c;
}

Image render(const TriangleMesh& mesh, const View& view, const RenderOptions& options) {
  Image img;
  img.width = img.height = options.size;
  img.rgb.assign(static_cast<std::size_t>(3) * options.size * options.size, 0);
  for (std::size_t i = 0; i < img.rgb.size(); i += 3) std::copy(background.begin(), background.end(), img.rgb.begin() + i);
  if (mesh.tri.empty() || options.size <= 0) return img;

  const Bounds& b = options.frame;
  const V3 centre = {(b.lo[0] + b.hi[0]) / 2, (b.lo[1] + b.hi[1]) / 2, (b.lo[2] + b.hi[2]) / 2};
  const V3 d = unit(view.direction);
  const V3 right = unit(cross(d, view.up));
  const V3 up = cross(right, d);
  // The frame box's projection, widened by 5%, sets the scale of this view.
  double radius = 1e-300, depth = 1e-300;
  for (int c = 0; c < 8; ++c) {
    const V3 corner = {(c & 1) ? b.hi[0] : b.lo[0], (c & 2) ? b.hi[1] : b.lo[1], (c & 4) ? b.hi[2] : b.lo[2]};
    const V3 q = sub(corner, centre);
    radius = std::max({radius, std::abs(dot(q, right)), std::abs(dot(q, up))});
    depth = std::max(depth, std::abs(dot(q, d)));
  }
  radius *= 1.05;
  const V3 light = unit(add(add(scale(d, -1), scale(up, 0.5)), scale(right, -0.3)));
  const Scene scene(mesh, Vec3(centre[0], centre[1], centre[2]));  // Embree, first hits
  const int n = options.size;
  const double pixel = 2 * radius / n;
  // Edges are drawn only when the mean triangle covers enough pixels to keep the shading.
  const bool wire = options.wireframe && static_cast<double>(mesh.triangle_count()) * 40 < static_cast<double>(n) * n;

  tbb::parallel_for(tbb::blocked_range<int>(0, n), [&](const tbb::blocked_range<int>& rows) {
    for (int j = rows.begin(); j != rows.end(); ++j)
      for (int i = 0; i < n; ++i) {
        const double x = -radius + (i + 0.5) * pixel, y = radius - (j + 0.5) * pixel;
        const V3 origin = add(add(scale(right, x), scale(up, y)), scale(d, -2 * depth - radius));  // local coordinates
        RawHit h;
        if (!scene.first_hit(Vec3(origin[0], origin[1], origin[2]), Vec3(d[0], d[1], d[2]), h)) continue;
        const std::size_t tri = h.prim;
        const double t = h.t;
        V3 p[3];
        for (int c = 0; c < 3; ++c) p[c] = mesh.vertex(mesh.tri[3 * tri + c]);
        const V3 normal = unit(cross(sub(p[1], p[0]), sub(p[2], p[0])));
        const bool front = dot(normal, d) < 0;
        const double lambert = std::abs(dot(normal, light));
        const double shade = 0.25 + 0.75 * lambert;
        double colour[3] = {170, 182, 200};  // a light steel blue
        if (!front) {
          colour[0] = 196, colour[1] = 64, colour[2] = 200;  // magenta: the inside of the surface
        } else if (options.triangle_colour) {
          const auto c = options.triangle_colour(tri);
          for (int k = 0; k < 3; ++k) colour[k] = c[k];
        } else if (options.scalar) {
          const V3 hit = add(add(origin, scale(d, t)), centre);
          const double s = options.scalar(hit);
          const auto c = s > options.scalar_max ? std::array<std::uint8_t, 3>{214, 32, 44}
                                                : ramp(options.scalar_max > 0 ? s / options.scalar_max : 0);
          for (int k = 0; k < 3; ++k) colour[k] = c[k];
        }
        double f = shade;
        if (wire) {
          double sx[3], sy[3];
          for (int c = 0; c < 3; ++c) {
            const V3 q = sub(p[c], centre);
            sx[c] = (dot(q, right) + radius) / pixel;
            sy[c] = (radius - dot(q, up)) / pixel;
          }
          const double px = i + 0.5, py = j + 0.5;
          double e = std::numeric_limits<double>::infinity();
          for (int c = 0; c < 3; ++c)
            e = std::min(e, segment_distance(px, py, sx[c], sy[c], sx[(c + 1) % 3], sy[(c + 1) % 3]));
          if (e < 0.6) f *= 0.7;
        }
        std::uint8_t* out = &img.rgb[3 * (static_cast<std::size_t>(j) * n + i)];
        for (int k = 0; k < 3; ++k) out[k] = static_cast<std::uint8_t>(std::clamp(colour[k] * f, 0.0, 255.0));
      }
  });
  return img;
}

}  // namespace octomesh::report
