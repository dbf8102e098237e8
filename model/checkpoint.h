// Model checkpoints: one file holding a format version, the ModelConfig and the weights,
// guarded by lengths and a CRC-32 so a truncated or corrupted file is reported, not loaded.
//
// Layout (all text lines end in '\n'):
//   FISHERPOSER-CHECKPOINT <format version>
//   config-bytes <n>
//   payload-bytes <m> crc32 <hex of CRC-32 over config + payload>
//   <n bytes of ModelConfig::ToText()>
//   <m bytes of a LibTorch serialized archive of the module's parameters and buffers>
#pragma once

#include <stdexcept>
#include <string>

#include "model/fisherposer_network.h"

namespace fisherposer {

inline constexpr int kCheckpointFormatVersion = 1;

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
LoadedModel LoadCheckpoint(const std::string& path);

// Lower-level pieces for other file kinds (e.g. training state) that embed a model.
std::string SerializeModule(torch::nn::Module& module);
void DeserializeModule(const std::string& bytes, torch::nn::Module& module);

}  // namespace fisherposer
