// Pair selection and localize candidates through the facade index give what
// testing every facade gives, on the shared data and on a generated city.
#include <gtest/gtest.h>

#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"
#include "citymatch/localization/localize_internal.h"
#include "citymatch/localization/pair_selection.h"

namespace citymatch {
namespace {

const std::string kTumRoot = std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade";

void ExpectSameVisibility(const FacadeVisibility& a, const FacadeVisibility& b) {
  EXPECT_EQ(a.whole_ring_in_front, b.whole_ring_in_front);
  EXPECT_EQ(a.distance_m, b.distance_m);
  EXPECT_EQ(a.view_angle_deg, b.view_angle_deg);
  EXPECT_EQ(a.projected_area_px, b.projected_area_px);
  EXPECT_EQ(a.visible_area_px, b.visible_area_px);
  EXPECT_EQ(a.facade_fraction, b.facade_fraction);
  EXPECT_EQ(a.image_coverage, b.image_coverage);
}

// The index selects exactly the brute force's pairs; the counts differ only
// in the pairs the index never tested.
void ExpectIndexMatchesBruteForce(const FacadeSet& facades,
                                  const std::vector<CameraListEntry>& cameras,
                                  PairSelectionOptions o, size_t min_pairs) {
  o.candidate_search = CandidateSearch::kBruteForce;
  const PairSelectionReport brute = SelectPairs(facades, cameras, o);
  o.candidate_search = CandidateSearch::kIndex;
  const PairSelectionReport index = SelectPairs(facades, cameras, o);
  ASSERT_GE(brute.pairs.size(), min_pairs);
  ASSERT_EQ(index.pairs.size(), brute.pairs.size());
  for (size_t i = 0; i < brute.pairs.size(); ++i) {
    EXPECT_EQ(index.pairs[i].facade, brute.pairs[i].facade) << i;
    EXPECT_EQ(index.pairs[i].camera_index, brute.pairs[i].camera_index) << i;
    ExpectSameVisibility(index.pairs[i].visibility, brute.pairs[i].visibility);
  }
  EXPECT_EQ(brute.rejected_outside_view, 0);
  EXPECT_EQ(index.rejected_behind + index.rejected_distance + index.rejected_outside_view,
            brute.rejected_behind + brute.rejected_distance);
  EXPECT_EQ(index.rejected_angle, brute.rejected_angle);
  EXPECT_EQ(index.rejected_visible, brute.rejected_visible);
  EXPECT_EQ(index.rejected_occluded, brute.rejected_occluded);
  EXPECT_EQ(brute.visibility_tests, static_cast<long long>(facades.faces.size() * cameras.size()));
  std::printf("pairs %zu; visibility tests %lld (index) vs %lld; faces in z-buffers %lld vs %lld\n",
              brute.pairs.size(), index.visibility_tests, brute.visibility_tests,
              index.occluders_rasterised, brute.occluders_rasterised);
}

// Every camera of the seed's pairs; the image size from the image where it
// ships, else from the principal point (cx = (W - 1) / 2).
std::vector<CameraListEntry> SharedCameras() {
  std::vector<CameraListEntry> cams;
  std::set<std::string> seen;
  for (const TumPair& p : ReadTumPairs(JoinPath(kTumRoot, "pairs.txt"))) {
    if (!seen.insert(p.image_path).second) continue;
    CameraListEntry e;
    e.image_path = p.image_path;
    e.camera.K = p.K;
    const std::string image = JoinPath(kTumRoot, p.image_path);
    const cv::Size size = FileExists(image)
                              ? ImageSizeOf(image)
                              : cv::Size(static_cast<int>(std::lround(2 * p.K(0, 2) + 1)),
                                         static_cast<int>(std::lround(2 * p.K(1, 2) + 1)));
    e.camera.width = size.width;
    e.camera.height = size.height;
    e.cam_from_world = p.cam_from_world;
    cams.push_back(e);
  }
  return cams;
}

TEST(PairSelectionIndex, SameAsBruteForceOnSharedData) {
  const FacadeSet facades = LoadFacadeSet(kTumRoot, /*require_images=*/false);
  const std::vector<CameraListEntry> cams = SharedCameras();
  ASSERT_GE(cams.size(), 5u);
  PairSelectionOptions o;
  o.raster_long_side = 512;
  for (bool occlusion : {false, true}) {
    for (double max_distance : {0.0, 40.0}) {
      SCOPED_TRACE(testing::Message() << "occlusion " << occlusion << " max " << max_distance);
      o.occlusion = occlusion;
      o.max_distance_m = max_distance;
      ExpectIndexMatchesBruteForce(facades, cams, o, 5);
    }
  }
}

class CityFixture : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    SynthCityOptions o;
    o.out_dir = FreshTempDir("pairs_index", "city");
    o.num_buildings = 60;
    o.num_cameras = 40;
    o.texture_long_side = 16;
    o.image_width = 320;
    o.image_height = 240;
    o.focal_px = 280;
    SynthesizeCity(o);
    root_ = new std::string(o.out_dir);
  }
  static std::string* root_;
};
std::string* CityFixture::root_ = nullptr;

