#pragma once
// The PackML state model (ISA-TR88.00.02 numbering) as data: one table of
// (state, command) -> next state, and one of acting state -> state on completion.
#include <array>
#include <optional>
#include <string>

#include "core/plc_codes.hpp"

namespace picker::packml {

struct Transition {
  State from;
  Command command;
  State to;
};

// Every accepted command; a (state, command) pair not listed is rejected.
inline constexpr std::array kTransitions = {
    Transition{State::kStopped, Command::kReset, State::kResetting},
    Transition{State::kComplete, Command::kReset, State::kResetting},
    Transition{State::kIdle, Command::kStart, State::kStarting},
    Transition{State::kExecute, Command::kHold, State::kHolding},
    Transition{State::kHeld, Command::kUnhold, State::kUnholding},
    Transition{State::kExecute, Command::kSuspend, State::kSuspending},
    Transition{State::kSuspended, Command::kUnsuspend, State::kUnsuspending},
    Transition{State::kAborted, Command::kClear, State::kClearing},
    // Stop from every state of the stoppable region.
    Transition{State::kResetting, Command::kStop, State::kStopping},
    Transition{State::kIdle, Command::kStop, State::kStopping},
    Transition{State::kStarting, Command::kStop, State::kStopping},
    Transition{State::kExecute, Command::kStop, State::kStopping},
    Transition{State::kCompleting, Command::kStop, State::kStopping},
    Transition{State::kComplete, Command::kStop, State::kStopping},
    Transition{State::kHolding, Command::kStop, State::kStopping},
    Transition{State::kHeld, Command::kStop, State::kStopping},
    Transition{State::kUnholding, Command::kStop, State::kStopping},
    Transition{State::kSuspending, Command::kStop, State::kStopping},
    Transition{State::kSuspended, Command::kStop, State::kStopping},
    Transition{State::kUnsuspending, Command::kStop, State::kStopping},
    // Abort from everywhere but Aborting and Aborted.
    Transition{State::kClearing, Command::kAbort, State::kAborting},
    Transition{State::kStopped, Command::kAbort, State::kAborting},
    Transition{State::kStarting, Command::kAbort, State::kAborting},
    Transition{State::kIdle, Command::kAbort, State::kAborting},
    Transition{State::kSuspended, Command::kAbort, State::kAborting},
    Transition{State::kExecute, Command::kAbort, State::kAborting},
    Transition{State::kStopping, Command::kAbort, State::kAborting},
    Transition{State::kHolding, Command::kAbort, State::kAborting},
    Transition{State::kHeld, Command::kAbort, State::kAborting},
    Transition{State::kUnholding, Command::kAbort, State::kAborting},
    Transition{State::kSuspending, Command::kAbort, State::kAborting},
    Transition{State::kUnsuspending, Command::kAbort, State::kAborting},
    Transition{State::kResetting, Command::kAbort, State::kAborting},
    Transition{State::kCompleting, Command::kAbort, State::kAborting},
    Transition{State::kComplete, Command::kAbort, State::kAborting},
};

struct Completion {
  State acting;
  State done;
};

// Acting states leave by themselves when their work is done (state complete, "SC").
// Execute completes into Completing when the target count is reached.
inline constexpr std::array kCompletions = {
    Completion{State::kClearing, State::kStopped},
    Completion{State::kStarting, State::kExecute},
    Completion{State::kStopping, State::kStopped},
    Completion{State::kAborting, State::kAborted},
    Completion{State::kHolding, State::kHeld},
    Completion{State::kUnholding, State::kExecute},
    Completion{State::kSuspending, State::kSuspended},
    Completion{State::kUnsuspending, State::kExecute},
    Completion{State::kResetting, State::kIdle},
    Completion{State::kCompleting, State::kComplete},
    Completion{State::kExecute, State::kCompleting},
};

std::optional<State> next(State from, Command command);
std::optional<State> onComplete(State acting);
// The robot is still: gripper commands from the PLC are allowed.
bool robotStill(State s);


// Mermaid state diagram generated from the two tables (docs/packml.md).
std::string mermaidDiagram();

}  // namespace picker::packml
