// `octomesh check` and the checks `octomesh mesh --check` runs on its own output: the
// report as JSON, and requirements evaluated on it.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "octomesh/mesh.h"

namespace octomesh::app {

using Json = nlohmann::ordered_json;

struct CheckSettings {
  double cell = 0;            ///< finest cell size: distances also in cells (0: unknown)
  double accuracy = 0;        ///< distance sample spacing (0: cell / 4, or diagonal / 2000)
  double feature_angle = 30;  ///< reference edges sharper than this are features
  bool self_intersections = true;
};

/// A requirement that cannot be parsed or cannot be evaluated with the data given.
class RequirementError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One parsed `--require` item: a verdict ("closed") or a comparison ("hausdorff_cells<=1").
struct Requirement {
  std::string text;
  std::string pointer;  ///< JSON pointer into the report
  std::string op;       ///< empty for verdicts, else <=, <, >=, >, ==
  double value = 0;
  bool needs_reference = false, needs_cell = false;
};

/// Parses a comma-separated list; throws RequirementError naming the bad item and the
/// names it knows.
std::vector<Requirement> parse_requirements(const std::vector<std::string>& items, bool have_reference,
                                            bool have_cell);

/// The report of a mesh, with distances to the reference when there is one.
Json check_report(const TriangleMesh& mesh, const TriangleMesh* reference, const CheckSettings& settings);

/// Adds "requirements" (each with its verdict and value) and "passed" to the report;
/// returns whether every requirement holds.
bool evaluate_requirements(Json& report, const std::vector<Requirement>& requirements);

/// A short human-readable summary of the report.
std::string summary(const Json& report);

}  // namespace octomesh::app
