#pragma once
// The edge PC has two cores: independent work split between the calling thread and one other.
#include <atomic>
#include <cstddef>
#include <future>

namespace picker::perception {

// fn(i) for i in [0, n) on two threads. Each thread takes the next i not yet taken, so one slow
// item (a cluster that needs a second try and a split) does not leave the other core idle behind
// a fixed half of the work. fn(i) must touch only what belongs to i.
template <typename Fn>
void onTwoThreads(size_t n, const Fn& fn) {
  if (n == 0) return;
  std::atomic<size_t> next{0};
  const auto work = [&] {
    for (size_t i = next++; i < n; i = next++) fn(i);
  };
  if (n == 1) {
    work();
    return;
  }
  auto other = std::async(std::launch::async, work);
  work();
  other.get();
}

}  // namespace picker::perception
