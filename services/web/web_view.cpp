#include "services/web/web_view.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <httplib.h>
#include <openssl/crypto.h>
#include <openssl/sha.h>
#include <sys/stat.h>
#include <yaml-cpp/yaml.h>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "calibration/calibration_file.hpp"
#include "core/config_reader.hpp"
#include "core/log.hpp"
#include "io/modbus/register_map.hpp"
#include "perception/result_io.hpp"
#include "services/web/web_assets.hpp"

namespace picker::web {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
constexpr const char* kLog = "web";
constexpr size_t kMaxBody = 4096;            // a command is a few dozen bytes
constexpr size_t kHistory = 100;             // cycles kept for the charts
constexpr auto kStreamPeriod = std::chrono::milliseconds(200);  // at most 5 events a second
constexpr auto kStreamKeepAlive = std::chrono::seconds(10);
constexpr std::chrono::seconds kIoTimeout{5};
constexpr size_t kArchiveSlack = 64u << 10;   // a tar file's headers and padding
constexpr size_t kArchivePerFile = 1024;
constexpr std::string_view kBearer = "Bearer ";
constexpr size_t kStampChars = 15;            // "20261220T054635" of a scan's folder name
// The files of a saved scan (perception/folder_scan_archive.hpp); nothing else in its folder is served.
const std::vector<std::pair<std::string, std::string>> kScanFiles = {
    {"annotated.png", "image/png"}, {"depth.png", "image/png"}, {"camera.yaml", "text/plain"},
    {"result.json", "application/json"}, {"reason.txt", "text/plain"}};
// Folder names the archive writes: a UTC stamp and a counter.
const std::regex kScanId("^[0-9]{8}T[0-9]{6}-[0-9]{6}$");

std::string isoTime(std::chrono::system_clock::time_point t) {
  const std::time_t tt = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  char out[32];
  std::strftime(out, sizeof out, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return out;
}

json code(int c, const char* text) { return {{"code", c}, {"text", text}}; }

// Texts from devices and faults may hold bytes that are not UTF-8: they are replaced, never thrown.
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
  j["parts_placed"] = c.parts_placed;
  j["parts_failed"] = c.parts_failed;
  j["grasp_attempts"] = c.grasp_attempts;
  j["cycles"] = c.cycles;
  j["bins_exchanged"] = c.bins_exchanged;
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

// Every value in the configuration file, with its line: what the station runs on, as written.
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

std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Compared as SHA-256 digests in constant time: the answer's timing tells neither how much of a
// guess matched nor how long the token is.
bool sameToken(const std::string& a, const std::string& b) {
  unsigned char da[SHA256_DIGEST_LENGTH], db[SHA256_DIGEST_LENGTH];
  SHA256(reinterpret_cast<const unsigned char*>(a.data()), a.size(), da);
  SHA256(reinterpret_cast<const unsigned char*>(b.data()), b.size(), db);
  return CRYPTO_memcmp(da, db, sizeof da) == 0;
}

void sendError(httplib::Response& res, int status, const std::string& why) {
  res.status = status;
  res.set_content(dump(json{{"error", why}}), "application/json");
}

void sendJson(httplib::Response& res, const json& j) { res.set_content(dump(j), "application/json"); }

// cpp-httplib's ThreadPool queues every accepted connection without bound. This one holds at most
// as many as it has workers: beyond that the listener waits before accepting more, and further
// clients wait in the kernel's backlog, which costs pickerd no memory.
class BoundedPool final : public httplib::TaskQueue {
 public:
  // `stopping`: once set, a connection is queued at once, so that the listener sees the server
  // stop rather than wait for room.
  BoundedPool(size_t workers, const std::atomic<bool>& stopping) : limit_(workers), stopping_(stopping) {
    for (size_t i = 0; i < workers; ++i) threads_.emplace_back([this] { work(); });
  }
  ~BoundedPool() override = default;
  void enqueue(std::function<void()> fn) override {
    std::unique_lock<std::mutex> l(m_);
    while (!room_.wait_for(l, kStopPoll, [&] { return jobs_.size() < limit_ || shutdown_ || stopping_.load(); })) {
    }
    jobs_.push_back(std::move(fn));
    ready_.notify_one();
  }
  void shutdown() override {
    {
      std::lock_guard<std::mutex> l(m_);
      shutdown_ = true;
    }
    ready_.notify_all();
    room_.notify_all();
    for (auto& t : threads_) t.join();
  }

 private:
  void work() {
    while (true) {
      std::function<void()> fn;
      {
        std::unique_lock<std::mutex> l(m_);
        ready_.wait(l, [&] { return !jobs_.empty() || shutdown_; });
        if (jobs_.empty()) return;  // shut down and drained
        fn = std::move(jobs_.front());
        jobs_.pop_front();
      }
      room_.notify_one();
      fn();
    }
  }
  static constexpr std::chrono::milliseconds kStopPoll{100};
  const size_t limit_;
  const std::atomic<bool>& stopping_;
  std::mutex m_;
  std::condition_variable ready_, room_;
  std::deque<std::function<void()>> jobs_;
  std::vector<std::thread> threads_;
  bool shutdown_ = false;
};

}  // namespace

const char* name(Command c) {
  switch (c) {
    case Command::kReset: return "reset";
    case Command::kStart: return "start";
    case Command::kStop: return "stop";
    case Command::kGripperOpen: return "gripper_open";
    case Command::kGripperClose: return "gripper_close";
  }
  return "?";
}

StationSnapshot snapshotOf(const Supervisor& sup) {
  StationSnapshot s;
  s.state = sup.state();
  s.unit_mode = sup.unitMode();
  s.stop_reason = sup.stopReason();
  s.warning = sup.warning();
  s.part_id = sup.partId();
  s.counters = sup.counters();
  const auto& r = sup.robotStatus();
  const auto& g = sup.gripperStatus();
  static const char* kGripperStates[] = {"unknown", "open", "closed, empty", "holding a part", "moving", "fault"};
  const int gs = static_cast<int>(g.state);
  s.devices = {
      {"camera", sup.cameraConnected(), sup.cameraConnected() ? "connected" : "not connected"},
      {"robot", r.connected && r.fault.empty(),
       !r.fault.empty() ? r.fault : !r.connected ? "not connected" : r.moving ? "moving" : "still"},
      {"gripper", g.connected && g.fault.empty(),
       !g.fault.empty()  ? g.fault
       : !g.connected    ? "not connected"
       : gs >= 0 && static_cast<size_t>(gs) < std::size(kGripperStates) ? kGripperStates[gs]
                         : "?"},
  };
  if (sup.hasLine()) {
    const BeltStatus& b = sup.beltStatus();
    s.devices.push_back({"belt", b.connected && b.fault.empty(),
                         !b.fault.empty() ? b.fault
                         : !b.connected   ? "not connected"
                         : b.running      ? "running, " + std::to_string(static_cast<int>(std::lround(b.speed_mm_s))) + " mm/s"
                                          : "stopped"});
  }
  s.faults.assign(sup.faults().entries().begin(), sup.faults().entries().end());
  s.last_scan = sup.lastScan();
  s.line_view = sup.lineView();
  return s;
}

struct WebView::Impl {
  const StationConfig* config = nullptr;
  const std::vector<perception::PartModel>* models = nullptr;
  httplib::Server server;
  std::thread listener;
  int port = 0;
  const std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();
  std::atomic<int> streams{0};
  std::atomic<bool> stopping{false};
  std::atomic<bool> listen_ended{false};

