#pragma once

#include <string>

namespace citymatch {

enum class LogLevel { kQuiet = 0, kWarning = 1, kInfo = 2, kDebug = 3 };

void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
void LogInfo(const std::string& message);
void LogWarning(const std::string& message);
void LogDebug(const std::string& message);

}  // namespace citymatch
