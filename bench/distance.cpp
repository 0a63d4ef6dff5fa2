// octomesh-distance MESH REFERENCE CELL: prints the distances between a mesh and its
// reference as JSON (absolute and in cells of size CELL), measured by verify/ (CGAL).
// Used by bench/run; issue 5 turns this into `octomesh check --ref`.
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "octomesh/io.h"
#include "octomesh/verify.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s MESH REFERENCE CELL_SIZE\n", argv[0]);
    return 1;
  }
  try {
    const auto mesh = octomesh::read_mesh(argv[1]).mesh;
    const auto ref = octomesh::read_mesh(argv[2]).mesh;
    const double h = std::atof(argv[3]);
    const auto d = octomesh::measure_distance(mesh, ref, {h / 4, 30});
    nlohmann::ordered_json j = {{"hausdorff_cells", d.hausdorff / h}, {"mesh_to_ref_cells", d.mesh_to_ref / h},
                                {"ref_to_mesh_cells", d.ref_to_mesh / h}, {"mean_cells", d.mean / h},
                                {"feature_mean_cells", d.feature_mean / h}, {"feature_max_cells", d.feature_max / h},
                                {"sample_spacing_cells", d.spacing / h}, {"sharp_edges", d.sharp_edges}};
    std::printf("%s\n", j.dump().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "octomesh-distance: %s\n", e.what());
    return 2;
  }
  return 0;
}