  // Guarded by m: what the supervisor's thread publishes, and the queued commands.
  std::mutex m;
  std::condition_variable changed;
  StationSnapshot snapshot;
  uint64_t version = 0;
  struct Cycle {
    uint32_t n;
    double cycle_ms, perception_ms;
  };
  std::deque<Cycle> cycles;
  struct Pending {
    uint64_t id;
    Command command;
    std::promise<CommandOutcome> answer;
  };
  std::deque<Pending> pending;
  uint64_t next_command = 0;

  // The last scan's picture, drawn on a web thread once per scan.
  std::mutex picture_m;
  uint64_t picture_id = 0;
  std::string picture_png;

  StationSnapshot copy(uint64_t* v = nullptr) {
    std::lock_guard<std::mutex> l(m);
    if (v) *v = version;
    return snapshot;
  }
  double uptime() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  }
  void routes();
  void command(const httplib::Request& req, httplib::Response& res);
  // Per event stream: the snapshot version and the event last sent. A snapshot comes with every
  // publish, an event only when what a page shows changed: a page redraws only then.
  struct StreamSeen {
    uint64_t version = 0;
    std::string sent;
    std::chrono::steady_clock::time_point at = std::chrono::steady_clock::now();
  };
  void events(httplib::Response& res);
  bool streamStep(StreamSeen& seen, httplib::DataSink& sink);
  void scanPicture(const httplib::Request& req, httplib::Response& res);
  void scanFile(const httplib::Request& req, httplib::Response& res);
  void scanArchive(const httplib::Request& req, httplib::Response& res);
  void metrics(httplib::Response& res);
  std::optional<fs::path> scanFolder(const std::string& id) const;
};

