// Model checkpoints: one file holding a format version, the ModelConfig and the weights,
// guarded by lengths and a CRC-32 so a truncated or corrupted file is reported, not loaded.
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

#include <stdexcept>
#include <string>

#include "model/fisherposer_network.h"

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

// Writes atomically (temporary file + rename). Throws CheckpointError on I/O failure.
void SaveCheckpoint(const std::string& path, FisherPoserNetwork& network);

struct LoadedModel {
  ModelConfig config;
  FisherPoserNetwork network{nullptr};
};
// Throws CheckpointError with the path and what is wrong (missing, not a checkpoint, newer
// format, truncated, corrupted, config invalid, weights not matching the config).
// weights_only_of_old_convention: accept a version 1 file too (to initialise a training from
// its weights, never to run it).
LoadedModel LoadCheckpoint(const std::string& path, bool weights_only_of_old_convention = false);

// Lower-level pieces for other file kinds (e.g. training state) that embed a model.
std::string SerializeModule(torch::nn::Module& module);
void DeserializeModule(const std::string& bytes, torch::nn::Module& module);

}  // namespace fisherposer
