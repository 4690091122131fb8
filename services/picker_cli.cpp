// picker: the station's command-line tool (perceive, detect, sim, plc, calib, record, telemetry, docs).
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <string>

#include "services/cli.hpp"

namespace picker::cli {

ArgParser::ArgParser(const Args& args, const std::vector<std::string>& flags) {
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) != 0) {
      positional_.push_back(a);
      continue;
    }
    bool is_flag = false;
    for (const auto& f : flags) is_flag = is_flag || f == a;
    if (is_flag) {
      values_.push_back({a, "1"});
    } else if (i + 1 < args.size()) {
      values_.push_back({a, args[++i]});
    } else {
      error_ = a + " needs a value";
    }
  }
}

bool ArgParser::has(const std::string& key) const {
  for (const auto& [k, v] : values_)
    if (k == key) return true;
  return false;
}

std::string ArgParser::get(const std::string& key, const std::string& def) const {
  for (const auto& [k, v] : values_)
    if (k == key) return v;
  return def;
}

}  // namespace picker::cli

int main(int argc, char** argv) {
  using namespace picker::cli;
  const char* usage =
      "usage: picker COMMAND [ARGS]\n"
      "  perceive   find parts and grasps in a depth image or point cloud (JSON on stdout)\n"
      "  detect     the conveyor's bits in a 2D image: class, box, angle, heading, position (JSON)\n"
      "  sim        simulated cell: sim scene --seed N --scenario separated|stacked|pile --out DIR\n"
      "  plc        PLC side over Modbus TCP: plc demo | plc status\n"
      "  calib      calibration: calib intrinsics | handeye | twopoint | homography | sim-capture\n"
      "  record     record an .oni file from an OpenNI2 depth camera\n"
      "  telemetry  print the stations' DDS telemetry as JSON lines\n"
      "  docs       print generated docs: docs plc | packml | config\n";
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::fputs(usage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string cmd = argv[1];
  const Args args(argv + 2, argv + argc);
  // COMMAND --help (or -h) anywhere: the command's usage on stdout.
  const std::pair<const char*, const char*> usages[] = {
      {"perceive", kPerceiveUsage}, {"detect", kDetectUsage}, {"sim", kSimUsage},       {"plc", kPlcUsage},
      {"docs", kDocsUsage},         {"calib", kCalibUsage},   {"record", kRecordUsage},
      {"telemetry", kTelemetryUsage}};
  const bool help = std::any_of(args.begin(), args.end(), [](const std::string& a) { return a == "--help" || a == "-h"; });
  for (const auto& [name, text] : usages) {
    if (cmd != name) continue;
    if (help) {
      std::fputs(text, stdout);
      return 0;
    }
    // The usage names every option a command takes: any other is a mistake, not something to ignore.
    const std::string usage_text = text;
    for (const auto& a : args) {
      if (a.rfind("--", 0) != 0) continue;
      bool named = false;
      for (size_t at = usage_text.find(a); at != std::string::npos && !named; at = usage_text.find(a, at + 1)) {
        const size_t end = at + a.size();
        named = end == usage_text.size() || !(std::isalnum(static_cast<unsigned char>(usage_text[end])) || usage_text[end] == '-');
      }
      if (!named) {
        std::fprintf(stderr, "picker %s: unknown option %s\n%s", name, a.c_str(), text);
        return 2;
      }
    }
  }
  if (cmd == "perceive") return perceive(args);
  if (cmd == "detect") return detect(args);
  if (cmd == "sim") return sim(args);
  if (cmd == "plc") return plc(args);
  if (cmd == "docs") return docs(args);
  if (cmd == "calib") return calib(args);
  if (cmd == "record") return record(args);
  if (cmd == "telemetry") return telemetry(args);
  if (cmd == "--version") {
    std::puts("picker " PICKER_VERSION);
    return 0;
  }
  std::fprintf(stderr, "picker: unknown command '%s'\n%s", cmd.c_str(), usage);
  return 2;
}
