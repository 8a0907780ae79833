// Procedural facade textures.
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "citymatch/datasets/synthetic_internal.h"

namespace citymatch {
namespace synthetic_internal {
namespace {

class FacadePainter {
 public:
  FacadePainter(const FacadeDesign& d, int long_side, Rand& rng)
      : d_(d), rng_(rng), ppm_(long_side / std::max(d.Width(), d.Height())) {
    width_ = static_cast<int>(std::lround(d.Width() * ppm_));
    height_ = static_cast<int>(std::lround(d.Height() * ppm_));
    img_ = cv::Mat(height_, width_, CV_32FC3);
  }

  cv::Mat Paint() {
    PaintWall();
    PaintGroundFloor();
    PaintCornices();
    for (int f = 0; f < d_.floors; ++f) {
      for (int c = 0; c < d_.columns; ++c) PaintWindow(f, c);
    }
    PaintDrainpipes();
    PaintDirt();
    cv::Mat out;
    img_.convertTo(out, CV_8UC3);
    return out;
  }

 private:
  // Metres (x from the left edge, z above the ground) to pixels.
  cv::Point Px(double x, double z) const {
    return cv::Point(static_cast<int>(std::lround(x * ppm_)),
                     static_cast<int>(std::lround((d_.Height() - z) * ppm_)));
  }
  cv::Rect Box(double x0, double z0, double x1, double z1) const {
    const cv::Point a = Px(x0, z1), b = Px(x1, z0);
    return cv::Rect(a, b) & cv::Rect(0, 0, width_, height_);
  }
  void Fill(double x0, double z0, double x1, double z1, const cv::Vec3f& c) {
    const cv::Rect r = Box(x0, z0, x1, z1);
    if (r.area() > 0) img_(r).setTo(cv::Scalar(c[0], c[1], c[2]));
  }
  void Line(double x0, double z0, double x1, double z1, const cv::Vec3f& c, double width_m) {
    const int t = std::max(1, static_cast<int>(std::lround(width_m * ppm_)));
    cv::line(img_, Px(x0, z0), Px(x1, z1), cv::Scalar(c[0], c[1], c[2]), t, cv::LINE_AA);
  }
  double AxisX(int c) const { return d_.margin + (c + 0.5) * d_.spacing; }

  void PaintWall() {
    static const cv::Vec3f kPlaster[] = {{225, 210, 170}, {215, 180, 120}, {235, 220, 150},
                                         {225, 190, 180}, {200, 200, 195}, {190, 205, 180},
                                         {232, 230, 224}, {205, 160, 130}};
    brick_ = rng_.Chance(0.3);
    wall_ = brick_ ? Jitter({150, 75, 55}, 12, rng_) : Jitter(kPlaster[rng_.Int(0, 7)], 8, rng_);
    img_.setTo(cv::Scalar(wall_[0], wall_[1], wall_[2]));
    if (brick_) {
      const cv::Vec3f mortar = Jitter({190, 185, 175}, 8, rng_);
      img_.setTo(cv::Scalar(mortar[0], mortar[1], mortar[2]));
      const double bh = 0.075, bl = 0.25, gap = 0.012;
      for (int row = 0; row * bh < d_.Height(); ++row) {
        const double z0 = row * bh;
        const double off = (row % 2) * bl * 0.5;
        for (double x = -off; x < d_.Width(); x += bl) {
          Fill(x + gap, z0 + gap, x + bl, z0 + bh, wall_ * rng_.Uniform(0.82, 1.15));
        }
      }
    }
    surround_ = !brick_ && rng_.Chance(0.6);
    static const cv::Vec3f kFrames[] = {{240, 240, 236}, {75, 52, 38}, {45, 70, 50}, {60, 60, 65}};
    frame_ = kFrames[rng_.Int(0, 3)];
    shutters_ = rng_.Chance(0.35);
    shutter_ = rng_.Chance(0.5) ? Jitter({60, 95, 65}, 10, rng_) : Jitter({120, 85, 55}, 10, rng_);
    window_w_ = std::min(d_.spacing - 0.9, rng_.Uniform(1.0, 1.35));
    window_h_ = std::min(d_.floor_h - 1.3, rng_.Uniform(1.4, 1.75));
  }

