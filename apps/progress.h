// Progress of a run on stderr, as a person or a job log wants it: a bar per stage with
// percent and elapsed time on a terminal, one line per finished stage elsewhere, or one
// JSON event a line (`--progress json`).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdio>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>

namespace octomesh::app {

enum class ProgressStyle { none, bar, lines, json };

/// `auto` picks bar on a terminal, lines elsewhere; -q gives none.
ProgressStyle progress_style(const std::string& name, bool quiet, bool terminal);

class ProgressPrinter {
 public:
  /// The bar is redrawn every quarter second by a thread of its own, so its elapsed time
  /// moves while a stage reports nothing.
  ProgressPrinter(ProgressStyle style, std::FILE* out);
  /// A run that failed leaves no line for its unfinished stage; a bar is cleared.
  ~ProgressPrinter();
  ProgressPrinter(const ProgressPrinter&) = delete;
  ProgressPrinter& operator=(const ProgressPrinter&) = delete;

  /// A RunHooks::progress event (serialised by the pipeline).
  void report(std::string_view stage, std::size_t done, std::size_t total);
  /// Ends the current stage (its line is printed) and clears the bar.
  void clear();

 private:
  using Clock = std::chrono::steady_clock;
  void end_stage();
  void draw_bar();
  ProgressStyle style_;
  std::FILE* out_;
  std::mutex mutex_;
  std::condition_variable stop_;
  bool stopping_ = false;
  std::thread redraw_;
  std::string stage_;
  double fraction_ = 0;
  Clock::time_point stage_start_ = Clock::now(), start_ = Clock::now();
  bool bar_shown_ = false;
};

}  // namespace octomesh::app