std::optional<fs::path> WebView::Impl::scanFolder(const std::string& id) const {
  // Only a name the archive writes, naming a real folder (not a link) right in scan_folder.
  if (!std::regex_match(id, kScanId)) return std::nullopt;
  const fs::path dir = fs::path(config->diagnostics.scan_folder) / id;
  std::error_code ec;
  if (!fs::is_directory(fs::symlink_status(dir, ec))) return std::nullopt;
  return dir;
}

void WebView::Impl::command(const httplib::Request& req, httplib::Response& res) {
  json body;
  try {
    body = json::parse(req.body);
  } catch (const std::exception&) {
    return sendError(res, 400, "the body is not JSON: send {\"command\": \"reset\"}");
  }
  static const std::map<std::string, Command> kCommands = {
      {"reset", Command::kReset}, {"start", Command::kStart}, {"stop", Command::kStop},
      {"gripper_open", Command::kGripperOpen}, {"gripper_close", Command::kGripperClose}};
  if (!body.is_object() || !body.contains("command") || !body["command"].is_string() ||
      !kCommands.count(body["command"].get<std::string>()))
    return sendError(res, 400, "\"command\" must be one of reset, start, stop, gripper_open, gripper_close");
  const Command c = kCommands.at(body["command"].get<std::string>());

  // Who may command: a token first, then the mode. The token is read at each command, so that a
  // new one takes effect at once; it is never logged.
  const std::string& token_file = config->web.token_file;
  struct stat st{};
  if (token_file.empty() || ::stat(token_file.c_str(), &st) != 0)
    return sendError(res, 403, "web commands are off: no token file (web.token_file " +
                                   (token_file.empty() ? std::string("is empty") : token_file + " does not exist") + ")");
  if (st.st_mode & (S_IRWXG | S_IRWXO)) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    return sendError(res, 403, "web commands are off: " + token_file + " has mode " + mode +
                                   ", open to group or others; chmod 600 it");
  }
  std::ifstream in(token_file, std::ios::binary);
  if (!in) return sendError(res, 403, "web commands are off: pickerd cannot read " + token_file);
  std::string token(std::istreambuf_iterator<char>(in), {});
  while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) token.pop_back();
  if (token.empty()) return sendError(res, 403, "web commands are off: " + token_file + " is empty");
  const std::string auth = req.get_header_value("Authorization");
  if (auth.rfind(kBearer, 0) != 0)
    return sendError(res, 401, "no token: send the header 'Authorization: Bearer <token from " + token_file + ">'");
  if (!sameToken(auth.substr(kBearer.size()), token)) return sendError(res, 401, "wrong token");
  if (copy().unit_mode == packml::UnitMode::kProduction)
    return sendError(res, 403, "refused in Production mode: the PLC commands the station (UnitMode register)");

  std::future<CommandOutcome> answer;
  uint64_t id = 0;
  {
    std::lock_guard<std::mutex> l(m);
    if (stopping) return sendError(res, 503, "pickerd is stopping");
    id = ++next_command;
    pending.push_back({id, c, {}});
    answer = pending.back().answer.get_future();
  }
  if (answer.wait_for(kCommandWait) != std::future_status::ready) {
    // Withdrawn unless the supervisor's thread has it already: then its answer is the answer.
    std::lock_guard<std::mutex> l(m);
    const auto it = std::find_if(pending.begin(), pending.end(), [&](const Pending& p) { return p.id == id; });
    if (it != pending.end()) {
      pending.erase(it);
      return sendError(res, 503, "the station did not take the command in time; it was withdrawn");
    }
  }
  const CommandOutcome out = answer.get();
  log::info(kLog, std::string("command ") + name(c) + " from " + req.remote_addr + ": " +
                      (out.accepted ? "accepted" : "refused, " + out.reason));
  if (!out.accepted) return sendError(res, 409, out.reason);
  sendJson(res, {{"command", name(c)}, {"accepted", true}});
}

