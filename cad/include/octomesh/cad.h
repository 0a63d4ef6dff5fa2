// CAD input: B-reps read from STEP, IGES and BREP files with OpenCASCADE, and
// their tessellation into a triangle soup whose every triangle knows the B-rep
// face it lies on.
//
// OpenCASCADE stays in this module's translation units (src/cad.cpp); a build
// without it still has this header, cad_available() is false, and reading a CAD
// file throws an InputError that says CAD input is not available in this build.
//
// Coordinates: STEP and IGES are converted to millimetres by OpenCASCADE
// (whatever the file's unit, which is reported in `unit`); a BREP file has no
// unit and is taken as is.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "octomesh/mesh.h"
#include "octomesh/verify.h"

namespace octomesh {

/// Whether this build reads CAD files (it was built with OpenCASCADE).
bool cad_available();

/// Whether the path names a CAD file by its extension (.step .stp .iges .igs
/// .brep .brp, any case).
bool is_cad_path(const std::filesystem::path& path);

/// One body of the model: a solid, a shell that is in no solid, or a face that
/// is in no shell, in the order the file's assembly lists them.
struct CadBody {
  enum class Kind { solid, shell, face };
  Kind kind = Kind::solid;
  std::string name;       ///< from the file (the instance or product name), or "solid 3" etc.
  std::size_t faces = 0;  ///< faces of the model that belong to it (body_of_face)
};
const char* kind_name(CadBody::Kind kind);

/// Loose faces and open shells sewn into shells on reading (where their edges
/// meet within `tolerance`): IGES models are mostly loose faces.
struct CadSewing {
  std::size_t faces = 0;       ///< faces that were in no solid and went to the sewing
  std::size_t bodies = 0;      ///< bodies the sewing made of them
  std::size_t free_edges = 0;  ///< edges still of one face after it
  double tolerance = 0;
};

/// Solids that touch or overlap, fused into their union before tessellating (the faces
/// where they meet lie inside it and go; what is left of a face keeps its body).
struct CadFusion {
  std::size_t solids = 0;          ///< solids that went into the union (0: none fused)
  std::size_t faces_before = 0;    ///< their faces before it
  std::size_t faces_after = 0;     ///< the union's faces
  bool failed = false;             ///< OpenCASCADE's union failed: the solids kept as they were
  std::string message;             ///< why, when it failed
};

struct TessellationOptions {
  /// Largest distance of a triangle from its face (absolute, in the model's
  /// coordinates); must be > 0.
  double deflection = 0;
  /// Largest angle between the normals of neighbouring triangles' nodes, in
  /// radians.
  double angle = 0.35;
  /// Tessellate faces in parallel (BRepMesh's own threads).
  bool parallel = true;
};

struct Tessellation {
  /// Vertices welded where their positions are equal (faces share their edges'
  /// nodes), so a closed solid tessellates to a closed mesh; triangles facing
  /// out of their solid.
  TriangleMesh mesh;
  std::vector<std::uint32_t> face_of_triangle;  ///< the model's face index of each triangle
  /// Each triangle's corners in its face's parameter domain (u, v per corner; NaN where
  /// BRepMesh gave none): points of the exact face inside its trims.
  std::vector<double> uv;
  std::size_t faces_without_triangles = 0;  ///< faces BRepMesh could not tessellate
  double deflection = 0, angle = 0;
};

/// A B-rep read from a file. Move-only; keeps the OpenCASCADE shape.
class CadModel {
 public:
  /// Reads a STEP, IGES or BREP file (by extension). Throws InputError naming
  /// the file when it cannot be read, is not of its format, or holds no face.
  static CadModel read(const std::filesystem::path& path);
  CadModel(CadModel&&) noexcept;
  CadModel& operator=(CadModel&&) noexcept;
  ~CadModel();

  const std::filesystem::path& path() const;
  /// "step", "iges" or "brep".
  const std::string& format() const;
  /// The file's length unit as it names it ("millimetre", "inch", ...; empty
  /// for BREP).
  const std::string& unit() const;
  /// The coordinates' unit after reading: "mm" for STEP and IGES, "" for BREP.
  const std::string& coordinates_unit() const;
  /// The bodies, and the faces each holds (a face shared by two bodies counts
  /// once).
  const std::vector<CadBody>& bodies() const;
  std::size_t face_count() const;
  /// The index of the body that holds a face.
  std::size_t body_of_face(std::size_t face) const;
  /// The face's area (exact, from its surface).
  double face_area(std::size_t face) const;
  const CadSewing& sewing() const;
  const CadFusion& fusion() const;
  /// Bounding box of the B-rep (tight: from the faces' geometry, not control
  /// points).
  Bounds bounds() const;

  /// Tessellates every face (BRepMesh, replacing any triangulation the file
  /// held). Not thread-safe against another tessellate() of the same model.
  Tessellation tessellate(const TessellationOptions& options) const;
  /// About how many triangles tessellate() makes with these options, without tessellating
  /// (for the memory check before it): from each face's area and its curvature on a grid of
  /// its parameters (cylinders and cones as strips), and its edges' lengths and curvatures.
  /// On OpenCASCADE's sample parts at N = 256 and 1024: 0.5-2.2x the count on most, 0.15x
  /// on the screw, 4.9x on the table.
  std::size_t predict_triangles(const TessellationOptions& options) const;

  struct Impl;

 private:
  friend class CadSurface;
  explicit CadModel(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// The exact B-rep behind a tessellation, for distances measured against the part the
/// designer drew (ExactSurface, verify.h): a point's distance is to the surface of the face
/// its nearest tessellation triangle lies on, within that face's trims, else to the face's
/// edges; samples are the faces' points at the tessellation's parameters; sharp edges are
/// the B-rep's edges whose two faces' normals differ by more than the angle. The model and
/// the tessellation must outlive it. Safe to use from several threads.
class CadSurface final : public ExactSurface {
 public:
  CadSurface(const CadModel& model, const Tessellation& tessellation);
  ~CadSurface() override;
  double distance(const std::array<double, 3>& p, std::size_t near) const override;
  std::vector<std::array<double, 3>> samples(double& spacing, std::size_t max_samples) const override;
  std::vector<std::array<double, 3>> sharp_edge_samples(double spacing, double angle,
                                                        std::size_t& edges) const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace octomesh
