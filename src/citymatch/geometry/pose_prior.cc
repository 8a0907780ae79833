#include "citymatch/geometry/pose_prior.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/geometry/pose_io.h"

namespace citymatch {

using json = nlohmann::json;

namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kRadToDeg = 180.0 / M_PI;

const char* const kTopKeys[] = {"cam_from_world",    "center",   "yaw_deg",
                                "pitch_deg",         "roll_deg", "sigma_position_m",
                                "sigma_rotation_deg"};
const char* const kAngleKeys[] = {"yaw_deg", "pitch_deg", "roll_deg"};

[[noreturn]] void FailKey(const std::string& where, const std::string& key,
                          const std::string& what) {
  ThrowInputError(where, 0, "key '" + key + "': " + what);
}

std::string Describe(const json& v) {
  if (v.is_number()) return FormatRoundTrip(v.get<double>());
  return v.type_name();
}

double FiniteNumber(const json& v, const std::string& where, const std::string& key) {
  if (!v.is_number() || !std::isfinite(v.get<double>())) {
    FailKey(where, key, "expected a finite number, found " + Describe(v));
  }
  return v.get<double>();
}

std::vector<double> FiniteArray(const json& v, size_t n, const std::string& where,
                                const std::string& key) {
  const std::string expected = "expected an array of " + std::to_string(n) + " numbers";
  if (!v.is_array()) FailKey(where, key, expected + ", found " + Describe(v));
  if (v.size() != n) {
    FailKey(where, key, expected + ", found " + std::to_string(v.size()) + " entries");
  }
  std::vector<double> values(n);
  for (size_t i = 0; i < n; ++i) {
    values[i] = FiniteNumber(v[i], where, key + "[" + std::to_string(i) + "]");
  }
  return values;
}

double Sigma(const json& j, const char* key, double fallback, const std::string& where) {
  if (!j.contains(key)) return fallback;
  const double sigma = FiniteNumber(j.at(key), where, key);
  if (!(sigma > 0.0)) FailKey(where, key, "must be > 0, found " + FormatRoundTrip(sigma));
  return sigma;
}

bool IsOneOf(const std::string& key, const char* const* begin, const char* const* end) {
  for (const char* const* k = begin; k != end; ++k) {
    if (key == *k) return true;
  }
  return false;
}

Rigid3d ParseCamFromWorld(const json& c, const std::string& where) {
  if (!c.is_object()) {
    FailKey(where, "cam_from_world",
            "expected an object {\"R\": [9], \"t\": [3]}, found " + Describe(c));
  }
  for (const auto& item : c.items()) {
    if (item.key() != "R" && item.key() != "t") {
      FailKey(where, "cam_from_world." + item.key(), "unknown key (expected R and t)");
    }
  }
  for (const char* key : {"R", "t"}) {
    if (!c.contains(key)) FailKey(where, std::string("cam_from_world.") + key, "missing");
  }
  const Eigen::Matrix3d r =
      Matrix3dFromRowMajor(FiniteArray(c.at("R"), 9, where, "cam_from_world.R"), 0);
  const double defect = RotationDefect(r);
  if (!(defect <= kPoseFileRotationTolerance)) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.1e", defect);
    FailKey(where, "cam_from_world.R",
            std::string("not a rotation (max defect ") + buf + " > 1e-4)");
  }
  const Eigen::Vector3d t = Vector3dFrom(FiniteArray(c.at("t"), 3, where, "cam_from_world.t"), 0);
  return Rigid3d(r, t);
}

// The integers splitmix64 (Steele, Lea and Flood 2014) produces depend on
// nothing but the state, so the draws are the same on every platform.
uint64_t Mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t state) : state_(state) {}
  uint64_t Next() {
    state_ += 0x9E3779B97F4A7C15ULL;
    return Mix64(state_);
  }

 private:
  uint64_t state_;
};

