#include "core/config_reader.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

namespace picker::config {

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

namespace {

std::string joinWords(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string out;
  for (size_t i = 0; i < v.size(); ++i) out += (i ? sep : "") + v[i];
  return out;
}

std::string folderOf(const std::string& file) {
  const auto slash = file.rfind('/');
  return slash == std::string::npos ? std::string(".") : file.substr(0, slash);
}

}  // namespace

std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "nothing (null)";
    case YAML::NodeType::Scalar: return "\"" + n.Scalar() + "\"";
    case YAML::NodeType::Sequence: return "a list of " + std::to_string(n.size());
    case YAML::NodeType::Map: return "a map";
    default: return "an undefined value";
  }
}

MapReader::MapReader(YAML::Node node, std::string path, ReadContext* ctx)
    : node_(std::move(node)), path_(std::move(path)), ctx_(ctx) {}

std::string MapReader::keyPath(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

std::string MapReader::where(const YAML::Node& at) const {
  std::string out = ctx_->file;
  if (at.IsDefined() && at.Mark().line >= 0) {
    out += ":" + std::to_string(at.Mark().line + 1) + ":" + std::to_string(at.Mark().column + 1);
  } else if (node_.IsDefined() && node_.Mark().line >= 0) {
    out += ":" + std::to_string(node_.Mark().line + 1) + ":" + std::to_string(node_.Mark().column + 1);
  }
  return out;
}

void MapReader::fail(const YAML::Node& at, const std::string& key, const std::string& found,
                     const std::string& allowed) const {
  throw ConfigError(where(at) + ": " + keyPath(key) + ": found " + found + "; allowed: " +
                    allowed);
}

YAML::Node MapReader::lookup(const std::string& key) {
  asked_.insert(key);
  if (!node_.IsDefined() || node_.IsNull()) return YAML::Node(YAML::NodeType::Undefined);
  return node_[key];
}

void MapReader::record(const std::string& key, const char* type, const char* unit,
                       const std::string& def, const std::string& allowed, const char* meaning) {
  if (!ctx_->docs) return;
  const std::string p = keyPath(key);
  for (const auto& d : *ctx_->docs)
    if (d.path == p) return;
  ctx_->docs->push_back({p, type, unit ? unit : "", def, allowed, meaning ? meaning : ""});
}

double MapReader::number(const std::string& key, double def, double lo, double hi,
                         const char* unit, const char* meaning) {
  const std::string range = "a number in [" + fmt(lo) + ", " + fmt(hi) + "]" +
                            (unit && *unit ? std::string(" ") + unit : "");
  record(key, "number", unit, fmt(def), "[" + fmt(lo) + ", " + fmt(hi) + "]", meaning);
  YAML::Node n = lookup(key);
  if (!n.IsDefined()) return def;
  double v = 0;
  if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v))
    fail(n, key, describe(n), range);
  if (v < lo || v > hi) fail(n, key, describe(n), range);
  return v;
}

int MapReader::integer(const std::string& key, int def, int lo, int hi, const char* unit,
                       const char* meaning) {
  const std::string range = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                            "]" + (unit && *unit ? std::string(" ") + unit : "");
  record(key, "integer", unit, std::to_string(def),
         "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]", meaning);
  YAML::Node n = lookup(key);
  if (!n.IsDefined()) return def;
  long long v = 0;
  if (!n.IsScalar() || !YAML::convert<long long>::decode(n, v)) fail(n, key, describe(n), range);
  if (v < lo || v > hi) fail(n, key, describe(n), range);
  return static_cast<int>(v);
}

bool MapReader::flag(const std::string& key, bool def, const char* meaning) {
  record(key, "boolean", "", def ? "true" : "false", "true, false", meaning);
  YAML::Node n = lookup(key);
  if (!n.IsDefined()) return def;
  bool v = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v))
    fail(n, key, describe(n), "true or false");
  return v;
}

