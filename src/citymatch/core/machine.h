#pragma once

#include <string>

namespace citymatch {

// The CPU model as /proc/cpuinfo names it ("unknown" elsewhere).
std::string CpuModel();
// The cores this process may use (std::thread::hardware_concurrency, at
// least 1).
int CpuCores();

}  // namespace citymatch
