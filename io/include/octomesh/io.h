// Reading and writing triangle meshes: STL (ASCII and binary), OBJ, PLY (ASCII,
// binary little and big endian), OFF. The format is chosen by the file extension.
//
// Readers are our own (see README: CGAL's reader reports no line numbers and
// accepts non-finite coordinates). Every failure throws InputError naming the file
// and, for text formats, the line.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "octomesh/error.h"
#include "octomesh/mesh.h"

namespace octomesh {

/// The input file cannot be read or is not a valid mesh (ErrorKind::invalid_input).
class InputError : public Error {
 public:
  InputError(const std::filesystem::path& file, std::size_t line, const std::string& what)
      : Error(ErrorKind::invalid_input, what, file, line) {}
};

/// The output file cannot be written; the target is left as it was (ErrorKind::output).
class OutputError : public Error {
 public:
  OutputError(const std::filesystem::path& file, const std::string& what)
      : Error(ErrorKind::output, "cannot write: " + what, file) {}
};

enum class MeshFormat { stl, obj, ply, off };

/// The format named by a path's extension (case-insensitive); throws InputError when unknown.
MeshFormat format_of(const std::filesystem::path& path);

struct ReadStats {
  std::size_t faces_read = 0;            ///< polygons in the file (before fan triangulation)
  std::size_t triangles_read = 0;        ///< triangles after fan triangulation
  std::size_t degenerate_dropped = 0;    ///< repeated vertex or zero area
  /// Of those, caps (three corners on a line) removed with their neighbour across the long
  /// edge split at the middle corner, so the surface stays closed there.
  std::size_t caps_resolved = 0;
  std::size_t duplicates_dropped = 0;    ///< same three vertices as an earlier triangle
  std::size_t vertices_welded = 0;       ///< vertices merged by equal position (STL's reader; the pipeline, any input)
};

struct ReadResult {
  TriangleMesh mesh;
  ReadStats stats;
};

struct ReadOptions {
  /// Coordinates whose magnitude exceeds this are rejected (the sampler works in
  /// floats around the model centre, and the frame's arithmetic must not overflow).
  double max_abs_coordinate = 1e15;
  /// Keep the soup as it is: degenerate and duplicate triangles and unused vertices stay
  /// (for `octomesh check`, which counts them).
  bool keep_all = false;
};

/// Reads a mesh file; degenerate and duplicate triangles are dropped and counted.
/// Throws InputError when the file is unreadable, malformed, or holds no triangle.
ReadResult read_mesh(const std::filesystem::path& path, const ReadOptions& options = {});

/// The same for the bytes of a file already in memory (`path` names it in messages).
ReadResult read_mesh_data(std::string_view data, MeshFormat format, const std::filesystem::path& path,
                          const ReadOptions& options = {});

/// Data of each triangle written with a mesh (where each came from): PLY face properties
/// and OBJ groups. STL and OFF hold neither and get none.
struct FaceData {
  /// Named integer columns of one value per triangle: `property int NAME` of PLY's faces.
  std::vector<std::pair<std::string, std::vector<std::int32_t>>> properties;
  /// OBJ: each triangle's group (an index into group_names), a `g` line where it changes
  /// (whitespace in names becomes '_'). Empty: no groups.
  std::vector<std::uint32_t> group;
  std::vector<std::string> group_names;
};

/// Writes a mesh (format by extension: OBJ and OFF text with round-trip doubles, PLY
/// binary in doubles, STL binary in floats, the one format that cannot hold doubles) to
/// a temporary file beside `path`, then renames it into place. On failure the target is untouched and no temporary is left.
/// `faces` (optional): per-triangle data, each column one value per triangle.
void write_mesh(const std::filesystem::path& path, const TriangleMesh& mesh, const FaceData* faces = nullptr);

/// Writes bytes (a JSON or HTML report) the same safe way: temporary file, then rename.
void write_file(const std::filesystem::path& path, std::string_view contents);
/// The same for a head and the contents after it (a large payload is not copied to
/// prepend its head).
void write_file(const std::filesystem::path& path, std::string_view head, std::string_view contents);

namespace detail {
/// Removes degenerate and duplicate triangles and unused vertices, counting them; a cap
/// (three distinct corners on a line) in a closed surface goes with its neighbour across
/// the long edge split at the middle corner (ReadStats::caps_resolved), so no slit is left.
/// The order of the rest is kept, the second halves of split neighbours after them, and
/// `kept` (when given) gets each one's index before (a half: its neighbour's).
void clean_triangles(TriangleMesh& mesh, ReadStats& stats, std::vector<std::uint32_t>* kept = nullptr);
}  // namespace detail

}  // namespace octomesh