// A uniformly distributed unit vector: rejection sampling of integer points
// in the cube [-2^26, 2^26)^3. The squared norm is exact in int64 and in
// double (<= 2^52), and the result is an exact integer divided by a correctly
// rounded sqrt, so no compiler contraction (FMA) or libm can change a bit.
Eigen::Vector3d RandomUnitVector(SplitMix64* rng) {
  constexpr int64_t kHalf = int64_t{1} << 26;
  for (;;) {
    int64_t v[3];
    for (int64_t& c : v) c = static_cast<int64_t>(rng->Next() >> 37) - kHalf;
    const int64_t n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    // Inside the ball and not too close to its centre, where the lattice
    // would make the directions visibly coarse.
    if (n2 > (kHalf * kHalf >> 12) && n2 <= kHalf * kHalf) {
      const double norm = std::sqrt(static_cast<double>(n2));
      return Eigen::Vector3d(static_cast<double>(v[0]) / norm, static_cast<double>(v[1]) / norm,
                             static_cast<double>(v[2]) / norm);
    }
  }
}

}  // namespace

Rigid3d PosePrior::CamFromWorld() const {
  if (!has_orientation) {
    ThrowError("PosePrior::CamFromWorld: the prior is position-only (no orientation)");
  }
  return Rigid3d(rotation, -(rotation * center));
}

PosePrior ParsePosePrior(const json& j, const std::string& where) {
  if (!j.is_object()) {
    ThrowInputError(where, 0,
                    std::string("expected a JSON object (a pose prior), found ") + j.type_name());
  }
  for (const auto& item : j.items()) {
    if (!IsOneOf(item.key(), std::begin(kTopKeys), std::end(kTopKeys))) {
      FailKey(where, item.key(),
              "unknown key (expected cam_from_world or center, yaw_deg, pitch_deg, roll_deg, "
              "sigma_position_m, sigma_rotation_deg)");
    }
  }
  const bool has_cam_from_world = j.contains("cam_from_world");
  const bool has_center = j.contains("center");
  if (has_cam_from_world && has_center) {
    ThrowInputError(where, 0, "keys 'cam_from_world' and 'center' are both given; give one");
  }
  if (!has_cam_from_world && !has_center) {
    ThrowInputError(where, 0, "missing key: give 'cam_from_world' or 'center'");
  }
  int num_angles = 0;
  for (const char* key : kAngleKeys) num_angles += j.contains(key) ? 1 : 0;

  PosePrior prior;
  if (has_cam_from_world) {
    for (const char* key : kAngleKeys) {
      if (j.contains(key)) {
        FailKey(where, key, "not allowed with 'cam_from_world' (its R is the orientation)");
      }
    }
    const Rigid3d cam_from_world = ParseCamFromWorld(j.at("cam_from_world"), where);
    prior.has_orientation = true;
    prior.rotation = cam_from_world.rotation;
    prior.center = cam_from_world.Center();
  } else {
    prior.center = Vector3dFrom(FiniteArray(j.at("center"), 3, where, "center"), 0);
    if (num_angles > 0) {
      for (const char* key : kAngleKeys) {
        if (!j.contains(key)) {
          FailKey(where, key, "missing (yaw_deg, pitch_deg and roll_deg come together)");
        }
      }
      prior.has_orientation = true;
      prior.rotation =
          CamFromWorldFromYawPitchRoll(FiniteNumber(j.at("yaw_deg"), where, "yaw_deg"),
                                       FiniteNumber(j.at("pitch_deg"), where, "pitch_deg"),
                                       FiniteNumber(j.at("roll_deg"), where, "roll_deg"));
    }
  }
  prior.sigma_position_m = Sigma(j, "sigma_position_m", prior.sigma_position_m, where);
  prior.sigma_rotation_deg = Sigma(j, "sigma_rotation_deg", prior.sigma_rotation_deg, where);
  return prior;
}

PosePrior ReadPosePrior(const std::string& file) {
  json j;
  try {
    j = json::parse(ReadFile(file));
  } catch (const json::exception& e) {  // parse_error, or out_of_range for 1e999
    ThrowError(file + ": malformed JSON: " + e.what());
  }
  return ParsePosePrior(j, file);
}

json Vector3Json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

