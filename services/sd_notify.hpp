#pragma once
// The sd_notify protocol, written directly: one datagram to $NOTIFY_SOCKET. A no-op when the
// service manager did not ask for notifications.
#include <string>

namespace picker {

bool sdNotify(const std::string& state);
// The watchdog period systemd asked for ($WATCHDOG_USEC), 0 when none.
long long sdWatchdogUsec();

}  // namespace picker
