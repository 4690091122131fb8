// The web view's API against a real HTTP client (cpp-httplib's) and raw sockets: the schema of
// each endpoint, who may command, and hostile requests.
#include "services/web/web_view.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "calibration/calibration_file.hpp"
#include "io/modbus/register_map.hpp"
#include "unit/temp_dir.hpp"

namespace picker::web {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kToken = "0123456789abcdef0123456789abcdef";

class WebViewTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto c = loadStationConfig(std::string(PICKER_SOURCE_DIR) + "/firmware_cfg/station.yaml");
    ASSERT_TRUE(c) << c.error().message;
    config = c.value();
    config.web.port = 0;
    config.web.max_streams = 4;
    config.web.token_file = (dir.path / "web-token").string();
    config.diagnostics.scan_folder = (dir.path / "scans").string();
    fs::create_directories(config.diagnostics.scan_folder);
    writeToken(kToken, 0600);
    auto v = WebView::start(config, nullptr);
    ASSERT_TRUE(v) << v.error().message;
    view = std::move(v.value());
    publish();
  }

  void writeToken(const std::string& token, fs::perms perms) {
    std::ofstream(config.web.token_file) << token << "\n";
    fs::permissions(config.web.token_file, perms);
  }
  void writeToken(const std::string& token, int mode) { writeToken(token, static_cast<fs::perms>(mode)); }

  void publish(packml::UnitMode mode = packml::UnitMode::kProduction, packml::State state = packml::State::kStopped) {
    snapshot.unit_mode = mode;
    snapshot.state = state;
    view->publish(snapshot);
  }

  httplib::Client client() {
    httplib::Client c("127.0.0.1", view->port());
    c.set_read_timeout(std::chrono::seconds(10));
    return c;
  }

  // POSTs a command while a thread plays the supervisor's loop, carrying out what is queued.
  httplib::Result command(const std::string& body, const std::string& token, std::vector<Command>* executed = nullptr,
                          CommandOutcome outcome = {true, ""}) {
    std::atomic<bool> done{false};
    std::thread loop([&] {
      while (!done) {
        view->takeCommands([&](Command c) {
          if (executed) executed->push_back(c);
          return outcome;
        });
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    });
    httplib::Headers h;
    if (!token.empty()) h.emplace("Authorization", "Bearer " + token);
    auto c = client();
    auto r = c.Post("/api/v1/command", h, body, "application/json");
    done = true;
    loop.join();
    return r;
  }

  fs::path makeScan(const std::string& id, const std::string& reason) {
    const fs::path d = fs::path(config.diagnostics.scan_folder) / id;
    fs::create_directories(d);
    std::ofstream(d / "reason.txt") << reason << "\n";
    std::ofstream(d / "result.json") << "{\"objects\":[]}\n";
    std::ofstream(d / "camera.yaml") << "width: 4\n";
    return d;
  }

  TempDir dir;
  StationConfig config;
  StationSnapshot snapshot;
  std::unique_ptr<WebView> view;
};

json body(const httplib::Result& r) { return json::parse(r->body); }

