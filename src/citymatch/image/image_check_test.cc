// Damaged, odd and huge image files: each is an Error naming the file and
// the problem; intact files load with exactly cv::imread's pixels.
#include "citymatch/image/image_check.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

std::string Shared(const std::string& rel) {
  const std::string path = std::string(CITYMATCH_SHARED_DIR) + "/data/" + rel;
  if (!fs::exists(path)) ADD_FAILURE() << "shared test data missing: absent: " << path;
  return path;
}

const char kCar[] = "tum_facade/car/gabelsburgerstrasse/build3/307t_2021_031121_296587_752_9.jpg";
const char kPng[] = "boat/boat1.png";
const char kTiff[] = "citygml/plateau/53392642_bldg_6697_appearance/hnap0878.tif";
const char kPpm[] = "hpatches/hpatches-sequences-release/v_graffiti/1.ppm";

// The Error message of LoadImageRGB(path), "" when it loads.
std::string LoadError(const std::string& path) {
  return ErrorOf([&] { LoadImageRGB(path); });
}

// Writes `bytes` into the test's folder and returns the load error, checking
// that it names the file.
class BadImage : public ::testing::Test {
 protected:
  std::string ErrorFor(const std::string& name, const std::string& bytes) {
    const std::string path = JoinPath(dir_.path(), name);
    WriteFileAtomic(path, bytes);
    const std::string what = LoadError(path);
    EXPECT_NE(what.find(path), std::string::npos) << "no file name in: " << what;
    // ImageSizeOf goes through the same checks.
    EXPECT_EQ(ErrorOf([&] { ImageSizeOf(path); }), what);
    return what;
  }
  ScopedTempDir dir_;
};

void ExpectContains(const std::string& what, const std::string& part) {
  EXPECT_NE(what.find(part), std::string::npos) << "'" << part << "' not in: " << what;
}

TEST(ImageCheck, EveryValidSharedImageEqualsImread) {
  int files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(Shared(""))) {
    const std::string ext = entry.path().extension().string();
    if (ext != ".jpg" && ext != ".png" && ext != ".tif" && ext != ".ppm") continue;
    const std::string path = entry.path().string();
    SCOPED_TRACE(path);
    cv::Mat want;
    cv::cvtColor(cv::imread(path, cv::IMREAD_COLOR), want, cv::COLOR_BGR2RGB);
    cv::Mat got;
    ASSERT_NO_THROW(got = LoadImageRGB(path));
    ASSERT_EQ(got.size(), want.size());
    ASSERT_EQ(got.type(), want.type());
    EXPECT_EQ(cv::norm(got, want, cv::NORM_INF), 0.0);
    EXPECT_EQ(ImageSizeOf(path), want.size());
    ++files;
  }
  EXPECT_GE(files, 40);  // 21 JPEG, 12 PNG, 2 TIFF, 6 PPM in the shared data
}

TEST_F(BadImage, ExifOrientationIsAppliedAsImreadDoes) {
  // A 6x4 JPEG with an EXIF orientation of 6 (rotate 90 degrees clockwise).
  cv::Mat bgr(4, 6, CV_8UC3);
  for (int y = 0; y < 4; ++y) {
    for (int x = 0; x < 6; ++x) bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(40 * x, 60 * y, 100);
  }
  std::vector<uchar> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", bgr, jpeg));
  const std::string exif(
      "\xff\xe1\x00\x22"
      "Exif\0\0"
      "MM\0\x2a\0\0\0\x08"
      "\0\x01"
      "\x01\x12\0\x03\0\0\0\x01\0\x06\0\0"
      "\0\0\0\0",
      36);
  std::string bytes(jpeg.begin(), jpeg.end());
  bytes.insert(2, exif);
  const std::string path = JoinPath(dir_.path(), "rotated.jpg");
  WriteFileAtomic(path, bytes);
  cv::Mat want;
  cv::cvtColor(cv::imread(path, cv::IMREAD_COLOR), want, cv::COLOR_BGR2RGB);
  ASSERT_EQ(want.size(), cv::Size(4, 6));  // imread turned it
  const cv::Mat got = LoadImageRGB(path);
  ASSERT_EQ(got.size(), want.size());
  EXPECT_EQ(cv::norm(got, want, cv::NORM_INF), 0.0);
}

TEST_F(BadImage, TruncatedJpeg) {
  const std::string bytes = ReadFile(Shared(kCar));
  // The first 5 kB: imread gives a grey image without complaint.
  const std::string what = ErrorFor("car5k.jpg", bytes.substr(0, 5000));
  ExpectContains(what, "JPEG: corrupt or truncated");
  ExpectContains(what, "Premature end of JPEG file");
  for (size_t n : {size_t{2}, size_t{200}, bytes.size() / 2, bytes.size() - 2}) {
    SCOPED_TRACE(n);
    ExpectContains(ErrorFor("cut.jpg", bytes.substr(0, n)), "JPEG: corrupt or truncated");
  }
}

