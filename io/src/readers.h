// Internals of the readers: a text cursor with line numbers and the per-format parsers.
#pragma once

#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "octomesh/io.h"

namespace octomesh::detail {

/// Walks a text buffer token by token, counting lines, for error messages that
/// name the line. '#' starts a comment to the end of the line when enabled.
class TextCursor {
 public:
  TextCursor(const std::filesystem::path& file, std::string_view text, bool hash_comments,
             std::size_t first_line = 1)
      : file_(file), text_(text), comments_(hash_comments), line_(first_line) {}

  /// Skips blanks and comments, including line breaks; false at the end of the text.
  bool skip_space() { return skip(true); }
  /// Skips blanks on the current line only; false at a line break or the end.
  bool skip_space_in_line() { return skip(false); }
  /// The next whitespace-delimited token ("" at the end).
  std::string_view token();
  /// The next token within the current line ("" at a line break).
  std::string_view token_in_line();
  /// Moves past the rest of the current line.
  void skip_line();
  bool at_end() const { return pos_ >= text_.size(); }
  std::size_t line() const { return line_; }
  std::size_t offset() const { return pos_; }

  [[noreturn]] void fail(const std::string& what) const { throw InputError(file_, line_, what); }

  double number(std::string_view tok, const char* what) const;
  double coordinate(std::string_view tok, double max_abs) const;
  long long integer(std::string_view tok, const char* what) const;

 private:
  bool skip(bool cross_lines);
  const std::filesystem::path& file_;
  std::string_view text_;
  bool comments_;
  std::size_t pos_ = 0;
  std::size_t line_;
};

/// Per-vertex coordinate check shared by every reader.
inline bool coordinate_ok(double v, double max_abs) { return std::isfinite(v) && std::fabs(v) <= max_abs; }

TriangleMesh read_stl(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                      ReadStats& stats);
TriangleMesh read_obj(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                      ReadStats& stats);
TriangleMesh read_off(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                      ReadStats& stats);
TriangleMesh read_ply(const std::filesystem::path& file, std::string_view data, const ReadOptions& o,
                      ReadStats& stats);

/// Appends the fan triangulation of a polygon given by its vertex indices.
void append_fan(TriangleMesh& mesh, const std::uint32_t* poly, std::size_t n);

}  // namespace octomesh::detail
