// octomesh-openvdb-mesh MODEL N ADAPTIVITY OUT: the pipeline users pick today, timed:
// OpenVDB meshToLevelSet (half-width 3, voxel = longest side / N) then volumeToMesh at an
// adaptivity, quads split into triangles; read and write as octomesh does. JSON on stdout.
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "bench_support.h"
#include "octomesh/io.h"
#include "octomesh/vdb.h"

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s MODEL N ADAPTIVITY OUT\n", argv[0]);
    return 1;
  }
  try {
    octomesh::bench::Lap lap;
    nlohmann::ordered_json s;
    octomesh::TriangleMesh mesh = octomesh::read_mesh(argv[1]).mesh;
    s["read"] = lap();
    const octomesh::Frame frame = octomesh::Frame::uniform(octomesh::bounds_of(mesh), {std::atoi(argv[2]), 0, 1});
    const octomesh::LevelSet ls = octomesh::LevelSet::openvdb_mesh_to_level_set(mesh, frame, 3);
    s["mesh_to_level_set"] = lap();
    const octomesh::TriangleMesh out = octomesh::openvdb_volume_to_mesh(ls, std::atof(argv[3]));
    s["volume_to_mesh"] = lap();
    octomesh::write_mesh(argv[4], out);
    s["write"] = lap();
    s["total"] = s["read"].get<double>() + s["mesh_to_level_set"].get<double>() + s["volume_to_mesh"].get<double>() +
                 s["write"].get<double>();
    nlohmann::ordered_json j = {{"seconds", s},
                                {"triangles", out.triangle_count()},
                                {"cell", frame.min_spacing()},
                                {"peak_memory_mb", octomesh::bench::peak_memory_mb()}};
    std::printf("%s\n", j.dump().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "octomesh-openvdb-mesh: %s\n", e.what());
    return 2;
  }
  return 0;
}
