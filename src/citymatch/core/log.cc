#include "citymatch/core/log.h"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace citymatch {
namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::kInfo)};
std::mutex g_mutex;

void Write(const char* prefix, const std::string& message) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "%s%s\n", prefix, message.c_str());
}
}  // namespace

void SetLogLevel(LogLevel level) { g_level = static_cast<int>(level); }
LogLevel GetLogLevel() { return static_cast<LogLevel>(g_level.load()); }
void LogInfo(const std::string& message) {
  if (g_level >= static_cast<int>(LogLevel::kInfo)) Write("", message);
}
void LogWarning(const std::string& message) {
  if (g_level >= static_cast<int>(LogLevel::kWarning)) Write("warning: ", message);
}
void LogDebug(const std::string& message) {
  if (g_level >= static_cast<int>(LogLevel::kDebug)) Write("debug: ", message);
}

}  // namespace citymatch
