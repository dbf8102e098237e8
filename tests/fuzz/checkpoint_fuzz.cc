// The checkpoint container (header, sizes, CRC) and the model config inside it, on arbitrary
// bytes; CheckpointError and the config's std::invalid_argument are the only ways out. The
// LibTorch weights archive itself is LibTorch's parser and is not fuzzed here.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "model/checkpoint_file.h"
#include "model/model_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size), std::ios::binary);
  try {
    const auto sections = fisherposer::DecodeCheckpointFile(in, "<fuzz>", true);
    const auto config = fisherposer::ModelConfig::FromText(sections.config);
    // What the config says must be a model one could build: ToText parses back the same.
    if (fisherposer::ModelConfig::FromText(config.ToText()).ToText() != config.ToText())
      __builtin_trap();
  } catch (const fisherposer::CheckpointError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