void WebView::Impl::events(httplib::Response& res) {
  if (streams.fetch_add(1) >= config->web.max_streams) {
    streams.fetch_sub(1);
    return sendError(res, 503, "too many live pages (web.max_streams " + std::to_string(config->web.max_streams) + ")");
  }
  res.set_header("Cache-Control", "no-store");
  auto seen = std::make_shared<StreamSeen>();
  res.set_chunked_content_provider(
      "text/event-stream",
      [this, seen](size_t, httplib::DataSink& sink) {
        // cpp-httplib calls this outside its own try: nothing may leave it.
        try {
          return streamStep(*seen, sink);
        } catch (const std::exception& e) {
          log::error(kLog, std::string("event stream: ") + e.what());
        } catch (...) {
          log::error(kLog, "event stream: unknown exception");
        }
        return false;
      },
      [this](bool) { streams.fetch_sub(1); });
}

bool WebView::Impl::streamStep(StreamSeen& seen, httplib::DataSink& sink) {
  uint64_t v = 0;
  StationSnapshot s;
  {
    std::unique_lock<std::mutex> l(m);
    changed.wait_for(l, kStreamKeepAlive, [&] { return stopping || version != seen.version; });
    if (stopping) return false;
    v = version;
    if (v != seen.version) s = snapshot;
  }
  std::string out;
  if (v != seen.version) {
    json j = statusJson(s, config->name, 0);
    j.erase("uptime_s");
    std::string event = "event: status\ndata: " + dump(j) + "\n\n";
    seen.version = v;
    if (event != seen.sent) {
      out = event;
      seen.sent = std::move(event);
    }
  }
  const auto now = std::chrono::steady_clock::now();
  if (out.empty() && now - seen.at >= kStreamKeepAlive) out = ": keep-alive\n\n";
  if (out.empty()) return true;  // called again at once: it waits for the next snapshot
  seen.at = now;
  if (!sink.write(out.data(), out.size())) return false;
  // A page needs no more than a few updates a second; the rest would only cost the cores.
  std::this_thread::sleep_for(kStreamPeriod);
  return true;
}