TEST_F(WebViewTest, StatusCarriesTheDocumentedFields) {
  snapshot.counters.parts_placed = 7;
  snapshot.counters.parts_failed = 1;
  snapshot.counters.last_cycle_ms = 5500;
  snapshot.stop_reason = StopReason::kBinEmpty;
  snapshot.warning = Warning::kNothingFound;
  snapshot.devices = {{"camera", true, "connected"}, {"robot", false, "not connected"}};
  snapshot.step = "descend";
  publish(packml::UnitMode::kMaintenance, packml::State::kSuspended);
  auto r = client().Get("/api/v1/status");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json");
  const json j = body(r);
  EXPECT_EQ(j["api"], 1);
  EXPECT_EQ(j["state"]["code"], 5);
  EXPECT_EQ(j["state"]["name"], "Suspended");
  EXPECT_EQ(j["unit_mode"]["code"], 2);
  EXPECT_EQ(j["unit_mode"]["name"], "Maintenance");
  EXPECT_EQ(j["stop_reason"]["code"], 3);
  EXPECT_EQ(j["stop_reason"]["text"], text(StopReason::kBinEmpty));
  EXPECT_EQ(j["warning"]["code"], 3);
  EXPECT_EQ(j["parts_placed"], 7);
  EXPECT_EQ(j["step"], "descend");
  EXPECT_EQ(j["parts_failed"], 1);
  EXPECT_DOUBLE_EQ(j["cycle_ms"].get<double>(), 5500);
  EXPECT_EQ(j["station"], config.name);
  ASSERT_EQ(j["devices"].size(), 2u);
  EXPECT_EQ(j["devices"][1]["name"], "robot");
  EXPECT_FALSE(j["devices"][1]["ok"].get<bool>());
  for (const char* key : {"grasp_attempts", "cycles", "perception_ms", "last_scan_id", "faults", "uptime_s", "version"})
    EXPECT_TRUE(j.contains(key)) << key;
}

TEST_F(WebViewTest, TheStationPageAndItsFilesAreServedAndNothingFromOutside) {
  auto c = client();
  auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("id=\"packml\""), std::string::npos);
  // Every script and style the page names is served by pickerd itself.
  for (const char* path : {"/app.js", "/style.css"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 200) << path;
    // No address outside the station, but for the name of SVG's XML namespace, which is not fetched.
    std::string text = r->body;
    for (size_t at; (at = text.find("http://www.w3.org/2000/svg")) != std::string::npos;) text.erase(at, 26);
    EXPECT_EQ(text.find("http://"), std::string::npos) << path;
    EXPECT_EQ(r->body.find("https://"), std::string::npos) << path;
  }
  EXPECT_EQ(page->body.find("https://"), std::string::npos);
  EXPECT_NE(page->get_header_value("Content-Security-Policy").find("default-src 'self'"), std::string::npos);
  auto missing = c.Get("/nothing-here");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
  EXPECT_TRUE(body(missing).contains("error"));
}

TEST_F(WebViewTest, EveryEndpointAnswersItsSchema) {
  auto c = client();
  auto iface = c.Get("/api/v1/interface");
  ASSERT_TRUE(iface);
  const json i = body(iface);
  EXPECT_EQ(i["registers"].size(), plc::registerMap().size());
  EXPECT_EQ(i["states"].size(), static_cast<size_t>(packml::kStateCount));
  EXPECT_EQ(i["transitions"].size(), packml::kTransitions.size() + packml::kCompletions.size());
  EXPECT_EQ(i["stop_reasons"].size(), allStopReasons().size());
  EXPECT_EQ(i["warnings"].size(), allWarnings().size());

  auto cfg = c.Get("/api/v1/config");
  ASSERT_TRUE(cfg);
  const json k = body(cfg);
  EXPECT_EQ(k["file"], config.source_file);
  bool found = false;
  for (const auto& e : k["entries"])
    if (e["key"] == "plc.port") {
      found = true;
      EXPECT_EQ(e["value"], "1502");
      EXPECT_GT(e["line"].get<int>(), 1);
      EXPECT_FALSE(e["meaning"].get<std::string>().empty());
    }
  EXPECT_TRUE(found) << "plc.port not listed";

  auto cal = c.Get("/api/v1/calibration");
  ASSERT_TRUE(cal);
  EXPECT_EQ(body(cal)["base_T_camera"].size(), 4u);

  auto faults = c.Get("/api/v1/faults");
  ASSERT_TRUE(faults);
  EXPECT_TRUE(body(faults)["faults"].is_array());

  auto cycles = c.Get("/api/v1/cycles");
  ASSERT_TRUE(cycles);
  EXPECT_TRUE(body(cycles)["cycles"].empty());

  auto scan = c.Get("/api/v1/scan");
  ASSERT_TRUE(scan);
  EXPECT_EQ(scan->status, 404);  // none yet

  auto metrics = c.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  EXPECT_NE(metrics->get_header_value("Content-Type").find("text/plain"), std::string::npos);
  for (const char* line : {"\npicker_state 2\n", "\npicker_parts_placed_total 0\n", "# TYPE picker_parts_placed_total counter",
                           "picker_state_seconds_total{state=\"Execute\"}"})
    EXPECT_NE(metrics->body.find(line), std::string::npos) << line;
}

