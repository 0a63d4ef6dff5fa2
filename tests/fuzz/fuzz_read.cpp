// libFuzzer target: one of the readers on arbitrary bytes (the format is fixed at build
// time by OCTOMESH_FUZZ_FORMAT). Built and run by scripts/fuzz with clang, ASan and UBSan.
// Any exception other than InputError escapes and counts as a crash, as do sanitizer
// reports and results that break the reader's promises.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "octomesh/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const octomesh::ReadResult r = octomesh::read_mesh_data(
        std::string_view(reinterpret_cast<const char*>(data), size), octomesh::MeshFormat::OCTOMESH_FUZZ_FORMAT,
        "fuzz-input");
    // What read_mesh promises: triangles, valid indices, finite coordinates.
    if (r.mesh.tri.empty() || r.mesh.tri.size() % 3 != 0 || r.mesh.xyz.size() % 3 != 0) std::abort();
    for (std::uint32_t v : r.mesh.tri)
      if (v >= r.mesh.vertex_count()) std::abort();
    for (double x : r.mesh.xyz)
      if (!std::isfinite(x)) std::abort();
  } catch (const octomesh::InputError&) {
  }
  return 0;
}
