#include "model/checkpoint.h"

#include "model/confidence_calibration.h"

#include <torch/serialize.h>
#include <zlib.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>

namespace fisherposer {
namespace {

uint32_t Crc32(const std::string& a, const std::string& b) {
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(a.data()), static_cast<uInt>(a.size()));
  crc = crc32(crc, reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(b.size()));
  return static_cast<uint32_t>(crc);
}

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw CheckpointError("checkpoint '" + path + "': " + what);
}

}  // namespace

std::string SerializeModule(torch::nn::Module& module) {
  torch::serialize::OutputArchive archive;
  module.save(archive);
  std::ostringstream os;
  archive.save_to(os);
  return os.str();
}

void DeserializeModule(const std::string& bytes, torch::nn::Module& module) {
  torch::serialize::InputArchive archive;
  archive.load_from(bytes.data(), bytes.size());
  module.load(archive);
}

void SaveCheckpoint(const std::string& path, FisherPoserNetwork& network) {
  const std::string config = network->config().ToText();
  const auto& cal = network->confidence_calibration();
  const std::string calibration = cal && !cal->empty() ? cal->ToText() : std::string();
  const std::string payload = SerializeModule(*network);
  char crc_hex[16];
  std::snprintf(crc_hex, sizeof(crc_hex), "%08x", Crc32(config + calibration, payload));
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) Fail(path, "cannot open '" + tmp + "' for writing");
    out << "FISHERPOSER-CHECKPOINT " << kCheckpointFormatVersion << "\n"
        << "config-bytes " << config.size() << "\n"
        << "calibration-bytes " << calibration.size() << "\n"
        << "payload-bytes " << payload.size() << " crc32 " << crc_hex << "\n"
        << config << calibration << payload;
    out.flush();
    if (!out) Fail(path, "write failed (disk full?)");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) Fail(path, "cannot rename '" + tmp + "'");
}

LoadedModel LoadCheckpoint(const std::string& path, bool weights_only_of_old_convention) {
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, "cannot open (missing or unreadable)");
  std::string magic, key1, key2, key3, key_cal, crc_hex;
  int version = 0;
  size_t config_bytes = 0, calibration_bytes = 0, payload_bytes = 0;
  if (!(in >> magic) || magic != "FISHERPOSER-CHECKPOINT") Fail(path, "not a FisherPoser checkpoint");
  if (!(in >> version)) Fail(path, "unreadable format version");
  if (version > kCheckpointFormatVersion) {
    Fail(path, "format version " + std::to_string(version) + " is newer than this program's (" +
                   std::to_string(kCheckpointFormatVersion) + "); upgrade fisherposer");
  }
  if (version < 1) Fail(path, "invalid format version " + std::to_string(version));
  if (version == 1 && !weights_only_of_old_convention)
    Fail(path, "format version 1: a model of the old tracker convention (head and wrist joint frames, "
               "before the device convention of version 2); retrain it with this fisherposer");
  if (!(in >> key1 >> config_bytes) || key1 != "config-bytes" ||
      (version >= 3 && (!(in >> key_cal >> calibration_bytes) || key_cal != "calibration-bytes")) ||
      !(in >> key2 >> payload_bytes >> key3 >> crc_hex) || key2 != "payload-bytes" ||
      key3 != "crc32") {
    Fail(path, "damaged header");
  }
  if (in.get() != '\n') Fail(path, "damaged header");
  constexpr size_t kMaxBytes = size_t{1} << 31;
  if (config_bytes > (1u << 20) || calibration_bytes > (1u << 20) || payload_bytes > kMaxBytes)
    Fail(path, "implausible sizes in header");
  std::string config_text(config_bytes, '\0'), calibration_text(calibration_bytes, '\0'), payload(payload_bytes, '\0');
  in.read(config_text.data(), static_cast<std::streamsize>(config_bytes));
  in.read(calibration_text.data(), static_cast<std::streamsize>(calibration_bytes));
  in.read(payload.data(), static_cast<std::streamsize>(payload_bytes));
  if (static_cast<size_t>(in.gcount()) != payload_bytes || !in) {
    Fail(path, "truncated (expected " + std::to_string(config_bytes + calibration_bytes + payload_bytes) +
                   " bytes after the header)");
  }
  if (in.peek() != std::ifstream::traits_type::eof()) Fail(path, "trailing bytes after payload");
  char expected[16];
  std::snprintf(expected, sizeof(expected), "%08x", Crc32(config_text + calibration_text, payload));
  if (crc_hex != expected) Fail(path, "CRC mismatch (file corrupted): header " + crc_hex + ", data " + expected);

  LoadedModel loaded;
  try {
    loaded.config = ModelConfig::FromText(config_text);
  } catch (const std::invalid_argument& e) {
    Fail(path, e.what());
  }
  loaded.network = FisherPoserNetwork(loaded.config);
  try {
    DeserializeModule(payload, *loaded.network);
  } catch (const c10::Error& e) {
    Fail(path, std::string("weights do not match its config (") + VariantName(loaded.config.variant) +
                   "): " + e.what_without_backtrace());
  }
  if (!calibration_text.empty()) {
    try {
      loaded.network->SetConfidenceCalibration(
          std::make_shared<const ConfidenceCalibration>(ConfidenceCalibration::FromText(calibration_text)));
    } catch (const std::invalid_argument& e) {
      Fail(path, e.what());
    }
  }
  loaded.network->eval();
  return loaded;
}

}  // namespace fisherposer
