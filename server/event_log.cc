#include "server/event_log.h"

#include <utility>

namespace ustir::server {

void EventLog::append(JobEvent event) {
  std::unique_lock lock(mutex_);
  if (end_ != End::kNone) return;
  events_.push_back(std::move(event));
  wakeAll(lock);
}

void EventLog::close(End how) {
  std::unique_lock lock(mutex_);
  if (end_ != End::kNone) return;
  end_ = how;
  wakeAll(lock);
}

void EventLog::wakeAll(std::unique_lock<std::mutex>& lock) {
  // Wake outside the lock: a waker may poll again straight away.
  auto wakers = std::exchange(wakers_, {});
  lock.unlock();
  for (auto& weak : wakers) {
    if (auto waker = weak.lock()) waker->wake();
  }
}

EventLog::Poll EventLog::poll(std::size_t index, JobEvent* out,
                              const std::shared_ptr<Waker>& waker) {
  std::lock_guard lock(mutex_);
  if (index < events_.size()) {
    *out = events_[index];
    return Poll::kReady;
  }
  if (end_ != End::kNone) return Poll::kEnded;
  if (waker) wakers_.push_back(waker);
  return Poll::kPending;
}

EventLog::End EventLog::end() const {
  std::lock_guard lock(mutex_);
  return end_;
}

std::size_t EventLog::size() const {
  std::lock_guard lock(mutex_);
  return events_.size();
}

}  // namespace ustir::server
