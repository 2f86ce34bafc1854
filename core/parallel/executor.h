// The core owns no threads: callers hand the engine an Executor
// (docs/design.md, Layers; after Jolt's JobSystem). parallelFor splits
// [0, n) into contiguous chunks; the engine never lets a result depend on
// how the range was split, so the state is bit-for-bit the same at any
// thread count.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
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
  // The fraction of a loop's work to give each worker (concurrency() of
  // them, summing to 1) so that all finish together: parallelFor's chunk
  // k goes to worker k, sized by its share. Equal, unless the workers have
  // been measured to run at different speeds.
  virtual std::vector<double> workShares() const {
    return std::vector<double>(static_cast<std::size_t>(concurrency()),
                               1.0 / static_cast<double>(concurrency()));
  }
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
//
// Between loops the helpers spin for up to kSpin before they sleep, and the
// caller spins as long for the helpers to finish: a step runs four loops
// with short serial parts in between, and waking a sleeping thread through
// the kernel took about 25 us here (an empty parallelFor at 2 threads: 26
// us sleeping, about 1 us spinning), 4-15% of a 5000-grain step.
//
// Chunk k is meant for worker k (the caller is worker 0), sized in proportion to
// the workers' measured speeds: on this shared host one core at times runs
// at 0.6-0.75 of the other's speed for many minutes, and equal chunks
// leave the fast worker waiting for the slow one. Each loop of at least
// kMeasureMin items times every worker's chunk; its items per second,
// relative to the others', moves the worker's share (an average over about
// the last ten such loops).
//
// A chunk whose worker has not started it by the time the caller is done
// with its own is run by the caller. With more runnable threads than
// cores (two 2-thread runs on 2 cores, or a build beside a run) a helper
// often waits a whole scheduler time slice (milliseconds) to run, and a
// caller that waited for it made each loop of a 100 us step that long: two
// 2-thread tests at once ran 40x slower than either alone. Who runs a chunk
// does not change what it computes. A worker whose chunk was taken counts
// in the shares as having done nothing in the loop.
class ThreadPoolExecutor final : public Executor {
 public:
  explicit ThreadPoolExecutor(int threads);
  ~ThreadPoolExecutor() override;
  ThreadPoolExecutor(const ThreadPoolExecutor&) = delete;
  ThreadPoolExecutor& operator=(const ThreadPoolExecutor&) = delete;

  int concurrency() const override { return static_cast<int>(workers_.size()) + 1; }
  void parallelFor(std::size_t n,
                   const std::function<void(std::size_t, std::size_t)>& body) override;
  std::vector<double> workShares() const override;

  // Loops shorter than this are not timed (too short to measure a speed).
  static constexpr std::size_t kMeasureMin = 2048;

 private:
  // Runs chunk k, [bounds_[k], bounds_[k + 1]), of the loop of generation
  // gen and times it, unless another thread has claimed it; returns whether
  // this one ran it.
  bool claimAndRun(std::size_t k, std::uint64_t gen);
  void updateShares();

  void workerLoop(int index);

  static constexpr std::chrono::microseconds kSpin{200};

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_cv_;
  std::condition_variable done_cv_;
  // Written by the caller before the generation is bumped, read by helpers
  // after they see it.
  const std::function<void(std::size_t, std::size_t)>* body_ = nullptr;
  std::vector<std::size_t> bounds_;  // the chunks, parts + 1 bounds
  std::vector<double> seconds_;      // per chunk: its time, written by the thread that ran it
  // Per chunk: the generation of the last loop whose chunk k a thread has
  // claimed (a chunk is run once: by the thread that raises it to the
  // loop's generation).
  std::unique_ptr<std::atomic<std::uint64_t>[]> claimed_;
  // Per chunk of the last loop: whether the caller ran it because its
  // worker had not started it (that worker then counts as having done
  // nothing in the loop's time, and its share falls).
  std::vector<std::uint8_t> stolen_;
  // Per worker, its share of the work (sums to 1), updated by the caller
  // after a loop; the lock is for workShares() called from elsewhere.
  std::vector<double> shares_;
  mutable std::mutex shares_mutex_;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> pending_{0};
  std::atomic<int> sleepers_{0};           // helpers asleep on start_cv_ (or about to be)
  std::atomic<bool> main_waiting_{false};  // the caller asleep on done_cv_
  std::atomic<bool> stop_{false};
};

}  // namespace ustir::core