  void PaintGroundFloor() {
    const cv::Vec3f stone = Jitter(brick_ ? cv::Vec3f(175, 170, 160) : wall_ * 0.85f, 8, rng_);
    Fill(0, 0, d_.Width(), d_.ground_h, stone);
    for (double z = 0.4; z < d_.ground_h - 0.3; z += 0.45) {  // rustication joints
      Line(0, z, d_.Width(), z, stone * 0.7f, 0.03);
    }
    Fill(0, 0, d_.Width(), 0.35, stone * 0.75f);  // plinth
    const int door = rng_.Int(0, d_.columns - 1);
    for (int c = 0; c < d_.columns; ++c) {
      const double x = AxisX(c);
      if (c == door || rng_.Chance(0.15)) {
        PaintDoor(x);
      } else if (rng_.Chance(0.65)) {
        PaintShopWindow(x);
      } else {
        PaintGlass(x - window_w_ / 2, 1.1, x + window_w_ / 2, 1.1 + window_h_);
        PaintFrame(x - window_w_ / 2, 1.1, x + window_w_ / 2, 1.1 + window_h_, true);
      }
    }
  }

  void PaintDoor(double x) {
    const double w = rng_.Uniform(1.0, 1.4),
                 h = std::min(d_.ground_h - 0.6, rng_.Uniform(2.2, 2.6));
    const cv::Vec3f wood = Jitter({95, 60, 38}, 15, rng_);
    Fill(x - w / 2 - 0.12, 0, x + w / 2 + 0.12, h + 0.12, wall_ * 0.6f);
    Fill(x - w / 2, 0.05, x + w / 2, h, wood);
    for (int side = 0; side < 2; ++side) {  // two leaves with panels
      const double x0 = x - w / 2 + side * w / 2;
      Fill(x0 + 0.08, 0.25, x0 + w / 2 - 0.08, h * 0.45, wood * 0.75f);
      Fill(x0 + 0.08, h * 0.5, x0 + w / 2 - 0.08, h - 0.1, wood * 0.8f);
    }
    Line(x, 0.05, x, h, wood * 0.5f, 0.02);
    if (rng_.Chance(0.6)) PaintGlass(x - w / 2, h + 0.15, x + w / 2, h + 0.55);
  }

  void PaintShopWindow(double x) {
    const double w = d_.spacing - rng_.Uniform(0.4, 0.8);
    const double top = std::min(d_.ground_h - 0.8, rng_.Uniform(2.6, 3.0));
    PaintGlass(x - w / 2, 0.45, x + w / 2, top);
    const cv::Vec3f frame = Jitter({50, 50, 55}, 10, rng_);
    PaintFrameColour(x - w / 2, 0.45, x + w / 2, top, frame, 0.08, false);
    if (rng_.Chance(0.7)) {  // sign band with "lettering"
      static const cv::Vec3f kSigns[] = {
          {180, 40, 40}, {30, 60, 120}, {230, 200, 60}, {40, 110, 60}, {30, 30, 30}};
      const cv::Vec3f sign = kSigns[rng_.Int(0, 4)];
      const double z0 = top + 0.15, z1 = std::min(d_.ground_h - 0.2, top + 0.6);
      Fill(x - w / 2, z0, x + w / 2, z1, sign);
      const cv::Vec3f ink =
          sign[0] + sign[1] + sign[2] > 350 ? cv::Vec3f(20, 20, 20) : cv::Vec3f(240, 240, 230);
      double lx = x - w / 2 + 0.2;
      while (lx < x + w / 2 - 0.3) {
        const double lw = rng_.Uniform(0.08, 0.22);
        Fill(lx, z0 + 0.1, lx + lw, z1 - 0.1, ink);
        lx += lw + rng_.Uniform(0.04, 0.12) + (rng_.Chance(0.15) ? 0.2 : 0);
      }
    }
  }

  void PaintCornices() {
    const cv::Vec3f light = Jitter(wall_ * 1.12f, 5, rng_);
    Fill(0, d_.ground_h - 0.1, d_.Width(), d_.ground_h + 0.2, light);
    Line(0, d_.ground_h - 0.12, d_.Width(), d_.ground_h - 0.12, wall_ * 0.55f, 0.04);
    const bool bands = rng_.Chance(0.6);
    for (int f = 1; bands && f < d_.floors; ++f) {
      const double z = d_.ground_h + f * d_.floor_h;
      Fill(0, z - 0.05, d_.Width(), z + 0.08, light);
    }
    const double zc = d_.Height() - d_.attic_h;
    Fill(0, zc, d_.Width(), zc + 0.4, light);
    Line(0, zc - 0.02, d_.Width(), zc - 0.02, wall_ * 0.5f, 0.06);
    for (double x = 0.1; x < d_.Width(); x += 0.3)
      Fill(x, zc + 0.05, x + 0.12, zc + 0.15, light * 0.8f);
    Fill(0, d_.Height() - 0.15, d_.Width(), d_.Height(), Jitter({120, 110, 105}, 10, rng_));
  }

