// One daemon per database: an exclusive flock(2) on "<db>.lock", held for the
// daemon's life, with the holder's pid written in it. Two daemons on one
// database would run the same queued jobs twice and resume each other's
// running ones. The kernel drops the lock when the process ends however it
// ends, so a killed daemon never leaves a stale lock behind.
#pragma once

#include <string>

namespace ustir::server {

class DatabaseLock {
 public:
  DatabaseLock() = default;
  ~DatabaseLock();
  DatabaseLock(const DatabaseLock&) = delete;
  DatabaseLock& operator=(const DatabaseLock&) = delete;

  // Takes the lock for db_path; false with *error set (naming the holder's
  // pid when another process has it).
  bool acquire(const std::string& db_path, std::string* error);
  const std::string& path() const { return path_; }

 private:
  int fd_ = -1;
  std::string path_;
};

}  // namespace ustir::server
