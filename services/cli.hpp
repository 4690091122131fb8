#pragma once
// `picker` subcommands. Each takes its own arguments (argv after the subcommand name) and
// returns the process exit code.
#include <string>
#include <vector>

namespace picker::cli {

using Args = std::vector<std::string>;

// Each command's usage, printed on --help (stdout, exit 0) and on a bad call (stderr, exit 2).
extern const char* const kSimUsage;
extern const char* const kPerceiveUsage;
extern const char* const kDetectUsage;
extern const char* const kPlcUsage;
extern const char* const kDocsUsage;
extern const char* const kCalibUsage;
extern const char* const kRecordUsage;
extern const char* const kTelemetryUsage;

int sim(const Args& args);
int perceive(const Args& args);
int detect(const Args& args);
int plc(const Args& args);
int docs(const Args& args);
int calib(const Args& args);
int record(const Args& args);
int telemetry(const Args& args);

// Small argument helper: --key value pairs and bare flags.
class ArgParser {
 public:
  ArgParser(const Args& args, const std::vector<std::string>& flags);
  bool has(const std::string& key) const;
  std::string get(const std::string& key, const std::string& def = "") const;
  const std::string& error() const { return error_; }
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  std::vector<std::pair<std::string, std::string>> values_;
  std::vector<std::string> positional_;
  std::string error_;
};

}  // namespace picker::cli