  // Glass: dark interior, a vertical gradient of reflected sky and a slanted
  // highlight whose position and strength differ per window.
  void PaintGlass(double x0, double z0, double x1, double z1) {
    const cv::Rect r = Box(x0, z0, x1, z1);
    if (r.area() == 0) return;
    const cv::Vec3f dark = Jitter({35, 42, 52}, 8, rng_);
    const cv::Vec3f sky = Jitter({150, 170, 195}, 15, rng_);
    const double refl = rng_.Uniform(0.15, 0.6);
    const double band = rng_.Uniform(-0.5, 1.5), band_w = rng_.Uniform(0.08, 0.3);
    const double slope = rng_.Uniform(0.4, 1.2);
    for (int y = 0; y < r.height; ++y) {
      cv::Vec3f* row = img_.ptr<cv::Vec3f>(r.y + y);
      const double v = static_cast<double>(y) / r.height;
      for (int x = 0; x < r.width; ++x) {
        const double u = static_cast<double>(x) / r.width;
        double w = refl * (1.0 - v);
        const double dist = std::abs(u + slope * v - band);
        if (dist < band_w) w += 0.35 * (1 - dist / band_w);
        w = std::min(w, 0.95);
        row[r.x + x] = dark * static_cast<float>(1 - w) + sky * static_cast<float>(w);
      }
    }
    if (rng_.Chance(0.4)) {  // curtains
      const cv::Vec3f cloth = Jitter({215, 205, 185}, 20, rng_);
      const double cw = (x1 - x0) * rng_.Uniform(0.12, 0.3);
      Fill(x0, z0, x0 + cw, z1, cloth * 0.9f);
      if (rng_.Chance(0.7)) Fill(x1 - cw, z0, x1, z1, cloth);
    }
    if (rng_.Chance(0.3)) {  // roller blind pulled down part way
      const cv::Vec3f blind = Jitter({195, 190, 178}, 15, rng_);
      const double zb = z1 - (z1 - z0) * rng_.Uniform(0.1, 0.9);
      Fill(x0, zb, x1, z1, blind);
      for (double z = zb + 0.04; z < z1; z += 0.06) Line(x0, z, x1, z, blind * 0.85f, 0.01);
    }
  }

  void PaintFrameColour(double x0, double z0, double x1, double z1, const cv::Vec3f& c, double t,
                        bool mullions) {
    Fill(x0, z0, x1, z0 + t, c);
    Fill(x0, z1 - t, x1, z1, c);
    Fill(x0, z0, x0 + t, z1, c);
    Fill(x1 - t, z0, x1, z1, c);
    if (mullions) {
      const double xm = (x0 + x1) / 2, zt = z1 - (z1 - z0) * 0.3;
      Fill(xm - t / 2, z0, xm + t / 2, z1, c);
      Fill(x0, zt - t / 2, x1, zt + t / 2, c);
    }
  }
  void PaintFrame(double x0, double z0, double x1, double z1, bool mullions) {
    PaintFrameColour(x0, z0, x1, z1, frame_, 0.07, mullions && rng_.Chance(0.85));
  }

  void PaintWindow(int floor, int column) {
    const double x = AxisX(column) + rng_.Gauss(0.01);
    const double w = window_w_, h = window_h_;
    const double z0 = d_.ground_h + floor * d_.floor_h + rng_.Uniform(0.8, 0.95);
    const double x0 = x - w / 2, x1 = x + w / 2, z1 = z0 + h;
    if (surround_) Fill(x0 - 0.13, z0 - 0.1, x1 + 0.13, z1 + 0.15, wall_ * 1.1f);
    if (brick_) Fill(x0 - 0.05, z1, x1 + 0.05, z1 + 0.16, wall_ * 0.75f);  // soldier course
    const bool closed = shutters_ && rng_.Chance(0.12);
    if (closed) {
      PaintShutter(x0, z0, x, z1);
      PaintShutter(x, z0, x1, z1);
    } else {
      PaintGlass(x0, z0, x1, z1);
      PaintFrame(x0, z0, x1, z1, true);
      if (shutters_) {
        PaintShutter(x0 - w / 2 - 0.02, z0, x0 - 0.02, z1);
        PaintShutter(x1 + 0.02, z0, x1 + w / 2 + 0.02, z1);
      }
    }
    const cv::Vec3f sill = Jitter({215, 210, 200}, 8, rng_);
    Fill(x0 - 0.08, z0 - 0.08, x1 + 0.08, z0, sill);
    Line(x0 - 0.08, z0 - 0.1, x1 + 0.08, z0 - 0.1, wall_ * 0.6f, 0.025);
    if (rng_.Chance(0.5)) {  // rain streak under the sill
      const double sx = rng_.Uniform(x0, x1), len = rng_.Uniform(0.3, 1.2);
      Darken(sx - 0.08, z0 - 0.1 - len, sx + 0.08, z0 - 0.1, rng_.Uniform(0.8, 0.93));
    }
  }

