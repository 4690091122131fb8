#pragma once
// Where the station's long jobs run (the device check at Reset, each capture and perception), so
// that the tick never waits for them. pickerd runs each on a thread of its own; the supervisor's
// tests run them at a point of their choosing, so that the same ticks give the same order on
// every run.
#include <algorithm>
#include <chrono>
#include <functional>
#include <future>
#include <memory>
#include <vector>

namespace picker {

class Executor {
 public:
  virtual ~Executor() = default;
  Executor() = default;
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;
  // Runs `job`, now or later, on this thread or another. The job catches what it throws.
  virtual void post(std::function<void()> job) = 0;
};

// One thread per job; the destructor waits for those still running. Called from one thread.
class ThreadExecutor final : public Executor {
 public:
  ~ThreadExecutor() override {
    for (auto& j : running_) j.wait();
  }
  void post(std::function<void()> job) override {
    std::erase_if(running_, [](const std::future<void>& j) {
      return j.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
    });
    running_.push_back(std::async(std::launch::async, std::move(job)));
  }

 private:
  std::vector<std::future<void>> running_;
};

// `f` as a job on `executor`; its result (or its exception) in the future.
template <typename T>
std::future<T> submit(Executor& executor, std::function<T()> f) {
  auto task = std::make_shared<std::packaged_task<T()>>(std::move(f));
  std::future<T> result = task->get_future();
  executor.post([task] { (*task)(); });
  return result;
}

}  // namespace picker
