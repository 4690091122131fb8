#include "services/web/web_json.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

#include "calibration/calibration_file.hpp"
#include "core/config_reader.hpp"
#include "io/modbus/register_map.hpp"
#include "perception/result_io.hpp"

namespace picker::web {
namespace fs = std::filesystem;
using nlohmann::json;

std::string isoTime(std::chrono::system_clock::time_point t) {
  const std::time_t tt = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  char out[32];
  std::strftime(out, sizeof out, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return out;
}

namespace {
json code(int c, const char* text) { return {{"code", c}, {"text", text}}; }

}  // namespace

std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

json statusJson(const StationSnapshot& s, const std::string& station, double uptime_s) {
  const auto& c = s.counters;
  json j;
  j["api"] = 1;
  j["station"] = station;
  j["version"] = PICKER_VERSION;
  j["uptime_s"] = uptime_s;
  j["state"] = {{"code", static_cast<int>(s.state)}, {"name", packml::name(s.state)}};
  j["unit_mode"] = {{"code", static_cast<int>(s.unit_mode)}, {"name", packml::name(s.unit_mode)}};
  j["stop_reason"] = code(static_cast<int>(s.stop_reason), text(s.stop_reason));
  j["warning"] = code(static_cast<int>(s.warning), text(s.warning));
  j["part_id"] = s.part_id;
  j["step"] = s.step;
  j["parts_placed"] = c.parts_placed;
  j["parts_failed"] = c.parts_failed;
  j["grasp_attempts"] = c.grasp_attempts;
  j["cycles"] = c.cycles;
  j["bins_exchanged"] = c.bins_exchanged;
  j["pushes"] = c.pushes;
  j["cycle_ms"] = c.last_cycle_ms;
  j["perception_ms"] = c.last_perception_ms;
  j["parts_seen"] = c.parts_seen;
  j["last_score"] = c.last_score;
  j["devices"] = json::array();
  for (const auto& d : s.devices) j["devices"].push_back({{"name", d.name}, {"ok", d.ok}, {"detail", d.detail}});
  // On a conveyor station the "scan" is the camera's last frame.
  j["last_scan_id"] = s.line_view ? s.line_view->frame : s.last_scan ? s.last_scan->id : 0;
  j["faults"] = s.faults.size();
  if (!s.faults.empty()) {
    const Fault& f = s.faults.back();
    j["last_fault"] = {{"code", static_cast<int>(f.code)}, {"text", f.text}, {"component", f.component},
                       {"time", isoTime(f.time)}};
  }
  return j;
}

json faultsJson(const StationSnapshot& s) {
  json out = json::array();
  for (auto it = s.faults.rbegin(); it != s.faults.rend(); ++it)
    out.push_back({{"time", isoTime(it->time)}, {"code", static_cast<int>(it->code)}, {"reason", text(it->code)},
                   {"component", it->component}, {"text", it->text}});
  return {{"faults", out}};
}

json lineJson(const conveyor::LineView& v) {
  json bits = json::array();
  for (const auto& b : v.bits)
    bits.push_back({{"class", b.class_name}, {"class_id", b.class_id}, {"score", b.score},
                    {"box_px", {b.box_px.x, b.box_px.y, b.box_px.width, b.box_px.height}},
                    {"position_mm", {b.position_mm.x, b.position_mm.y}}, {"angle_deg", b.angle_deg},
                    {"heading_deg", b.heading_deg}, {"oriented", b.oriented}});
  return {{"id", v.frame}, {"time", isoTime(v.time)}, {"kind", "conveyor"}, {"bits", bits}, {"tracked", v.tracked},
          {"wall_ms", v.vision_ms}, {"has_picture", !v.bgr.empty()}};
}

json scanJson(const ScanRecord& r, const StationConfig& config) {
  json j = r.result ? perception::resultToJson(*r.result) : json::object();
  j["id"] = r.id;
  j["time"] = isoTime(r.time);
  j["part_index"] = r.part_index;
  if (r.part_index >= 0 && static_cast<size_t>(r.part_index) < config.parts.size())
    j["part"] = config.parts[static_cast<size_t>(r.part_index)].name;
  j["wall_ms"] = r.wall_ms;
  if (!r.error.empty()) j["error"] = r.error;
  j["has_picture"] = !r.frame.depth.empty();
  return j;
}

json interfaceJson() {
  static const char* kTables[] = {"coil", "discrete input", "input register", "holding register"};
  static const char* kKinds[] = {"bit", "u16", "u32", "6 x f32"};
  json regs = json::array();
  for (const auto& e : plc::registerMap()) {
    json r{{"table", kTables[static_cast<int>(e.table)]}, {"address", e.address}, {"size", e.words},
           {"type", kKinds[static_cast<int>(e.kind)]}, {"name", e.name}, {"meaning", e.meaning}};
    if (e.table == plc::Table::kHoldingRegister) r["range"] = {e.min, e.max};
    regs.push_back(r);
  }
  json states = json::array();
  for (int v = 1; v <= packml::kStateCount; ++v)
    states.push_back({{"code", v}, {"name", packml::name(static_cast<packml::State>(v))}});
  json transitions = json::array();
  for (const auto& t : packml::kTransitions)
    transitions.push_back({{"from", packml::name(t.from)}, {"command", packml::name(t.command)}, {"to", packml::name(t.to)}});
  for (const auto& c : packml::kCompletions)
    transitions.push_back({{"from", packml::name(c.acting)}, {"command", "state complete"}, {"to", packml::name(c.done)}});
  json reasons = json::array();
  for (const auto& r : allStopReasons()) reasons.push_back(code(static_cast<int>(r.code), r.text));
  json warnings = json::array();
  for (const auto& w : allWarnings()) warnings.push_back(code(static_cast<int>(w.code), w.text));
  return {{"registers", regs}, {"states", states}, {"transitions", transitions}, {"stop_reasons", reasons},
          {"warnings", warnings}};
}

namespace {
void walkYaml(const YAML::Node& n, const std::string& path, json& out, const std::map<std::string, std::string>& meaning) {
  const auto emit = [&](const std::string& value) {
    const std::string generic = std::regex_replace(path, std::regex("\\[[0-9]+\\]"), "[i]");
    json e{{"key", path}, {"value", value}, {"line", n.Mark().line + 1}};
    if (auto it = meaning.find(generic); it != meaning.end()) e["meaning"] = it->second;
    out.push_back(e);
  };
  if (n.IsMap()) {
    for (const auto& kv : n) walkYaml(kv.second, path.empty() ? kv.first.as<std::string>() : path + "." + kv.first.as<std::string>(), out, meaning);
  } else if (n.IsSequence()) {
    const bool scalars = std::all_of(n.begin(), n.end(), [](const YAML::Node& e) { return e.IsScalar(); });
    if (scalars) {
      std::string v = "[";
      for (size_t i = 0; i < n.size(); ++i) v += (i ? ", " : "") + n[i].as<std::string>();
      emit(v + "]");
    } else {
      for (size_t i = 0; i < n.size(); ++i) walkYaml(n[i], path + "[" + std::to_string(i) + "]", out, meaning);
    }
  } else if (n.IsScalar()) {
    emit(n.as<std::string>());
  } else {
    emit("");
  }
}

}  // namespace

json configJson(const StationConfig& config) {
  json j{{"file", config.source_file}, {"entries", json::array()}};
  std::vector<config::KeyDoc> docs;
  std::map<std::string, std::string> meaning;
  if (parseStationConfig(config.source_file, &docs))
    for (const auto& d : docs) meaning[d.path] = d.meaning;
  try {
    walkYaml(YAML::LoadFile(config.source_file), "", j["entries"], meaning);
  } catch (const std::exception& e) {
    j["error"] = std::string("cannot read it again: ") + e.what();
  }
  return j;
}

std::string reportStem(const std::string& calibration_file) {
  const fs::path p(calibration_file);
  return (p.parent_path() / p.stem()).string() + "_report";
}

json calibrationJson(const StationConfig& config) {
  json j;
  const Pose& b = config.camera.base_T_camera;
  json m = json::array();
  for (int r = 0; r < 4; ++r) m.push_back({b(r, 0), b(r, 1), b(r, 2), b(r, 3)});
  j["base_T_camera"] = m;
  const auto& k = config.camera.intrinsics;
  j["intrinsics"] = {{"width", k.width}, {"height", k.height}, {"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}};
  j["file"] = config.camera.calibration_file;
  if (config.camera.calibration_file.empty()) {
    j["source"] = "station configuration (camera.base_T_camera): no calibration file configured";
    return j;
  }
  j["source"] = config.camera.calibration_file;
  auto c = calibration::readCalibrationFile(config.camera.calibration_file);
  if (!c) {
    j["error"] = c.error().message;
    return j;
  }
  j["kind"] = c->kind;
  if (c->rms_px >= 0) j["rms_px"] = c->rms_px;
  if (!c->per_view_errors_px.empty()) j["per_view_errors_px"] = c->per_view_errors_px;
  if (!c->setup.empty()) j["setup"] = c->setup;
  if (!c->method.empty()) j["method"] = c->method;
  if (c->rms_rotation_deg >= 0) j["rms_rotation_deg"] = c->rms_rotation_deg;
  if (c->rms_translation_mm >= 0) j["rms_translation_mm"] = c->rms_translation_mm;
  if (c->rms_mm >= 0) j["rms_mm"] = c->rms_mm;
  const std::string stem = reportStem(config.camera.calibration_file);
  j["has_report_picture"] = fs::is_regular_file(stem + ".png");
  std::ifstream report(stem + ".txt");
  if (report) j["report"] = std::string(std::istreambuf_iterator<char>(report), {});
  return j;
}

}  // namespace picker::web
