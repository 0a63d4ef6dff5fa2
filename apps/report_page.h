// The HTML report with its JSON beside it, for `octomesh mesh --report` and `octomesh report`.
#pragma once

#include <string>

#include "octomesh/mesher.h"
#include "octomesh/mesh.h"

namespace octomesh::app {

struct ReportSettings {
  int image_size = 480;
  double cell = 0;  ///< finest cell: the distance colours span one cell (else the Hausdorff distance)
  /// CAD input: each output triangle's B-rep face (MeshResult::source_face), for views by face.
  const std::vector<std::uint32_t>* source_face = nullptr;
};

/// The JSON file written beside an HTML report: FILE.html -> FILE.json.
std::string json_path_for(const std::string& html_path);

/// Renders the input (when given) and the output (coloured by distance to the input), and
/// writes the page and the JSON of `data` (title, settings, stats, check). Both files go
/// through a temporary file and a rename.
void write_report(const std::string& html_path, const TriangleMesh& output, const TriangleMesh* input, Json data,
                  const ReportSettings& settings);

}  // namespace octomesh::app