std::string MapReader::choice(const std::string& key, const std::string& def,
                              const std::vector<std::string>& allowed, const char* meaning) {
  record(key, "choice", "", def, joinWords(allowed), meaning);
  YAML::Node n = lookup(key);
  if (!n.IsDefined()) return def;
  if (!n.IsScalar()) fail(n, key, describe(n), "one of " + joinWords(allowed));
  for (const auto& a : allowed)
    if (n.Scalar() == a) return a;
  fail(n, key, describe(n), "one of " + joinWords(allowed));
}

std::string MapReader::text(const std::string& key, const std::string& def, const char* meaning) {
  record(key, "text", "", def.empty() ? "(empty)" : def, "any text", meaning);
  YAML::Node n = lookup(key);
  if (!n.IsDefined()) return def;
  if (!n.IsScalar()) fail(n, key, describe(n), "a text value");
  return n.Scalar();
}

std::string MapReader::filePath(const std::string& key, const std::string& def, bool required,
                                const char* meaning) {
  record(key, "file path", "", def.empty() ? "(none)" : def,
         "a readable file; relative to the config file's folder", meaning);
  YAML::Node n = lookup(key);
  if (!n.IsDefined()) {
    if (required) fail(n, key, "no value", "a readable file path");
    if (def.empty()) return def;
  }
  std::string value = def;
  if (n.IsDefined()) {
    if (!n.IsScalar()) fail(n, key, describe(n), "a file path");
    value = n.Scalar();
  }
  if (value.empty()) return value;
  const std::string full = value[0] == '/' ? value : folderOf(ctx_->file) + "/" + value;
  struct stat st {};
  errno = 0;
  if (::stat(full.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || ::access(full.c_str(), R_OK) != 0) {
    const std::string why = errno ? std::strerror(errno) : "not a regular file";
    fail(n, key, "\"" + value + "\" (" + full + ": " + why + ")", "a readable file");
  }
  return full;
}

std::vector<std::string> MapReader::textList(const std::string& key, const char* meaning,
                                            const std::function<bool(const std::string&)>& valid,
                                            const char* allowed) {
  record(key, "list of text", "", "[]", allowed, meaning);
  YAML::Node n = lookup(key);
  std::vector<std::string> out;
  if (!n.IsDefined() || n.IsNull()) return out;
  if (!n.IsSequence()) fail(n, key, describe(n), "a list of text values");
  for (const auto& e : n) {
    if (!e.IsScalar()) fail(e, key, describe(e), "a list of text values");
    if (valid && !valid(e.Scalar())) fail(e, key, "\"" + e.Scalar() + "\"", allowed);
    out.push_back(e.Scalar());
  }
  return out;
}

std::vector<double> MapReader::numberList(const std::string& key, size_t count,
                                          const std::vector<double>& def, double lo, double hi,
                                          const char* unit, const char* meaning) {
  std::string d = "[";
  for (size_t i = 0; i < def.size(); ++i) d += (i ? ", " : "") + fmt(def[i]);
  d += "]";
  const std::string allowed = std::to_string(count) + " numbers in [" + fmt(lo) + ", " + fmt(hi) + "]";
  record(key, "list of numbers", unit, d, allowed, meaning);
  YAML::Node n = lookup(key);
  if (!n.IsDefined()) return def;
  if (!n.IsSequence() || n.size() != count) fail(n, key, describe(n), allowed);
  std::vector<double> out;
  for (const auto& e : n) {
    double v = 0;
    if (!e.IsScalar() || !YAML::convert<double>::decode(e, v) || !std::isfinite(v) || v < lo ||
        v > hi)
      fail(e, key, describe(e), allowed);
    out.push_back(v);
  }
  return out;
}

Pose MapReader::selfPose() {
  const auto p = numberList("position_mm", 3, {0, 0, 0}, -1e5, 1e5, "mm", "translation");
  const auto a = numberList("rpy_deg", 3, {0, 0, 0}, -360, 360, "deg",
                            "rotation, fixed-axis XYZ: R = Rz*Ry*Rx");
  finish();
  return poseFromXyzRpyDeg({p[0], p[1], p[2]}, {a[0], a[1], a[2]});
}

Pose MapReader::pose(const std::string& key, const Pose& def, const char* meaning) {
  record(key, "pose", "mm, deg", "see position_mm / rpy_deg", "a map", meaning);
  YAML::Node n = lookup(key);
  if (!n.IsDefined()) return def;
  if (!n.IsMap()) fail(n, key, describe(n), "a map with position_mm and rpy_deg");
  return MapReader(n, keyPath(key), ctx_).selfPose();
}

MapReader MapReader::map(const std::string& key) {
  YAML::Node n = lookup(key);
  if (n.IsDefined() && !n.IsNull() && !n.IsMap()) fail(n, key, describe(n), "a map");
  return MapReader(n, keyPath(key), ctx_);
}

std::vector<MapReader> MapReader::mapList(const std::string& key, const char* meaning) {
  record(key, "list of maps", "", "[]", "see the keys below", meaning);
  YAML::Node n = lookup(key);
  std::vector<MapReader> out;
  if (!n.IsDefined() || n.IsNull()) return out;
  if (!n.IsSequence()) fail(n, key, describe(n), "a list of maps");
  for (size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsMap()) fail(n[i], key + "[" + std::to_string(i) + "]", describe(n[i]), "a map");
    out.emplace_back(n[i], keyPath(key) + "[" + std::to_string(i) + "]", ctx_);
  }
  return out;
}

