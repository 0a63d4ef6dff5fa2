#include "progress.h"

#include <nlohmann/json.hpp>

namespace octomesh::app {

ProgressStyle progress_style(const std::string& name, bool quiet, bool terminal) {
  if (quiet || name == "none") return ProgressStyle::none;
  if (name == "json") return ProgressStyle::json;
  if (name == "lines") return ProgressStyle::lines;
  if (name == "bar") return ProgressStyle::bar;
  return terminal ? ProgressStyle::bar : ProgressStyle::lines;
}

ProgressPrinter::ProgressPrinter(ProgressStyle style, std::FILE* out) : style_(style), out_(out) {
  if (style_ != ProgressStyle::bar) return;
  redraw_ = std::thread([this] {
    std::unique_lock lock(mutex_);
    while (!stop_.wait_for(lock, std::chrono::milliseconds(250), [this] { return stopping_; }))
      if (!stage_.empty()) draw_bar();
  });
}

ProgressPrinter::~ProgressPrinter() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  stop_.notify_one();
  if (redraw_.joinable()) redraw_.join();
  if (bar_shown_) std::fprintf(out_, "\r\033[K");
}

void ProgressPrinter::draw_bar() {
  constexpr int width = 30;
  const double elapsed = std::chrono::duration<double>(Clock::now() - stage_start_).count();
  const int filled = static_cast<int>(fraction_ * width + 0.5);
  std::fprintf(out_, "\r\033[K%-10s [%.*s%*s] %3d%%  %.1f s", stage_.c_str(), filled, "##############################",
               width - filled, "", static_cast<int>(100 * fraction_ + 0.5), elapsed);
  std::fflush(out_);
  bar_shown_ = true;
}

void ProgressPrinter::report(std::string_view stage, std::size_t done, std::size_t total) {
  if (style_ == ProgressStyle::none) return;
  std::lock_guard lock(mutex_);
  const auto now = Clock::now();
  if (stage != stage_) {
    end_stage();
    stage_ = stage;
    stage_start_ = now;
  }
  const double elapsed = std::chrono::duration<double>(now - stage_start_).count();
  const double fraction = total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 0;
  if (style_ == ProgressStyle::json) {
    const nlohmann::ordered_json event = {{"stage", stage_},
                                          {"done", done},
                                          {"total", total},
                                          {"seconds", elapsed},
                                          {"run_seconds", std::chrono::duration<double>(now - start_).count()}};
    std::fprintf(out_, "%s\n", event.dump().c_str());
    std::fflush(out_);
  } else if (style_ == ProgressStyle::bar) {
    fraction_ = fraction;
    draw_bar();
  }
}

void ProgressPrinter::end_stage() {
  if (stage_.empty()) return;
  if (style_ == ProgressStyle::lines)
    std::fprintf(out_, "octomesh: %s %.3f s\n", stage_.c_str(),
                 std::chrono::duration<double>(Clock::now() - stage_start_).count());
  stage_.clear();
}

void ProgressPrinter::clear() {
  std::lock_guard lock(mutex_);
  end_stage();
  if (bar_shown_) std::fprintf(out_, "\r\033[K");
  bar_shown_ = false;
  std::fflush(out_);
}

}  // namespace octomesh::app
