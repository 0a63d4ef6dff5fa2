#include "octomesh/mesher.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <map>

#include "octomesh/check.h"
#include "octomesh/verify.h"

namespace octomesh {
namespace {

/// Figures with a length: absolute, relative to the reference's diagonal, in cells.
Json length(double v, double diagonal, double cell) {
  Json j = {{"absolute", v}, {"relative", diagonal > 0 ? v / diagonal : 0.0}};
  j["cells"] = cell > 0 ? Json(v / cell) : Json(nullptr);
  return j;
}

struct Known {
  const char* pointer;
  bool verdict;
  bool reference;
  bool length;  // takes _cells and _rel suffixes
};

const std::map<std::string, Known>& known() {
  static const std::map<std::string, Known> k = {
      {"closed", {"/mesh/closed", true, false, false}},
      {"manifold", {"/mesh/manifold", true, false, false}},
      {"orientable", {"/mesh/orientable", true, false, false}},
      {"oriented", {"/mesh/oriented", true, false, false}},
      {"no-self-intersections", {"/mesh/self_intersecting_pairs", true, false, false}},
      {"no-degenerate-faces", {"/mesh/degenerate_faces", true, false, false}},
      {"triangles", {"/mesh/triangles", false, false, false}},
      {"components", {"/mesh/components", false, false, false}},
      {"genus", {"/mesh/genus", false, false, false}},
      {"euler", {"/mesh/euler", false, false, false}},
      {"boundary_edges", {"/mesh/boundary_edges", false, false, false}},
      {"nonmanifold_edges", {"/mesh/nonmanifold_edges", false, false, false}},
      {"self_intersecting_pairs", {"/mesh/self_intersecting_pairs", false, false, false}},
      {"min_angle", {"/mesh/angles/min", false, false, false}},
      {"hausdorff", {"/distance/hausdorff", false, true, true}},
      {"mesh_to_ref", {"/distance/mesh_to_ref", false, true, true}},
      {"ref_to_mesh", {"/distance/ref_to_mesh", false, true, true}},
      {"mean", {"/distance/mean", false, true, true}},
      {"feature_max", {"/distance/feature/max", false, true, true}},
      {"feature_mean", {"/distance/feature/mean", false, true, true}},
      {"normal_mean", {"/distance/normal/mean_degrees", false, true, false}},
      {"normal_p95", {"/distance/normal/p95_degrees", false, true, false}},
  };
  return k;
}

std::string known_names() {
  std::string s;
  for (const auto& [name, k] : known()) {
    if (!s.empty()) s += ", ";
    s += name;
    if (k.length) s += "[_cells|_rel]";
  }
  return s;
}

bool compare(double a, const std::string& op, double b) {
  if (op == "<=") return a <= b;
  if (op == "<") return a < b;
  if (op == ">=") return a >= b;
  if (op == ">") return a > b;
  return a == b;
}

}  // namespace

std::vector<Requirement> parse_requirements(const std::vector<std::string>& items, bool have_reference,
                                            bool have_cell) {
  std::vector<Requirement> out;
  for (const std::string& raw : items) {
    Requirement r;
    r.text = raw;
    const std::size_t at = raw.find_first_of("<>=");
    std::string name = raw.substr(0, at);
    std::string suffix;
    for (const char* s : {"_cells", "_rel"}) {
      const std::string sfx = s;
      if (name.size() > sfx.size() && name.compare(name.size() - sfx.size(), sfx.size(), sfx) == 0 &&
          known().count(name.substr(0, name.size() - sfx.size())) && known().at(name.substr(0, name.size() - sfx.size())).length) {
        suffix = sfx;
        name.resize(name.size() - sfx.size());
      }
    }
    const auto it = known().find(name);
    if (it == known().end())
      throw Error(ErrorKind::invalid_options, "unknown requirement '" + raw + "' (known: " + known_names() + ")");
    const Known& k = it->second;
    r.pointer = k.pointer;
    if (k.length) r.pointer += suffix == "_cells" ? "/cells" : suffix == "_rel" ? "/relative" : "/absolute";
    r.needs_reference = k.reference;
    r.needs_cell = suffix == "_cells";
    if (k.verdict) {
      if (at != std::string::npos) throw Error(ErrorKind::invalid_options, "requirement '" + raw + "' takes no comparison");
    } else {
      if (at == std::string::npos)
        throw Error(ErrorKind::invalid_options, "requirement '" + raw + "' needs a comparison, for example " + name + "<=1");
      std::size_t len = (at + 1 < raw.size() && raw[at + 1] == '=') ? 2 : 1;
      r.op = raw.substr(at, len);
      if (r.op == "=") throw Error(ErrorKind::invalid_options, "requirement '" + raw + "': use == for equality");
      const std::string number = raw.substr(at + len);
      char* end = nullptr;
      r.value = std::strtod(number.c_str(), &end);
      if (number.empty() || *end != '\0' || !std::isfinite(r.value))
        throw Error(ErrorKind::invalid_options, "requirement '" + raw + "': '" + number + "' is not a number");
    }
    if (r.needs_reference && !have_reference)
      throw Error(ErrorKind::invalid_options, "requirement '" + raw + "' needs a reference (--ref)");
    if (r.needs_cell && !have_cell) throw Error(ErrorKind::invalid_options, "requirement '" + raw + "' needs the cell size (--cell)");
    out.push_back(std::move(r));
  }
  return out;
}

Json check_report(const TriangleMesh& mesh, const TriangleMesh* reference, const CheckSettings& settings) {
  CheckOptions co;
  co.self_intersections = settings.self_intersections;
  const MeshCheck c = check_mesh(mesh, co);
  Json examples = Json::array();
  for (const auto& [f, g] : c.intersecting_examples) examples.push_back({f, g});
  Json m = {{"vertices", c.vertices},
            {"isolated_vertices", c.isolated_vertices},
            {"welded_vertices", c.welded_vertices},
            {"triangles", c.triangles},
            {"edges", c.edges},
            {"components", c.components},
            {"boundary_edges", c.boundary_edges},
            {"nonmanifold_edges", c.nonmanifold_edges},
            {"nonmanifold_vertices", c.nonmanifold_vertices},
            {"misoriented_edges", c.misoriented_edges},
            {"degenerate_faces", c.degenerate_faces},
            {"duplicate_faces", c.duplicate_faces},
            {"closed", c.closed},
            {"manifold", c.manifold},
            {"orientable", c.orientable},
            {"oriented", c.oriented},
            {"euler", c.euler}};
  m["genus"] = c.genus >= 0 ? Json(c.genus) : Json(nullptr);
  m["self_intersecting_pairs"] = c.self_intersections_checked ? Json(c.self_intersecting_pairs) : Json(nullptr);
  m["self_intersecting_examples"] = examples;
  m["angles"] = {{"min", c.min_angle},
                 {"mean", c.mean_angle},
                 {"max", c.max_angle},
                 {"bin_degrees", 180.0 / static_cast<double>(c.angle_histogram.size())},
                 {"histogram", c.angle_histogram},
                 {"min_angle_histogram", c.min_angle_histogram}};
  const Bounds b = bounds_of(mesh);
  m["bounds"] = {{"min", b.lo}, {"max", b.hi}, {"diagonal", b.diagonal()}};
  Json report = {{"mesh", m}};
  if (reference) {
    DistanceOptions d;
    const double diagonal = bounds_of(*reference).diagonal();
    d.sample_spacing = settings.accuracy > 0 ? settings.accuracy : settings.cell > 0 ? settings.cell / 4 : diagonal / 2000;
    d.feature_angle = settings.feature_angle;
    d.histogram_bins = 30;
    d.exact = settings.exact;
    const DistanceReport r = measure_distance(mesh, *reference, d);
    const double h = settings.cell;
    Json dist = {{"against", r.exact ? "the exact B-rep (the reference triangles guide the queries)" : "the reference triangles"},
                 {"reference_triangles", reference->triangle_count()},
                 {"reference_diagonal", diagonal},
                 {"cell", h > 0 ? Json(h) : Json(nullptr)},
                 {"accuracy", r.spacing},
                 {"samples", r.samples},
                 {"hausdorff", length(r.hausdorff, diagonal, h)},
                 {"mesh_to_ref", length(r.mesh_to_ref, diagonal, h)},
                 {"ref_to_mesh", length(r.ref_to_mesh, diagonal, h)},
                 {"mesh_to_ref_at", r.mesh_to_ref_at},
                 {"ref_to_mesh_at", r.ref_to_mesh_at},
                 {"mean", length(r.mean, diagonal, h)},
                 {"feature",
                  {{"angle", settings.feature_angle},
                   {"sharp_edges", r.sharp_edges},
                   {"max", length(r.feature_max, diagonal, h)},
                   {"mean", length(r.feature_mean, diagonal, h)}}},
                 {"normal", {{"mean_degrees", r.normal_mean}, {"p95_degrees", r.normal_p95}}},
                 {"histogram",
                  {{"max", r.histogram_max},
                   {"mesh_to_ref", r.mesh_to_ref_histogram},
                   {"ref_to_mesh", r.ref_to_mesh_histogram}}}};
    report["distance"] = dist;
  }
  return report;
}

bool evaluate_requirements(Json& report, const std::vector<Requirement>& requirements) {
  bool all = true;
  Json list = Json::array();
  for (const Requirement& r : requirements) {
    const Json::json_pointer ptr(r.pointer);
    const Json value = report.contains(ptr) ? report.at(ptr) : Json(nullptr);
    bool ok = false;
    if (r.op.empty()) {
      // Verdicts: a true flag, or a count of zero (self-intersections, degenerate faces).
      ok = value.is_boolean() ? value.get<bool>() : value.is_number() && value.get<double>() == 0;
    } else {
      ok = value.is_number() && compare(value.get<double>(), r.op, r.value);
    }
    all = all && ok;
    list.push_back({{"requirement", r.text}, {"passed", ok}, {"value", value}});
  }
  report["requirements"] = list;
  report["passed"] = all;
  return all;
}

std::string summary(const Json& r) {
  const Json& m = r["mesh"];
  auto yes = [](const Json& v) { return v.is_boolean() && v.get<bool>() ? "yes" : "no"; };
  char buf[2048];
  std::string s;
  std::snprintf(buf, sizeof buf,
                "  %zu vertices (%zu welded by position), %zu triangles, %zu components, Euler %lld, genus %s\n"
                "  closed %s (%zu boundary edges), 2-manifold %s (%zu non-manifold edges, %zu vertices), "
                "orientable %s, oriented %s\n"
                "  self-intersecting pairs %s, degenerate faces %zu, duplicate faces %zu\n"
                "  angles: min %.2f, mean %.2f, max %.2f degrees\n",
                m["vertices"].get<std::size_t>(), m.value("welded_vertices", std::size_t(0)), m["triangles"].get<std::size_t>(), m["components"].get<std::size_t>(),
                m["euler"].get<long long>(), m["genus"].is_null() ? "-" : std::to_string(m["genus"].get<int>()).c_str(),
                yes(m["closed"]), m["boundary_edges"].get<std::size_t>(), yes(m["manifold"]),
                m["nonmanifold_edges"].get<std::size_t>(), m["nonmanifold_vertices"].get<std::size_t>(),
                yes(m["orientable"]), yes(m["oriented"]),
                m["self_intersecting_pairs"].is_null() ? "not checked"
                                                       : std::to_string(m["self_intersecting_pairs"].get<std::size_t>()).c_str(),
                m["degenerate_faces"].get<std::size_t>(), m["duplicate_faces"].get<std::size_t>(),
                m["angles"]["min"].get<double>(), m["angles"]["mean"].get<double>(), m["angles"]["max"].get<double>());
  s += buf;
  if (r.contains("distance")) {
    const Json& d = r["distance"];
    auto fig = [&](const Json& v) {
      char b[128];
      if (v["cells"].is_null())
        std::snprintf(b, sizeof b, "%.6g (%.3g%% of the diagonal)", v["absolute"].get<double>(),
                      100 * v["relative"].get<double>());
      else
        std::snprintf(b, sizeof b, "%.6g (%.3f cells, %.3g%% of the diagonal)", v["absolute"].get<double>(),
                      v["cells"].get<double>(), 100 * v["relative"].get<double>());
      return std::string(b);
    };
    std::snprintf(buf, sizeof buf, "%.4g", d["accuracy"].get<double>());
    s += "  Hausdorff " + fig(d["hausdorff"]) + ", sampled every " + buf + " (true distances exceed these by at most that)\n";
    auto at = [&](const char* key) {
      if (!d.contains(key)) return std::string();
      const auto p = d[key].get<std::array<double, 3>>();
      char w[96];
      std::snprintf(w, sizeof w, " at %.6g %.6g %.6g", p[0], p[1], p[2]);
      return std::string(w);
    };
    s += "    mesh->ref " + fig(d["mesh_to_ref"]) + at("mesh_to_ref_at") + "\n";
    s += "    ref->mesh " + fig(d["ref_to_mesh"]) + at("ref_to_mesh_at") + "\n";
    s += "  mean distance " + fig(d["mean"]) + "\n";
    s += "  feature error (" + std::to_string(d["feature"]["sharp_edges"].get<std::size_t>()) + " sharp edges): mean " +
         fig(d["feature"]["mean"]) + ", max " + fig(d["feature"]["max"]) + "\n";
    std::snprintf(buf, sizeof buf, "  normal error: mean %.2f, 95th percentile %.2f degrees\n",
                  d["normal"]["mean_degrees"].get<double>(), d["normal"]["p95_degrees"].get<double>());
    s += buf;
  }
  if (r.contains("requirements"))
    for (const Json& q : r["requirements"])
      s += std::string("  require ") + q["requirement"].get<std::string>() + ": " +
           (q["passed"].get<bool>() ? "passed" : "FAILED") + " (" + q["value"].dump() + ")\n";
  return s;
}

}  // namespace octomesh
