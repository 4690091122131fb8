#include "services/web/web_view.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <httplib.h>
#include <openssl/crypto.h>
#include <openssl/sha.h>
#include <sys/stat.h>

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

#include "core/log.hpp"
#include "perception/result_io.hpp"
#include "services/web/bounded_pool.hpp"
#include "services/web/web_assets.hpp"
#include "services/web/web_json.hpp"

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

}  // namespace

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
  metric("picker_pushes_total", "counter", "parts pushed over when none could be grasped, or every grasp had failed", c.pushes);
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
