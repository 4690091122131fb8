#pragma once
// Small helpers shared by the benchmarks: means, percentiles and starting pickerd on a variant config.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace picker::bench {

inline double mean(const std::vector<double>& v) {
  double sum = 0;
  for (double x : v) sum += x;
  return v.empty() ? 0.0 : sum / static_cast<double>(v.size());
}

inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p / 100.0 * static_cast<double>(v.size() - 1) + 0.5));
  return v[i];
}

// pickerd on a copy of the shipped station.yaml with another port; killed on destruction.
class Pickerd {
 public:
  Pickerd(const std::string& build_dir, int port, const std::string& extra_sed = "") {
    dir_ = std::filesystem::temp_directory_path() / ("picker-bench-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    std::filesystem::copy(PICKER_SOURCE_DIR "/firmware_cfg/models", dir_ / "models",
                          std::filesystem::copy_options::recursive | std::filesystem::copy_options::overwrite_existing);
    std::ifstream in(PICKER_SOURCE_DIR "/firmware_cfg/station.yaml");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    replace(text, "  port: 1502", "  port: " + std::to_string(port));
    replace(text, "  port: 8080", "  port: " + std::to_string(port + 1));  // the web view
    replace(text, "/var/tmp/picker/scans", (dir_ / "scans").string());
    replace(text, "  heartbeat_timeout_ms: 1000", "  heartbeat_timeout_ms: 0");
    if (!extra_sed.empty()) {
      const auto eq = extra_sed.find("=>");
      replace(text, extra_sed.substr(0, eq), extra_sed.substr(eq + 2));
    }
    std::ofstream(dir_ / "station.yaml") << text;
    const std::string pickerd = build_dir + "/pickerd", config = (dir_ / "station.yaml").string(),
                      log = (dir_ / "pickerd.log").string();
    pid_ = ::fork();
    if (pid_ == 0) {
      if (!std::freopen(log.c_str(), "w", stderr)) ::_exit(126);
      ::execl(pickerd.c_str(), pickerd.c_str(), "--config", config.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
  }
  ~Pickerd() {
    ::kill(pid_, SIGTERM);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    std::filesystem::remove_all(dir_);
  }

 private:
  static void replace(std::string& t, const std::string& from, const std::string& to) {
    const auto at = t.find(from);
    if (at != std::string::npos) t.replace(at, from.size(), to);
  }
  std::filesystem::path dir_;
  pid_t pid_ = -1;
};

}  // namespace picker::bench
