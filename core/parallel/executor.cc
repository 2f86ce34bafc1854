#include "core/parallel/executor.h"

#include <algorithm>
#include <chrono>
#include <thread>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace ustir::core {

namespace {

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
    // A thread waiting to run on this core (another run's, or this pool's
    // own helper) gets it now rather than at the end of the time slice.
    std::this_thread::yield();
  }
}

}  // namespace

ThreadPoolExecutor::ThreadPoolExecutor(int threads) {
  const int helpers = std::max(threads, 1) - 1;
  const std::size_t parts = static_cast<std::size_t>(helpers) + 1;
  bounds_.assign(parts + 1, 0);
  seconds_.assign(parts, 0.0);
  stolen_.assign(parts, 0);
  claimed_ = std::make_unique<std::atomic<std::uint64_t>[]>(parts);
  for (std::size_t k = 0; k < parts; ++k) claimed_[k].store(0);
  shares_.assign(parts, 1.0 / static_cast<double>(parts));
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
  {
    // Cut in proportion to the shares (written only on this thread, in
    // updateShares: read without the lock); each worker gets at least one
    // item.
    const std::size_t np = static_cast<std::size_t>(parts);
    double acc = 0.0;
    bounds_[0] = 0;
    for (std::size_t k = 1; k < np; ++k) {
      acc += shares_[k - 1];
      const auto cut = static_cast<std::size_t>(acc * static_cast<double>(n) + 0.5);
      bounds_[k] = std::clamp(cut, bounds_[k - 1] + 1, n - (np - k));
    }
    bounds_[np] = n;
  }
  pending_.store(parts - 1);
  // Published by the generation (seq_cst): a helper that sees it sees body_
  // and bounds_. A helper asleep, or about to sleep, is woken under the mutex
  // (it re-checks the generation under it, so no wake-up is lost).
  const std::uint64_t gen = generation_.fetch_add(1) + 1;
  if (sleepers_.load() > 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    start_cv_.notify_all();
  }
  claimAndRun(0, gen);
  // The helpers' chunks not yet started: run here.
  for (std::size_t k = 1; k < static_cast<std::size_t>(parts); ++k) {
    stolen_[k] = claimAndRun(k, gen) ? 1 : 0;
    if (stolen_[k]) pending_.fetch_sub(1);
  }
  if (!spinUntil([this] { return pending_.load(std::memory_order_acquire) == 0; }, kSpin)) {
    std::unique_lock<std::mutex> lock(mutex_);
    main_waiting_.store(true);
    done_cv_.wait(lock, [this] { return pending_.load() == 0; });
    main_waiting_.store(false);
  }
  body_ = nullptr;
  if (n >= kMeasureMin) updateShares();
}

bool ThreadPoolExecutor::claimAndRun(std::size_t k, std::uint64_t gen) {
  // Claimed once per loop: by whoever raises claimed_[k] to gen (the
  // caller or a helper that saw gen, so body_ and bounds_ are gen's).
  std::uint64_t was = claimed_[k].load();
  do {
    if (was >= gen) return false;
  } while (!claimed_[k].compare_exchange_weak(was, gen));
  const std::size_t b = bounds_[k], e = bounds_[k + 1];
  const auto t0 = std::chrono::steady_clock::now();
  (*body_)(b, e);
  seconds_[k] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return true;
}

void ThreadPoolExecutor::updateShares() {
  const std::size_t np = seconds_.size();
  auto rate = [&](std::size_t k) {  // items per second; none if the caller took the chunk
    return stolen_[k] ? 0.0 : static_cast<double>(bounds_[k + 1] - bounds_[k]) / seconds_[k];
  };
  double sum = 0.0;
  for (std::size_t k = 0; k < np; ++k) {
    if (!stolen_[k] && !(seconds_[k] > 0.0)) return;  // too short to tell
    sum += rate(k);
  }
  // An average over about the last ten loops; each share kept above a
  // quarter of an equal one, so one stalled loop does not starve a worker.
  constexpr double kWeight = 0.1;
  const double floor_share = 0.25 / static_cast<double>(np);
  std::lock_guard<std::mutex> lock(shares_mutex_);
  double total = 0.0;
  for (std::size_t k = 0; k < np; ++k) {
    shares_[k] = std::max(floor_share, (1.0 - kWeight) * shares_[k] + kWeight * rate(k) / sum);
    total += shares_[k];
  }
  for (double& sh : shares_) sh /= total;
}

std::vector<double> ThreadPoolExecutor::workShares() const {
  std::lock_guard<std::mutex> lock(shares_mutex_);
  return shares_;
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
    // The caller may have run this chunk already (then it counted it).
    if (!claimAndRun(static_cast<std::size_t>(index), seen)) continue;
    if (pending_.fetch_sub(1) == 1 && main_waiting_.load()) {
      std::lock_guard<std::mutex> lock(mutex_);
      done_cv_.notify_one();
    }
  }
}

}  // namespace ustir::core
