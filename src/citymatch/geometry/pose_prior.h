#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// A GNSS/INS pose prior.
struct PosePrior {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // camera centre, world (model CRS)
  bool has_orientation = false;
  Eigen::Matrix3d rotation =
      Eigen::Matrix3d::Identity();  // cam_from_world R (when has_orientation)
  double sigma_position_m = 5.0;
  double sigma_rotation_deg = 5.0;

  // R and t = -R C. Throws Error when the prior has no orientation.
  Rigid3d CamFromWorld() const;
};

// A pose prior file is one JSON object of one of three forms:
//   {"cam_from_world": {"R": [9 numbers, row-major], "t": [3 numbers]}, sigmas...}
//   {"center": [E, N, U], "yaw_deg": y, "pitch_deg": p, "roll_deg": r, sigmas...}
//   {"center": [E, N, U], sigmas...}   (position only: has_orientation = false)
// with the optional sigmas "sigma_position_m" and "sigma_rotation_deg"
// (defaults as in PosePrior; finite and > 0). Any other key, a missing or
// non-finite number, an array of the wrong length, R that is not a rotation
// to kPoseFileRotationTolerance (pose_io.h), both "cam_from_world" and
// "center", or some but not all of the three angles is an Error that names
// the file and the key ("prior.json: key 'center[2]': expected a finite
// number, found null").
PosePrior ReadPosePrior(const std::string& file);
// As ReadPosePrior for a parsed document; `where` (a file name) prefixes the
// errors.
PosePrior ParsePosePrior(const nlohmann::json& j, const std::string& where);
// The cam_from_world form when the prior has an orientation, else the centre
// form. The numbers written are exact ("R", "t" or "center"); a centre read
// back from "t" is -R^T t, equal to rounding (~1e-9 m at UTM magnitudes).
nlohmann::json PosePriorToJson(const PosePrior& prior);

// [x, y, z] and {"R": [9, row-major], "t": [3]}, in full precision: how
// results and priors write vectors and cam_from_world poses.
nlohmann::json Vector3Json(const Eigen::Vector3d& v);
nlohmann::json CamFromWorldJson(const Rigid3d& cam_from_world);

// Yaw/pitch/roll (degrees) of a camera in an East-North-Up world. Camera axes
// are OpenCV's: x right, y down, z forward. With
//   Rz(a) = [cos a, -sin a, 0; sin a, cos a, 0; 0, 0, 1]   (about z)
//   Rx(a) = [1, 0, 0; 0, cos a, -sin a; 0, sin a, cos a]    (about x)
//   R0    = [1, 0, 0; 0, 0, -1; 0, 1, 0]  (rows: image x = E, image y = -U,
//                                          view z = N)
// the cam_from_world rotation is
//   R = Rz(-roll) * Rx(-pitch) * R0 * Rz(yaw),
// i.e. world_from_cam = Rz(-yaw) * R0^T * Rx(pitch) * Rz(roll): starting from
// the camera that looks north with image x east and image y down, turn
// clockwise seen from above by yaw (about world U), tilt the view up by pitch
// (about the camera's x axis), then rotate the camera clockwise as seen from
// behind it by roll (about its z axis). In closed form, with
// f = viewing direction, r0 / d0 = image x / y before the roll:
//   f  = (sin yaw cos pitch, cos yaw cos pitch, sin pitch)
//   r0 = (cos yaw, -sin yaw, 0)
//   d0 = f x r0 = (sin pitch sin yaw, sin pitch cos yaw, -cos pitch)
//   rows of R: x = cos roll r0 + sin roll d0, y = -sin roll r0 + cos roll d0, z = f.
// So yaw 90 looks east, pitch 90 looks straight up, roll 90 turns image x
// to point down (-U) for a level camera.
Eigen::Matrix3d CamFromWorldFromYawPitchRoll(double yaw_deg, double pitch_deg, double roll_deg);
// The inverse: pitch = atan2(f_U, |f_EN|) in [-90, 90], yaw = atan2(f_E, f_N)
// and roll = atan2(-x_U, -y_U), both in (-180, 180]. At pitch = +-90 (view
// straight up or down) yaw and roll are one rotation; there roll = 0 and yaw
// takes all of it. Round trip to 1e-9 deg away from pitch = +-90.
void YawPitchRollFromCamFromWorld(const Eigen::Matrix3d& cam_from_world_rotation, double* yaw_deg,
                                  double* pitch_deg, double* roll_deg);

// A pose perturbed by exactly `position_m` metres of camera-centre
// displacement in a uniformly random direction and exactly `rotation_deg`
// degrees of rotation about a uniformly random axis: R' = exp(angle * axis) R
// (axis in camera coordinates), C' = C + position_m * direction,
// t' = -R' C'. Deterministic for (seed, stream) on every platform: the
// directions come from a splitmix64 generator by rejection sampling in the
// cube, which needs only IEEE arithmetic and sqrt (no <random>
// distributions, whose output differs between standard libraries). Both
// magnitudes must be finite and >= 0 (Error otherwise).
struct PosePerturbation {
  Rigid3d cam_from_world;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  // unit, world
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();       // unit, camera frame
};
PosePerturbation PerturbPose(const Rigid3d& cam_from_world, double position_m, double rotation_deg,
                             uint64_t seed, uint64_t stream);

}  // namespace citymatch
