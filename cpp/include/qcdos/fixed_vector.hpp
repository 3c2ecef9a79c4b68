// A std::vector-like container with compile-time capacity and no heap.
//
// Used for the per-neighbour storage of an Agent so that the maximum number of
// neighbours is a template parameter (firmware) while hosts may choose
// `qcdos::kDynamic` and get an ordinary std::vector.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

namespace qcdos {

/// Size value that selects run-time (heap-allocated, host-only) storage.
inline constexpr int kDynamic = Eigen::Dynamic;

template <class T, int Capacity>
class FixedVector {
  static_assert(Capacity > 0, "FixedVector capacity must be positive");

 public:
  static constexpr std::size_t capacity() noexcept { return static_cast<std::size_t>(Capacity); }
  std::size_t size() const noexcept { return size_; }
  bool empty() const noexcept { return size_ == 0; }
  /// Returns false (and changes nothing) when full.
  bool push_back(const T& value) noexcept {
    if (size_ >= capacity()) return false;
    data_[size_++] = value;
    return true;
  }
  void clear() noexcept { size_ = 0; }
  T& operator[](std::size_t i) noexcept { return data_[i]; }
  const T& operator[](std::size_t i) const noexcept { return data_[i]; }
  T* begin() noexcept { return data_.data(); }
  T* end() noexcept { return data_.data() + size_; }
  const T* begin() const noexcept { return data_.data(); }
  const T* end() const noexcept { return data_.data() + size_; }

 private:
  std::array<T, Capacity> data_{};
  std::size_t size_ = 0;
};

/// Growable host-side counterpart with the same interface (push_back never fails
/// short of std::bad_alloc, which host builds may let terminate).
template <class T>
class DynamicVector {
 public:
  static constexpr std::size_t capacity() noexcept { return static_cast<std::size_t>(-1); }
  std::size_t size() const noexcept { return data_.size(); }
  bool empty() const noexcept { return data_.empty(); }
  bool push_back(const T& value) {
    data_.push_back(value);
    return true;
  }
  void clear() noexcept { data_.clear(); }
  T& operator[](std::size_t i) noexcept { return data_[i]; }
  const T& operator[](std::size_t i) const noexcept { return data_[i]; }
  T* begin() noexcept { return data_.data(); }
  T* end() noexcept { return data_.data() + data_.size(); }
  const T* begin() const noexcept { return data_.data(); }
  const T* end() const noexcept { return data_.data() + data_.size(); }

 private:
  std::vector<T> data_;
};

template <class T, int Capacity>
using BoundedVector = std::conditional_t<Capacity == kDynamic, DynamicVector<T>, FixedVector<T, Capacity>>;

}  // namespace qcdos
