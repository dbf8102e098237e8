// NumPy arrays: one .npy array parsed from its bytes, and the named arrays of a .npz (a zip
// of .npy files) read through libzip, from a file or from memory. No LibTorch, so that the
// fuzz targets (tests/fuzz) can parse untrusted files with it. Everything a hostile file can
// say is bounded: shapes, element counts and entry sizes are checked before any allocation,
// and every failure is a MotionFileError naming the file and field.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "model/bvh_loader.h"  // MotionFileError

typedef struct zip zip_t;

namespace fisherposer {

struct NpyArray {
  std::vector<int64_t> shape;
  std::vector<double> data;  // C order, converted from <f8 or <f4
};

// The most elements one array may have: 2^26 (512 MiB of doubles; AMASS's longest files have
// about 5 million).
inline constexpr int64_t kMaxNpyElements = int64_t{1} << 26;

NpyArray ParseNpy(const std::string& bytes, const std::string& where);

class NpzArchive {
 public:
  static NpzArchive Open(const std::string& path);
  // `bytes` must outlive the archive; `name` is used in messages.
  static NpzArchive FromMemory(const std::string& bytes, const std::string& name);
  // The array `field`.npy, or nullopt when the archive has none.
  std::optional<NpyArray> Read(const std::string& field) const;

 private:
  NpzArchive(std::shared_ptr<zip_t> zip, std::string name)
      : zip_(std::move(zip)), name_(std::move(name)) {}
  std::shared_ptr<zip_t> zip_;
  std::string name_;
};

}  // namespace fisherposer
