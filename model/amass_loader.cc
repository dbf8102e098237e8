#include "model/amass_loader.h"

#include <torch/torch.h>
#include <zip.h>

#include <cstring>
#include <optional>
#include <map>
#include <memory>

#include "model/rotations.h"
#include "model/skeleton.h"

namespace fisherposer {
namespace {

struct NpyArray {
  std::vector<int64_t> shape;
  std::vector<double> data;
};

[[noreturn]] void Fail(const std::string& path, const std::string& what) { throw MotionFileError(path + ": " + what); }

NpyArray ParseNpy(const std::string& bytes, const std::string& where) {
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) Fail(where, "not a .npy array");
  const int major = static_cast<unsigned char>(bytes[6]);
  size_t header_len, offset;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    offset = 10;
  } else {
    if (bytes.size() < 12) Fail(where, "truncated .npy header");
    header_len = 0;
    for (int k = 0; k < 4; ++k) header_len |= static_cast<size_t>(static_cast<unsigned char>(bytes[8 + k])) << (8 * k);
    offset = 12;
  }
  if (offset + header_len > bytes.size()) Fail(where, "truncated .npy header");
  const std::string header = bytes.substr(offset, header_len);
  auto field = [&](const std::string& key) {
    const auto k = header.find("'" + key + "'");
    if (k == std::string::npos) Fail(where, "npy header lacks '" + key + "'");
    return header.substr(header.find(':', k) + 1);
  };
  const std::string descr = field("descr");
  const auto q1 = descr.find('\''), q2 = descr.find('\'', q1 + 1);
  const std::string dtype = descr.substr(q1 + 1, q2 - q1 - 1);
  if (field("fortran_order").find("True") < field("fortran_order").find(',')) Fail(where, "Fortran-ordered arrays are not supported");
  const std::string shape_text = field("shape");
  NpyArray a;
  const auto open = shape_text.find('('), close = shape_text.find(')');
  std::string inner = shape_text.substr(open + 1, close - open - 1);
  size_t pos = 0;
  while (pos < inner.size()) {
    const auto comma = inner.find(',', pos);
    const auto tok = inner.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    if (tok.find_first_of("0123456789") != std::string::npos) a.shape.push_back(std::stoll(tok));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  int64_t n = 1;
  for (auto s : a.shape) n *= s;
  const char* p = bytes.data() + offset + header_len;
  const size_t avail = bytes.size() - offset - header_len;
  a.data.resize(n);
  if (dtype == "<f8") {
    if (avail < static_cast<size_t>(n) * 8) Fail(where, "array data truncated");
    std::memcpy(a.data.data(), p, n * 8);
  } else if (dtype == "<f4") {
    if (avail < static_cast<size_t>(n) * 4) Fail(where, "array data truncated");
    for (int64_t i = 0; i < n; ++i) {
      float f;
      std::memcpy(&f, p + 4 * i, 4);
      a.data[i] = f;
    }
  } else {
    Fail(where, "unsupported dtype '" + dtype + "' (expected <f8 or <f4)");
  }
  return a;
}

}  // namespace

SmplMotion LoadAmassNpz(const std::string& path) {
  int err = 0;
  std::unique_ptr<zip_t, decltype(&zip_close)> z(zip_open(path.c_str(), ZIP_RDONLY, &err), &zip_close);
  if (!z) Fail(path, "cannot open as a .npz (zip) archive (libzip error " + std::to_string(err) + ")");
  auto read = [&](const std::string& name) -> std::optional<NpyArray> {
    zip_stat_t st;
    if (zip_stat(z.get(), (name + ".npy").c_str(), 0, &st) != 0) return std::nullopt;
    std::unique_ptr<zip_file_t, decltype(&zip_fclose)> f(zip_fopen(z.get(), (name + ".npy").c_str(), 0), &zip_fclose);
    if (!f) Fail(path, "cannot read field '" + name + "'");
    std::string bytes(st.size, '\0');
    if (zip_fread(f.get(), bytes.data(), st.size) != static_cast<zip_int64_t>(st.size)) Fail(path, "field '" + name + "' is truncated");
    return ParseNpy(bytes, path + " field '" + name + "'");
  };
  const auto poses = read("poses");
  const auto trans = read("trans");
  auto rate = read("mocap_framerate");
  if (!rate) rate = read("mocap_frame_rate");
  if (!poses) Fail(path, "no 'poses' field (is this an AMASS file?)");
  if (!trans) Fail(path, "no 'trans' field");
  if (!rate || rate->data.empty()) Fail(path, "no 'mocap_framerate' field");
  if (poses->shape.size() != 2 || poses->shape[1] < 66) Fail(path, "'poses' must be [frames, >=66]");
  if (trans->shape.size() != 2 || trans->shape[1] != 3 || trans->shape[0] != poses->shape[0])
    Fail(path, "'trans' must be [frames, 3] like 'poses'");
  const int64_t F = poses->shape[0], D = poses->shape[1];
  auto aa = torch::from_blob(const_cast<double*>(poses->data.data()), {F, D}, torch::kFloat64)
                .narrow(1, 0, kNumJoints * 3)
                .reshape({F, kNumJoints, 3})
                .clone();
  auto rot = AxisAngleToMatrix(aa);
  auto t = torch::from_blob(const_cast<double*>(trans->data.data()), {F, 3}, torch::kFloat64).clone();
  // Z-up -> Y-up: (x, y, z) -> (x, z, -y), applied to the root orientation and translation.
  const auto W = torch::tensor({{1.0, 0.0, 0.0}, {0.0, 0.0, 1.0}, {0.0, -1.0, 0.0}}, torch::kFloat64);
  rot.select(1, 0).copy_(torch::matmul(W, rot.select(1, 0)));
  // SMPL places the pelvis at trans + J0 (J0 of the neutral template, in the model's frame).
  const auto j0 = torch::tensor({-0.0018, -0.2233, 0.0282}, torch::kFloat64);
  const auto pelvis = torch::matmul(W, (t + j0).unsqueeze(-1)).squeeze(-1);
  SmplMotion m;
  m.name = path;
  m.fps = rate->data[0];
  if (!(m.fps > 0)) Fail(path, "'mocap_framerate' must be positive");
  m.world_local_rotations = rot.to(torch::kFloat32);
  m.root_positions = pelvis.to(torch::kFloat32);
  return m;
}

}  // namespace fisherposer