  void PaintShutter(double x0, double z0, double x1, double z1) {
    const cv::Vec3f c = shutter_ * static_cast<float>(rng_.Uniform(0.92, 1.08));
    Fill(x0, z0, x1, z1, c);
    for (double z = z0 + 0.05; z < z1 - 0.03; z += 0.055)
      Line(x0 + 0.04, z, x1 - 0.04, z, c * 0.7f, 0.012);
    PaintFrameColour(x0, z0, x1, z1, c * 0.85f, 0.04, false);
  }

  void PaintDrainpipes() {
    const cv::Vec3f pipe = Jitter({150, 150, 150}, 15, rng_);
    const double gutter_z = d_.Height() - 0.2;
    std::vector<double> xs = {rng_.Uniform(0.2, d_.margin * 0.6)};
    if (rng_.Chance(0.5)) xs.push_back(d_.Width() - rng_.Uniform(0.2, d_.margin * 0.6));
    for (double x : xs) {
      Fill(x - 0.05, 0.1, x + 0.05, gutter_z, pipe);
      Fill(x - 0.05, 0.1, x - 0.02, gutter_z, pipe * 0.75f);
      for (double z = 1.5; z < gutter_z; z += rng_.Uniform(1.8, 2.2)) {
        Fill(x - 0.08, z, x + 0.08, z + 0.05, pipe * 0.6f);
      }
    }
  }

  void Darken(double x0, double z0, double x1, double z1, double factor) {
    const cv::Rect r = Box(x0, z0, x1, z1);
    if (r.area() > 0) img_(r) *= factor;
  }

  // Weathering: low-frequency dirt, darker towards the ground, and grain.
  void PaintDirt() {
    const cv::Size size(width_, height_);
    const cv::Mat dirt = FractalNoise(size, 1.5 * ppm_, 3, rng_);
    const cv::Mat grain = FractalNoise(size, 3.0, 2, rng_);
    for (int y = 0; y < height_; ++y) {
      cv::Vec3f* row = img_.ptr<cv::Vec3f>(y);
      const float* di = dirt.ptr<float>(y);
      const float* gr = grain.ptr<float>(y);
      const float ground = 1.0f - 0.12f * std::pow(static_cast<float>(y) / height_, 4.0f);
      for (int x = 0; x < width_; ++x) {
        const float f = (0.86f + 0.2f * di[x]) * ground;
        row[x] = row[x] * f + cv::Vec3f(1, 1, 1) * (14.0f * (gr[x] - 0.5f));
      }
    }
  }

  const FacadeDesign& d_;
  Rand& rng_;
  double ppm_;
  int width_ = 0, height_ = 0;
  cv::Mat img_;
  bool brick_ = false, surround_ = false, shutters_ = false;
  cv::Vec3f wall_, frame_, shutter_;
  double window_w_ = 1.2, window_h_ = 1.6;
};

}  // namespace

FacadeDesign RandomDesign(Rand& rng) {
  FacadeDesign d;
  d.floors = rng.Int(2, 4);
  d.columns = rng.Int(3, 6);
  d.margin = rng.Uniform(0.8, 1.6);
  d.spacing = rng.Uniform(2.5, 3.2);
  d.ground_h = rng.Uniform(3.6, 4.6);
  d.floor_h = rng.Uniform(3.0, 3.5);
  d.attic_h = rng.Uniform(0.6, 1.4);
  return d;
}

cv::Mat PaintFacade(const FacadeDesign& design, int long_side, Rand& rng) {
  FacadePainter painter(design, long_side, rng);
  return painter.Paint();
}

}  // namespace synthetic_internal
}  // namespace citymatch