void WebView::Impl::scanPicture(const httplib::Request&, httplib::Response& res) {
  // Drawn on a web thread once per scan (or frame), kept for the next request.
  const auto serve = [&](uint64_t id, const std::function<cv::Mat()>& draw) {
    std::lock_guard<std::mutex> l(picture_m);
    if (picture_id != id) {
      std::vector<uchar> png;
      if (!cv::imencode(".png", draw(), png)) return sendError(res, 500, "the picture could not be encoded");
      picture_png.assign(png.begin(), png.end());
      picture_id = id;
    }
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Scan-Id", std::to_string(picture_id));
    res.set_content(picture_png, "image/png");
  };
  const auto snap = copy();
  if (const auto& view = snap.line_view) {
    // A conveyor station's: its camera's last frame, with what the vision found drawn on it.
    if (view->bgr.empty()) return sendError(res, 404, "no frame with a picture yet");
    return serve(view->frame, [&] {
      cv::Mat picture = view->bgr.clone();
      conveyor::drawBits(picture, view->bits);
      return picture;
    });
  }
  const auto& scan = snap.last_scan;
  if (!scan || scan->frame.depth.empty()) return sendError(res, 404, "no scan with a picture yet");
  serve(scan->id, [&] {
    const perception::PartModel* model = nullptr;
    if (models && scan->part_index >= 0 && static_cast<size_t>(scan->part_index) < models->size())
      model = &(*models)[static_cast<size_t>(scan->part_index)];
    return scan->result ? perception::renderResult(scan->frame, *scan->result, model, config->gripper.stroke_mm)
                        : perception::colorizeDepth(scan->frame);
  });
}

void WebView::Impl::scanFile(const httplib::Request& req, httplib::Response& res) {
  const auto dir = scanFolder(req.matches[1].str());
  if (!dir) return sendError(res, 404, "no such scan");
  const std::string file = req.matches[2].str();
  const auto it = std::find_if(kScanFiles.begin(), kScanFiles.end(), [&](const auto& f) { return f.first == file; });
  if (it == kScanFiles.end()) return sendError(res, 404, "a scan holds only annotated.png, depth.png, camera.yaml, result.json, reason.txt");
  std::error_code ec;
  if (!fs::is_regular_file(fs::symlink_status(*dir / file, ec))) return sendError(res, 404, file + " is not in this scan");
  res.set_content(readFile(*dir / file), it->second.c_str());
}

void WebView::Impl::scanArchive(const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1].str();
  const auto dir = scanFolder(id);
  if (!dir) return sendError(res, 404, "no such scan");
  size_t total = kArchiveSlack;
  std::error_code ec;
  for (const auto& f : kScanFiles)
    total += fs::is_regular_file(fs::symlink_status(*dir / f.first, ec)) ? fs::file_size(*dir / f.first, ec) + kArchivePerFile : 0;
  struct archive* a = archive_write_new();
  archive_write_set_format_pax_restricted(a);
  std::string out;
  out.resize(total);
  size_t used = 0;
  bool ok = archive_write_open_memory(a, out.data(), out.size(), &used) == ARCHIVE_OK;
  for (const auto& [file, type] : kScanFiles) {
    const fs::path p = *dir / file;
    if (!ok || !fs::is_regular_file(fs::symlink_status(p, ec))) continue;
    const std::string data = readFile(p);
    struct archive_entry* e = archive_entry_new();
    archive_entry_set_pathname(e, (id + "/" + file).c_str());
    archive_entry_set_size(e, static_cast<la_int64_t>(data.size()));
    archive_entry_set_filetype(e, AE_IFREG);
    archive_entry_set_perm(e, 0644);
    archive_entry_set_mtime(e, std::time(nullptr), 0);
    ok = archive_write_header(a, e) == ARCHIVE_OK &&
         archive_write_data(a, data.data(), data.size()) == static_cast<la_ssize_t>(data.size());
    archive_entry_free(e);
  }
  ok = archive_write_close(a) == ARCHIVE_OK && ok;
  const std::string why = ok ? "" : archive_error_string(a) ? archive_error_string(a) : "unknown";
  archive_write_free(a);
  if (!ok) return sendError(res, 500, "the archive could not be written: " + why);
  out.resize(used);
  res.set_header("Content-Disposition", "attachment; filename=\"scan-" + id + ".tar\"");
  res.set_content(out, "application/x-tar");
}

