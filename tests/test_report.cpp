// report/: rendering of known scenes, PNG and base64 encoding, and the page.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "octomesh/report.h"
#include "shapes.h"

using namespace octomesh;
using report::Image;

namespace {

std::size_t covered(const Image& img) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < img.rgb.size(); i += 3)
    if (img.rgb[i] != report::background[0] || img.rgb[i + 1] != report::background[1] ||
        img.rgb[i + 2] != report::background[2])
      ++n;
  return n;
}

std::array<std::uint8_t, 3> pixel(const Image& img, int x, int y) {
  const std::size_t i = 3 * (static_cast<std::size_t>(y) * img.width + x);
  return {img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]};
}

report::RenderOptions options_for(const TriangleMesh& m) {
  report::RenderOptions o;
  o.size = 400;
  o.frame = bounds_of(m);
  o.wireframe = false;
  return o;
}

const report::View& view(const char* name) {
  for (const auto& v : report::standard_views())
    if (std::string(v.name) == name) return v;
  throw std::runtime_error(name);
}

}  // namespace

TEST(Render, CubeCoversItsProjectedArea) {
  const TriangleMesh cube = test::make_box({0, 0, 0}, {1, 1, 1});
  const auto o = options_for(cube);
  // The image spans the frame's bounding sphere, radius sqrt(3)/2, widened by 5%.
  const double front_side = 1.05;  // the frame box's projection, widened by 5%
  const double pixels = static_cast<double>(o.size) * o.size;
  // Looking along an axis the cube is a unit square; along a body diagonal a regular
  // hexagon of area sqrt(3).
  const Image front = report::render(cube, view("front"), o);
  EXPECT_NEAR(covered(front) / pixels, 1 / (front_side * front_side), 0.01);
  // Seen along a body diagonal, the hexagon's width is sqrt(2) and its height 2 sqrt(2/3);
  // the larger sets the scale.
  const double oblique_side = 1.05 * 2 * std::sqrt(2.0 / 3.0);
  const Image oblique = report::render(cube, view("oblique"), o);
  EXPECT_NEAR(covered(oblique) / pixels, std::sqrt(3.0) / (oblique_side * oblique_side), 0.01);
  // One face seen head-on, flat-shaded: a single colour.
  std::set<std::array<std::uint8_t, 3>> colours;
  for (int y = 0; y < o.size; ++y)
    for (int x = 0; x < o.size; ++x)
      if (pixel(front, x, y) != report::background) colours.insert(pixel(front, x, y));
  EXPECT_EQ(colours.size(), 1u);
  // The oblique view sees three faces, at equal angles to the view, in three shades.
  colours.clear();
  for (int y = 0; y < o.size; ++y)
    for (int x = 0; x < o.size; ++x)
      if (pixel(oblique, x, y) != report::background) colours.insert(pixel(oblique, x, y));
  EXPECT_EQ(colours.size(), 3u);
}

TEST(Render, InsideOutFacesAreMagentaAndEdgesAreDrawn) {
  TriangleMesh cube = test::make_box({0, 0, 0}, {1, 1, 1});
  auto o = options_for(cube);
  const Image outside = report::render(cube, view("front"), o);
  for (std::size_t t = 0; t < cube.triangle_count(); ++t) std::swap(cube.tri[3 * t + 1], cube.tri[3 * t + 2]);
  const Image inside = report::render(cube, view("front"), o);
  EXPECT_EQ(covered(inside), covered(outside));
  const auto c = pixel(inside, o.size / 2, o.size / 2);
  EXPECT_GT(c[0], c[1] + 50);
  EXPECT_GT(c[2], c[1] + 50);
  const auto b = pixel(outside, o.size / 2, o.size / 2);
  EXPECT_LT(b[0], b[2]);  // steel blue outside
  // With edges: the face's diagonal crosses the centre pixel's neighbourhood, darker.
  o.wireframe = true;
  const Image wire = report::render(cube, view("front"), o);
  EXPECT_EQ(covered(wire), covered(inside));
  std::size_t darker = 0;
  for (int y = 0; y < o.size; ++y)
    for (int x = 0; x < o.size; ++x)
      if (pixel(outside, x, y) != report::background && pixel(wire, x, y)[0] < pixel(outside, x, y)[0]) ++darker;
  // The face's diagonal, at least a pixel per row, and the square's outline, at most
  // about two pixels wide.
  const double square = o.size / 1.05;
  EXPECT_GT(darker, static_cast<std::size_t>(0.95 * square));
  EXPECT_LT(darker, static_cast<std::size_t>(2.5 * (4 + std::sqrt(2.0)) * square));
}

TEST(Render, ScalarColoursFollowTheRamp) {
  const TriangleMesh cube = test::make_box({0, 0, 0}, {1, 1, 1});
  auto o = options_for(cube);
  o.scalar = [](const std::array<double, 3>& p) { return p[0] < 0.5 ? 0.0 : p[0] < 0.9 ? 1.0 : 2.0; };
  o.scalar_max = 1;
  const Image img = report::render(cube, view("front"), o);
  // Looking along +y, x grows to the right. Colours are the ramp's, shaded.
  auto hue = [](std::array<std::uint8_t, 3> c) { return std::array<double, 3>{c[0] / 255.0, c[1] / 255.0, c[2] / 255.0}; };
  const auto left = hue(pixel(img, o.size / 2 - 40, o.size / 2)), mid = hue(pixel(img, o.size / 2 + 40, o.size / 2)),
             right = hue(pixel(img, o.size / 2 + 175, o.size / 2));
  const auto r0 = report::ramp(0), r1 = report::ramp(1);
  // Equal shading on the one face: ratios of channels match the ramp's.
  EXPECT_NEAR(left[2] / left[0], r0[2] / double(r0[0]), 0.05);
  EXPECT_NEAR(mid[0] / mid[1], r1[0] / double(r1[1]), 0.05);
  EXPECT_GT(right[0], 2 * right[1]);  // beyond the scale: red
}