TEST_F(CityFixture, PairsSameAsBruteForce) {
  const FacadeSet facades = LoadFacadeSet(*root_, /*require_images=*/true);
  ASSERT_EQ(facades.faces.size(), 240u);
  const std::vector<CameraListEntry> cams = ReadCameraList(JoinPath(*root_, "cameras.txt"));
  ASSERT_EQ(cams.size(), 40u);
  PairSelectionOptions o;
  o.min_visible = 0.01;
  for (bool occlusion : {false, true}) {
    for (double max_distance : {0.0, 50.0}) {
      for (VisibleMeasure m : {VisibleMeasure::kFacadeFraction, VisibleMeasure::kImageCoverage}) {
        SCOPED_TRACE(testing::Message() << "occlusion " << occlusion << " max " << max_distance
                                        << " measure " << static_cast<int>(m));
        o.occlusion = occlusion;
        o.max_distance_m = max_distance;
        o.visible_measure = m;
        o.require_whole_ring_in_front = m == VisibleMeasure::kImageCoverage;
        ExpectIndexMatchesBruteForce(facades, cams, o, 20);
      }
    }
  }
  // Occlusion matters in a city (walls behind walls), and the index looks
  // at a fraction of the pairs.
  o.occlusion = true;
  o.max_distance_m = 50;
  o.visible_measure = VisibleMeasure::kFacadeFraction;
  const PairSelectionReport r = SelectPairs(facades, cams, o);
  EXPECT_GT(r.rejected_occluded, 0);
  EXPECT_LT(r.visibility_tests * 2, static_cast<long long>(240 * 40));
}

TEST_F(CityFixture, LocalizeCandidatesTouchOnlyFacadesNearThePrior) {
  const FacadeSet facades = LoadFacadeSet(*root_, /*require_images=*/true);
  const std::vector<CameraListEntry> cams = ReadCameraList(JoinPath(*root_, "cameras.txt"));
  LocalizeOptions o;
  o.has_prior = true;
  o.prior_radius_m = 10;
  o.candidate_range_m = 30;
  for (size_t c = 0; c < cams.size(); c += 7) {
    o.prior_position = cams[c].cam_from_world.Center() + Eigen::Vector3d(3, -2, 0);
    const localize_internal::Candidates brute =
        localize_internal::SelectCandidates(facades, o, CandidateSearch::kBruteForce);
    const localize_internal::Candidates index =
        localize_internal::SelectCandidates(facades, o, CandidateSearch::kIndex);
    EXPECT_EQ(index.names, brute.names);
    EXPECT_EQ(index.points, brute.points);
    ASSERT_FALSE(index.names.empty());
    EXPECT_EQ(brute.facades_tested, 240);
    // Touched: exactly the facades whose box comes within the range.
    const std::vector<int> near =
        NearPointBruteForce(FacadeIndexOf(facades)->boxes(), o.prior_position, 40.0);
    EXPECT_EQ(index.facades_tested, static_cast<int>(near.size()));
    EXPECT_LT(index.facades_tested, 120);
  }
}

