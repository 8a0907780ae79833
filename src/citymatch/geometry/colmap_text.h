#pragma once

#include <string>
#include <vector>

#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// COLMAP's text model (cameras.txt, images.txt, points3D.txt) as COLMAP 3.8
// and hloc read it, without 2D or 3D points: the cameras and the posed images
// that a reconstruction, a triangulation or a localization starts from.

struct ColmapCamera {
  int camera_id = 1;
  Camera camera;  // OpenCV pixels: (0, 0) is the centre of the top-left pixel
};

struct ColmapImage {
  int image_id = 1;
  int camera_id = 1;
  std::string name;  // relative to the image folder; no whitespace
  Rigid3d cam_from_world;
};

struct ColmapTextModel {
  std::vector<ColmapCamera> cameras;
  std::vector<ColmapImage> images;
};

// Writes DIR/cameras.txt, DIR/images.txt (each image line followed by the
// empty 2D-points line that COLMAP expects) and DIR/points3D.txt (header
// comments only), each atomically, creating DIR. A camera without distortion
// is written as PINHOLE (fx fy cx cy), one with up to 4 coefficients as
// OPENCV (fx fy cx cy k1 k2 p1 p2), one with 5 to 8 as FULL_OPENCV. COLMAP
// puts the centre of the top-left pixel at (0.5, 0.5), so cx + 0.5 and
// cy + 0.5 are written. The rotation goes as the quaternion QW QX QY QZ with
// QW >= 0; every number in full precision (%.17g), so translations of
// 1e6 m survive. Throws Error (naming the camera or image) for nonzero skew
// or another defect of K, a non-positive size, more than 8 distortion
// coefficients, a rotation that is not one (kPoseFileRotationTolerance), a
// non-finite number, an empty name or one with whitespace, a duplicate id or
// an image whose camera is not in the model.
void WriteColmapTextModel(const std::string& dir, const ColmapTextModel& model);

// Reads DIR/cameras.txt and DIR/images.txt as COLMAP writes them: lines
// starting with '#' and empty lines between entries are skipped, the line
// after each image line holds its 2D points (checked to be X Y POINT3D_ID
// triples, otherwise ignored); points3D.txt is not read. Cameras may be
// SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV or FULL_OPENCV; the
// radial models become OpenCV coefficients (k1, k2, 0, 0) and
// cx, cy lose COLMAP's 0.5. Quaternions within 1e-6 of unit norm are
// normalised. Errors are "file:line: what" for a malformed line, an unknown
// camera model, a wrong number of parameters, an image naming an unknown
// camera, a non-unit quaternion, a duplicate id or a missing 2D-points line.
ColmapTextModel ReadColmapTextModel(const std::string& dir);

}  // namespace citymatch
