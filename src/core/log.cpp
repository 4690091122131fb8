#include "core/log.hpp"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>

namespace picker::log {
namespace {
// PICKER_LOG=debug turns on debug lines in every program.
int initialLevel() {
  const char* v = std::getenv("PICKER_LOG");
  return static_cast<int>(v && std::string(v) == "debug" ? Level::kDebug : Level::kInfo);
}
std::atomic<int> g_min_level{initialLevel()};
std::mutex g_mutex;

bool stderrIsJournal() {
  static const bool journal = std::getenv("JOURNAL_STREAM") != nullptr;
  return journal;
}

const char* word(Level level) {
  switch (level) {
    case Level::kDebug: return "DEBUG";
    case Level::kInfo: return "INFO";
    case Level::kWarning: return "WARN";
    case Level::kError: return "ERROR";
  }
  return "?";
}
}  // namespace

void setMinimumLevel(Level level) { g_min_level = static_cast<int>(level); }

bool enabled(Level level) { return static_cast<int>(level) <= g_min_level; }

void write(Level level, const std::string& component, const std::string& text) {
  if (!enabled(level)) return;
  std::lock_guard<std::mutex> lock(g_mutex);
  if (stderrIsJournal()) {
    std::fprintf(stderr, "<%d>%s: %s\n", static_cast<int>(level), component.c_str(), text.c_str());
  } else {
    std::fprintf(stderr, "%-5s %s: %s\n", word(level), component.c_str(), text.c_str());
  }
  std::fflush(stderr);
}

}  // namespace picker::log
