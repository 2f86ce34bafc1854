// ThreadPoolExecutor (core/parallel/executor.h): every index of [0, n) is
// handed out exactly once per loop, at any thread count and range size,
// over many loops in a row and after pauses (the hand-over between the
// caller and the helpers must not lose or repeat a loop), and a loop ends
// only when all its chunks are done.
#include "core/parallel/executor.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

namespace ustir::core {
namespace {

TEST(ThreadPool, EveryIndexOnceAtAnyThreadCountAndSize) {
  for (const int threads : {1, 2, 3, 5}) {
    ThreadPoolExecutor ex(threads);
    EXPECT_EQ(ex.concurrency(), threads);
    for (const std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{3},
                                std::size_t{7}, std::size_t{1000}, std::size_t{100003}}) {
      std::vector<int> hits(n, 0);
      ex.parallelFor(n, [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i) ++hits[i];  // chunks are disjoint
      });
      for (std::size_t i = 0; i < n; ++i)
        ASSERT_EQ(hits[i], 1) << "index " << i << " of " << n << ", " << threads << " threads";
    }
  }
}

// 20,000 short loops back to back, and loops after pauses long enough for
// the helpers to have gone to sleep: each loop's sum is complete when
// parallelFor returns.
TEST(ThreadPool, BackToBackAndAfterSleepingLoopsAreComplete) {
  ThreadPoolExecutor ex(3);
  std::atomic<long> sum{0};
  auto loop = [&](std::size_t n) {
    sum.store(0);
    ex.parallelFor(n, [&](std::size_t b, std::size_t e) {
      long local = 0;
      for (std::size_t i = b; i < e; ++i) local += static_cast<long>(i);
      sum.fetch_add(local);
    });
    return sum.load();
  };
  for (int k = 0; k < 20000; ++k) {
    const std::size_t n = 16 + static_cast<std::size_t>(k % 50);
    ASSERT_EQ(loop(n), static_cast<long>(n * (n - 1) / 2)) << "loop " << k;
  }
  for (int k = 0; k < 5; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ASSERT_EQ(loop(1000), 1000L * 999 / 2) << "after a pause, loop " << k;
  }
}

// Helpers spin for a while between loops and the caller for a while for
// them to finish, then both sleep (executor.h). Loops whose helper chunks
// outlast the caller's chunk and spin by far (the caller sleeps and must be woken),
// alternating with short ones (everyone spins): each is complete when
// parallelFor returns.
TEST(ThreadPool, CallerWaitingLongerThanItSpinsIsWoken) {
  ThreadPoolExecutor ex(2);
  const std::thread::id caller = std::this_thread::get_id();
  for (int k = 0; k < 20; ++k) {
    std::atomic<long> sum{0};
    const bool slow = k % 2 == 0;
    ex.parallelFor(100, [&](std::size_t b, std::size_t e) {
      // The caller's own chunk lasts long enough for the helper to have
      // claimed its chunk (else the caller would run it, executor.h).
      if (slow) {
        const bool helper = std::this_thread::get_id() != caller;
        std::this_thread::sleep_for(std::chrono::milliseconds(helper ? 5 : 1));
      }
      long local = 0;
      for (std::size_t i = b; i < e; ++i) local += static_cast<long>(i);
      sum.fetch_add(local);
    });
    ASSERT_EQ(sum.load(), 100L * 99 / 2) << "loop " << k;
  }
}

// A chunk whose helper has not started it when the caller is done with its
// own is run by the caller (executor.h): with four times more helpers than
// cores and loops of one item per worker, the caller finishes its item long
// before every helper has woken, so over 2000 loops it runs helpers' chunks
// (if it did not, it would wait on each). Each item is still run once.
TEST(ThreadPool, CallerRunsChunksWhoseHelperHasNotStarted) {
  const int threads = 4 * static_cast<int>(std::max(1u, std::thread::hardware_concurrency())) + 1;
  ThreadPoolExecutor ex(threads);
  const std::size_t n = static_cast<std::size_t>(threads);
  const std::thread::id caller = std::this_thread::get_id();
  long taken = 0;
  for (int k = 0; k < 2000; ++k) {
    std::vector<std::atomic<int>> hits(n);
    std::atomic<long> by_caller{0};
    ex.parallelFor(n, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) hits[i].fetch_add(1, std::memory_order_relaxed);
      if (b > 0 && std::this_thread::get_id() == caller) by_caller.fetch_add(1);
    });
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "index " << i;
    taken += by_caller.load();
  }
  EXPECT_GT(taken, 0) << "the caller never ran a helper's chunk";
}

// Chunks are sized by the workers' measured speeds (executor.h): with the
// helper's items made four times as costly as the caller's, the caller's
// share moves towards 4/5 (equal at the start), the shares sum to 1, and
// every index is still handed out once. The bound (above 0.65, from 0.5)
// leaves room for a shared machine's noise in the timings.
TEST(ThreadPool, SharesFollowTheWorkersMeasuredSpeeds) {
  ThreadPoolExecutor ex(2);
  ASSERT_EQ(ex.workShares().size(), 2u);
  EXPECT_DOUBLE_EQ(ex.workShares()[0], 0.5);
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<long> sink{0};
  const std::size_t n = 4 * ThreadPoolExecutor::kMeasureMin;
  for (int k = 0; k < 60; ++k) {
    std::vector<std::atomic<int>> hits(n);
    ex.parallelFor(n, [&](std::size_t b, std::size_t e) {
      const int reps = std::this_thread::get_id() == caller ? 50 : 200;
      long local = 0;
      for (std::size_t i = b; i < e; ++i) {
        hits[i].fetch_add(1, std::memory_order_relaxed);
        for (int r = 0; r < reps; ++r) local += static_cast<long>((i * 2654435761u) >> (r & 7));
      }
      sink.fetch_add(local);
    });
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "index " << i;
  }
  const std::vector<double> shares = ex.workShares();
  EXPECT_NEAR(shares[0] + shares[1], 1.0, 1e-12);
  EXPECT_GT(shares[0], 0.65) << "the caller's share after 60 loops at 4x the helper's speed";
}

}  // namespace
}  // namespace ustir::core
