// Little-endian (x86-64 in-memory) byte writer and reader for the versioned
// blobs: settled beds ("USTIRBD1"), run checkpoints ("USTIRCK1") and the
// world inside them ("USTIRWD1"). Both have pod() and vec(), so one field
// list, a template on the codec, serves writing and reading.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

namespace ustir::core::byte_io {

// Whether T's bytes are its value: trivially copyable types, and Eigen's
// fixed-size vectors, matrices and quaternions of double (plain arrays of
// doubles with a user-written copy constructor).
template <typename T>
inline constexpr bool kBytesAreValue = std::is_trivially_copyable_v<T>;
template <int R, int C, int O>
inline constexpr bool kBytesAreValue<Eigen::Matrix<double, R, C, O, R, C>> = R > 0 && C > 0;
template <>
inline constexpr bool kBytesAreValue<Eigen::Quaterniond> = true;

class ByteWriter {
 public:
  static constexpr bool kReading = false;
  explicit ByteWriter(std::vector<std::uint8_t>& out) : out_(out) {}
  void magic(const char (&m)[9]) { append(m, 8); }
  template <typename T>
  void pod(const T& v) {
    static_assert(kBytesAreValue<T>);
    append(&v, sizeof(T));
  }
  template <typename T>
  void vec(const std::vector<T>& v) {
    static_assert(kBytesAreValue<T>);
    pod(static_cast<std::uint64_t>(v.size()));
    append(v.data(), sizeof(T) * v.size());
  }

 private:
  // resize + memcpy rather than insert(): GCC 12 reports a false
  // -Wstringop-overflow on vector<uint8_t>::insert into an empty vector.
  void append(const void* p, std::size_t n) {
    if (n == 0) return;
    const std::size_t at = out_.size();
    out_.resize(at + n);
    std::memcpy(out_.data() + at, p, n);
  }

  std::vector<std::uint8_t>& out_;
};

class ByteReader {
 public:
  static constexpr bool kReading = true;
  explicit ByteReader(const std::vector<std::uint8_t>& in, std::size_t pos = 0)
      : in_(in), pos_(pos) {}
  bool magic(const char (&m)[9]) {
    if (pos_ + 8 > in_.size() || std::memcmp(in_.data() + pos_, m, 8) != 0) return ok_ = false;
    pos_ += 8;
    return true;
  }
  template <typename T>
  void pod(T& v) {
    static_assert(kBytesAreValue<T>);
    if (!ok_ || pos_ + sizeof(T) > in_.size()) {
      ok_ = false;
      return;
    }
    std::memcpy(static_cast<void*>(&v), in_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
  }
  template <typename T>
  void vec(std::vector<T>& v) {
    std::uint64_t n = 0;
    pod(n);
    if (!ok_ || n > (in_.size() - pos_) / (sizeof(T) > 0 ? sizeof(T) : 1)) {
      ok_ = false;
      return;
    }
    v.resize(static_cast<std::size_t>(n));
    if (n > 0) std::memcpy(static_cast<void*>(v.data()), in_.data() + pos_, sizeof(T) * n);
    pos_ += sizeof(T) * static_cast<std::size_t>(n);
  }
  bool ok() const { return ok_; }
  std::size_t pos() const { return pos_; }
  std::size_t remaining() const { return in_.size() - pos_; }

 private:
  const std::vector<std::uint8_t>& in_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

}  // namespace ustir::core::byte_io
