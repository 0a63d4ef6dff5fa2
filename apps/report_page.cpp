#include "report_page.h"

#include <algorithm>

#include "octomesh/io.h"
#include "octomesh/report.h"
#include "octomesh/verify.h"

namespace octomesh::app {

std::string json_path_for(const std::string& html_path) {
  std::filesystem::path p(html_path);
  if (p.extension() == ".html" || p.extension() == ".htm") return p.replace_extension(".json").string();
  return html_path + ".json";
}

void write_report(const std::string& html_path, const TriangleMesh& output, const TriangleMesh* input, Json data,
                  const ReportSettings& settings) {
  report::RenderOptions ro;
  ro.size = settings.image_size;
  ro.frame = bounds_of(input ? *input : output);
  std::vector<report::Figure> in_views, out_views;
  if (input)
    for (const report::View& v : report::standard_views())
      in_views.push_back({std::string("input, ") + v.name, report::encode_png(report::render(*input, v, ro))});

  std::unique_ptr<DistanceField> field;
  if (input) {
    field = std::make_unique<DistanceField>(*input);
    double max = settings.cell;
    std::string unit = "finest cells";
    if (!(max > 0)) {
      const Json& h = data["check"]["distance"]["hausdorff"]["absolute"];
      max = h.is_number() && h.get<double>() > 0 ? h.get<double>() : ro.frame.diagonal() / 1000;
      unit = "model units";
    }
    ro.scalar = [&f = *field](const std::array<double, 3>& p) { return f(p); };
    ro.scalar_max = max;
    data["colour_scale"] = {{"max", unit == "finest cells" ? 1.0 : max}, {"unit", unit}};
  }
  for (const report::View& v : report::standard_views())
    out_views.push_back({std::string("output, ") + v.name, report::encode_png(report::render(output, v, ro))});

  std::vector<report::Figure> source_views;
  if (settings.source_face && settings.source_face->size() == output.triangle_count()) {
    report::RenderOptions by_face = ro;
    by_face.scalar = nullptr;
    by_face.triangle_colour = [&faces = *settings.source_face](std::size_t t) {
      return faces[t] == 0xFFFFFFFFu ? std::array<std::uint8_t, 3>{150, 150, 150} : report::category_colour(faces[t]);
    };
    for (const report::View& v : report::standard_views())
      source_views.push_back(
          {std::string("output by B-rep face, ") + v.name, report::encode_png(report::render(output, v, by_face))});
  }
  const std::string page = report::html_page(data, in_views, out_views, source_views);
  write_file(json_path_for(html_path), data.dump(2) + "\n");
  write_file(html_path, page);
}

}  // namespace octomesh::app
