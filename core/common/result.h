// Result<T>: a value or an error message, for bad input and physical
// blow-up (docs/design.md, Errors). Programmer errors use USTIR_ASSERT.
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace ustir::core {

// An error with a human-readable message that names the offending field or
// particle and says what to change, e.g.
// "materials.particle.poisson must be in (-1, 0.5), got 0.7".
struct Error {
  enum class Kind {
    kInvalidArgument,  // the caller's input is wrong; never retry as is
    kPhysics,          // the run blew up (NaN, runaway speed, overlap)
    kCancelled,        // the caller asked to stop
    kInternal,         // a bug or an unreadable checkpoint
  };
  Kind kind = Kind::kInvalidArgument;
  std::string message;
};

inline Error invalidArgument(std::string message) {
  return Error{Error::Kind::kInvalidArgument, std::move(message)};
}
inline Error physicsError(std::string message) {
  return Error{Error::Kind::kPhysics, std::move(message)};
}

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
  Result(Error error) : v_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return std::holds_alternative<T>(v_); }
  explicit operator bool() const { return ok(); }

  T& value() & {
    assert(ok());
    return std::get<T>(v_);
  }
  const T& value() const& {
    assert(ok());
    return std::get<T>(v_);
  }
  T&& value() && {
    assert(ok());
    return std::get<T>(std::move(v_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  const Error& error() const {
    assert(!ok());
    return std::get<Error>(v_);
  }

 private:
  std::variant<T, Error> v_;
};

// Status: a Result with no value.
struct Ok {};
using Status = Result<Ok>;
inline Status okStatus() {
  return Ok{};
}

}  // namespace ustir::core

// Programmer-error checks (tier 2): on in Debug and CI builds, off with NDEBUG.
#ifndef NDEBUG
#define USTIR_ASSERT(cond) assert(cond)
#else
#define USTIR_ASSERT(cond) ((void)0)
#endif
