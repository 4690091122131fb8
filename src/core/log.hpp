#pragma once
// Plain text lines with a level prefix journald understands (<N> sd-daemon priorities when
// stderr is the journal; a readable "LEVEL" word otherwise).
#include <sstream>
#include <string>

namespace picker::log {

enum class Level { kDebug = 7, kInfo = 6, kWarning = 4, kError = 3 };

void setMinimumLevel(Level level);
// Whether a line at this level would be written: guard debug lines that cost work to format.
bool enabled(Level level);
void write(Level level, const std::string& component, const std::string& text);

inline void info(const std::string& c, const std::string& t) { write(Level::kInfo, c, t); }
inline void warn(const std::string& c, const std::string& t) { write(Level::kWarning, c, t); }
inline void error(const std::string& c, const std::string& t) { write(Level::kError, c, t); }
inline void debug(const std::string& c, const std::string& t) { write(Level::kDebug, c, t); }

}  // namespace picker::log
