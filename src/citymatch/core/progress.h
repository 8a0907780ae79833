#pragma once

#include <cstdio>
#include <string>

#include "citymatch/core/timer.h"

namespace citymatch {

// Progress of a long job on stderr: items done / total, rate and ETA,
// redrawn in place on a terminal; on a pipe or log file one line per 10 %.
class Progress {
 public:
  Progress(std::string label, int total, std::FILE* stream = stderr);
  void Update(int done);
  void Finish();

 private:
  std::string label_;
  int total_;
  std::FILE* stream_;
  bool is_tty_;
  int last_decile_ = -1;
  double last_draw_s_ = -1.0;
  bool finished_ = false;
  Timer timer_;
};

std::string FormatDuration(double seconds);

}  // namespace citymatch
