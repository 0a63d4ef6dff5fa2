// The report page: plain HTML and CSS, charts as inline SVG, images as data URIs, so the
// one file opens from disk without a network.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "octomesh/report.h"

namespace octomesh::report {
namespace {

using Json = nlohmann::ordered_json;

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string num(double v, const char* f = "%.4g") {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string text_of(const Json& v) {
  if (v.is_null()) return "&ndash;";
  if (v.is_boolean()) return v.get<bool>() ? "yes" : "no";
  if (v.is_number_integer() || v.is_number_unsigned()) return v.dump();
  if (v.is_number()) return num(v.get<double>());
  if (v.is_string()) return esc(v.get<std::string>());
  return esc(v.dump());
}

/// A vertical bar chart: one bar per value, x labels under some bars.
std::string bar_chart(const std::string& title, const std::vector<double>& raw, const std::vector<std::string>& labels,
                      const std::string& x_label, const std::string& y_label, const char* colour, bool log_scale = false) {
  const int w = 560, h = 240, left = 64, right = 12, top = 28, bottom = 44;
  // On a log scale bars show log10(1 + count), so single samples in the tail stay visible.
  std::vector<double> values = raw;
  if (log_scale)
    for (double& v : values) v = std::log10(1 + v);
  const double vmax = values.empty() ? 1 : std::max(1e-300, *std::max_element(values.begin(), values.end()));
  const double bw = values.empty() ? 0 : static_cast<double>(w - left - right) / static_cast<double>(values.size());
  std::string s = "<svg class=\"chart\" viewBox=\"0 0 " + std::to_string(w) + " " + std::to_string(h) +
                  "\" role=\"img\" aria-label=\"" + esc(title) + "\">";
  s += "<text x=\"" + std::to_string(left) + "\" y=\"16\" class=\"title\">" + esc(title) + "</text>";
  const int y0 = h - bottom, ph = h - top - bottom;
  s += "<line x1=\"" + std::to_string(left) + "\" y1=\"" + std::to_string(y0) + "\" x2=\"" + std::to_string(w - right) +
       "\" y2=\"" + std::to_string(y0) + "\" class=\"axis\"/>";
  s += "<line x1=\"" + std::to_string(left) + "\" y1=\"" + std::to_string(top) + "\" x2=\"" + std::to_string(left) +
       "\" y2=\"" + std::to_string(y0) + "\" class=\"axis\"/>";
  for (int k = 0; k <= 2; ++k) {
    const double v = log_scale ? std::pow(10.0, vmax * k / 2) - 1 : vmax * k / 2;
    const double y = y0 - ph * k / 2.0;
    s += "<text x=\"" + std::to_string(left - 4) + "\" y=\"" + num(y + 4, "%.1f") + "\" class=\"tick\" text-anchor=\"end\">" +
         num(v, "%.3g") + "</text>";
    if (k) s += "<line x1=\"" + std::to_string(left) + "\" y1=\"" + num(y, "%.1f") + "\" x2=\"" + std::to_string(w - right) +
                "\" y2=\"" + num(y, "%.1f") + "\" class=\"grid\"/>";
  }
  const std::size_t every = std::max<std::size_t>(1, (labels.size() + 8) / 9);
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double bh = ph * values[i] / vmax;
    const double x = left + bw * static_cast<double>(i);
    s += "<rect x=\"" + num(x + 0.5, "%.2f") + "\" y=\"" + num(y0 - bh, "%.2f") + "\" width=\"" +
         num(std::max(0.5, bw - 1), "%.2f") + "\" height=\"" + num(bh, "%.2f") + "\" fill=\"" + colour + "\"><title>" +
         (i < labels.size() ? esc(labels[i]) + ": " : "") + num(raw[i], "%.6g") + "</title></rect>";
    if (i < labels.size() && i % every == 0)
      s += "<text x=\"" + num(x + bw / 2, "%.1f") + "\" y=\"" + std::to_string(y0 + 14) +
           "\" class=\"tick\" text-anchor=\"middle\">" + esc(labels[i]) + "</text>";
  }
  s += "<text x=\"" + std::to_string((left + w - right) / 2) + "\" y=\"" + std::to_string(h - 8) +
       "\" class=\"label\" text-anchor=\"middle\">" + esc(x_label) + "</text>";
  s += "<text transform=\"translate(12 " + std::to_string(top + ph / 2) + ") rotate(-90)\" class=\"label\" "
       "text-anchor=\"middle\">" + esc(y_label) + "</text>";
  return s + "</svg>";
}

/// Horizontal bars with labels and values (stage times).
std::string hbar_chart(const std::string& title, const std::vector<std::pair<std::string, double>>& rows,
                       const std::string& unit) {
  const int w = 560, row = 22, left = 90, top = 28;
  const int h = top + row * static_cast<int>(rows.size()) + 8;
  double vmax = 1e-300;
  for (const auto& r : rows) vmax = std::max(vmax, r.second);
  std::string s = "<svg class=\"chart\" viewBox=\"0 0 " + std::to_string(w) + " " + std::to_string(h) +
                  "\" role=\"img\" aria-label=\"" + esc(title) + "\">";
  s += "<text x=\"8\" y=\"16\" class=\"title\">" + esc(title) + "</text>";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const int y = top + row * static_cast<int>(i);
    const double bw = (w - left - 110) * rows[i].second / vmax;
    s += "<text x=\"" + std::to_string(left - 6) + "\" y=\"" + std::to_string(y + 15) + "\" class=\"tick\" text-anchor=\"end\">" +
         esc(rows[i].first) + "</text>";
    s += "<rect x=\"" + std::to_string(left) + "\" y=\"" + std::to_string(y + 3) + "\" width=\"" + num(bw, "%.2f") +
         "\" height=\"16\" fill=\"#4a78b5\"/>";
    s += "<text x=\"" + num(left + bw + 6, "%.1f") + "\" y=\"" + std::to_string(y + 15) + "\" class=\"tick\">" +
         num(rows[i].second, "%.3g") + " " + esc(unit) + "</text>";
  }
  return s + "</svg>";
}

std::string legend(double max, const std::string& unit) {
  std::string s = "<svg class=\"legend\" viewBox=\"0 0 480 46\" role=\"img\" aria-label=\"colour scale\"><defs>"
                  "<linearGradient id=\"ramp\">";
  for (int k = 0; k <= 8; ++k) {
    const auto c = ramp(k / 8.0);
    char col[16];
    std::snprintf(col, sizeof col, "#%02x%02x%02x", c[0], c[1], c[2]);
    s += "<stop offset=\"" + num(k / 8.0, "%.3f") + "\" stop-color=\"" + col + "\"/>";
  }
  s += "</linearGradient></defs><rect x=\"10\" y=\"6\" width=\"320\" height=\"14\" fill=\"url(#ramp)\"/>"
       "<rect x=\"336\" y=\"6\" width=\"24\" height=\"14\" fill=\"#d6202c\"/>";
  for (int k = 0; k <= 4; ++k)
    s += "<text x=\"" + std::to_string(10 + 80 * k) + "\" y=\"36\" class=\"tick\" text-anchor=\"middle\">" +
         num(max * k / 4, "%.3g") + "</text>";
  s += "<text x=\"348\" y=\"36\" class=\"tick\" text-anchor=\"middle\">more</text>"
       "<text x=\"380\" y=\"17\" class=\"tick\">" + esc(unit) + "</text></svg>";
  return s;
}

const char* style = R"(
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#1d2330;background:#f4f6f9}
header{background:#1d2b44;color:#fff;padding:18px 28px}header h1{margin:0;font-size:21px}header p{margin:4px 0 0;color:#c5d0e2}
main{padding:8px 28px 40px;max-width:1220px}section{background:#fff;border-radius:8px;margin:18px 0;padding:14px 18px;
box-shadow:0 1px 3px rgba(0,0,0,.12)}h2{font-size:16px;margin:2px 0 10px}
.badges span{display:inline-block;margin:3px 6px 3px 0;padding:4px 10px;border-radius:14px;font-weight:600;font-size:13px}
.pass{background:#d8f1dc;color:#17612a}.fail{background:#fbd9d7;color:#9b1c14}.warn{background:#fdf0c8;color:#7a5a00}
.neutral{background:#eef1f5;color:#2a3344}
table{border-collapse:collapse;width:100%}td,th{padding:4px 8px;border-bottom:1px solid #e6e9ef;text-align:left;vertical-align:top}
th{font-weight:600;color:#4b5567;font-size:12px;text-transform:uppercase;letter-spacing:.03em}
td.v{font-variant-numeric:tabular-nums;white-space:nowrap}tr.pass td:first-child{border-left:4px solid #2e9e4a}
tr.fail td:first-child{border-left:4px solid #d0342c}tr.warn td:first-child{border-left:4px solid #d6a300}
.cols{display:grid;grid-template-columns:repeat(auto-fit,minmax(460px,1fr));gap:14px}
.views{display:grid;grid-template-columns:repeat(3,1fr);gap:10px}.views figure{margin:0;text-align:center}
.views img{width:100%;max-width:420px;border:1px solid #e1e5eb;border-radius:4px;image-rendering:auto}
figcaption{font-size:12px;color:#5a6475}svg.chart{width:100%;max-width:560px;height:auto}svg.legend{width:480px;max-width:100%}
svg text{font:11px system-ui,sans-serif;fill:#3b4455}svg text.title{font-weight:600;font-size:12px}
svg text.label{fill:#5a6475}.axis{stroke:#7a8495}.grid{stroke:#e3e7ee}
)";

struct Row {
  std::string name, value, status;  // status: pass, fail, warn or empty
};

std::string table(const std::vector<Row>& rows, const char* head1, const char* head2) {
  std::string s = "<table><tr><th>" + std::string(head1) + "</th><th>" + head2 + "</th></tr>";
  for (const Row& r : rows)
    s += "<tr" + (r.status.empty() ? std::string() : " class=\"" + r.status + "\"") + "><td>" + r.name +
         "</td><td class=\"v\">" + r.value + "</td></tr>";
  return s + "</table>";
}

std::string length_text(const Json& v) {
  if (!v.is_object()) return "&ndash;";
  std::string s = num(v["absolute"].get<double>());
  if (!v["cells"].is_null()) s += " &middot; " + num(v["cells"].get<double>(), "%.3f") + " cells";
  s += " &middot; " + num(100 * v["relative"].get<double>(), "%.3g") + "% of diagonal";
  return s;
}

std::string figures(const std::vector<Figure>& figs) {
  std::string s = "<div class=\"views\">";
  for (const Figure& f : figs)
    s += "<figure><img alt=\"" + esc(f.caption) + "\" src=\"data:image/png;base64," + base64(f.png) + "\"><figcaption>" +
         esc(f.caption) + "</figcaption></figure>";
  return s + "</div>";
}

}  // namespace

std::string html_page(const Json& data, const std::vector<Figure>& input_views, const std::vector<Figure>& output_views,
                      const std::vector<Figure>& source_views) {
  const Json& check = data.contains("check") ? data["check"] : Json::object();
  const Json& mesh = check.contains("mesh") ? check["mesh"] : Json::object();
  const Json& dist = check.contains("distance") ? check["distance"] : Json::object();
  const Json& stats = data.contains("stats") ? data["stats"] : Json::object();
  std::string title = data.value("title", std::string("octomesh report"));

  // Which metrics a requirement names, and whether it held.
  std::map<std::string, bool> required;
  if (check.contains("requirements"))
    for (const Json& r : check["requirements"]) {
      std::string name = r["requirement"].get<std::string>();
      name = name.substr(0, name.find_first_of("<>="));
      for (const char* sfx : {"_cells", "_rel"})
        if (name.size() > std::string(sfx).size() && name.ends_with(sfx)) name.resize(name.size() - std::string(sfx).size());
      required[name] = required.count(name) ? required[name] && r["passed"].get<bool>() : r["passed"].get<bool>();
    }
  auto status = [&](const std::string& metric, const std::string& natural) {
    if (required.count(metric)) return std::string(required[metric] ? "pass" : "fail");
    return natural;
  };
  auto flag = [&](const char* key) { return mesh.contains(key) && mesh[key].is_boolean() && mesh[key].get<bool>(); };
  auto count = [&](const char* key) {
    return mesh.contains(key) && mesh[key].is_number() ? mesh[key].get<double>() : -1.0;
  };

  std::string page = "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + esc(title) +
                     "</title><meta name=\"viewport\" content=\"width=device-width,initial-scale=1\"><style>" + style +
                     "</style></head><body><header><h1>" + esc(title) + "</h1><p>" +
                     esc(data.value("subtitle", std::string())) + "</p></header><main>";

  // Verdicts at a glance.
  page += "<section><h2>Verdict</h2><div class=\"badges\">";
  auto badge = [&](bool good, const std::string& text) {
    page += "<span class=\"" + std::string(good ? "pass" : "fail") + "\">" + esc(text) + "</span>";
  };
  if (!mesh.empty()) {
    badge(flag("closed"), flag("closed") ? "closed" : "open: " + mesh["boundary_edges"].dump() + " boundary edges");
    badge(flag("manifold"), flag("manifold") ? "2-manifold" : "not 2-manifold");
    badge(flag("oriented"), flag("oriented") ? "consistently oriented" : "not consistently oriented");
    if (mesh["self_intersecting_pairs"].is_null())
      page += "<span class=\"neutral\">self-intersections not checked</span>";
    else
      badge(count("self_intersecting_pairs") == 0,
            count("self_intersecting_pairs") == 0 ? "no self-intersections"
                                                  : mesh["self_intersecting_pairs"].dump() + " self-intersecting pairs");
  }
  if (check.contains("requirements"))
    for (const Json& r : check["requirements"])
      badge(r["passed"].get<bool>(), "require " + r["requirement"].get<std::string>() + (r["passed"].get<bool>() ? "" : ": failed"));
  page += "</div></section>";

  // Settings and metrics side by side.
  std::vector<Row> settings;
  if (data.contains("settings"))
    for (const auto& [k, v] : data["settings"].items()) settings.push_back({esc(k), text_of(v), ""});
  std::vector<Row> metrics;
  if (!mesh.empty()) {
    metrics.push_back({"vertices", text_of(mesh["vertices"]), ""});
    metrics.push_back({"triangles", text_of(mesh["triangles"]), status("triangles", "")});
    metrics.push_back({"connected components", text_of(mesh["components"]), status("components", "")});
    metrics.push_back({"Euler characteristic", text_of(mesh["euler"]), status("euler", "")});
    metrics.push_back({"genus", text_of(mesh["genus"]), status("genus", "")});
    metrics.push_back({"boundary edges", text_of(mesh["boundary_edges"]), status("closed", count("boundary_edges") == 0 ? "pass" : "fail")});
    metrics.push_back({"non-manifold edges", text_of(mesh["nonmanifold_edges"]), status("manifold", count("nonmanifold_edges") == 0 ? "pass" : "fail")});
    metrics.push_back({"non-manifold vertices", text_of(mesh["nonmanifold_vertices"]), status("manifold", count("nonmanifold_vertices") == 0 ? "pass" : "fail")});
    metrics.push_back({"misoriented edges", text_of(mesh["misoriented_edges"]), status("oriented", count("misoriented_edges") == 0 ? "pass" : "fail")});
    metrics.push_back({"orientable", text_of(mesh["orientable"]), status("orientable", flag("orientable") ? "pass" : "fail")});
    metrics.push_back({"self-intersecting pairs", text_of(mesh["self_intersecting_pairs"]),
                       status("no-self-intersections", count("self_intersecting_pairs") == 0 ? "pass" : count("self_intersecting_pairs") < 0 ? "" : "fail")});
    metrics.push_back({"degenerate faces", text_of(mesh["degenerate_faces"]), status("no-degenerate-faces", count("degenerate_faces") == 0 ? "pass" : "warn")});
    metrics.push_back({"duplicate faces", text_of(mesh["duplicate_faces"]), count("duplicate_faces") == 0 ? "pass" : "warn"});
    const Json& a = mesh["angles"];
    metrics.push_back({"triangle angles (min / mean / max)",
                       num(a["min"].get<double>(), "%.2f") + "&deg; / " + num(a["mean"].get<double>(), "%.2f") + "&deg; / " +
                           num(a["max"].get<double>(), "%.2f") + "&deg;",
                       status("min_angle", "")});
  }
  if (!dist.empty()) {
    metrics.push_back({"Hausdorff distance (symmetric)", length_text(dist["hausdorff"]), status("hausdorff", "")});
    // Where each one-sided maximum is (reports written before it was measured have none).
    auto at = [&](const char* key) {
      if (!dist.contains(key) || !dist[key].is_array() || dist[key].size() != 3) return std::string();
      return " &middot; at " + num(dist[key][0].get<double>()) + " " + num(dist[key][1].get<double>()) + " " +
             num(dist[key][2].get<double>());
    };
    metrics.push_back({"&nbsp;&nbsp;output &rarr; input", length_text(dist["mesh_to_ref"]) + at("mesh_to_ref_at"),
                       status("mesh_to_ref", "")});
    metrics.push_back({"&nbsp;&nbsp;input &rarr; output", length_text(dist["ref_to_mesh"]) + at("ref_to_mesh_at"),
                       status("ref_to_mesh", "")});
    metrics.push_back({"mean distance", length_text(dist["mean"]), status("mean", "")});
    metrics.push_back({"feature error, mean (" + dist["feature"]["sharp_edges"].dump() + " sharp edges)",
                       length_text(dist["feature"]["mean"]), status("feature_mean", "")});
    metrics.push_back({"feature error, max", length_text(dist["feature"]["max"]), status("feature_max", "")});
    metrics.push_back({"normal error, mean / 95th percentile",
                       num(dist["normal"]["mean_degrees"].get<double>(), "%.2f") + "&deg; / " +
                           num(dist["normal"]["p95_degrees"].get<double>(), "%.2f") + "&deg;",
                       status("normal_mean", status("normal_p95", ""))});
    metrics.push_back({"distance sample spacing (accuracy)", num(dist["accuracy"].get<double>()), ""});
    if (dist.contains("against")) metrics.push_back({"distances measured against", esc(dist["against"].get<std::string>()), ""});
  }
  page += "<div class=\"cols\"><section><h2>Settings</h2>" + table(settings, "setting", "value") +
          "</section><section><h2>Metrics</h2>" + table(metrics, "metric", "value") + "</section></div>";

  // What the run changed about the input, and what the output could not keep: open sheets
  // left out, holes patched, faces flipped, the offset meshed instead, places of the input
  // farther than the lost distance from the output.
  {
    std::vector<Row> rows;
    const Json& in = stats.contains("input") ? stats["input"] : Json::object();
    auto at = [](const Json& j, const char* key) -> const Json& {
      static const Json none;
      return j.is_object() && j.contains(key) ? j[key] : none;
    };
    auto number = [&](const Json& j, const char* key) { return at(j, key).is_number() ? at(j, key).get<double>() : 0.0; };
    const Json& orient = at(in, "orientation");
    if (number(orient, "faces_flipped") > 0)
      rows.push_back({"faces flipped to agree with their neighbours", text_of(orient["faces_flipped"]), "warn"});
    const Json& holes = at(in, "holes");
    // The loops of boundary edges: holes, the slits of dropped zero-area faces (closed as
    // they are) and the loops of open sheets (no hole of a solid).
    const double sheet_loops = number(at(holes, "unfilled"), "sheets"), slits = number(holes, "slits");
    const double hole_loops = number(holes, "loops") - sheet_loops - slits;
    if (hole_loops > 0)
      rows.push_back({"holes patched (loops of boundary edges, not counting slits and open sheets)",
                      text_of(holes["filled"]) + " of " + num(hole_loops, "%.0f") + ", " +
                          text_of(holes["added_triangles"]) + " triangles added",
                      number(holes, "filled") < hole_loops ? "warn" : ""});
    if (sheet_loops > 0 || slits > 0)
      rows.push_back({"loops left as they are", num(sheet_loops, "%.0f") + " of open sheets, " + num(slits, "%.0f") +
                                                    " slits (of zero area)",
                      ""});
    const Json& sheets = at(holes, "sheets_left_out");
    if (number(sheets, "parts") > 0)
      rows.push_back({"open sheets left out (they bound no solid)",
                      text_of(sheets["parts"]) + " parts, " + text_of(sheets["triangles"]) + " triangles, " +
                          num(100 * number(sheets, "area_fraction"), "%.3g") + "% of the input's area",
                      "fail"});
    const Json& offset = at(stats, "offset");
    if (offset.is_object()) {
      const bool inward = at(offset, "inward").is_boolean() && offset["inward"].get<bool>();
      rows.push_back({inward ? "meshed: the inner offset, at distance" : "meshed: the outer offset, at distance",
                      num(number(offset, "distance")) + " (" + num(number(offset, "distance_cells"), "%.3g") + " cells)",
                      ""});
      if (number(offset, "cavities_filled") > 0)
        rows.push_back({"inward-facing components dropped (cavities of the offset)", text_of(offset["cavities_filled"]), ""});
    }
    const Json& coverage = at(stats, "coverage");
    if (coverage.is_object()) {
      const double lost = number(coverage, "lost_places");
      rows.push_back({"places of the input farther than " + num(number(coverage, "lost_distance_cells"), "%.3g") +
                          " cells from the output",
                      lost > 0 ? text_of(coverage["lost_places"]) + " (up to " +
                                     num(number(coverage, "max_distance_cells"), "%.3g") + " cells)"
                               : std::string("none"),
                      lost > 0 ? "fail" : "pass"});
    }
    if (!rows.empty())
      page += "<section><h2>Kept and lost</h2><p>What the run changed about the input, and what the output could not "
              "keep (stats: input.orientation, input.holes, offset, coverage).</p>" +
              table(rows, "what", "") + "</section>";
  }

  // Images.
  if (!input_views.empty() || !output_views.empty()) {
    page += "<section><h2>Input and output</h2>";
    if (!input_views.empty()) page += "<p>Input, shaded (magenta: the back of a face, where a surface is inside out).</p>" + figures(input_views);
    if (!output_views.empty()) {
      page += "<p>Output, coloured by the distance of every visible point to the input.</p>" + figures(output_views);
      if (data.contains("colour_scale"))
        page += legend(data["colour_scale"]["max"].get<double>(), data["colour_scale"]["unit"].get<std::string>());
    }
    if (!source_views.empty())
      page += "<p>Output, coloured by the B-rep face each triangle came from (grey: none; stats: sources).</p>" +
              figures(source_views);
    page += "</section>";
  }

  // Charts.
  std::string charts;
  if (dist.contains("histogram") && dist["histogram"].contains("mesh_to_ref")) {
    const Json& h = dist["histogram"];
    const double max = h["max"].get<double>();
    const double unit = dist["cell"].is_null() ? 1.0 : dist["cell"].get<double>();
    const std::string unit_name = dist["cell"].is_null() ? "model units" : "finest cells";
    std::vector<double> v;
    std::vector<std::string> labels;
    const auto& bins = h["mesh_to_ref"];
    for (std::size_t i = 0; i < bins.size(); ++i) {
      v.push_back(bins[i].get<double>());
      labels.push_back(num(max * static_cast<double>(i) / static_cast<double>(bins.size()) / unit, "%.2g"));
    }
    charts += "<section>" + bar_chart("Distance of output samples to the input", v, labels, "distance (" + unit_name + ")",
                                      "samples (log scale)", "#3b8f8c", true) + "</section>";
  }
  if (mesh.contains("angles")) {
    const Json& a = mesh["angles"];
    const double bin = a["bin_degrees"].get<double>();
    for (const auto& [key, name] : {std::pair<const char*, const char*>{"histogram", "Triangle angles"},
                                    {"min_angle_histogram", "Smallest angle of each triangle"}}) {
      std::vector<double> v;
      std::vector<std::string> labels;
      for (std::size_t i = 0; i < a[key].size(); ++i) {
        v.push_back(a[key][i].get<double>());
        labels.push_back(num(bin * static_cast<double>(i), "%.0f"));
      }
      charts += "<section>" + bar_chart(name, v, labels, "degrees", "count", "#6a5fb0") + "</section>";
    }
  }
  if (stats.contains("seconds")) {
    std::vector<std::pair<std::string, double>> rows, memory;
    for (const auto& [k, v] : stats["seconds"].items())
      if (k != "total") rows.push_back({k, v.get<double>()});
    charts += "<section>" + hbar_chart("Time per stage (total " + num(stats["seconds"]["total"].get<double>(), "%.3g") + " s)",
                                       rows, "s");
    if (stats.contains("peak_memory_mb_after")) {
      for (const auto& [k, v] : stats["peak_memory_mb_after"].items()) memory.push_back({k, v.get<double>()});
      charts += hbar_chart("Peak memory after each stage", memory, "MB");
    }
    charts += "</section>";
  }
  if (stats.contains("octree") && stats["octree"].contains("leaves_per_level")) {
    std::vector<double> v;
    std::vector<std::string> labels;
    const auto& l = stats["octree"]["leaves_per_level"];
    for (std::size_t i = 0; i < l.size(); ++i) {
      v.push_back(l[i].get<double>());
      labels.push_back(std::to_string(i));
    }
    charts += "<section>" + bar_chart("Octree leaves per level", v, labels, "level (0: root)", "leaves", "#4a78b5") +
              "</section>";
  }
  if (!charts.empty()) page += "<div class=\"cols\">" + charts + "</div>";
  page += "<section><h2>Numbers</h2><p>Every figure on this page is in the JSON file written beside it.</p></section>";
  return page + "</main></body></html>\n";
}

}  // namespace octomesh::report
