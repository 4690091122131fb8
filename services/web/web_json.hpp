#pragma once
// The web view's JSON documents (docs/web.md), built from a snapshot of the station or from its
// configuration: nothing here reads the live supervisor.
#include <chrono>
#include <nlohmann/json.hpp>
#include <string>

#include "core/config.hpp"
#include "services/web/web_view.hpp"

namespace picker::web {

std::string isoTime(std::chrono::system_clock::time_point t);
// Texts from devices and faults may hold bytes that are not UTF-8: they are replaced, never thrown.
std::string dump(const nlohmann::json& j);

nlohmann::json statusJson(const StationSnapshot& s, const std::string& station, double uptime_s);
nlohmann::json faultsJson(const StationSnapshot& s);
nlohmann::json lineJson(const conveyor::LineView& v);
nlohmann::json scanJson(const ScanRecord& r, const StationConfig& config);
// The register map, the PackML states and transitions, the StopReasons and Warnings.
nlohmann::json interfaceJson();
// Every value in the configuration file, with its line and meaning: what the station runs on, as written.
nlohmann::json configJson(const StationConfig& config);
nlohmann::json calibrationJson(const StationConfig& config);
// The calibration report's files beside the calibration file: STEM.png, STEM.txt.
std::string reportStem(const std::string& calibration_file);

}  // namespace picker::web
