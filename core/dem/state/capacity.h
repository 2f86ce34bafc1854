// Bytes held by vectors (their capacity), for the memory report.
#pragma once

#include <cstddef>

namespace ustir::core {

template <typename... V>
std::size_t capacityBytes(const V&... v) {
  return ((v.capacity() * sizeof(typename V::value_type)) + ... + 0);
}

}  // namespace ustir::core
