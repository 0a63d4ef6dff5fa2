// Progress of a run on stderr, as a person or a job log wants it: a bar per stage with
// percent and elapsed time on a terminal, one line per finished stage elsewhere, or one
// JSON event a line (`--progress json`).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdio>
#include <string>
#include <string_view>

namespace octomesh::app {

enum class ProgressStyle { none, bar, lines, json };

/// `auto` picks bar on a terminal, lines elsewhere; -q gives none.
ProgressStyle progress_style(const std::string& name, bool quiet, bool terminal);

class ProgressPrinter {
 public:
  ProgressPrinter(ProgressStyle style, std::FILE* out) : style_(style), out_(out) {}
  /// A run that failed leaves no line for its unfinished stage; a bar is cleared.
  ~ProgressPrinter() {
    if (bar_shown_) std::fprintf(out_, "\r\033[K");
  }
  ProgressPrinter(const ProgressPrinter&) = delete;
  ProgressPrinter& operator=(const ProgressPrinter&) = delete;

  /// A RunHooks::progress event (serialised by the pipeline).
  void report(std::string_view stage, std::size_t done, std::size_t total);
  /// Ends the current stage (its line is printed) and clears the bar.
  void clear();

 private:
  using Clock = std::chrono::steady_clock;
  void end_stage();
  ProgressStyle style_;
  std::FILE* out_;
  std::string stage_;
  Clock::time_point stage_start_ = Clock::now(), start_ = Clock::now();
  bool bar_shown_ = false;
};

}  // namespace octomesh::app
