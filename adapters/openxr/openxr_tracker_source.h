// The OpenXR adapter's source: runs beside a headset app as its own headless OpenXR client
// (XR_MND_headless, no graphics), reading the HMD (VIEW space) and both controllers' grip
// poses (khr/simple_controller bindings) in the STAGE space (LOCAL when the runtime has no
// stage) once per frame of the runtime's frame loop, and returns OpenXR-convention samples
// stamped with the predicted display time.
#pragma once

#include <openxr/openxr.h>

#include <optional>
#include <stdexcept>
#include <string>

#include "server/session/tracker_sample.h"

namespace fisherposer::adapters {

class OpenXrError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class OpenXrTrackerSource {
 public:
  // Creates the instance, session, spaces and actions; throws OpenXrError naming the call.
  OpenXrTrackerSource();
  ~OpenXrTrackerSource();
  OpenXrTrackerSource(const OpenXrTrackerSource&) = delete;
  OpenXrTrackerSource& operator=(const OpenXrTrackerSource&) = delete;

  // Waits for the runtime's next frame and locates the three devices; nullopt when the
  // session is not running (yet) or is ending.
  std::optional<server::TrackerSample> Next();
  const std::string& runtime_name() const { return runtime_name_; }

 private:
  void Check(XrResult r, const char* call) const;
  void PollEvents();

  XrInstance instance_ = XR_NULL_HANDLE;
  XrSystemId system_ = XR_NULL_SYSTEM_ID;
  XrSession session_ = XR_NULL_HANDLE;
  XrSpace base_ = XR_NULL_HANDLE, view_ = XR_NULL_HANDLE,
          grips_[2] = {XR_NULL_HANDLE, XR_NULL_HANDLE};
  XrActionSet action_set_ = XR_NULL_HANDLE;
  XrAction grip_action_ = XR_NULL_HANDLE;
  XrPath hands_[2] = {XR_NULL_PATH, XR_NULL_PATH};
  bool running_ = false;
  uint64_t sequence_ = 0;
  std::string runtime_name_;
};

}  // namespace fisherposer::adapters
