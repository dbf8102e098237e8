#include "model/retarget.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "model/kinematics_eigen.h"
#include "model/skeleton.h"

namespace fisherposer {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Matrix3d UpAxisChange(char up) {
  if (up == 'z') {  // +Z up -> +Y up, +Y -> -Z
    Matrix3d W;
    W << 1, 0, 0, 0, 0, 1, 0, -1, 0;
    return W;
  }
  return Matrix3d::Identity();
}

// Smallest rotation taking unit a to unit b.
Matrix3d Swing(const Vector3d& a, const Vector3d& b) {
  const Vector3d axis = a.cross(b);
  const double s = axis.norm(), c = a.dot(b);
  if (s < 1e-12) {
    if (c > 0) return Matrix3d::Identity();
    Vector3d perp = a.unitOrthogonal();
    return Eigen::AngleAxisd(M_PI, perp).toRotationMatrix();
  }
  return Eigen::AngleAxisd(std::atan2(s, c), axis / s).toRotationMatrix();
}

// Rotation R minimising sum |R v_i - u_i|^2 over unit vectors.
Matrix3d Kabsch(const std::vector<Vector3d>& v, const std::vector<Vector3d>& u) {
  Matrix3d H = Matrix3d::Zero();
  for (size_t i = 0; i < v.size(); ++i) H += v[i] * u[i].transpose();
  Eigen::JacobiSVD<Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Matrix3d D = Matrix3d::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixV() * D * svd.matrixU().transpose();
}

// Orthonormal frame from a primary direction and a lateral one (made perpendicular).
Matrix3d Frame(const Vector3d& primary, const Vector3d& lateral) {
  const Vector3d y = primary.normalized();
  const Vector3d x = (lateral - lateral.dot(y) * y).normalized();
  Matrix3d F;
  F.col(0) = x;
  F.col(1) = y;
  F.col(2) = x.cross(y);
  return F;
}

// The left/right counterpart of an SMPL joint (-1 for torso joints).
int Mirror(int j) {
  const std::string_view n = kJointNames[j];
  for (int k = 0; k < kNumJoints; ++k) {
    const std::string_view m = kJointNames[k];
    if (n.rfind("left_", 0) == 0 && m == std::string("right_") + std::string(n.substr(5))) return k;
  }
  return -1;
}

bool IsAncestor(const SourceMotion& m, int ancestor, int joint) {
  for (int j = m.joints[joint].parent; j >= 0; j = m.joints[j].parent)
    if (j == ancestor) return true;
  return false;
}

}  // namespace

