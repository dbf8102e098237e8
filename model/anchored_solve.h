// The tracker-anchored MAP refinement after the network: per session and frame,
// the local rotations that maximise the joints' Matrix-Fisher log-likelihoods (the network's
// F = mode * diag(s) per joint) plus soft constraints from what is observed:
//   - the head joint at the pose the HMD implies, the wrists at the poses the grips imply
//     (position and orientation, weighted by a tracker-noise model);
//   - no ankle or foot joint below its floor height (the height it has in the rest pose,
//     standing flat);
//   - an ankle or foot joint the motion says is planted stays where it was planted.
// Only rotations (and the root's position) change, so bones keep their lengths; a target out
// of reach is approached as far as the skeleton and the priors allow. A joint the network is
// sure about (large concentration) moves little; uncertain ones absorb the correction.
//
// Gauss-Newton on right perturbations R_j <- R_j exp([d_j]): near the mode the MF
// log-likelihood is -1/2 sum_i kappa_i w_i^2 with w = log(M^T R) and kappa_i = s_j + s_k.
// The Hessian is that diagonal plus J^T J of at most 30 constraint rows, so each step is
// solved in the constraints' dimension (Woodbury). Posterior concentrations come from the
// same factorisation: a joint pinned by a tracker becomes more certain.
//
// Plain Eigen, no LibTorch: one implementation for `eval`, `replay` and the daemon. The
// solver object holds a session's state across frames (the previous correction for the
// warm start, planted-foot anchors); it is part of the session, never of the model.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "model/device_convention.h"
#include "model/kinematics_eigen.h"
#include "model/skeleton.h"