TEST_F(WebViewTest, CyclesAndFaultsAreKeptAsTheSupervisorPublishesThem) {
  for (uint32_t n = 1; n <= 120; ++n) {
    snapshot.counters.cycles = n;
    snapshot.counters.last_cycle_ms = 5000 + n;
    view->publish(snapshot);
  }
  snapshot.faults.push_back({StopReason::kCameraLost, "camera disconnected", "camera", std::chrono::system_clock::now()});
  view->publish(snapshot);
  auto c = client();
  const json cycles = body(c.Get("/api/v1/cycles"))["cycles"];
  ASSERT_EQ(cycles.size(), 100u);  // the last 100
  EXPECT_EQ(cycles.front()["cycle"], 21);
  EXPECT_EQ(cycles.back()["cycle"], 120);
  EXPECT_DOUBLE_EQ(cycles.back()["cycle_ms"].get<double>(), 5120);
  const json faults = body(c.Get("/api/v1/faults"))["faults"];
  ASSERT_EQ(faults.size(), 1u);
  EXPECT_EQ(faults[0]["code"], static_cast<int>(StopReason::kCameraLost));
  EXPECT_EQ(faults[0]["component"], "camera");
  EXPECT_EQ(body(c.Get("/api/v1/status"))["last_fault"]["text"], "camera disconnected");
}

TEST_F(WebViewTest, TheLastScanComesWithItsPicture) {
  auto scan = std::make_shared<ScanRecord>();
  scan->id = 3;
  scan->time = std::chrono::system_clock::now();
  scan->frame.intrinsics = config.camera.intrinsics;
  scan->frame.depth.assign(static_cast<size_t>(config.camera.intrinsics.width * config.camera.intrinsics.height), 900);
  PerceptionResult r;
  PerceivedPart p;
  p.camera_T_part = Pose::Identity();
  p.camera_T_part.translation() = Eigen::Vector3d(10, 20, 800);
  p.score = 0.9;
  r.objects.push_back(p);
  r.timing_ms["total"] = 120;
  scan->result = r;
  snapshot.last_scan = scan;
  view->publish(snapshot);
  auto c = client();
  auto j = c.Get("/api/v1/scan");
  ASSERT_TRUE(j);
  ASSERT_EQ(j->status, 200);
  const json s = body(j);
  EXPECT_EQ(s["id"], 3);
  EXPECT_EQ(s["objects"].size(), 1u);
  EXPECT_DOUBLE_EQ(s["objects"][0]["position_mm"][2].get<double>(), 800);
  EXPECT_TRUE(s["has_picture"].get<bool>());
  EXPECT_EQ(s["part"], config.parts[0].name);
  auto png = c.Get("/api/v1/scan/picture.png");
  ASSERT_TRUE(png);
  ASSERT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("X-Scan-Id"), "3");
  const cv::Mat img = cv::imdecode(std::vector<uchar>(png->body.begin(), png->body.end()), cv::IMREAD_COLOR);
  EXPECT_EQ(img.cols, config.camera.intrinsics.width);
  EXPECT_EQ(img.rows, config.camera.intrinsics.height);
}

