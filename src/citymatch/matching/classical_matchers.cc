#include "citymatch/matching/classical_matchers.h"

#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>

#include "citymatch/core/error.h"
#include "citymatch/matching/rng_stream.h"

namespace citymatch {
namespace {

void CheckDescriptors(const Features& f, const char* which) {
  if (static_cast<size_t>(f.descriptors.rows) != f.size()) {
    ThrowError(std::string("matcher: features of image ") + which + " have " +
               std::to_string(f.size()) + " keypoints but " + std::to_string(f.descriptors.rows) +
               " descriptors");
  }
}

}  // namespace

uint64_t FlannKdTreeRngDraws(size_t n0, size_t n1) {
  if (n0 == 0 || n1 == 0) return 0;
  constexpr uint64_t kTrees = 5;
  return kTrees * (2 * static_cast<uint64_t>(n1) - 1);
}

Matches MatchFlannRatio(const Features& f0, const Features& f1, double ratio,
                        const uint64_t* rng_state) {
  CheckDescriptors(f0, "0");
  CheckDescriptors(f1, "1");
  Matches out;
  if (f0.size() == 0 || f1.size() < 2) return out;
  if (f0.descriptors.type() != CV_32F || f1.descriptors.type() != CV_32F) {
    ThrowError("FLANN kd-tree matching needs float descriptors");
  }
  cv::FlannBasedMatcher matcher(cv::makePtr<cv::flann::KDTreeIndexParams>(5),
                                cv::makePtr<cv::flann::SearchParams>(50));
  std::vector<std::vector<cv::DMatch>> knn;
  {
    // FLANN shuffles the points and picks kd-tree split dimensions with
    // cv::theRNG(), a per-thread generator: the trees are built from the
    // given state (the seed pipeline's process state before this pair), and
    // the caller's state is restored afterwards.
    const cv::RNG saved = cv::theRNG();
    const uint64_t start = rng_state ? *rng_state : kCvRngDefaultState;
    cv::theRNG() = cv::RNG(start);
    matcher.add(std::vector<cv::Mat>{f1.descriptors});
    matcher.train();
    const uint64_t end = cv::theRNG().state;
    cv::theRNG() = saved;
    const uint64_t draws = FlannKdTreeRngDraws(f0.size(), f1.size());
    if (end != AdvanceCvRng(start, draws)) {
      ThrowError("FLANN took another number of random draws than the " + std::to_string(draws) +
                 " expected for " + std::to_string(f1.size()) +
                 " train descriptors (OpenCV's kd-tree build changed?)");
    }
  }
  matcher.knnMatch(f0.descriptors, knn, 2);
  for (const std::vector<cv::DMatch>& m : knn) {
    // As the reference's ratio test: a lone neighbour is a match.
    if (m.size() == 1 || (m.size() >= 2 && m[0].distance < ratio * m[1].distance)) {
      out.push_back({m[0].queryIdx, m[0].trainIdx, 1.0f});
    }
  }
  return out;
}

Matches MatchBruteForceCrossCheck(const Features& f0, const Features& f1) {
  CheckDescriptors(f0, "0");
  CheckDescriptors(f1, "1");
  Matches out;
  if (f0.size() == 0 || f1.size() == 0) return out;
  if (f0.descriptors.type() != f1.descriptors.type()) {
    ThrowError("brute-force matching: descriptor types of the two images differ");
  }
  const bool binary = f0.descriptors.depth() == CV_8U;
  cv::BFMatcher matcher(binary ? cv::NORM_HAMMING : cv::NORM_L2, /*crossCheck=*/true);
  std::vector<cv::DMatch> matches;
  matcher.match(f0.descriptors, f1.descriptors, matches);
  out.reserve(matches.size());
  for (const cv::DMatch& m : matches) out.push_back({m.queryIdx, m.trainIdx, 1.0f});
  return out;
}

}  // namespace citymatch
