#include "citymatch/core/progress.h"

#include <unistd.h>

#include <cmath>

namespace citymatch {

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const long s = std::lround(seconds);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof(buf), "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%02ld:%02ld", s / 60, s % 60);
  }
  return buf;
}

Progress::Progress(std::string label, int total, std::FILE* stream)
    : label_(std::move(label)),
      total_(total),
      stream_(stream),
      // A terminal on both streams: redraw in place; otherwise (a log, a
      // pipe) a line per 10 %.
      is_tty_(::isatty(::fileno(stream)) != 0 && ::isatty(::fileno(stdout)) != 0) {}

void Progress::Update(int done) {
  if (total_ <= 0) return;
  const double elapsed = timer_.ElapsedSeconds();
  const double rate = elapsed > 0 ? done / elapsed : 0.0;
  const double eta = rate > 0 ? (total_ - done) / rate : -1.0;
  if (is_tty_) {
    if (done < total_ && elapsed - last_draw_s_ < 0.1) return;
    last_draw_s_ = elapsed;
    std::fprintf(stream_, "\r%s %d/%d  %.2f/s  elapsed %s  ETA %s   ", label_.c_str(), done, total_,
                 rate, FormatDuration(elapsed).c_str(), FormatDuration(eta).c_str());
    std::fflush(stream_);
  } else {
    const int decile = done * 10 / total_;
    if (decile == last_decile_ || decile == 0) return;
    last_decile_ = decile;
    std::fprintf(stream_, "%s %d/%d (%d%%)  %.2f/s  ETA %s\n", label_.c_str(), done, total_,
                 decile * 10, rate, FormatDuration(eta).c_str());
    std::fflush(stream_);
  }
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (is_tty_ && total_ > 0) std::fprintf(stream_, "\n");
}

}  // namespace citymatch
