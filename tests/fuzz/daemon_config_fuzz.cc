// The YAML config loader and its validation; ConfigError is the only way out.
#include <cstddef>
#include <cstdint>
#include <string>

#include "server/config/daemon_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fisherposer::server::DaemonConfig c;
  try {
    c.LoadYamlText(std::string(reinterpret_cast<const char*>(data), size), "<fuzz>");
    c.Validate();
    c.ToYaml();
  } catch (const fisherposer::server::ConfigError&) {
  }
  return 0;
}