namespace fisherposer {

// Height of a joint above the floor in the canonical rest pose (metres).
double RestJointHeight(int joint);

struct AnchoredSolveSettings {
  // Tracker noise: one standard deviation of a device pose after calibration.
  double hmd_position_m = 0.001, hmd_rotation_deg = 1.5;
  double grip_position_m = 0.004, grip_rotation_deg = 3.0;
  // A grip farther than this from its wrist pulls with a bounded force (Huber): a grip out of
  // reach (or a wrong calibration) straightens the arm toward it instead of dragging the body
  // off the HMD.
  double grip_huber_m = 0.05;
  // The floor (model world, +Y up) and how hard it is.
  double floor_height_m = 0.0;
  double floor_m = 0.002;
  // Grounded joints: an ankle or foot joint the network puts within contact_height_m of its
  // floor height, or below it, is held at its floor height (vertically only) with standard
  // deviation ground_m: a crouch bends the legs instead of sinking, and grips out of reach
  // do not lift the body off the floor.
  bool ground_feet = true;
  double ground_m = 0.01;
  // Planted joints (plant_feet): a joint is planted while the network's joint is within
  // contact_height_m of its floor height and moves slower than contact_speed_m_s; while
  // planted it is held to its anchor with standard deviation contact_m, and the anchor is
  // dragged along when the network's joint is more than contact_release_m from it. With the
  // terms ramped in and out (constraint_ramp_frames) and a soft anchor, planting lowers MPJPE
  // and jitter on 6 of the 7 held-out collections (docs/results/anchored-solve.md); switched
  // on at once, it had doubled the jitter.
  bool plant_feet = true;
  double contact_m = 0.1;
  double contact_height_m = 0.03;
  double contact_speed_m_s = 0.3;
  double contact_release_m = 0.08;
  // Every ankle and foot joint's horizontal step from the last frame follows the network's own
  // step (one standard deviation per frame, m; 0: off). The solve's corrections for the
  // trackers turn the torso, and hung from the HMD that sweeps the feet across the floor:
  // without this term they slid faster with the solve than without it on every collection.
  // Only the step is held, not the position, so the solve may still move a foot away from
  // where the network puts it (docs/results/anchored-solve.md).
  double foot_follow_m = 0.03;
  // The correction (refined rotation against the mode) changes smoothly: its change from the
  // previous frame costs `smoothing` times the joint's own concentration. Keeps the solve
  // from switching between near-equal solutions frame to frame (jitter) without holding the
  // network's own motion back.
  double smoothing = 20.0;
  // The joints outside the arms (pelvis, spine, neck, head, collars, legs) get smoothing times
  // this. A hand correction the trackers ask for changes with the network's own hand error
  // from frame to frame; the torso takes part of it, and that is most of the jitter the solve
  // adds (docs/results/anchored-solve.md). A larger scale leaves it to the arms: smoother
  // slow motion, but a torso that lags fast motion (dance), so the default keeps 1.
  double body_smoothing_scale = 1.0;
  // A motion prior on the published pose: each joint's refined rotation is drawn toward where
  // its last two refined rotations extrapolate, costing `velocity_smoothing` times the joint's
  // own concentration. Unlike `smoothing` (which keeps the correction still), this damps what
  // jitter is, sudden changes of angular velocity, whoever causes them (the network's mode or
  // the correction). The extrapolation carries `velocity_carry` of the last frame's angular
  // velocity (1: constant velocity, which overshoots and rings when strong; 0: the last pose,
  // which lags). 0: off. The default (20, half of it on the legs, 4 iterations) keeps jitter
  // at or below the network's own on every collection's validation split, not yet on every
  // training-split sequence (docs/results/anchored-solve.md). The carry was 0.5 until the
  // prior's gradient was made exact; at 0.5 that left salsa 0.13 cm worse.
  double velocity_smoothing = 20.0;
  double velocity_carry = 0.6;
  // The share of velocity_smoothing the legs get (hips, knees, ankles, feet; 0..1). No tracker
  // holds the legs, and fast leg motion (dance, jumps) is what the prior lags behind most.
  double leg_velocity_share = 0.5;
  // How far the root may move from where the network's pose, hung from the HMD, puts it (one
  // standard deviation): the root is not observed, so a correction the trackers ask for comes
  // from the joints' rotations rather than from sliding the whole body (and its feet).
  double root_position_m = 1.0;
  // The grounded and planted terms switch on (and planted ones off) over this many frames
  // instead of at once (1: at once): a foot crossing the contact height does not make the
  // pose jump.
  double constraint_ramp_frames = 15.0;
  // A grounded term switches off over this many frames: a foot the network lifts is let go
  // within a run's swing. Released over the 15 ramp frames, a swing foot stayed held near the
  // floor and the lower body was worse than without the solve on runs (daz_extra).
  double ground_release_frames = 3.0;
  // Standing still: while the head is near its standing height (within stance_head_drop_m
  // below it, fading out over as much again) and the HMD moves slower than
  // stance_head_speed_m_s, the legs' prior (hips, knees, ankles) is drawn this share of the
  // way toward straight (the rest pose) before the solve. People stand with nearly straight
  // knees; the network, which sees no leg, keeps them bent 20-35 deg. A crouch
  // (the head lower) or a walk (the head moving) keeps the network's legs. 0: off. Standing
  // still also holds planted feet firmly (one sigma stance_contact_m instead of contact_m, no
  // dragging, no foot following): feet stay put while the head turns or the arms reach.
  double stance_straighten = 0.7;
  double stance_contact_m = 0.003;
  // Procedural steps while the head moves faster than step_head_speed_m_s (0 trigger: off):
  // a planted leg the network's foot has left step_trigger_m behind swings to ahead of it
  // over step_swing_s on an arc step_height_m high (held with one sigma
  // step_swing_contact_m), while the other leg stands firmly; a foot the network lifts
  // steps as the network has it (model/anchored_solve.cc, StepLegs).
  double step_trigger_m = 0.2;
  double step_head_speed_m_s = 0.2;
  double step_swing_s = 0.3;
  double step_height_m = 0.08;
  double step_swing_contact_m = 0.01;
  double stance_head_drop_m = 0.04;
  double stance_head_speed_m_s = 0.25;
  int iterations = 4;
  // Up to this many further iterations while a foot joint is still more than 5 mm below the
  // floor: 4 iterations left a foot through the floor on a few frames of hdm05 and daz_extra
  // (0.05 and 0.12 % of frames), and running 6 on every frame cost salsa 0.27 cm of MPJPE.
  int floor_iterations = 4;
  // The iterations stop early once one lowers the cost by less than this fraction of it (and
  // no foot is below the floor): a warm-started frame is often solved in fewer. With the
  // prior's exact gradient an iteration after the third lowers the cost by less than 1e-4 of
  // it; 1e-3 ends most frames after three and moves each collection's MPJPE by 0.02 cm at most
  // (cmu131; docs/results/anchored-solve.md). 0: always all iterations.
  double min_improvement = 1e-3;
  // Per-axis concentration assumed for models that predict none.
  double default_concentration = 200.0;
  double fps = 60.0;
  // Which pose the next frame gets as pose history: with feed_refined_history, the network's
  // mode with history_correction of the solve's correction (per joint, on the geodesic; 1: the
  // refined pose), else the mode. The daemon and `eval` both read these settings
  // (docs/results/anchored-solve.md). Half the correction: the network drifts less when its
  // history agrees with the trackers, without feeding back all of the correction's jitter.
  bool feed_refined_history = true;
  double history_correction = 0.5;
};

// Sets a setting by name ("grip_position_m", "iterations", "plant_feet", ...; flags 0 or 1);
// throws std::invalid_argument for an unknown name or a value out of range.
void SetAnchoredSolveSetting(AnchoredSolveSettings& settings, const std::string& name,
                             double value);
// The same from "NAME=VALUE" (the command line's --solve); throws std::invalid_argument.
void SetAnchoredSolveSetting(AnchoredSolveSettings& settings, const std::string& name_value);

struct AnchoredSolveInput {
  JointRotations rotations;  // the network's mode: local rotations, joint 0 in the world
  std::array<Eigen::Vector3f, kNumJoints> concentration;  // MF diag s; used if has_concentration
  bool has_concentration = false;
  std::array<DevicePose, kNumDevicePoses> devices;  // measured, model world
};

// The network's output for one frame as the solve's input: model-frame local rotations
// (joint 0 relative to the frame's heading, `heading_yaw` about +Y), the MF concentrations
// (null for models without), the measured devices.
AnchoredSolveInput SolveInputFromModelFrame(
    const JointRotations& model_rotations, float heading_yaw,
    const std::array<Eigen::Vector3f, kNumJoints>* concentration,
    const std::array<DevicePose, kNumDevicePoses>& devices);

// The four joints that touch the floor, in this order.
inline constexpr std::array<int, 4> kFloorJoints = {kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot};

struct AnchoredPose {
  JointRotations rotations;  // local, joint 0 in the world
  // The next frame's pose history under feed_refined_history (local, joint 0 in the world).
  JointRotations history_rotations;
  Eigen::Vector3f root_position;
  JointPositions positions;
  // Posterior concentration (MF diag s about the refined rotation) and, per joint, the
  // ratio of the posterior to the prior angular standard deviation (<= 1).
  std::array<Eigen::Vector3f, kNumJoints> concentration;
  std::array<float, kNumJoints> error_scale;
  std::array<bool, 4> planted{}, grounded{};  // kFloorJoints
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
  bool refined = false;  // false: the head-aligned network pose (inputs unusable)
};

// The network pose with the head joint put where the HMD says (no refinement).
AnchoredPose HeadAlignedPose(const AnchoredSolveInput& input);

// The procedural stepper's state per session (AnchoredSolveSettings::step_*).
struct LegStepper {
  enum Phase { kNetwork, kStance, kSwing };
  std::array<Phase, 2> phase{kNetwork, kNetwork};  // left, right
  std::array<Eigen::Vector3d, 4> anchor;           // kFloorJoints: where stance or swing holds them
  std::array<Eigen::Vector3d, 2> swing_from, swing_foot_from;
  std::array<int, 2> swing_frame{};
  bool walking = false;
};

class AnchoredSolver {
 public:
  explicit AnchoredSolver(const AnchoredSolveSettings& settings = {});
  // Refines one frame; the session's next frame follows this one.
  AnchoredPose Solve(const AnchoredSolveInput& input);
  // Forgets the session's past (after a tracking gap).
  void Reset();
  const AnchoredSolveSettings& settings() const { return settings_; }

