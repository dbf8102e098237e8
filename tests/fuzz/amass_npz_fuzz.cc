// AMASS input on arbitrary bytes: the .npy parser on the bytes themselves, then the bytes as
// a .npz archive (libzip from memory) with the AMASS fields read and checked, as
// LoadAmassNpz reads a file. MotionFileError is the only way out.
#include <cstddef>
#include <cstdint>
#include <string>

#include "model/amass_arrays.h"
#include "model/npz_archive.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    fisherposer::ParseNpy(bytes, "<fuzz>");
  } catch (const fisherposer::MotionFileError&) {
  }
  try {
    const auto npz = fisherposer::NpzArchive::FromMemory(bytes, "<fuzz>");
    const auto a = fisherposer::ReadAmassArrays(npz, "<fuzz>");
    if (a.poses.data.size() != static_cast<size_t>(a.frames() * a.poses.shape[1])) __builtin_trap();
  } catch (const fisherposer::MotionFileError&) {
  }
  return 0;
}