std::map<std::string, int> MapReader::channelMap(const std::string& key,
                                                 const std::vector<std::string>& allowed, int hi,
                                                 const char* meaning) {
  record(key, "map name -> channel", "", "none", "signals " + joinWords(allowed) + "; channels [0, " + std::to_string(hi) + "]",
         meaning);
  YAML::Node n = lookup(key);
  std::map<std::string, int> out;
  if (!n.IsDefined() || n.IsNull()) return out;
  if (!n.IsMap()) fail(n, key, describe(n), "a map of signal name to channel number");
  for (const auto& kv : n) {
    const std::string name = kv.first.Scalar();
    bool known = false;
    for (const auto& a : allowed) known = known || a == name;
    if (!known) fail(kv.first, key + "." + name, "an unknown signal", "one of " + joinWords(allowed));
    long long ch = -1;
    if (!kv.second.IsScalar() || !YAML::convert<long long>::decode(kv.second, ch) || ch < 0 ||
        ch > hi)
      fail(kv.second, key + "." + name, describe(kv.second),
           "an integer channel in [0, " + std::to_string(hi) + "]");
    for (const auto& [other, other_ch] : out)
      if (other_ch == ch)
        fail(kv.second, key + "." + name, "channel " + std::to_string(ch) + ", already used by " + other,
             "one signal per channel");
    out[name] = static_cast<int>(ch);
  }
  return out;
}

void MapReader::finish() {
  if (!node_.IsDefined() || !node_.IsMap()) return;
  for (const auto& kv : node_) {
    const std::string k = kv.first.Scalar();
    if (asked_.count(k)) continue;
    std::vector<std::string> known(asked_.begin(), asked_.end());
    fail(kv.first, k, "an unknown key", known.empty() ? "no keys here" : joinWords(known));
  }
}

YamlDocument loadYamlFile(const std::string& path, const std::string& what) {
  YamlDocument d;
  std::ifstream in(path);
  if (!in) {
    d.error = path + ": cannot open " + what;
    return d;
  }
  try {
    d.root = YAML::Load(in);
  } catch (const YAML::Exception& e) {
    d.error = path + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) + ": not valid YAML: " + e.msg;
  } catch (const std::exception& e) {
    d.error = path + ": " + e.what();
  }
  return d;
}

}  // namespace picker::config
