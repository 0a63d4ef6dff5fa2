// octomesh-alpha-wrap MODEL N OUT: CGAL's Alpha_wrap_3, the tool users reach for on input
// that bounds no solid, with alpha and offset of one cell (longest side / N), timed; read
// and write as octomesh does. JSON on stdout.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/alpha_wrap_3.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <vector>

#include "bench_support.h"
#include "octomesh/io.h"

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s MODEL N OUT\n", argv[0]);
    return 1;
  }
  try {
    octomesh::bench::Lap lap;
    nlohmann::ordered_json s;
    const octomesh::TriangleMesh mesh = octomesh::read_mesh(argv[1]).mesh;
    s["read"] = lap();
    const double cell = octomesh::bounds_of(mesh).longest_side() / std::atof(argv[2]);
    std::vector<Kernel::Point_3> points;
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
      points.emplace_back(mesh.xyz[3 * v], mesh.xyz[3 * v + 1], mesh.xyz[3 * v + 2]);
    std::vector<std::array<std::size_t, 3>> faces;
    for (std::size_t t = 0; t < mesh.triangle_count(); ++t)
      faces.push_back({mesh.tri[3 * t], mesh.tri[3 * t + 1], mesh.tri[3 * t + 2]});
    CGAL::Surface_mesh<Kernel::Point_3> wrap;
    CGAL::alpha_wrap_3(points, faces, cell, cell, wrap);
    s["alpha_wrap"] = lap();
    octomesh::TriangleMesh out;
    for (const auto v : wrap.vertices()) {
      const auto& p = wrap.point(v);
      out.xyz.insert(out.xyz.end(), {p.x(), p.y(), p.z()});
    }
    for (const auto f : wrap.faces())
      for (const auto v : CGAL::vertices_around_face(wrap.halfedge(f), wrap)) out.tri.push_back(static_cast<std::uint32_t>(v));
    octomesh::write_mesh(argv[3], out);
    s["write"] = lap();
    s["total"] = s["read"].get<double>() + s["alpha_wrap"].get<double>() + s["write"].get<double>();
    nlohmann::ordered_json j = {{"seconds", s},
                                {"triangles", out.triangle_count()},
                                {"cell", cell},
                                {"peak_memory_mb", octomesh::bench::peak_memory_mb()}};
    std::printf("%s\n", j.dump().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "octomesh-alpha-wrap: %s\n", e.what());
    return 2;
  }
  return 0;
}
