#pragma once
#include <httplib.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace picker::web {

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

}  // namespace picker::web
