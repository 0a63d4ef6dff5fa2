// octomesh-vdb-bench MODEL N ours|openvdb OUT.vdb: one level-set export, timed, as JSON.
// `ours`: Embree distances in the band, signed by the mesher's classification;
// `openvdb`: openvdb::tools::meshToLevelSet on the same voxels (half-width 3).
// Run in separate processes by bench/vdb-run, so each peak memory is its own.
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

#include "bench_support.h"
#include "octomesh/io.h"
#include "octomesh/mesher.h"
#include "octomesh/solid.h"
#include "octomesh/vdb.h"

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s MODEL N ours|openvdb OUT.vdb\n", argv[0]);
    return 1;
  }
  const std::string which = argv[3];
  try {
    octomesh::bench::Lap lap;
    nlohmann::ordered_json j, s;
    octomesh::TriangleMesh mesh = octomesh::read_mesh(argv[1]).mesh;
    octomesh::orient_shells(mesh);
    s["read"] = lap();
    const octomesh::Frame frame = octomesh::Frame::uniform(octomesh::bounds_of(mesh), {std::atoi(argv[2]), 0, 1});
    octomesh::LevelSet ls;
    if (which == "ours") {
      // The pipeline's call, as `octomesh vdb` makes it.
      octomesh::MeshOptions o;
      o.frame = {std::atoi(argv[2]), 0, 1};
      octomesh::LevelSetResult r = octomesh::level_set(mesh, o, {});
      for (const char* stage : {"prepare", "bvh", "sample", "distances"}) s[stage] = r.stats["seconds"][stage];
      lap();
      ls = std::move(r.level_set);
    } else {
      ls = octomesh::LevelSet::openvdb_mesh_to_level_set(mesh, frame, 3);
      s["mesh_to_level_set"] = lap();
    }
    ls.write(argv[4]);
    s["write"] = lap();
    double total = 0;
    for (const auto& [k, v] : s.items()) total += v.get<double>();
    s["total"] = total;
    j = {{"method", which}, {"n", std::atoi(argv[2])}, {"triangles", mesh.triangle_count()},
         {"active_voxels", ls.active_voxels()}, {"tree_bytes", ls.memory_bytes()}, {"seconds", s},
         {"peak_memory_mb", octomesh::bench::peak_memory_mb()}};
    std::printf("%s\n", j.dump().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "octomesh-vdb-bench: %s\n", e.what());
    return 2;
  }
  return 0;
}