json CamFromWorldJson(const Rigid3d& cam_from_world) {
  std::vector<double> r(9);
  for (int i = 0; i < 9; ++i) r[i] = cam_from_world.rotation(i / 3, i % 3);
  return {{"R", r}, {"t", Vector3Json(cam_from_world.translation)}};
}

json PosePriorToJson(const PosePrior& prior) {
  json j = json::object();
  if (prior.has_orientation) {
    j["cam_from_world"] = CamFromWorldJson(prior.CamFromWorld());
  } else {
    j["center"] = Vector3Json(prior.center);
  }
  j["sigma_position_m"] = prior.sigma_position_m;
  j["sigma_rotation_deg"] = prior.sigma_rotation_deg;
  return j;
}

Eigen::Matrix3d CamFromWorldFromYawPitchRoll(double yaw_deg, double pitch_deg, double roll_deg) {
  const double yaw = yaw_deg * kDegToRad, pitch = pitch_deg * kDegToRad,
               roll = roll_deg * kDegToRad;
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  const double cp = std::cos(pitch), sp = std::sin(pitch);
  const double cr = std::cos(roll), sr = std::sin(roll);
  const Eigen::Vector3d f(sy * cp, cy * cp, sp);
  const Eigen::Vector3d r0(cy, -sy, 0.0);
  const Eigen::Vector3d d0(sp * sy, sp * cy, -cp);
  Eigen::Matrix3d r;
  r.row(0) = (cr * r0 + sr * d0).transpose();
  r.row(1) = (-sr * r0 + cr * d0).transpose();
  r.row(2) = f.transpose();
  return r;
}

void YawPitchRollFromCamFromWorld(const Eigen::Matrix3d& cam_from_world_rotation, double* yaw_deg,
                                  double* pitch_deg, double* roll_deg) {
  const Eigen::Matrix3d& r = cam_from_world_rotation;
  const Eigen::Vector3d x = r.row(0).transpose(), y = r.row(1).transpose(),
                        f = r.row(2).transpose();
  const double horizontal = std::hypot(f.x(), f.y());
  *pitch_deg = std::atan2(f.z(), horizontal) * kRadToDeg;
  // Below this the view is vertical to within ~1e-10 deg, where yaw and roll
  // are one rotation and their split is noise.
  if (horizontal < 1e-12) {
    *roll_deg = 0.0;
    *yaw_deg = std::atan2(-x.y(), x.x()) * kRadToDeg;
  } else {
    *yaw_deg = std::atan2(f.x(), f.y()) * kRadToDeg;
    *roll_deg = std::atan2(-x.z(), -y.z()) * kRadToDeg;
  }
  if (*yaw_deg == -180.0) *yaw_deg = 180.0;
  if (*roll_deg == -180.0) *roll_deg = 180.0;
}

PosePerturbation PerturbPose(const Rigid3d& cam_from_world, double position_m, double rotation_deg,
                             uint64_t seed, uint64_t stream) {
  if (!std::isfinite(position_m) || position_m < 0.0) {
    ThrowError("PerturbPose: position_m must be finite and >= 0, got " +
               FormatRoundTrip(position_m));
  }
  if (!std::isfinite(rotation_deg) || rotation_deg < 0.0 || rotation_deg > 180.0) {
    ThrowError("PerturbPose: rotation_deg must be in [0, 180], got " +
               FormatRoundTrip(rotation_deg));
  }
  // Hashing the stream into the state keeps the sequences of neighbouring
  // (seed, stream) pairs from being shifted copies of one another.
  SplitMix64 rng(Mix64(seed ^ Mix64(stream + 0x9E3779B97F4A7C15ULL)));
  PosePerturbation out;
  out.direction = RandomUnitVector(&rng);
  out.axis = RandomUnitVector(&rng);
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(rotation_deg * kDegToRad, out.axis).toRotationMatrix() *
      cam_from_world.rotation;
  const Eigen::Vector3d center = cam_from_world.Center() + position_m * out.direction;
  out.cam_from_world = Rigid3d(rotation, -(rotation * center));
  return out;
}

}  // namespace citymatch
