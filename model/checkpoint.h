// Model checkpoints: a network (its ModelConfig, confidence recalibration and weights) in
// and out of the container of model/checkpoint_file.h, which is guarded by lengths and a
// CRC-32 so a truncated or corrupted file is reported, not loaded.
#pragma once

#include <string>

#include "model/checkpoint_file.h"

#include "model/fisherposer_network.h"

namespace fisherposer {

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