TEST_F(BadImage, TruncatedPng) {
  const std::string bytes = ReadFile(Shared(kPng));
  // Up to the IHDR, inside IDAT, and without the 12-byte IEND chunk.
  for (size_t n : {size_t{8}, size_t{20}, size_t{100}, bytes.size() / 2, bytes.size() - 12,
                   bytes.size() - 1}) {
    SCOPED_TRACE(n);
    ExpectContains(ErrorFor("cut.png", bytes.substr(0, n)), "PNG: corrupt or truncated");
  }
}

TEST_F(BadImage, TruncatedTiff) {
  const std::string bytes = ReadFile(Shared(kTiff));
  // This file ends with an EXIF directory (56 bytes) that neither libtiff
  // nor OpenCV reads for the pixels; 100 bytes less cuts the last strip.
  for (size_t n : {size_t{4}, size_t{8}, size_t{200}, bytes.size() / 2, bytes.size() - 100}) {
    SCOPED_TRACE(n);
    ExpectContains(ErrorFor("cut.tif", bytes.substr(0, n)), "TIFF: corrupt or truncated");
  }
}

TEST_F(BadImage, TruncatedPpm) {
  const std::string bytes = ReadFile(Shared(kPpm));
  ExpectContains(ErrorFor("cut.ppm", bytes.substr(0, bytes.size() - 1)),
                 "PNM: truncated: the raster of 800x640 needs 1536000 bytes, 1535999 present");
  ExpectContains(ErrorFor("cut.ppm", bytes.substr(0, 6)), "PNM: truncated");
  ExpectContains(ErrorFor("ascii.ppm", "P3\n2 2\n255\n1 2 3 4 5 6 7 8 9 10 11\n"),
                 "PNM: truncated: 11 of 12 samples");
  ExpectContains(ErrorFor("over.pgm", "P2\n2 1\n15\n3 16\n"), "bad sample 1: over 15");
  // The intact ASCII pixmap loads as imread reads it.
  const std::string ok = JoinPath(dir_.path(), "ok.ppm");
  WriteFileAtomic(ok, "P3\n# comment\n2 1\n255\n1 2 3 4 5 6\n");
  EXPECT_EQ(LoadImageRGB(ok).at<cv::Vec3b>(0, 1), cv::Vec3b(4, 5, 6));
}

TEST_F(BadImage, EveryFlippedPngByteIsFound) {
  // PNG protects each chunk with a CRC, so any changed byte is found.
  const std::string bytes =
      ReadFile(Shared("citygml/plateau/53392642_bldg_6697_appearance/hnap0034.png"));
  std::mt19937 rng(7);
  for (int k = 0; k < 40; ++k) {
    std::string damaged = bytes;
    const size_t at = rng() % damaged.size();
    damaged[at] = static_cast<char>(damaged[at] ^ (1 + rng() % 255));
    SCOPED_TRACE(at);
    EXPECT_NE(ErrorFor("flipped.png", damaged), "");
  }
}

TEST_F(BadImage, FlippedJpegMarkersAreFound) {
  // JPEG has no checksum: a changed coefficient bit can decode to other
  // valid data. Damaged markers and headers are always found.
  const std::string bytes = ReadFile(Shared(kCar));
  int markers = 0;
  for (size_t p = 2; p + 1 < bytes.size();) {
    ASSERT_EQ(static_cast<unsigned char>(bytes[p]), 0xff) << p;
    const unsigned char marker = static_cast<unsigned char>(bytes[p + 1]);
    const size_t length =
        (static_cast<unsigned char>(bytes[p + 2]) << 8) | static_cast<unsigned char>(bytes[p + 3]);
    std::string damaged = bytes;
    damaged[p] = 0x00;  // the marker's 0xFF
    SCOPED_TRACE("marker " + std::to_string(marker) + " at " + std::to_string(p));
    ExpectContains(ErrorFor("marker.jpg", damaged), "JPEG: corrupt or truncated");
    ++markers;
    if (marker == 0xda) break;  // start of scan: entropy-coded data follows
    p += 2 + length;
  }
  EXPECT_GE(markers, 4);
  // Random changes in the entropy-coded data: most are found; none may
  // crash or hang.
  std::mt19937 rng(11);
  int found = 0;
  const int tries = 20;
  for (int k = 0; k < tries; ++k) {
    std::string damaged = bytes;
    const size_t at = bytes.size() / 4 + rng() % (bytes.size() / 2);
    damaged[at] = static_cast<char>(0xff);  // a marker where none may be
    damaged[at + 1] = static_cast<char>(0xd0 + rng() % 8);
    found += ErrorFor("scan.jpg", damaged).empty() ? 0 : 1;
  }
  std::printf("[ info     ] %d of %d JPEGs with a stray marker in the scan found\n", found, tries);
  EXPECT_EQ(found, tries);
}

TEST_F(BadImage, ExtensionIsNotTrusted) {
  // A PNG named .jpg is a PNG (as OpenCV reads it); a truncated JPEG named
  // .png is still a truncated JPEG.
  const std::string png = ReadFile(Shared(kPng));
  const std::string path = JoinPath(dir_.path(), "really_png.jpg");
  WriteFileAtomic(path, png);
  EXPECT_EQ(cv::norm(LoadImageRGB(path), LoadImageRGB(Shared(kPng)), cv::NORM_INF), 0.0);
  ExpectContains(ErrorFor("jpeg.png", ReadFile(Shared(kCar)).substr(0, 5000)), "JPEG: corrupt");
}