void WebView::Impl::metrics(httplib::Response& res) {
  const StationSnapshot s = copy();
  const auto& c = s.counters;
  std::ostringstream o;
  // Counters as integers, however large; times with their fraction (never 1.23457e+06).
  const auto num = [](double v) {
    char out[48];
    if (v == std::floor(v) && std::abs(v) < 1e15) std::snprintf(out, sizeof out, "%lld", static_cast<long long>(v));
    else std::snprintf(out, sizeof out, "%.6f", v);
    return std::string(out);
  };
  const auto metric = [&](const char* name, const char* type, const char* help, double v) {
    o << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n" << name << " " << num(v) << "\n";
  };
  metric("picker_state", "gauge", "PackML state number (docs/packml.md)", static_cast<int>(s.state));
  metric("picker_unit_mode", "gauge", "unit mode: 1 Production, 2 Maintenance, 3 Manual", static_cast<int>(s.unit_mode));
  metric("picker_stop_reason", "gauge", "StopReason code (docs/plc-interface.md)", static_cast<int>(s.stop_reason));
  metric("picker_warning", "gauge", "Warning code (docs/plc-interface.md)", static_cast<int>(s.warning));
  metric("picker_parts_placed_total", "counter", "parts placed", c.parts_placed);
  metric("picker_parts_failed_total", "counter", "failed grasp attempts", c.parts_failed);
  metric("picker_grasp_attempts_total", "counter", "gripper closes on a part commanded", c.grasp_attempts);
  metric("picker_cycles_total", "counter", "pick cycles finished", c.cycles);
  metric("picker_bins_exchanged_total", "counter", "bins exchanged", c.bins_exchanged);
  metric("picker_last_cycle_seconds", "gauge", "the last cycle's time", c.last_cycle_ms / 1000.0);
  metric("picker_last_perception_seconds", "gauge", "the last scan's capture and perception time", c.last_perception_ms / 1000.0);
  metric("picker_faults", "gauge", "faults in the fault log", static_cast<double>(s.faults.size()));
  metric("picker_web_streams", "gauge", "live pages watching", streams.load());
  o << "# HELP picker_state_seconds_total time spent in each PackML state\n# TYPE picker_state_seconds_total counter\n";
  for (int v = 1; v <= packml::kStateCount; ++v)
    o << "picker_state_seconds_total{state=\"" << packml::name(static_cast<packml::State>(v)) << "\"} "
      << num(c.state_time_s[static_cast<size_t>(v)]) << "\n";
  o << "# HELP picker_device_up 1 when the device is connected and without fault\n# TYPE picker_device_up gauge\n";
  for (const auto& d : s.devices) o << "picker_device_up{device=\"" << d.name << "\"} " << (d.ok ? 1 : 0) << "\n";
  res.set_content(o.str(), "text/plain; version=0.0.4");
}