TEST(Png, EncodesAValidImage) {
  Image img;
  img.width = 7;
  img.height = 5;
  img.rgb.assign(3 * 7 * 5, 100);
  const std::string png = report::encode_png(img);
  ASSERT_GT(png.size(), 33u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(png.substr(12, 4), "IHDR");
  auto be32 = [&](std::size_t at) {
    return (static_cast<unsigned char>(png[at]) << 24) | (static_cast<unsigned char>(png[at + 1]) << 16) |
           (static_cast<unsigned char>(png[at + 2]) << 8) | static_cast<unsigned char>(png[at + 3]);
  };
  EXPECT_EQ(be32(16), 7);
  EXPECT_EQ(be32(20), 5);
}

TEST(Png, Base64MatchesRfc4648Vectors) {
  EXPECT_EQ(report::base64(""), "");
  EXPECT_EQ(report::base64("f"), "Zg==");
  EXPECT_EQ(report::base64("fo"), "Zm8=");
  EXPECT_EQ(report::base64("foo"), "Zm9v");
  EXPECT_EQ(report::base64("foob"), "Zm9vYg==");
  EXPECT_EQ(report::base64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(report::base64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(report::base64(std::string("\xff\x00\x80", 3)), "/wCA");
}

TEST(Page, EmbedsImagesTablesAndCharts) {
  nlohmann::ordered_json data = {
      {"title", "a <test> page"},
      {"settings", {{"method", "dc"}, {"resolution", 64}}},
      {"check",
       {{"mesh",
         {{"vertices", 8}, {"triangles", 12345}, {"components", 1}, {"euler", 2}, {"genus", 0},
          {"boundary_edges", 0}, {"nonmanifold_edges", 0}, {"nonmanifold_vertices", 0}, {"misoriented_edges", 0},
          {"orientable", true}, {"oriented", true}, {"closed", true}, {"manifold", true},
          {"self_intersecting_pairs", 3}, {"degenerate_faces", 0}, {"duplicate_faces", 0},
          {"angles", {{"min", 12.5}, {"mean", 60}, {"max", 120}, {"bin_degrees", 10},
                      {"histogram", std::vector<int>(18, 2)}, {"min_angle_histogram", std::vector<int>(18, 1)}}}}},
        {"requirements", {{{"requirement", "closed"}, {"passed", true}, {"value", true}},
                          {{"requirement", "no-self-intersections"}, {"passed", false}, {"value", 3}}}}}},
      {"stats", {{"seconds", {{"read", 0.5}, {"contour", 1.5}, {"total", 2.0}}},
                 {"octree", {{"leaves_per_level", {0, 0, 8, 40}}}},
                 {"input", {{"holes", {{"loops", 5}, {"filled", 2}, {"added_triangles", 17}, {"slits", 1},
                                       {"unfilled", {{"sheets", 1}}},
                                       {"sheets_left_out", {{"parts", 4}, {"triangles", 321}, {"area_fraction", 0.25}}}}}}},
                 {"coverage", {{"lost_distance_cells", 1.0}, {"lost_places", 2}, {"max_distance_cells", 3.5}}}}}};
  const report::Figure f{"view one", report::encode_png(Image{2, 2, std::vector<std::uint8_t>(12, 50)})};
  const std::string page = report::html_page(data, {f}, {f, f});
  EXPECT_EQ(page.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(page.find("a &lt;test&gt; page"), std::string::npos);  // escaped
  std::size_t images = 0;
  for (std::size_t at = page.find("data:image/png;base64,"); at != std::string::npos;
       at = page.find("data:image/png;base64,", at + 1))
    ++images;
  EXPECT_EQ(images, 3u);
  EXPECT_NE(page.find(report::base64(f.png)), std::string::npos);
  EXPECT_NE(page.find("12345"), std::string::npos);
  EXPECT_NE(page.find("3 self-intersecting pairs"), std::string::npos);
  EXPECT_NE(page.find("require no-self-intersections: failed"), std::string::npos);
  EXPECT_NE(page.find("Octree leaves per level"), std::string::npos);
  EXPECT_NE(page.find("Time per stage"), std::string::npos);
  EXPECT_NE(page.find("Triangle angles"), std::string::npos);
  // What was left out and lost, with its numbers.
  EXPECT_NE(page.find("Kept and lost"), std::string::npos);
  EXPECT_NE(page.find("2 of 3, 17 triangles added"), std::string::npos);  // 5 loops, a slit and a sheet's
  EXPECT_NE(page.find("1 of open sheets, 1 slits (of zero area)"), std::string::npos);
  EXPECT_NE(page.find("4 parts, 321 triangles, 25% of the input's area"), std::string::npos);
  EXPECT_NE(page.find("2 (up to 3.5 cells)"), std::string::npos);
  EXPECT_EQ(page.find("meshed: the"), std::string::npos);  // no offset
  {
    nlohmann::ordered_json off = data;
    off["stats"]["offset"] = {{"distance", 0.25}, {"distance_cells", 2.0}, {"inward", true}};
    const std::string p2 = report::html_page(off, {}, {});
    EXPECT_NE(p2.find("meshed: the inner offset, at distance</td><td class=\"v\">0.25 (2 cells)"), std::string::npos);
  }
  // Nothing fetched from elsewhere: no external scripts, styles or images.
  EXPECT_EQ(page.find("http://"), std::string::npos);
  EXPECT_EQ(page.find("https://"), std::string::npos);
  EXPECT_EQ(page.find("<script"), std::string::npos);
}
