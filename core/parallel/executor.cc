#include "core/parallel/executor.h"

#include <algorithm>
#include <chrono>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace ustir::core {

namespace {

// Chunk k of `parts` equal chunks of [0, n).
inline std::pair<std::size_t, std::size_t> chunk(std::size_t n, int parts, int k) {
  const std::size_t p = static_cast<std::size_t>(parts);
  const std::size_t kk = static_cast<std::size_t>(k);
  return {n * kk / p, n * (kk + 1) / p};
}

inline void cpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#endif
}

// Spins until done() or `budget` has passed; true if done().
template <typename Done>
bool spinUntil(Done&& done, std::chrono::microseconds budget) {
  const auto until = std::chrono::steady_clock::now() + budget;
  for (;;) {
    for (int i = 0; i < 64; ++i) {
      if (done()) return true;
      cpuRelax();
    }
    if (std::chrono::steady_clock::now() >= until) return done();
  }
}

}  // namespace

ThreadPoolExecutor::ThreadPoolExecutor(int threads) {
  const int helpers = std::max(threads, 1) - 1;
  workers_.reserve(static_cast<std::size_t>(helpers));
  for (int i = 0; i < helpers; ++i) workers_.emplace_back([this, i] { workerLoop(i + 1); });
}

ThreadPoolExecutor::~ThreadPoolExecutor() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  start_cv_.notify_all();
  for (auto& t : workers_) t.join();
}

void ThreadPoolExecutor::parallelFor(std::size_t n,
                                     const std::function<void(std::size_t, std::size_t)>& body) {
  if (n == 0) return;
  const int parts = concurrency();
  if (parts == 1 || n < static_cast<std::size_t>(parts)) {
    body(0, n);
    return;
  }
  body_ = &body;
  n_ = n;
  pending_.store(parts - 1);
  // Published by the generation (seq_cst): a helper that sees it sees body_
  // and n_. A helper asleep, or about to sleep, is woken under the mutex
  // (it re-checks the generation under it, so no wake-up is lost).
  generation_.fetch_add(1);
  if (sleepers_.load() > 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    start_cv_.notify_all();
  }
  const auto [b, e] = chunk(n, parts, 0);
  body(b, e);
  if (!spinUntil([this] { return pending_.load(std::memory_order_acquire) == 0; }, kSpin)) {
    std::unique_lock<std::mutex> lock(mutex_);
    main_waiting_.store(true);
    done_cv_.wait(lock, [this] { return pending_.load() == 0; });
    main_waiting_.store(false);
  }
  body_ = nullptr;
}

void ThreadPoolExecutor::workerLoop(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    auto started = [&] { return stop_.load() || generation_.load() != seen; };
    if (!spinUntil(started, kSpin)) {
      std::unique_lock<std::mutex> lock(mutex_);
      sleepers_.fetch_add(1);
      start_cv_.wait(lock, started);
      sleepers_.fetch_sub(1);
    }
    if (stop_.load()) return;
    seen = generation_.load();
    const auto [b, e] = chunk(n_, concurrency(), index);
    (*body_)(b, e);
    if (pending_.fetch_sub(1) == 1 && main_waiting_.load()) {
      std::lock_guard<std::mutex> lock(mutex_);
      done_cv_.notify_one();
    }
  }
}

}  // namespace ustir::core
