// The parts of cad.h that do not need OpenCASCADE.
#include <algorithm>
#include <cctype>

#include "octomesh/cad.h"

namespace octomesh {

bool is_cad_path(const std::filesystem::path& path) {
  std::string e = path.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e == ".step" || e == ".stp" || e == ".iges" || e == ".igs" || e == ".brep" || e == ".brp";
}

const char* kind_name(CadBody::Kind kind) {
  switch (kind) {
    case CadBody::Kind::solid:
      return "solid";
    case CadBody::Kind::shell:
      return "shell";
    case CadBody::Kind::face:
      return "face";
  }
  return "solid";
}

}  // namespace octomesh
