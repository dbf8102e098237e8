// The checkpoint container without LibTorch: its header, sections and CRC-32, encoded and
// decoded (model/checkpoint.h puts a network in and takes it out). Decoding trusts nothing in
// the file: every size is checked against the bytes actually there before anything is
// allocated, so a damaged or hostile header is a CheckpointError, never a crash or a 2 GB
// allocation (tests/fuzz/checkpoint_fuzz.cc).
//
// Layout (all text lines end in '\n'):
//   FISHERPOSER-CHECKPOINT <format version>
//   config-bytes <n>
//   calibration-bytes <k>                    (format 3 and later)
//   payload-bytes <m> crc32 <hex of CRC-32 over config + calibration + payload>
//   <n bytes of ModelConfig::ToText()>
//   <k bytes of ConfidenceCalibration::ToText(); 0 bytes: none>
//   <m bytes of a LibTorch serialized archive of the module's parameters and buffers>
#pragma once

#include <istream>
#include <stdexcept>
#include <string>

namespace fisherposer {

// 2: inputs are device poses (HMD view pose, grip poses; model/device_convention.h) of
//    anatomically calibrated bodies (model/retarget.h). Version 1 models were trained on
//    head/wrist joint frames and would be fed the wrong signals, so they are refused.
// 3: adds the confidence recalibration (model/confidence_calibration.h). Version 2 files
//    load as before, without one.
inline constexpr int kCheckpointFormatVersion = 3;

class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CheckpointSections {
  int version = kCheckpointFormatVersion;
  std::string config, calibration, payload;
};

// The file's bytes for `sections` (written at kCheckpointFormatVersion).
std::string EncodeCheckpointFile(const CheckpointSections& sections);

// Reads the whole container from `in` (a file opened in binary mode, or any stream) and
// verifies it. accept_version_1: a version 1 file is returned instead of refused (to
// initialise a training from its weights, never to run it). Throws CheckpointError naming
// `path` and what is wrong.
CheckpointSections DecodeCheckpointFile(std::istream& in, const std::string& path,
                                        bool accept_version_1 = false);

}  // namespace fisherposer