// The z-buffer with masks the size of each face's bounding rectangle equals
// one with whole-image masks (cv::fillPoly is exact under whole-pixel
// moves), on random overlapping quads, some cut by the image border.
TEST(ComputeOcclusion, SameAsWholeImageMasks) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  Camera cam;
  cam.K << 200, 0, 79.5, 0, 200, 59.5, 0, 0, 1;
  cam.width = 160;
  cam.height = 120;
  const Rigid3d pose;  // identity: camera at the origin looking along +z
  std::vector<std::vector<Eigen::Vector3d>> rings;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d c(u(rng) * 3, u(rng) * 2, 6 + 3 * u(rng));
    const Eigen::Vector3d a = Eigen::Vector3d(u(rng), u(rng), 0.5 * u(rng)).normalized();
    const Eigen::Vector3d b = a.cross(Eigen::Vector3d(u(rng), u(rng), u(rng))).normalized();
    const double s = 0.5 + std::abs(u(rng));
    rings.push_back({c - s * a - s * b, c + s * a - s * b, c + s * a + s * b, c - s * a + s * b});
  }
  const std::vector<FaceOcclusion> got = ComputeOcclusion(rings, cam, pose, 0);
  // Reference: full masks, the same depth rule.
  cv::Mat depth(cam.height, cam.width, CV_64F, cv::Scalar(1e308));
  cv::Mat label(cam.height, cam.width, CV_32S, cv::Scalar(-1));
  const Eigen::Matrix3d k_inv = cam.K.inverse();
  for (size_t f = 0; f < rings.size(); ++f) {
    const FacadeVisibility v = ComputeFacadeVisibility(rings[f], cam, pose);
    if (v.image_polygon.size() < 3) continue;
    std::vector<cv::Point> pts;
    for (const Eigen::Vector2d& p : v.image_polygon) {
      pts.emplace_back(static_cast<int>(std::lround(p.x() * 256)),
                       static_cast<int>(std::lround(p.y() * 256)));
    }
    cv::Mat mask = cv::Mat::zeros(cam.height, cam.width, CV_8U);
    const cv::Point* ptr = pts.data();
    const int np = static_cast<int>(pts.size());
    cv::fillPoly(mask, &ptr, &np, 1, cv::Scalar(255), cv::LINE_8, 8);
    const Eigen::Vector3d n = RingNormal(rings[f]);
    const double d = n.dot(rings[f][0]);
    for (int y = 0; y < cam.height; ++y) {
      for (int x = 0; x < cam.width; ++x) {
        if (!mask.at<uchar>(y, x)) continue;
        const Eigen::Vector3d ray = k_inv * Eigen::Vector3d(x, y, 1);
        const double denom = n.dot(ray);
        const double zf = std::abs(denom) > 1e-12 ? d / denom * ray.z() : v.max_depth_m;
        const double z = std::min(std::max(zf, v.min_depth_m), v.max_depth_m);
        if (z < depth.at<double>(y, x)) {
          depth.at<double>(y, x) = z;
          label.at<int>(y, x) = static_cast<int>(f);
        }
      }
    }
  }
  std::vector<double> wins(rings.size(), 0);
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      if (label.at<int>(y, x) >= 0) ++wins[label.at<int>(y, x)];
    }
  }
  int occluded = 0;
  for (size_t f = 0; f < rings.size(); ++f) {
    EXPECT_EQ(got[f].visible_area_px, wins[f]) << f;
    occluded += got[f].unoccluded_fraction < 1;
  }
  EXPECT_GT(occluded, 5);
}

}  // namespace
}  // namespace citymatch
