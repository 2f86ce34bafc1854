#include "core/parallel/executor.h"

#include <algorithm>

namespace ustir::core {

ThreadPoolExecutor::ThreadPoolExecutor(int threads) {
  const int helpers = std::max(threads, 1) - 1;
  workers_.reserve(static_cast<std::size_t>(helpers));
  for (int i = 0; i < helpers; ++i) workers_.emplace_back([this, i] { workerLoop(i + 1); });
}

ThreadPoolExecutor::~ThreadPoolExecutor() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  start_cv_.notify_all();
  for (auto& t : workers_) t.join();
}

namespace {
// Chunk k of `parts` equal chunks of [0, n).
inline std::pair<std::size_t, std::size_t> chunk(std::size_t n, int parts, int k) {
  const std::size_t p = static_cast<std::size_t>(parts);
  const std::size_t kk = static_cast<std::size_t>(k);
  return {n * kk / p, n * (kk + 1) / p};
}
}  // namespace

void ThreadPoolExecutor::parallelFor(std::size_t n,
                                     const std::function<void(std::size_t, std::size_t)>& body) {
  if (n == 0) return;
  const int parts = concurrency();
  if (parts == 1 || n < static_cast<std::size_t>(parts)) {
    body(0, n);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    body_ = &body;
    n_ = n;
    pending_ = parts - 1;
    ++generation_;
  }
  start_cv_.notify_all();
  const auto [b, e] = chunk(n, parts, 0);
  body(b, e);
  std::unique_lock<std::mutex> lock(mutex_);
  done_cv_.wait(lock, [this] { return pending_ == 0; });
  body_ = nullptr;
}

void ThreadPoolExecutor::workerLoop(int index) {
  std::size_t seen = 0;
  for (;;) {
    const std::function<void(std::size_t, std::size_t)>* body = nullptr;
    std::size_t n = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_cv_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      body = body_;
      n = n_;
    }
    const auto [b, e] = chunk(n, concurrency(), index);
    (*body)(b, e);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_cv_.notify_one();
    }
  }
}

}  // namespace ustir::core