// A conveyor station's "scan" is its camera's last frame: the bits found in it, and the picture
// with them drawn.
TEST_F(WebViewTest, AConveyorStationShowsItsCamerasLastFrame) {
  auto v = std::make_shared<conveyor::LineView>();
  v->frame = 41;
  v->time = std::chrono::system_clock::now();
  v->bgr = cv::Mat(480, 640, CV_8UC3, cv::Scalar(60, 60, 60));
  conveyor::BitResult b;
  b.class_name = "PH2";
  b.class_id = 9;
  b.score = 0.97f;
  b.box_px = {300, 200, 120, 30};
  b.oriented = true;
  b.rect_px = cv::RotatedRect({360, 215}, {110, 24}, 0);
  b.center_px = {360, 215};
  b.position_mm = {10.5, -3.25};
  b.angle_deg = 0.5;
  b.heading_deg = 180.5;
  v->bits = {b};
  v->tracked = 3;
  snapshot.line_view = v;
  view->publish(snapshot);
  auto c = client();
  auto st = c.Get("/api/v1/status");
  ASSERT_TRUE(st);
  EXPECT_EQ(body(st)["last_scan_id"], 41);
  auto j = c.Get("/api/v1/scan");
  ASSERT_TRUE(j);
  ASSERT_EQ(j->status, 200);
  const json s = body(j);
  EXPECT_EQ(s["kind"], "conveyor");
  EXPECT_EQ(s["id"], 41);
  EXPECT_EQ(s["tracked"], 3);
  ASSERT_EQ(s["bits"].size(), 1u);
  EXPECT_EQ(s["bits"][0]["class"], "PH2");
  EXPECT_DOUBLE_EQ(s["bits"][0]["position_mm"][1].get<double>(), -3.25);
  EXPECT_DOUBLE_EQ(s["bits"][0]["heading_deg"].get<double>(), 180.5);
  auto png = c.Get("/api/v1/scan/picture.png");
  ASSERT_TRUE(png);
  ASSERT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("X-Scan-Id"), "41");
  const cv::Mat img = cv::imdecode(std::vector<uchar>(png->body.begin(), png->body.end()), cv::IMREAD_COLOR);
  ASSERT_EQ(img.size(), cv::Size(640, 480));
  // The bit is drawn: the picture differs from the bare frame around it, not far from it.
  cv::Mat diff;
  cv::absdiff(img, v->bgr, diff);
  EXPECT_GT(cv::countNonZero(diff.reshape(1)(cv::Rect(290 * 3, 190, 140 * 3, 50))), 0);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)(cv::Rect(0, 400, 100 * 3, 80))), 0);
}