SmplMotion Retarget(const SourceMotion& src, const JointMap& map, RetargetReport* report) {
  const Matrix3d W = UpAxisChange(map.up_axis);
  std::array<int, kNumJoints> sidx;
  for (int j = 0; j < kNumJoints; ++j) {
    sidx[j] = map.source[j].empty() ? -1 : src.FindJoint(map.source[j]);
    if (!map.source[j].empty() && sidx[j] < 0)
      throw std::invalid_argument(src.path + ": joint map '" + map.name + "' needs source joint '" +
                                  map.source[j] + "' (for " + std::string(kJointNames[j]) +
                                  "), not in the file");
  }
  // Nearest mapped SMPL ancestor of each joint, and the mapped descendants of each joint.
  std::array<int, kNumJoints> mapped_ancestor;
  std::array<std::vector<int>, kNumJoints> descendants;
  for (int j = 0; j < kNumJoints; ++j) {
    int a = kParents[j];
    while (a >= 0 && sidx[a] < 0) a = kParents[a];
    mapped_ancestor[j] = a;
    if (sidx[j] >= 0 && a >= 0) {
      descendants[a].push_back(j);
      if (!IsAncestor(src, sidx[a], sidx[j]))
        throw std::invalid_argument(src.path + ": source joint '" + map.source[j] +
                                    "' is not below '" + map.source[a] + "' as SMPL's " +
                                    std::string(kJointNames[j]) + " is below " +
                                    std::string(kJointNames[a]));
    }
  }
  if (sidx[kPelvis] < 0) throw std::invalid_argument("joint map must map pelvis");

  // Rest positions: SMPL T-pose and the source's zero pose (in SMPL's world via W).
  JointRotations identity;
  identity.fill(Eigen::Matrix3f::Identity());
  const auto target_rest = ForwardKinematicsEigen(identity, Eigen::Vector3f::Zero());
  const auto source_rest = SourceRestPose(src);
  auto tgt_rest = [&](int j) { return target_rest.positions[j].cast<double>(); };
  auto src_rest = [&](int j) -> Vector3d { return W * source_rest.positions[sidx[j]]; };

  // Source T-pose rotations Q_j, top-down (SMPL order lists parents first).
  std::array<Matrix3d, kNumJoints> Q;
  double len_target = 0, len_source = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    if (sidx[j] < 0) continue;
    const Matrix3d Qa = mapped_ancestor[j] >= 0 ? Q[mapped_ancestor[j]] : Matrix3d::Identity();
    std::vector<Vector3d> v, u;
    for (int d : descendants[j]) {
      const Vector3d vt = tgt_rest(d) - tgt_rest(j), vs = src_rest(d) - src_rest(j);
      len_target += vt.norm();
      len_source += vs.norm();
      if (vt.norm() < 1e-9 || vs.norm() < 1e-9) continue;
      u.push_back(vt.normalized());
      v.push_back(vs.normalized());
    }
    // A branching joint (pelvis, spine3): align its continuing bone exactly and the line
    // through its left/right children about it; otherwise least squares over all bones.
    int left = -1, right = -1, straight = -1;
    for (int d : descendants[j]) {
      if (Mirror(d) >= 0 && std::find(descendants[j].begin(), descendants[j].end(), Mirror(d)) !=
                                descendants[j].end()) {
        left = d;
        right = Mirror(d);
      } else if (kJointRegion[d] == kTorso) {
        straight = d;
      }
    }
    auto lateral_ok = [&](const Vector3d& primary, const Vector3d& lateral) {
      return primary.norm() > 1e-9 &&
             (lateral - lateral.dot(primary.normalized()) * primary.normalized()).norm() > 1e-6;
    };
    // Where the source starts both sides at one point, take the left/right line from the next
    // mapped joints down, in both skeletons alike: CMU ASF starts the neck and both
    // clavicles at the thorax end, so spine3's left/right line is only seen at the shoulders
    // (without this, spine3 fell back to a least-squares fit over three identical directions,
    // which leaves its turn about the spine free: the upper body and head came out reversed).
    auto only_child = [&](int d) { return descendants[d].size() == 1 ? descendants[d][0] : -1; };
    const double tiny = 1e-6 * std::max(1.0, src_rest(j).norm());
    while (left >= 0 && (src_rest(left) - src_rest(right)).norm() < tiny) {
      const int l = only_child(left), r = only_child(right);
      if (l < 0 || r < 0 || Mirror(l) != r) break;
      left = l;
      right = r;
    }
    if (left >= 0 && straight >= 0 &&
        lateral_ok(tgt_rest(straight) - tgt_rest(j), tgt_rest(left) - tgt_rest(right)) &&
        lateral_ok(src_rest(straight) - src_rest(j), src_rest(left) - src_rest(right))) {
      const Matrix3d Ft = Frame(tgt_rest(straight) - tgt_rest(j), tgt_rest(left) - tgt_rest(right));
      const Matrix3d Fs = Frame(src_rest(straight) - src_rest(j), src_rest(left) - src_rest(right));
      Q[j] = Ft * Fs.transpose();
    } else if (v.size() >= 2) {
      Q[j] = Kabsch(v, u);
    } else if (v.size() == 1) {
      Q[j] = Swing(Qa * v[0], u[0]) * Qa;
    } else {
      Q[j] = Qa;
    }
  }
  if (!(len_source > 0))
    throw std::invalid_argument(src.path + ": source skeleton has no mapped bones");
  const double scale = len_target / len_source;

  const int F = src.num_frames();
  auto rot = torch::empty({F, kNumJoints, 3, 3}, torch::kFloat32);
  auto root = torch::empty({F, 3}, torch::kFloat32);
  auto ra = rot.accessor<float, 4>();
  auto pa = root.accessor<float, 2>();
  std::vector<double> low_source(F), low_target(F);
  double angle_sum = 0, angle_max = 0, limb_sum = 0;
  int angle_count = 0, limb_count = 0;
  for (int f = 0; f < F; ++f) {
    const auto pose = SourceForwardKinematics(src, f);
    std::array<Matrix3d, kNumJoints> G;
    JointRotations local;
    for (int j = 0; j < kNumJoints; ++j) {
      if (sidx[j] >= 0)
        G[j] = W * pose.rotations[sidx[j]] * W.transpose() * Q[j].transpose();
      else
        G[j] = G[kParents[j]];
      const Matrix3d L = kParents[j] < 0 ? G[j] : Matrix3d(G[kParents[j]].transpose() * G[j]);
      local[j] = L.cast<float>();
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) ra[f][j][a][b] = static_cast<float>(L(a, b));
    }
    const Vector3d pelvis = scale * (W * pose.positions[sidx[kPelvis]]);
    for (int k = 0; k < 3; ++k) pa[f][k] = static_cast<float>(pelvis[k]);
    // Fidelity and floor bookkeeping on the retargeted skeleton.
    const auto tgt = ForwardKinematicsEigen(local, pelvis.cast<float>());
    double frame_sum = 0;
    int frame_count = 0;
    for (int j = 0; j < kNumJoints; ++j) {
      for (int d : descendants[j]) {
        const Vector3d bt = (tgt.positions[d] - tgt.positions[j]).cast<double>();
        const Vector3d bs = W * (pose.positions[sidx[d]] - pose.positions[sidx[j]]);
        if (bt.norm() < 1e-9 || bs.norm() < 1e-9) continue;
        const double angle = std::atan2(bt.cross(bs).norm(), bt.dot(bs)) * 180.0 / M_PI;
        frame_sum += angle;
        ++frame_count;
        if (descendants[j].size() == 1) {
          limb_sum += angle;
          ++limb_count;
        }
      }
    }
    if (frame_count > 0) {
      angle_sum += frame_sum;
      angle_count += frame_count;
      angle_max = std::max(angle_max, frame_sum / frame_count);
    }
    low_target[f] = 1e9;
    low_source[f] = 1e9;
    for (int j : {kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot}) {
      low_target[f] = std::min<double>(low_target[f], tgt.positions[j].y());
      if (sidx[j] >= 0)
        low_source[f] = std::min(low_source[f], scale * (W * pose.positions[sidx[j]]).y());
    }
  }
  // Keep the source's feet-above-floor height on average (the skeletons' legs differ).
  double shift = 0;
  int n = 0;
  for (int f = 0; f < F; ++f) {
    if (low_source[f] < 1e8) {
      shift += low_source[f] - low_target[f];
      ++n;
    }
  }
  if (n > 0) root.select(1, 1).add_(shift / n);

  if (report) {
    report->skeleton = map.name;
    report->scale = scale;
    report->frames = F;
    report->mean_bone_angle_deg = angle_count ? angle_sum / angle_count : 0.0;
    report->max_bone_angle_deg = angle_max;
    report->mean_limb_angle_deg = limb_count ? limb_sum / limb_count : 0.0;
  }
  SmplMotion out;
  out.name = src.path;
  out.fps = src.fps;
  out.world_local_rotations = rot;
  out.root_positions = root;
  return out;
}

}  // namespace fisherposer