void WebView::Impl::routes() {
  auto& s = server;
  for (const auto& asset : assets()) {
    const std::string path = asset.path == "index.html" ? "/" : "/" + asset.path;
    s.Get(path, [&asset](const httplib::Request&, httplib::Response& res) {
      res.set_content(asset.data, asset.size, asset.content_type);
    });
  }
  s.Get("/api/v1/status", [this](const httplib::Request&, httplib::Response& res) {
    sendJson(res, statusJson(copy(), config->name, uptime()));
  });
  s.Get("/api/v1/events", [this](const httplib::Request&, httplib::Response& res) { events(res); });
  s.Get("/api/v1/cycles", [this](const httplib::Request&, httplib::Response& res) {
    json out = json::array();
    {
      std::lock_guard<std::mutex> l(m);
      for (const auto& c : cycles) out.push_back({{"cycle", c.n}, {"cycle_ms", c.cycle_ms}, {"perception_ms", c.perception_ms}});
    }
    sendJson(res, {{"cycles", out}});
  });
  s.Get("/api/v1/faults", [this](const httplib::Request&, httplib::Response& res) { sendJson(res, faultsJson(copy())); });
  s.Get("/api/v1/scan", [this](const httplib::Request&, httplib::Response& res) {
    const auto snap = copy();
    if (snap.line_view) return sendJson(res, lineJson(*snap.line_view));
    const auto scan = snap.last_scan;
    if (!scan) return sendError(res, 404, "no scan yet");
    sendJson(res, scanJson(*scan, *config));
  });
  s.Get("/api/v1/scan/picture.png", [this](const httplib::Request& req, httplib::Response& res) { scanPicture(req, res); });
  s.Get("/api/v1/scans", [this](const httplib::Request&, httplib::Response& res) {
    std::vector<fs::path> dirs;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(config->diagnostics.scan_folder, ec))
      if (std::regex_match(e.path().filename().string(), kScanId) && fs::is_directory(e.symlink_status())) dirs.push_back(e.path());
    std::sort(dirs.rbegin(), dirs.rend());  // newest first
    json out = json::array();
    for (const auto& d : dirs) {
      // Only the scan's own files, never what a link in it points to.
      const auto own = [&](const char* f) { return fs::is_regular_file(fs::symlink_status(d / f, ec)); };
      std::string reason = own("reason.txt") ? readFile(d / "reason.txt") : "";
      while (!reason.empty() && reason.back() == '\n') reason.pop_back();
      json files = json::array();
      for (const auto& [f, type] : kScanFiles)
        if (own(f.c_str())) files.push_back(f);
      const std::string id = d.filename().string();
      out.push_back({{"id", id}, {"time", id.substr(0, kStampChars)}, {"reason", reason}, {"files", files}});
    }
    sendJson(res, {{"folder", config->diagnostics.scan_folder}, {"scans", out}});
  });
  s.Get(R"(/api/v1/scans/([^/]+)/archive\.tar)", [this](const httplib::Request& req, httplib::Response& res) { scanArchive(req, res); });
  s.Get(R"(/api/v1/scans/([^/]+)/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) { scanFile(req, res); });
  s.Get("/api/v1/interface", [](const httplib::Request&, httplib::Response& res) { sendJson(res, interfaceJson()); });
  s.Get("/api/v1/config", [this](const httplib::Request&, httplib::Response& res) { sendJson(res, configJson(*config)); });
  s.Get("/api/v1/calibration", [this](const httplib::Request&, httplib::Response& res) { sendJson(res, calibrationJson(*config)); });
  s.Get("/api/v1/calibration/report.png", [this](const httplib::Request&, httplib::Response& res) {
    if (config->camera.calibration_file.empty()) return sendError(res, 404, "no calibration file configured");
    const std::string png = reportStem(config->camera.calibration_file) + ".png";
    if (!fs::is_regular_file(png)) return sendError(res, 404, png + " does not exist");
    res.set_content(readFile(png), "image/png");
  });
  s.Post("/api/v1/command", [this](const httplib::Request& req, httplib::Response& res) { command(req, res); });
  s.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) { metrics(res); });

  s.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) {
      const std::string why = res.status == 404   ? "no such page or endpoint"
                              : res.status == 413 ? "the body is too large"
                              : res.status == 414 ? "the request line is too long"
                              : res.status == 400 ? "bad request"
                                                  : "error " + std::to_string(res.status);
      res.set_content(dump(json{{"error", why}}), "application/json");
    }
  });
  s.set_exception_handler([](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "unknown";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    log::error(kLog, req.method + " " + req.path + ": " + what);
    sendError(res, 500, "internal error: " + what);
  });
  // cpp-httplib limits a body only by its Content-Length: a chunked or compressed one would be
  // read whole, however large. Neither is needed here, so neither is read.
  s.set_pre_routing_handler([](const httplib::Request& req, httplib::Response& res) {
    const char* why = req.has_header("Transfer-Encoding")                      ? "send a body with Content-Length, not chunked"
                      : req.has_header("Content-Encoding")                     ? "send the body uncompressed"
                      : req.method == "POST" && !req.has_header("Content-Length") ? "a POST needs a Content-Length"
                                                                                   : nullptr;
    if (!why) return httplib::Server::HandlerResponse::Unhandled;
    sendError(res, req.has_header("Content-Encoding") ? 415 : 411, why);
    res.set_header("Connection", "close");  // the unread body must not be taken for the next request
    return httplib::Server::HandlerResponse::Handled;
  });
  s.set_post_routing_handler([](const httplib::Request&, httplib::Response& res) {
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Content-Security-Policy", "default-src 'self'; img-src 'self' data:");
    if (!res.has_header("Cache-Control")) res.set_header("Cache-Control", "no-cache");
  });
}

