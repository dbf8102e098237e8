#include "model/bvh_loader.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace fisherposer {
namespace {

enum class Channel { kXpos, kYpos, kZpos, kXrot, kYrot, kZrot };

// Whitespace tokenizer that remembers line numbers for messages.
class Tokens {
 public:
  Tokens(const std::string& text, std::string path) : text_(text), path_(std::move(path)) {}
  bool Next(std::string& tok) {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return false;
    const size_t start = pos_;
    while (pos_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    tok = text_.substr(start, pos_ - start);
    return true;
  }
  std::string Expect(const char* what) {
    std::string tok;
    if (!Next(tok)) Fail(std::string("unexpected end of file, expected ") + what);
    return tok;
  }
  void ExpectWord(const std::string& word) {
    const auto tok = Expect(word.c_str());
    if (tok != word) Fail("expected '" + word + "', got '" + tok + "'");
  }
  double Number(const char* what) {
    const auto tok = Expect(what);
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0' || !std::isfinite(v))
      Fail(std::string("expected a number for ") + what + ", got '" + tok + "'");
    return v;
  }
  [[noreturn]] void Fail(const std::string& what) const {
    throw MotionFileError(path_ + ":" + std::to_string(line_) + ": " + what);
  }

 private:
  const std::string& text_;
  std::string path_;
  size_t pos_ = 0;
  int line_ = 1;
};

Eigen::Matrix3d AxisRotation(Channel c, double degrees) {
  const double r = degrees * M_PI / 180.0;
  const Eigen::Vector3d axis = c == Channel::kXrot   ? Eigen::Vector3d::UnitX()
                               : c == Channel::kYrot ? Eigen::Vector3d::UnitY()
                                                     : Eigen::Vector3d::UnitZ();
  return Eigen::AngleAxisd(r, axis).toRotationMatrix();
}

}  // namespace

SourceMotion ParseBvh(const std::string& text, const std::string& path) {
  Tokens tk(text, path);
  SourceMotion m;
  m.path = path;
  std::vector<std::vector<Channel>> channels;
  tk.ExpectWord("HIERARCHY");
  std::vector<int> stack;  // open joints; -2 marks an End Site block
  std::string tok = tk.Expect("ROOT");
  if (tok != "ROOT") tk.Fail("expected 'ROOT', got '" + tok + "'");
  auto open_joint = [&](int parent) {
    SourceJoint j;
    j.name = tk.Expect("joint name");
    j.parent = parent;
    tk.ExpectWord("{");
    m.joints.push_back(j);
    channels.emplace_back();
    stack.push_back(static_cast<int>(m.joints.size()) - 1);
  };
  open_joint(-1);
  while (!stack.empty()) {
    tok = tk.Expect("OFFSET, CHANNELS, JOINT, End or }");
    if (tok == "OFFSET") {
      Eigen::Vector3d o;
      for (int k = 0; k < 3; ++k) o[k] = tk.Number("OFFSET");
      if (stack.back() >= 0) {
        m.joints[stack.back()].offset = o;
      } else if (stack.size() >= 2 && stack[stack.size() - 2] >= 0) {  // End Site of its joint
        auto& owner = m.joints[stack[stack.size() - 2]];
        owner.end_offset = o;
        owner.has_end = true;
      }
    } else if (tok == "CHANNELS") {
      if (stack.back() < 0) tk.Fail("CHANNELS inside an End Site");
      const double n = tk.Number("channel count");
      if (n < 0 || n > 6 || n != std::floor(n)) tk.Fail("channel count must be 0..6");
      for (int k = 0; k < static_cast<int>(n); ++k) {
        const auto c = tk.Expect("channel name");
        Channel ch;
        if (c == "Xposition")
          ch = Channel::kXpos;
        else if (c == "Yposition")
          ch = Channel::kYpos;
        else if (c == "Zposition")
          ch = Channel::kZpos;
        else if (c == "Xrotation")
          ch = Channel::kXrot;
        else if (c == "Yrotation")
          ch = Channel::kYrot;
        else if (c == "Zrotation")
          ch = Channel::kZrot;
        else
          tk.Fail("unknown channel '" + c + "'");
        channels[stack.back()].push_back(ch);
      }
    } else if (tok == "JOINT") {
      if (stack.back() < 0) tk.Fail("JOINT inside an End Site");
      open_joint(stack.back());
    } else if (tok == "End") {
      tk.Expect("Site");
      tk.ExpectWord("{");
      stack.push_back(-2);
    } else if (tok == "}") {
      stack.pop_back();
    } else {
      tk.Fail("unexpected '" + tok + "' in HIERARCHY");
    }
  }
  tk.ExpectWord("MOTION");
  tk.ExpectWord("Frames:");
  const double frames = tk.Number("Frames");
  if (frames < 0 || frames != std::floor(frames)) tk.Fail("bad frame count");
  tok = tk.Expect("Frame Time:");
  if (tok != "Frame") tk.Fail("expected 'Frame Time:', got '" + tok + "'");
  tk.ExpectWord("Time:");
  const double frame_time = tk.Number("Frame Time");
  if (!(frame_time > 0)) tk.Fail("Frame Time must be positive");
  m.fps = 1.0 / frame_time;
  // Headers round the frame time (0.0333333, 0.0083333): snap to the integer rate it means.
  if (std::abs(m.fps - std::round(m.fps)) < 1e-3 * m.fps) m.fps = std::round(m.fps);

  const size_t J = m.joints.size();
  // The header's frame count is checked against what the text can hold (each channel value
  // takes at least 2 bytes) before anything is allocated: "Frames: 1e15" in a damaged or
  // hostile file is an error, not an allocation of petabytes (found by fuzzing).
  size_t values_per_frame = 0;
  for (const auto& c : channels) values_per_frame += c.size();
  const double most_frames =
      values_per_frame == 0 ? 1e6
                            : (text.size() / 2.0 + 1.0) / static_cast<double>(values_per_frame);
  if (frames > most_frames)
    tk.Fail("Frames: " + std::to_string(static_cast<long double>(frames)) +
            " is more than the file holds");
  m.local_rotations.resize(static_cast<size_t>(frames));
  m.local_translations.resize(static_cast<size_t>(frames));
  for (size_t f = 0; f < static_cast<size_t>(frames); ++f) {
    auto& rots = m.local_rotations[f];
    auto& trans = m.local_translations[f];
    rots.assign(J, Eigen::Matrix3d::Identity());
    trans.resize(J);
    for (size_t j = 0; j < J; ++j) {
      Eigen::Vector3d t = m.joints[j].offset;  // position channels replace the offset
      Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
      for (const Channel ch : channels[j]) {
        const double v = tk.Number("a channel value");
        switch (ch) {
          case Channel::kXpos:
            t[0] = v;
            break;
          case Channel::kYpos:
            t[1] = v;
            break;
          case Channel::kZpos:
            t[2] = v;
            break;
          default:
            R = R * AxisRotation(ch, v);  // channels apply in the listed order
        }
      }
      rots[j] = R;
      trans[j] = t;
    }
  }
  std::string extra;
  if (tk.Next(extra)) tk.Fail("more values than Frames x channels (got '" + extra + "')");
  return m;
}

SourceMotion LoadBvh(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MotionFileError(path + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseBvh(ss.str(), path);
}

}  // namespace fisherposer
