#include "model/amass_arrays.h"

#include <cmath>

namespace fisherposer {

AmassArrays ReadAmassArrays(const NpzArchive& npz, const std::string& path) {
  auto fail = [&](const std::string& what) { throw MotionFileError(path + ": " + what); };
  auto poses = npz.Read("poses");
  auto trans = npz.Read("trans");
  auto rate = npz.Read("mocap_framerate");
  if (!rate) rate = npz.Read("mocap_frame_rate");
  if (!poses) fail("no 'poses' field (is this an AMASS file?)");
  if (!trans) fail("no 'trans' field");
  if (!rate || rate->data.empty()) fail("no 'mocap_framerate' field");
  if (poses->shape.size() != 2 || poses->shape[1] < 66) fail("'poses' must be [frames, >=66]");
  if (trans->shape.size() != 2 || trans->shape[1] != 3 || trans->shape[0] != poses->shape[0])
    fail("'trans' must be [frames, 3] like 'poses'");
  if (poses->shape[0] == 0) fail("no frames");
  AmassArrays a;
  a.fps = rate->data[0];
  if (!(a.fps > 0) || !std::isfinite(a.fps) || a.fps > 10000)
    fail("'mocap_framerate' must be in (0, 10000]");
  for (double v : poses->data)
    if (!std::isfinite(v)) fail("'poses' holds a NaN or infinity");
  for (double v : trans->data)
    if (!std::isfinite(v)) fail("'trans' holds a NaN or infinity");
  a.poses = std::move(*poses);
  a.trans = std::move(*trans);
  return a;
}

}  // namespace fisherposer
