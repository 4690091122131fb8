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
