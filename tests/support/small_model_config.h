// A small FisherPoser config for tests: the same code paths as the paper-sized network,
// seconds instead of minutes on 2 cores.
#pragma once

#include "model/model_config.h"

namespace fisherposer::testing {

inline ModelConfig SmallModelConfig(ModelVariant variant = ModelVariant::kFull, int width = 32,
                                    int window = 12) {
  ModelConfig c;
  c.variant = variant;
  c.model_dim = width;
  c.feedforward_dim = 2 * width;
  c.head_hidden_dim = width;
  c.refine_hidden_dim = width;
  c.region_token_dim = width;
  c.pooled_dim = width / 2;
  c.window = window;
  return c;
}

}  // namespace fisherposer::testing