WebView::WebView() : impl_(std::make_unique<Impl>()) {}

WebView::~WebView() {
  {
    // Under the lock, so that no stream waits past its check of `stopping`, and the browsers
    // waiting on a command hear why at once.
    std::lock_guard<std::mutex> l(impl_->m);
    impl_->stopping = true;
    for (auto& p : impl_->pending) p.answer.set_value({false, "pickerd is stopping"});
    impl_->pending.clear();
  }
  impl_->changed.notify_all();
  impl_->server.stop();
  if (impl_->listener.joinable()) impl_->listener.join();
}

Expected<std::unique_ptr<WebView>> WebView::start(const StationConfig& config,
                                                  const std::vector<perception::PartModel>* models) {
  std::unique_ptr<WebView> v(new WebView());
  auto& d = *v->impl_;
  d.config = &config;
  d.models = models;
  const size_t threads = static_cast<size_t>(config.web.max_clients);
  d.server.new_task_queue = [threads, &d] { return new BoundedPool(threads, d.stopping); };
  d.server.set_read_timeout(kIoTimeout);
  d.server.set_write_timeout(kIoTimeout);
  d.server.set_keep_alive_timeout(kIoTimeout.count());
  d.server.set_payload_max_length(kMaxBody);
  // SO_REUSEADDR only: cpp-httplib's default adds SO_REUSEPORT, with which a second pickerd on
  // the same port would bind too and share the browsers with the first.
  d.server.set_socket_options([](socket_t sock) {
    const int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  d.routes();
  const std::string& host = config.web.bind_address;
  if (config.web.port == 0) {
    d.port = d.server.bind_to_any_port(host);
    if (d.port <= 0) return Error{"web: cannot listen on " + host + ": " + std::strerror(errno)};
  } else {
    if (!d.server.bind_to_port(host, config.web.port))
      return Error{"web: cannot listen on " + host + ":" + std::to_string(config.web.port) + ": " + std::strerror(errno) +
                   " (web.port; web.enabled: false turns the view off)"};
    d.port = config.web.port;
  }
  d.listener = std::thread([&d] {
    try {
      d.server.listen_after_bind();
    } catch (const std::exception& e) {
      log::error(kLog, std::string("the web view stopped: ") + e.what());
    } catch (...) {
      log::error(kLog, "the web view stopped: unknown exception");
    }
    d.listen_ended = true;
  });
  // Until the listener runs, stop() would find nothing to stop and the destructor would wait on
  // it for ever.
  while (!d.server.is_running() && !d.listen_ended) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return v;
}

int WebView::port() const { return impl_->port; }

void WebView::publish(StationSnapshot snapshot) {
  auto& d = *impl_;
  {
    std::lock_guard<std::mutex> l(d.m);
    const auto& c = snapshot.counters;
    if (c.cycles != d.snapshot.counters.cycles && c.cycles > 0) {
      d.cycles.push_back({c.cycles, c.last_cycle_ms, c.last_perception_ms});
      if (d.cycles.size() > kHistory) d.cycles.pop_front();
    }
    d.snapshot = std::move(snapshot);
    ++d.version;
  }
  d.changed.notify_all();
}

void WebView::takeCommands(const std::function<CommandOutcome(Command)>& execute) {
  std::deque<Impl::Pending> todo;
  {
    std::lock_guard<std::mutex> l(impl_->m);
    if (impl_->pending.empty()) return;
    todo.swap(impl_->pending);
  }
  for (auto& p : todo) {
    CommandOutcome out;
    try {
      out = execute(p.command);
    } catch (const std::exception& e) {
      out = {false, std::string("internal error: ") + e.what()};
    }
    p.answer.set_value(out);
  }
}

}  // namespace picker::web
