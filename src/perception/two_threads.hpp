#pragma once
// The edge PC has two cores: independent work split between the calling thread and one other.
#include <cstddef>
#include <future>

namespace picker::perception {

// fn(i) for i in [0, n) on two threads: each takes every other i.
template <typename Fn>
void onTwoThreads(size_t n, const Fn& fn) {
  const auto work = [&](size_t first) {
    for (size_t i = first; i < n; i += 2) fn(i);
  };
  auto other = std::async(std::launch::async, work, 1);
  work(0);
  other.get();
}

}  // namespace picker::perception
