#pragma once
// A strict reader over one YAML map: every key it is asked for is recorded (for unknown-key
// detection and for docs/configuration.md); every error names file, key path, line, found value
// and what is allowed.
#include <yaml-cpp/yaml.h>

#include <functional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/enum_names.hpp"
#include "core/pose.hpp"

namespace picker::config {

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// One documented key, collected while reading (docs generation).
struct KeyDoc {
  std::string path, type, unit, default_value, allowed, meaning;
};

struct ReadContext {
  std::string file;
  std::vector<KeyDoc>* docs = nullptr;  // when set, keys are recorded here
};

class MapReader {
 public:
  MapReader(YAML::Node node, std::string path, ReadContext* ctx);

  double number(const std::string& key, double def, double lo, double hi, const char* unit,
                const char* meaning);
  int integer(const std::string& key, int def, int lo, int hi, const char* unit,
              const char* meaning);
  bool flag(const std::string& key, bool def, const char* meaning);
  std::string choice(const std::string& key, const std::string& def,
                     const std::vector<std::string>& allowed, const char* meaning);
  // One of an enum's names (core/enum_names.hpp); the docs list them all.
  template <NamedEnum E>
  E choice(const std::string& key, E def, const char* meaning) {
    std::vector<std::string> allowed;
    for (const auto& n : enumNames(def)) allowed.push_back(n.name);
    return *parseName<E>(choice(key, picker::name(def), allowed, meaning));
  }
  std::string text(const std::string& key, const std::string& def, const char* meaning);
  // A file path relative to the config file's folder; checked readable when non-empty.
  std::string filePath(const std::string& key, const std::string& def, bool required,
                       const char* meaning);
  // Each entry, where `valid` is given, must pass it; `allowed` says what passes.
  std::vector<std::string> textList(const std::string& key, const char* meaning,
                                    const std::function<bool(const std::string&)>& valid = {},
                                    const char* allowed = "any");
  std::vector<double> numberList(const std::string& key, size_t count,
                                 const std::vector<double>& def, double lo, double hi,
                                 const char* unit, const char* meaning);
  // {position_mm: [x, y, z], rpy_deg: [rx, ry, rz]} (fixed-axis XYZ).
  Pose pose(const std::string& key, const Pose& def, const char* meaning);
  // This map itself as a pose; finishes it.
  Pose selfPose();
  // Optional sub-map: absent gives an empty reader that yields defaults.
  MapReader map(const std::string& key);
  // Optional list of maps.
  std::vector<MapReader> mapList(const std::string& key, const char* meaning);
  // A map of name -> integer (signal -> channel), names restricted to `allowed`.
  std::map<std::string, int> channelMap(const std::string& key,
                                        const std::vector<std::string>& allowed, int hi,
                                        const char* meaning);

  // Throws for every key present in the file that nobody asked for.
  void finish();

  [[noreturn]] void fail(const YAML::Node& at, const std::string& key, const std::string& found,
                         const std::string& allowed) const;
  const std::string& path() const { return path_; }
  bool present() const { return node_.IsDefined() && !node_.IsNull(); }  // the key was in the file

 private:
  YAML::Node lookup(const std::string& key);
  std::string keyPath(const std::string& key) const;
  void record(const std::string& key, const char* type, const char* unit, const std::string& def,
              const std::string& allowed, const char* meaning);
  std::string where(const YAML::Node& at) const;

  YAML::Node node_;
  std::string path_;
  ReadContext* ctx_;
  std::set<std::string> asked_;
};

std::string describe(const YAML::Node& n);
// A number as error texts and the docs write it: the shortest form that reads back ("30", "0.5").
std::string fmt(double v);

// The file's YAML document. The error names the file and, for bad YAML, the line and column;
// `what` says what the file is ("the station configuration").
struct YamlDocument {
  YAML::Node root;
  std::string error;  // empty when read
};
YamlDocument loadYamlFile(const std::string& path, const std::string& what);

}  // namespace picker::config
