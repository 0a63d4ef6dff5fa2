// Quality reports a person can look at: meshes rendered with Embree, PNG images, and one
// self-contained HTML page with tables and inline SVG charts.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "octomesh/mesh.h"

namespace octomesh::report {

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  ///< row-major, top row first, 3 bytes per pixel
};

/// An orthographic view: the camera looks along `direction`, `up` points up in the image.
struct View {
  const char* name;
  std::array<double, 3> direction;
  std::array<double, 3> up;
};

/// Front (looking along +y), side (along -x) and an oblique view from above.
const std::vector<View>& standard_views();

struct RenderOptions {
  int size = 480;  ///< square image, pixels
  /// Each view frames this box's projection, so the input and the output of one view
  /// share a scale.
  Bounds frame;
  /// When set, the surface is coloured by this value at every visible point (distance to
  /// the input), from 0 to `scalar_max`; values beyond are drawn in red.
  std::function<double(const std::array<double, 3>&)> scalar;
  double scalar_max = 1;
  /// When set (instead of scalar): each triangle's own colour (the B-rep face it came from).
  std::function<std::array<std::uint8_t, 3>(std::size_t triangle)> triangle_colour;
  /// Triangle edges drawn when triangles are large enough on screen.
  bool wireframe = true;
};

inline constexpr std::array<std::uint8_t, 3> background{255, 255, 255};

/// Ray casts the mesh (Embree, first hits, TBB over rows): Lambert shading with a head
/// light; back faces in magenta, so inside-out parts show.
Image render(const TriangleMesh& mesh, const View& view, const RenderOptions& options);

/// The colour of the scalar ramp at t in [0, 1].
std::array<std::uint8_t, 3> ramp(double t);

/// A colour for category k (a face index): neighbouring indices get distinct hues.
std::array<std::uint8_t, 3> category_colour(std::size_t k);

/// PNG bytes (stb_image_write).
std::string encode_png(const Image& image);

std::string base64(const std::string& bytes);

struct Figure {
  std::string caption;
  std::string png;  ///< PNG bytes
};

/// The page: `data` holds "title", "settings" (key -> value), optionally "stats" (an
/// `octomesh mesh --stats` object), "check" (an `octomesh check` report with requirements)
/// and "colour_scale" ({"max": .., "unit": ..}); the figures are embedded as data URIs.
/// `source_views`: the output coloured by source face (CAD input).
std::string html_page(const nlohmann::ordered_json& data, const std::vector<Figure>& input_views,
                      const std::vector<Figure>& output_views, const std::vector<Figure>& source_views = {});

}  // namespace octomesh::report
