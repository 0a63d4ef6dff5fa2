// octomesh-ray-floor MODEL N: the ray-casting floor. The BVH and one multi-hit ray along
// every grid line of the three axes (as octomesh samples), nothing done with the hits but
// counting them. JSON on stdout.
#include <tbb/parallel_for.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "bench_support.h"
#include "octomesh/io.h"
#include "octomesh/octree.h"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s MODEL N\n", argv[0]);
    return 1;
  }
  try {
    octomesh::bench::Lap lap;
    nlohmann::ordered_json s;
    const octomesh::TriangleMesh mesh = octomesh::read_mesh(argv[1]).mesh;
    s["read"] = lap();
    const octomesh::Frame frame = octomesh::Frame::uniform(octomesh::bounds_of(mesh), {std::atoi(argv[2]), 0, 1});
    const octomesh::Scene scene(mesh, frame.centre());
    s["bvh"] = lap();
    std::atomic<std::size_t> hits{0}, rays{0};
    for (int axis = 0; axis < 3; ++axis) {
      const int au = (axis + 1) % 3, av = (axis + 2) % 3;
      const std::uint32_t nu = frame.plane_count(au), nv = frame.plane_count(av);
      const double start = frame.plane(axis, 0), length = frame.plane(axis, frame.cells(axis)) - start;
      tbb::parallel_for(std::uint32_t(0), nv, [&](std::uint32_t v) {
        std::vector<octomesh::RawHit> raw;
        std::size_t h = 0;
        for (std::uint32_t u = 0; u < nu; ++u) {
          octomesh::Vec3 o;
          o[axis] = start;
          o[au] = frame.plane(au, u) + frame.perturbation();
          o[av] = frame.plane(av, v) + frame.perturbation();
          raw.clear();
          scene.line_hits(axis, o - frame.centre(), length, raw);
          h += raw.size();
        }
        hits += h;
        rays += nu;
      });
    }
    s["rays"] = lap();
    s["total"] = s["read"].get<double>() + s["bvh"].get<double>() + s["rays"].get<double>();
    nlohmann::ordered_json j = {{"seconds", s},
                                {"rays", rays.load()},
                                {"hits", hits.load()},
                                {"peak_memory_mb", octomesh::bench::peak_memory_mb()}};
    std::printf("%s\n", j.dump().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "octomesh-ray-floor: %s\n", e.what());
    return 2;
  }
  return 0;
}