 private:
  // How much this frame is standing still (0..1: the head tall and slow, the body not
  // turning; ramped).
  double StandingStill(const DevicePose& hmd);
  void TrackTurning(const AnchoredSolveInput& input);  // turn_rate_ from the grips' heading

  AnchoredSolveSettings settings_;
  int solved_frames_ = 0;  // since the last reset, counted up to 2
  std::array<Eigen::Vector3d, kNumJoints> previous_correction_;
  // The refined local rotations of the last two frames (velocity_smoothing), newest first.
  std::array<std::array<Eigen::Matrix3d, kNumJoints>, 2> previous_refined_;
  std::array<Eigen::Vector3d, 4> previous_network_, anchor_;
  std::array<Eigen::Vector3d, 4> previous_solved_feet_;  // kFloorJoints in the last refined pose
  std::array<bool, 4> planted_{};
  std::array<double, 4> ground_share_{}, plant_share_{};
  // Standing still (stance_straighten): the head joint's last target and smoothed speed.
  Eigen::Vector3d previous_head_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d head_velocity_ = Eigen::Vector3d::Zero();  // horizontal, smoothed
  double previous_grip_yaw_ = 0, turn_rate_ = 0;             // the grips' heading, rad/s
  double stance_share_ = 0;
  LegStepper stepper_;
};

}  // namespace fisherposer