// A PNG of the given size: signature, IHDR (CRC computed) and an empty IDAT.
std::string PngHeader(uint32_t w, uint32_t h) {
  std::string ihdr = "IHDR";
  for (uint32_t v : {w, h}) {
    for (int s = 24; s >= 0; s -= 8) ihdr += static_cast<char>((v >> s) & 0xff);
  }
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB
  uint32_t crc = 0xffffffffu;
  for (unsigned char c : ihdr) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  crc ^= 0xffffffffu;
  std::string out = "\x89PNG\r\n\x1a\n";
  out += std::string("\x00\x00\x00\x0d", 4) + ihdr;
  for (int s = 24; s >= 0; s -= 8) out += static_cast<char>((crc >> s) & 0xff);
  // An empty IDAT (CRC of "IDAT"), where libpng's header reading stops.
  return out + std::string("\x00\x00\x00\x00IDAT\x35\xaf\x06\x1e", 12);
}

TEST_F(BadImage, HugeDimensionsAreRefusedBeforeDecoding) {
  ExpectContains(ErrorFor("huge.png", PngHeader(100000, 100000)),
                 "PNG: declares 100000x100000 pixels, more than the limit");
  ExpectContains(ErrorFor("huge.ppm", "P6\n100000 100000\n255\n"),
                 "PNM: declares 100000x100000 pixels");
  ExpectContains(ErrorFor("wide.pgm", "P5\n99999999999 1\n255\n"), "PNM: bad header width");
  // A real JPEG whose SOF says 60000x60000.
  std::string jpeg = ReadFile(Shared(kCar));
  const size_t sof = jpeg.find("\xff\xc0");
  ASSERT_NE(sof, std::string::npos);
  for (int k : {5, 7}) {
    jpeg[sof + k] = static_cast<char>(60000 >> 8);
    jpeg[sof + k + 1] = static_cast<char>(60000 & 0xff);
  }
  ExpectContains(ErrorFor("huge.jpg", jpeg), "JPEG: declares 60000x60000 pixels");
  // A real TIFF whose first directory says 60000x60000 (SHORT values).
  std::string tiff = ReadFile(Shared(kTiff));
  ASSERT_EQ(tiff.substr(0, 4), std::string("II*\0", 4));
  auto le = [&](size_t at, int n) {
    uint32_t v = 0;
    for (int k = n - 1; k >= 0; --k) v = (v << 8) | static_cast<unsigned char>(tiff[at + k]);
    return v;
  };
  const size_t ifd = le(4, 4);
  int patched = 0;
  for (uint32_t e = 0; e < le(ifd, 2); ++e) {
    const size_t entry = ifd + 2 + 12 * e;
    if ((le(entry, 2) == 256 || le(entry, 2) == 257) && le(entry + 2, 2) == 3) {
      tiff[entry + 8] = static_cast<char>(60000 & 0xff);
      tiff[entry + 9] = static_cast<char>(60000 >> 8);
      ++patched;
    }
  }
  ASSERT_EQ(patched, 2);
  ExpectContains(ErrorFor("huge.tif", tiff), "TIFF: declares 60000x60000 pixels");
  // 0x0 is no image either.
  ExpectContains(ErrorFor("empty.png", PngHeader(0, 0)), "PNG: corrupt");
}

TEST_F(BadImage, NotAnImage) {
  ExpectContains(ErrorFor("text.jpg", "this is not an image at all"),
                 "not an image in a format OpenCV reads (first bytes 0x7468697320697320)");
  ExpectContains(ErrorFor("empty.png", ""), "image file is empty (0 bytes)");
  ExpectContains(ErrorFor("magic_only.jpg", "\xff\xd8\xff"), "JPEG: corrupt or truncated");
  ExpectContains(LoadError(dir_.path()), "is a directory, not an image file");
  const std::string missing = JoinPath(dir_.path(), "missing.png");
  ExpectContains(LoadError(missing), missing + ": image file does not exist");
}

TEST(ImageCheck, CheckAndDecodeTimes) {
  const std::string path = Shared(kCar);
  const std::string bytes = ReadFile(path);
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
  auto ms = [](auto&& f) {
    const auto start = std::chrono::steady_clock::now();
    for (int k = 0; k < 3; ++k) f();
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
               .count() /
           3;
  };
  const double check = ms([&] { CheckImageBytes(path, bytes); });
  const double decode = ms([&] { cv::imdecode(buffer, cv::IMREAD_COLOR); });
  std::printf("[ timing   ] JPEG %zu bytes: check %.1f ms, OpenCV decode %.1f ms\n", bytes.size(),
              check, decode);
  EXPECT_EQ(CheckImageBytes(path, bytes).width, 2464);
}

}  // namespace
}  // namespace citymatch
