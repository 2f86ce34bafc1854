// The core owns no threads: callers hand the engine an Executor (STYLE.md,
// after Jolt's JobSystem). parallelFor splits [0, n) into contiguous chunks;
// the engine never lets a result depend on how the range was split, so the
// state is bit-for-bit the same at any thread count.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace ustir::core {

class Executor {
 public:
  virtual ~Executor() = default;
  // Number of workers that may run chunks at once (>= 1).
  virtual int concurrency() const = 0;
  // Calls body(begin, end) over disjoint chunks covering [0, n) and returns
  // when all are done. body must not throw.
  virtual void parallelFor(std::size_t n,
                           const std::function<void(std::size_t, std::size_t)>& body) = 0;
};

// Runs everything on the calling thread.
class SerialExecutor final : public Executor {
 public:
  int concurrency() const override { return 1; }
  void parallelFor(std::size_t n,
                   const std::function<void(std::size_t, std::size_t)>& body) override {
    if (n > 0) body(0, n);
  }
};

// A fixed pool of worker threads, created by the caller (the daemon, a test or
// a benchmark), never by the engine. The calling thread works too, so
// ThreadPoolExecutor(2) uses the caller plus one helper thread.
class ThreadPoolExecutor final : public Executor {
 public:
  explicit ThreadPoolExecutor(int threads);
  ~ThreadPoolExecutor() override;
  ThreadPoolExecutor(const ThreadPoolExecutor&) = delete;
  ThreadPoolExecutor& operator=(const ThreadPoolExecutor&) = delete;

  int concurrency() const override { return static_cast<int>(workers_.size()) + 1; }
  void parallelFor(std::size_t n,
                   const std::function<void(std::size_t, std::size_t)>& body) override;

 private:
  void workerLoop(int index);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_cv_;
  std::condition_variable done_cv_;
  const std::function<void(std::size_t, std::size_t)>* body_ = nullptr;
  std::size_t n_ = 0;
  std::size_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
};

}  // namespace ustir::core
