#include "adapters/openxr/openxr_tracker_source.h"

#include <cstring>

namespace fisherposer::adapters {

void OpenXrTrackerSource::Check(XrResult r, const char* call) const {
  if (XR_SUCCEEDED(r)) return;
  char text[XR_MAX_RESULT_STRING_SIZE] = {0};
  if (instance_ != XR_NULL_HANDLE) xrResultToString(instance_, r, text);
  throw OpenXrError(std::string("OpenXR: ") + call +
                    " failed: " + (text[0] ? text : std::to_string(r)));
}

OpenXrTrackerSource::OpenXrTrackerSource() {
  const char* extensions[] = {XR_MND_HEADLESS_EXTENSION_NAME};
  XrInstanceCreateInfo ci{XR_TYPE_INSTANCE_CREATE_INFO};
  std::strcpy(ci.applicationInfo.applicationName, "fisherposer-openxr-adapter");
  std::strcpy(ci.applicationInfo.engineName, "fisherposer");
  ci.applicationInfo.apiVersion = XR_CURRENT_API_VERSION;
  ci.enabledExtensionCount = 1;
  ci.enabledExtensionNames = extensions;
  Check(xrCreateInstance(&ci, &instance_),
        "xrCreateInstance (a runtime with XR_MND_headless is needed)");
  XrInstanceProperties props{XR_TYPE_INSTANCE_PROPERTIES};
  if (XR_SUCCEEDED(xrGetInstanceProperties(instance_, &props))) runtime_name_ = props.runtimeName;

  XrSystemGetInfo si{XR_TYPE_SYSTEM_GET_INFO};
  si.formFactor = XR_FORM_FACTOR_HEAD_MOUNTED_DISPLAY;
  Check(xrGetSystem(instance_, &si, &system_), "xrGetSystem");
  XrSessionCreateInfo sci{XR_TYPE_SESSION_CREATE_INFO};  // headless: no graphics binding
  sci.systemId = system_;
  Check(xrCreateSession(instance_, &sci, &session_), "xrCreateSession");

  XrReferenceSpaceCreateInfo rs{XR_TYPE_REFERENCE_SPACE_CREATE_INFO};
  rs.poseInReferenceSpace.orientation.w = 1;
  rs.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_STAGE;
  if (XR_FAILED(xrCreateReferenceSpace(session_, &rs, &base_))) {
    rs.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_LOCAL;
    Check(xrCreateReferenceSpace(session_, &rs, &base_), "xrCreateReferenceSpace(LOCAL)");
  }
  rs.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_VIEW;
  Check(xrCreateReferenceSpace(session_, &rs, &view_), "xrCreateReferenceSpace(VIEW)");

  Check(xrStringToPath(instance_, "/user/hand/left", &hands_[0]), "xrStringToPath");
  Check(xrStringToPath(instance_, "/user/hand/right", &hands_[1]), "xrStringToPath");
  XrActionSetCreateInfo as{XR_TYPE_ACTION_SET_CREATE_INFO};
  std::strcpy(as.actionSetName, "fisherposer_tracking");
  std::strcpy(as.localizedActionSetName, "FisherPoser tracking");
  Check(xrCreateActionSet(instance_, &as, &action_set_), "xrCreateActionSet");
  XrActionCreateInfo ac{XR_TYPE_ACTION_CREATE_INFO};
  ac.actionType = XR_ACTION_TYPE_POSE_INPUT;
  std::strcpy(ac.actionName, "grip_pose");
  std::strcpy(ac.localizedActionName, "Grip pose");
  ac.countSubactionPaths = 2;
  ac.subactionPaths = hands_;
  Check(xrCreateAction(action_set_, &ac, &grip_action_), "xrCreateAction");
  XrPath profile, bindings_paths[2];
  Check(xrStringToPath(instance_, "/interaction_profiles/khr/simple_controller", &profile),
        "xrStringToPath");
  Check(xrStringToPath(instance_, "/user/hand/left/input/grip/pose", &bindings_paths[0]),
        "xrStringToPath");
  Check(xrStringToPath(instance_, "/user/hand/right/input/grip/pose", &bindings_paths[1]),
        "xrStringToPath");
  XrActionSuggestedBinding b[2] = {{grip_action_, bindings_paths[0]},
                                   {grip_action_, bindings_paths[1]}};
  XrInteractionProfileSuggestedBinding sb{XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING};
  sb.interactionProfile = profile;
  sb.countSuggestedBindings = 2;
  sb.suggestedBindings = b;
  Check(xrSuggestInteractionProfileBindings(instance_, &sb), "xrSuggestInteractionProfileBindings");
  XrSessionActionSetsAttachInfo at{XR_TYPE_SESSION_ACTION_SETS_ATTACH_INFO};
  at.countActionSets = 1;
  at.actionSets = &action_set_;
  Check(xrAttachSessionActionSets(session_, &at), "xrAttachSessionActionSets");
  for (int h = 0; h < 2; ++h) {
    XrActionSpaceCreateInfo sp{XR_TYPE_ACTION_SPACE_CREATE_INFO};
    sp.action = grip_action_;
    sp.subactionPath = hands_[h];
    sp.poseInActionSpace.orientation.w = 1;
    Check(xrCreateActionSpace(session_, &sp, &grips_[h]), "xrCreateActionSpace");
  }
}

OpenXrTrackerSource::~OpenXrTrackerSource() {
  if (running_) xrEndSession(session_);
  for (XrSpace s : {grips_[0], grips_[1], view_, base_})
    if (s != XR_NULL_HANDLE) xrDestroySpace(s);
  if (grip_action_ != XR_NULL_HANDLE) xrDestroyAction(grip_action_);
  if (action_set_ != XR_NULL_HANDLE) xrDestroyActionSet(action_set_);
  if (session_ != XR_NULL_HANDLE) xrDestroySession(session_);
  if (instance_ != XR_NULL_HANDLE) xrDestroyInstance(instance_);
}

void OpenXrTrackerSource::PollEvents() {
  XrEventDataBuffer event{XR_TYPE_EVENT_DATA_BUFFER};
  while (xrPollEvent(instance_, &event) == XR_SUCCESS) {
    if (event.type == XR_TYPE_EVENT_DATA_SESSION_STATE_CHANGED) {
      const auto& e = *reinterpret_cast<const XrEventDataSessionStateChanged*>(&event);
      if (e.state == XR_SESSION_STATE_READY && !running_) {
        XrSessionBeginInfo bi{XR_TYPE_SESSION_BEGIN_INFO};
        bi.primaryViewConfigurationType = XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO;
        Check(xrBeginSession(session_, &bi), "xrBeginSession");
        running_ = true;
      } else if (e.state == XR_SESSION_STATE_STOPPING && running_) {
        xrEndSession(session_);
        running_ = false;
      }
    }
    event = XrEventDataBuffer{XR_TYPE_EVENT_DATA_BUFFER};
  }
}

std::optional<server::TrackerSample> OpenXrTrackerSource::Next() {
  PollEvents();
  if (!running_) return std::nullopt;
  XrFrameWaitInfo wi{XR_TYPE_FRAME_WAIT_INFO};
  XrFrameState fs{XR_TYPE_FRAME_STATE};
  Check(xrWaitFrame(session_, &wi, &fs), "xrWaitFrame");
  XrFrameBeginInfo bi{XR_TYPE_FRAME_BEGIN_INFO};
  Check(xrBeginFrame(session_, &bi), "xrBeginFrame");
  XrActiveActionSet active{action_set_, XR_NULL_PATH};
  XrActionsSyncInfo sync{XR_TYPE_ACTIONS_SYNC_INFO};
  sync.countActiveActionSets = 1;
  sync.activeActionSets = &active;
  Check(xrSyncActions(session_, &sync), "xrSyncActions");

  server::TrackerSample s;
  s.sample_time_ns = static_cast<uint64_t>(fs.predictedDisplayTime);
  s.sequence = ++sequence_;
  const XrSpace devices[3] = {view_, grips_[0], grips_[1]};
  for (int d = 0; d < 3; ++d) {
    XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
    Check(xrLocateSpace(devices[d], base_, fs.predictedDisplayTime, &loc), "xrLocateSpace");
    auto& out = s.devices[d];
    out.position = Eigen::Vector3d(loc.pose.position.x, loc.pose.position.y, loc.pose.position.z);
    out.orientation = Eigen::Quaterniond(loc.pose.orientation.w, loc.pose.orientation.x,
                                         loc.pose.orientation.y, loc.pose.orientation.z);
    const XrSpaceLocationFlags valid =
        XR_SPACE_LOCATION_ORIENTATION_VALID_BIT | XR_SPACE_LOCATION_POSITION_VALID_BIT;
    out.tracked = (loc.locationFlags & valid) == valid;
  }
  XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
  ei.displayTime = fs.predictedDisplayTime;
  ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;
  Check(xrEndFrame(session_, &ei), "xrEndFrame");
  return s;
}

}  // namespace fisherposer::adapters
