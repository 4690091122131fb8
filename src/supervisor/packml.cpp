#include "supervisor/packml.hpp"

#include <sstream>

namespace picker::packml {

std::optional<State> next(State from, Command command) {
  for (const auto& t : kTransitions)
    if (t.from == from && t.command == command) return t.to;
  return std::nullopt;
}

std::optional<State> onComplete(State acting) {
  for (const auto& c : kCompletions)
    if (c.acting == acting) return c.done;
  return std::nullopt;
}

bool robotStill(State s) {
  switch (s) {
    case State::kStopped:
    case State::kIdle:
    case State::kHeld:
    case State::kSuspended:
    case State::kComplete:
    case State::kAborted: return true;
    default: return false;
  }
}

const char* name(State s) {
  switch (s) {
    case State::kClearing: return "Clearing";
    case State::kStopped: return "Stopped";
    case State::kStarting: return "Starting";
    case State::kIdle: return "Idle";
    case State::kSuspended: return "Suspended";
    case State::kExecute: return "Execute";
    case State::kStopping: return "Stopping";
    case State::kAborting: return "Aborting";
    case State::kAborted: return "Aborted";
    case State::kHolding: return "Holding";
    case State::kHeld: return "Held";
    case State::kUnholding: return "Unholding";
    case State::kSuspending: return "Suspending";
    case State::kUnsuspending: return "Unsuspending";
    case State::kResetting: return "Resetting";
    case State::kCompleting: return "Completing";
    case State::kComplete: return "Complete";
  }
  return "?";
}

const char* name(Command c) {
  switch (c) {
    case Command::kReset: return "Reset";
    case Command::kStart: return "Start";
    case Command::kStop: return "Stop";
    case Command::kHold: return "Hold";
    case Command::kUnhold: return "Unhold";
    case Command::kSuspend: return "Suspend";
    case Command::kUnsuspend: return "Unsuspend";
    case Command::kAbort: return "Abort";
    case Command::kClear: return "Clear";
  }
  return "?";
}

const char* name(UnitMode m) {
  switch (m) {
    case UnitMode::kProduction: return "Production";
    case UnitMode::kMaintenance: return "Maintenance";
    case UnitMode::kManual: return "Manual";
  }
  return "?";
}

bool validState(int v) { return v >= 1 && v <= kStateCount; }
bool validCommand(int v) { return v >= 1 && v <= kCommandCount; }
bool validUnitMode(int v) { return v >= 1 && v <= 3; }

std::string mermaidDiagram() {
  std::ostringstream out;
  out << "stateDiagram-v2\n";
  out << "    [*] --> Stopped\n";
  for (const auto& t : kTransitions)
    out << "    " << name(t.from) << " --> " << name(t.to) << ": " << name(t.command) << "\n";
  for (const auto& c : kCompletions)
    out << "    " << name(c.acting) << " --> " << name(c.done) << ": SC\n";
  return out.str();
}

}  // namespace picker::packml