TEST_F(WebViewTest, CommandsAreRefusedInProductionAndWithoutTheToken) {
  std::vector<Command> executed;
  publish(packml::UnitMode::kProduction);
  auto r = command(R"({"command":"reset"})", kToken, &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_NE(body(r)["error"].get<std::string>().find("Production"), std::string::npos);

  publish(packml::UnitMode::kMaintenance);
  r = command(R"({"command":"reset"})", "", &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401);
  EXPECT_NE(body(r)["error"].get<std::string>().find("no token"), std::string::npos);
  r = command(R"({"command":"reset"})", "not-the-token", &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401);
  EXPECT_EQ(body(r)["error"], "wrong token");
  r = command(R"({"command":"reset"})", std::string(kToken) + "0", &executed);  // the token is a prefix
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401);
  EXPECT_TRUE(executed.empty());

  r = command(R"({"command":"reset"})", kToken, &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  EXPECT_TRUE(body(r)["accepted"].get<bool>());
  publish(packml::UnitMode::kManual);
  r = command(R"({"command":"gripper_close"})", kToken, &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(executed, (std::vector<Command>{Command::kReset, Command::kGripperClose}));

  // The station's own refusal comes back with its reason.
  r = command(R"({"command":"start"})", kToken, &executed, {false, "start is not allowed in state Stopped"});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 409);
  EXPECT_EQ(body(r)["error"], "start is not allowed in state Stopped");
}

TEST_F(WebViewTest, ABadCommandBodyOrTokenFileIsRefusedWithWhy) {
  publish(packml::UnitMode::kMaintenance);
  std::vector<Command> executed;
  auto r = command("reset", kToken, &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  r = command(R"({"command":"fly"})", kToken, &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(body(r)["error"].get<std::string>().find("reset, start, stop"), std::string::npos);
  r = command(R"({"command":["reset"]})", kToken, &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);

  writeToken(kToken, 0644);  // readable by others: not a secret any more
  r = command(R"({"command":"reset"})", kToken, &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_NE(body(r)["error"].get<std::string>().find("mode 0644"), std::string::npos);
  EXPECT_NE(body(r)["error"].get<std::string>().find("chmod 600"), std::string::npos);
  fs::remove(config.web.token_file);
  r = command(R"({"command":"reset"})", kToken, &executed);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_NE(body(r)["error"].get<std::string>().find("does not exist"), std::string::npos);
  EXPECT_TRUE(executed.empty());
}

TEST_F(WebViewTest, ACommandNobodyTakesIsAnswered503) {
  publish(packml::UnitMode::kMaintenance);
  auto r = client().Post("/api/v1/command", {{"Authorization", std::string("Bearer ") + kToken}}, R"({"command":"stop"})",
                         "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
  EXPECT_NE(body(r)["error"].get<std::string>().find("withdrawn"), std::string::npos);
  // A browser told 503 never sees its command happen later.
  std::vector<Command> executed;
  view->takeCommands([&](Command c) {
    executed.push_back(c);
    return CommandOutcome{true, ""};
  });
  EXPECT_TRUE(executed.empty());
}

TEST_F(WebViewTest, SavedScansAreListedAndDownloaded) {
  makeScan("20261220T050000-000001", "grasp failed: the part slipped");
  makeScan("20261220T050100-000002", "no parts found");
  auto c = client();
  const json list = body(c.Get("/api/v1/scans"));
  ASSERT_EQ(list["scans"].size(), 2u);
  EXPECT_EQ(list["scans"][0]["id"], "20261220T050100-000002");  // newest first
  EXPECT_EQ(list["scans"][1]["reason"], "grasp failed: the part slipped");
  auto file = c.Get("/api/v1/scans/20261220T050000-000001/reason.txt");
  ASSERT_TRUE(file);
  EXPECT_EQ(file->status, 200);
  EXPECT_EQ(file->body, "grasp failed: the part slipped\n");

  auto tar = c.Get("/api/v1/scans/20261220T050000-000001/archive.tar");
  ASSERT_TRUE(tar);
  ASSERT_EQ(tar->status, 200);
  EXPECT_EQ(tar->get_header_value("Content-Type"), "application/x-tar");
  struct archive* a = archive_read_new();
  archive_read_support_format_tar(a);
  ASSERT_EQ(archive_read_open_memory(a, tar->body.data(), tar->body.size()), ARCHIVE_OK);
  std::set<std::string> names;
  struct archive_entry* e = nullptr;
  while (archive_read_next_header(a, &e) == ARCHIVE_OK) names.insert(archive_entry_pathname(e));
  archive_read_free(a);
  EXPECT_EQ(names, (std::set<std::string>{"20261220T050000-000001/camera.yaml", "20261220T050000-000001/reason.txt",
                                          "20261220T050000-000001/result.json"}));
}

TEST_F(WebViewTest, NothingOutsideTheScanFolderIsServed) {
  makeScan("20261220T050000-000001", "no parts found");
  // A secret beside the scan folder, a folder that links out of it, a file that links out of a scan.
  std::ofstream(dir.path / "secret.txt") << "SECRET\n";
  fs::create_directory_symlink(dir.path, fs::path(config.diagnostics.scan_folder) / "20261220T050200-000003");
  fs::remove(fs::path(config.diagnostics.scan_folder) / "20261220T050000-000001" / "result.json");
  fs::create_symlink(dir.path / "secret.txt", fs::path(config.diagnostics.scan_folder) / "20261220T050000-000001" / "result.json");
  auto c = client();
  for (const std::string path : {
           "/api/v1/scans/../secret.txt", "/api/v1/scans/..%2Fsecret.txt", "/api/v1/scans/..%2F..%2Fsecret.txt",
           "/api/v1/scans/%2e%2e/secret.txt", "/api/v1/scans/%2E%2E%2Fsecret.txt/reason.txt",
           "/api/v1/scans/20261220T050000-000001/..%2F..%2Fsecret.txt", "/api/v1/scans/20261220T050000-000001/%2e%2e%2f%2e%2e%2fsecret.txt",
           "/api/v1/scans/20261220T050000-000001/../../secret.txt", "/api/v1/scans/20261220T050000-000001/result.json",
           "/api/v1/scans/20261220T050200-000003/secret.txt", "/api/v1/scans/20261220T050200-000003/reason.txt",
           "/api/v1/scans/20261220T050200-000003/archive.tar", "/api/v1/scans/%00/reason.txt", "/..%2f..%2fetc%2fpasswd",
           "/../../etc/passwd", "/api/v1/scans/....//....//etc/passwd", "/api/v1/scans/20261220T050000-000001%2F..%2F..%2Fsecret.txt/reason.txt"}) {
    auto r = c.Get(path);
    if (!r) continue;  // dropped: fine
    EXPECT_GE(r->status, 400) << path;
    EXPECT_LT(r->status, 500) << path;
    EXPECT_EQ(r->body.find("SECRET"), std::string::npos) << path;
    EXPECT_EQ(r->body.find("root:"), std::string::npos) << path;
  }
  // The linked folder is not listed either, nor the linked file.
  const json list = body(c.Get("/api/v1/scans"));
  ASSERT_EQ(list["scans"].size(), 1u);
  for (const auto& f : list["scans"][0]["files"]) EXPECT_NE(f, "result.json");
}

TEST_F(WebViewTest, OversizedRequestsAreRefused) {
  publish(packml::UnitMode::kMaintenance);
  auto c = client();
  auto big = c.Post("/api/v1/command", {{"Authorization", std::string("Bearer ") + kToken}}, std::string(1 << 20, 'x'),
                    "application/json");
  if (big) {
    EXPECT_EQ(big->status, 413);
  }
  auto header = c.Get("/api/v1/status", {{"X-Big", std::string(64 << 10, 'y')}});
  if (header) {
    EXPECT_GE(header->status, 400);
  }
  auto uri = c.Get("/api/v1/status?" + std::string(64 << 10, 'z'));
  if (uri) {
    EXPECT_GE(uri->status, 400);
  }
  // And the view still answers.
  auto ok = client().Get("/api/v1/status");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200);
}

int connectTo(int port);

// What a raw request gets back: the status line's code, or 0 when the connection closed first.
int rawStatus(int port, const std::string& request) {
  const int fd = connectTo(port);
  if (fd < 0) return -1;
  ::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  timeval tv{10, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  char buf[64] = {};
  const ssize_t n = ::recv(fd, buf, sizeof buf - 1, 0);
  ::close(fd);
  return n > 12 ? std::atoi(buf + 9) : 0;
}

TEST_F(WebViewTest, BodiesWithoutALengthOrCompressedAreNotRead) {
  // cpp-httplib would read these whole, however large: they are refused before a byte is read.
  const std::string auth = std::string("Authorization: Bearer ") + kToken + "\r\n";
  EXPECT_EQ(rawStatus(view->port(), "POST /api/v1/command HTTP/1.1\r\nHost: x\r\n" + auth +
                                        "Transfer-Encoding: chunked\r\n\r\n1000\r\n" + std::string(64, 'x')),
            411);
  EXPECT_EQ(rawStatus(view->port(), "POST /api/v1/command HTTP/1.1\r\nHost: x\r\n" + auth +
                                        "Content-Encoding: br\r\nContent-Length: 10\r\n\r\n0123456789"),
            415);
  EXPECT_EQ(rawStatus(view->port(), "POST /api/v1/command HTTP/1.1\r\nHost: x\r\n" + auth + "\r\n{\"command\""), 411);
  EXPECT_EQ(rawStatus(view->port(), "GET /api/v1/status HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"), 411);
  EXPECT_EQ(rawStatus(view->port(), "GET /api/v1/status HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"), 200);
}

TEST_F(WebViewTest, CountersPrintWholeAndTextsThatAreNotUtf8AreReplaced) {
  snapshot.counters.parts_placed = 123456789;
  snapshot.counters.state_time_s[static_cast<size_t>(packml::State::kExecute)] = 2345678.25;
  snapshot.faults.push_back({StopReason::kRobotFault, std::string("controller says \xff\xfe"), "robot",
                             std::chrono::system_clock::now()});
  view->publish(snapshot);
  auto c = client();
  auto m = c.Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_NE(m->body.find("\npicker_parts_placed_total 123456789\n"), std::string::npos) << m->body;
  EXPECT_NE(m->body.find("picker_state_seconds_total{state=\"Execute\"} 2345678.250000\n"), std::string::npos);
  auto s = c.Get("/api/v1/status");
  ASSERT_TRUE(s);
  EXPECT_EQ(s->status, 200);
  EXPECT_NE(body(s)["last_fault"]["text"].get<std::string>().find("controller says"), std::string::npos);
  auto f = c.Get("/api/v1/faults");
  ASSERT_TRUE(f);
  EXPECT_EQ(f->status, 200);
}

int connectTo(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

TEST_F(WebViewTest, FiftySlowClientsNeitherStopTheViewNorReachTheTick) {
  // A tick goes on publishing while 50 clients each send a request's first bytes and then nothing.
  std::atomic<bool> stop{false};
  std::atomic<long long> slowest_publish_us{0};
  std::thread tick([&] {
    while (!stop) {
      const auto t0 = std::chrono::steady_clock::now();
      view->publish(snapshot);
      const long long us = std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0).count();
      if (us > slowest_publish_us) slowest_publish_us = us;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  });
  std::vector<int> slow;
  for (int i = 0; i < 50; ++i) {
    const int fd = connectTo(view->port());
    ASSERT_GE(fd, 0);
    const char* partial = "GET /api/v1/status HTTP/1.1\r\nHost: x\r\n";
    ASSERT_GT(::send(fd, partial, std::strlen(partial), MSG_NOSIGNAL), 0);
    slow.push_back(fd);
  }
  // The server drops them once they are silent past its read timeout; a request meanwhile is
  // served when a thread frees up.
  auto ok = client().Get("/api/v1/status");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200);
  size_t dropped = 0;
  for (int fd : slow) {
    timeval tv{15, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    char buf[256];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    // Closed (0), reset, or answered with a 4xx: never served a page, never left hanging.
    if (n == 0 || (n < 0 && errno == ECONNRESET) || (n > 9 && buf[9] == '4')) ++dropped;
    ::close(fd);
  }
  EXPECT_EQ(dropped, slow.size());
  stop = true;
  tick.join();
  // A tick's publish waits on nothing a client holds (it would be seconds, a read timeout, if it did).
  EXPECT_LT(slowest_publish_us.load(), 200000);
}

TEST_F(WebViewTest, TheEventStreamSendsEachNewStatusAndIsBounded) {
  std::string received;
  std::atomic<bool> got{false};
  std::thread reader([&] {
    httplib::Client c("127.0.0.1", view->port());
    c.set_read_timeout(std::chrono::seconds(10));
    c.Get("/api/v1/events", [&](const char* data, size_t n) {
      received.append(data, n);
      if (received.find("\"Execute\"") != std::string::npos) {
        got = true;
        return false;
      }
      return true;
    });
  });
  for (int i = 0; i < 100 && !got; ++i) {
    publish(packml::UnitMode::kProduction, packml::State::kExecute);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  reader.join();
  EXPECT_TRUE(got);
  EXPECT_NE(received.find("event: status\ndata: {"), std::string::npos);
  // One event per change, not per snapshot: the same Execute snapshot, published again and
  // again, was sent once.
  size_t events = 0;
  for (size_t at = 0; (at = received.find("\"Execute\"", at)) != std::string::npos; ++at) ++events;
  EXPECT_EQ(events, 1u);

  // The first stream is let go at its next event (one is sent when what a page shows changed).
  for (int i = 0; i < 100; ++i) {
    ++snapshot.counters.cycles;
    view->publish(snapshot);
    auto m = client().Get("/metrics");
    if (m && m->body.find("\npicker_web_streams 0\n") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // Beyond web.max_streams a stream is refused, and an API call is still served.
  std::vector<std::unique_ptr<httplib::Client>> open;
  std::vector<std::thread> holders;
  std::atomic<bool> release{false};
  std::atomic<int> refused{0};
  for (int i = 0; i < config.web.max_streams + 2; ++i) {
    holders.emplace_back([&] {
      httplib::Client c("127.0.0.1", view->port());
      c.set_read_timeout(std::chrono::seconds(20));
      auto r = c.Get("/api/v1/events", [&](const char*, size_t) { return !release.load(); });
      if (r && r->status == 503) ++refused;
    });
  }
  for (int i = 0; i < 100 && refused < 2; ++i) {
    view->publish(snapshot);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_EQ(refused.load(), 2);
  auto ok = client().Get("/api/v1/status");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200);
  release = true;
  for (int i = 0; i < 20; ++i) {
    ++snapshot.counters.cycles;
    view->publish(snapshot);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  for (auto& t : holders) t.join();
}

TEST_F(WebViewTest, TheCalibrationPageShowsTheFileItsFiguresAndItsReport) {
  calibration::CalibrationFile f;
  f.kind = "handeye";
  f.setup = "eye-to-hand";
  f.method = "park";
  f.base_T_camera = poseFromXyzRpyDeg({500, 0, 1000}, {180, 0, 0});
  f.rms_rotation_deg = 0.21;
  f.rms_translation_mm = 1.3;
  const std::string file = (dir.path / "handeye.yaml").string();
  ASSERT_TRUE(calibration::writeCalibrationFile(file, f));
  ASSERT_TRUE(cv::imwrite((dir.path / "handeye_report.png").string(), cv::Mat(40, 60, CV_8UC3, cv::Scalar(0, 128, 255))));
  std::ofstream(dir.path / "handeye_report.txt") << "hand-eye: 12 poses\n";
  config.camera.calibration_file = file;  // the view reads the config it was started with
  auto c = client();
  const json j = body(c.Get("/api/v1/calibration"));
  EXPECT_EQ(j["source"], file);
  EXPECT_EQ(j["kind"], "handeye");
  EXPECT_EQ(j["setup"], "eye-to-hand");
  EXPECT_NEAR(j["rms_translation_mm"].get<double>(), 1.3, 1e-9);
  EXPECT_NEAR(j["rms_rotation_deg"].get<double>(), 0.21, 1e-9);
  EXPECT_TRUE(j["has_report_picture"].get<bool>());
  EXPECT_EQ(j["report"], "hand-eye: 12 poses\n");
  auto png = c.Get("/api/v1/calibration/report.png");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 200);
  EXPECT_EQ(cv::imdecode(std::vector<uchar>(png->body.begin(), png->body.end()), cv::IMREAD_COLOR).cols, 60);
  config.camera.calibration_file = (dir.path / "missing.yaml").string();
  EXPECT_TRUE(body(c.Get("/api/v1/calibration")).contains("error"));
}

TEST(WebViewStart, APortInUseIsAClearError) {
  auto c = loadStationConfig(std::string(PICKER_SOURCE_DIR) + "/firmware_cfg/station.yaml");
  ASSERT_TRUE(c);
  c->web.port = 0;
  auto first = WebView::start(c.value(), nullptr);
  ASSERT_TRUE(first);
  c->web.port = first.value()->port();
  auto second = WebView::start(c.value(), nullptr);
  ASSERT_FALSE(second);
  EXPECT_NE(second.error().message.find("web.port"), std::string::npos) << second.error().message;
}

}  // namespace
}  // namespace picker::web
