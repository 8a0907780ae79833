// TIFF (libtiff, reading from memory with per-handle error and warning
// handlers) and PNM (by structure: the header, then the raster's length or
// its ASCII samples).
#include <tiffio.h>

#include <algorithm>
#include <cctype>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <vector>

#include "citymatch/image/image_check.h"

namespace citymatch {
namespace image_check_internal {
namespace {

struct TiffSource {
  const std::string* bytes;
  uint64_t pos = 0;
  std::string problem;  // the first error or warning
};

tmsize_t TiffRead(thandle_t h, void* buf, tmsize_t n) {
  auto* src = static_cast<TiffSource*>(h);
  const uint64_t size = src->bytes->size();
  if (n <= 0 || src->pos >= size) return 0;
  const uint64_t take = std::min<uint64_t>(static_cast<uint64_t>(n), size - src->pos);
  std::memcpy(buf, src->bytes->data() + src->pos, take);
  src->pos += take;
  return static_cast<tmsize_t>(take);
}

tmsize_t TiffWrite(thandle_t, void*, tmsize_t) { return -1; }

toff_t TiffSeek(thandle_t h, toff_t off, int whence) {
  auto* src = static_cast<TiffSource*>(h);
  const uint64_t size = src->bytes->size();
  uint64_t base = 0;
  if (whence == SEEK_CUR) base = src->pos;
  if (whence == SEEK_END) base = size;
  // Seeking past the end is allowed (reads there return nothing).
  src->pos = base + off;
  return src->pos;
}

int TiffClose(thandle_t) { return 0; }
toff_t TiffSize(thandle_t h) { return static_cast<TiffSource*>(h)->bytes->size(); }
int TiffMap(thandle_t, void**, toff_t*) { return 0; }
void TiffUnmap(thandle_t, void*, toff_t) {}

// Tags libtiff does not know (GeoTIFF keys, vendor tags) are metadata; it
// warns about them but the pixels are unaffected.
bool BenignTiffWarning(const std::string& message) {
  return message.find("Unknown field with tag") != std::string::npos;
}

int TiffHandler(TIFF*, void* user, const char* module, const char* fmt, va_list ap, bool warning) {
  auto* src = static_cast<TiffSource*>(user);
  char text[512];
  std::vsnprintf(text, sizeof(text), fmt, ap);
  std::string message = std::string(module != nullptr ? module : "libtiff") + ": " + text;
  if (warning && BenignTiffWarning(message)) return 1;
  if (warning) message += " (a libtiff warning)";
  if (src->problem.empty()) src->problem = message;
  return 1;  // handled: the global handlers print nothing
}

int TiffError(TIFF* tif, void* user, const char* module, const char* fmt, va_list ap) {
  return TiffHandler(tif, user, module, fmt, ap, false);
}
int TiffWarning(TIFF* tif, void* user, const char* module, const char* fmt, va_list ap) {
  return TiffHandler(tif, user, module, fmt, ap, true);
}

}  // namespace

ImageHeader CheckTiff(const std::string& path, const std::string& bytes) {
  const ImageFormat kTiff = ImageFormat::kTiff;
  TiffSource src;
  src.bytes = &bytes;
  TIFFOpenOptions* opts = TIFFOpenOptionsAlloc();
  TIFFOpenOptionsSetErrorHandlerExtR(opts, TiffError, &src);
  TIFFOpenOptionsSetWarningHandlerExtR(opts, TiffWarning, &src);
  TIFF* tif = TIFFClientOpenExt(path.c_str(), "rm", &src, TiffRead, TiffWrite, TiffSeek, TiffClose,
                                TiffSize, TiffMap, TiffUnmap, opts);
  TIFFOpenOptionsFree(opts);
  auto fail = [&](const std::string& what) {
    if (tif != nullptr) TIFFClose(tif);
    Fail(path, kTiff, "corrupt or truncated: " + what);
  };
  if (tif == nullptr) fail(src.problem.empty() ? "libtiff cannot open it" : src.problem);
  uint32_t width = 0, height = 0;
  const bool sized = TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &width) &&
                     TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &height);
  // Oversized dimensions are named even where libtiff has already warned
  // about strips that do not fit them.
  if (sized && width > 0 && height > 0) {
    try {
      CheckDimensions(path, kTiff, width, height);
    } catch (...) {
      TIFFClose(tif);
      throw;
    }
  }
  if (!src.problem.empty()) fail(src.problem);
  if (!sized) fail("no image width or length");
  if (width == 0 || height == 0) {
    fail("image of " + std::to_string(width) + "x" + std::to_string(height) + " pixels (empty)");
  }
  // OpenCV decodes the first image only, so only its strips or tiles are
  // read (and decompressed).
  const bool tiled = TIFFIsTiled(tif) != 0;
  const uint32_t chunks = tiled ? TIFFNumberOfTiles(tif) : TIFFNumberOfStrips(tif);
  const tmsize_t chunk_size = tiled ? TIFFTileSize(tif) : TIFFStripSize(tif);
  if (chunks == 0 || chunk_size <= 0 || !src.problem.empty()) {
    fail(src.problem.empty() ? "no strips or tiles" : src.problem);
  }
  std::vector<uint8_t> buf(static_cast<size_t>(chunk_size));
  for (uint32_t c = 0; c < chunks; ++c) {
    const tmsize_t got = tiled ? TIFFReadEncodedTile(tif, c, buf.data(), chunk_size)
                               : TIFFReadEncodedStrip(tif, c, buf.data(), chunk_size);
    if (got < 0 || !src.problem.empty()) {
      fail(src.problem.empty()
               ? std::string(tiled ? "tile " : "strip ") + std::to_string(c) + " cannot be read"
               : src.problem);
    }
  }
  TIFFClose(tif);
  return {kTiff, width, height};
}

// ---------------------------------------------------------------------------
// PNM: P1/P4 bitmaps, P2/P5 grey maps, P3/P6 pixmaps (ASCII / binary).

ImageHeader CheckPnm(const std::string& path, const std::string& b) {
  const ImageFormat kPnm = ImageFormat::kPnm;
  const char kind = b[1];
  size_t pos = 2;
  // Whitespace and '#' comments to the end of the line separate fields.
  auto skip = [&] {
    while (pos < b.size()) {
      if (std::isspace(static_cast<unsigned char>(b[pos]))) {
        ++pos;
      } else if (b[pos] == '#') {
        while (pos < b.size() && b[pos] != '\n' && b[pos] != '\r') ++pos;
      } else {
        break;
      }
    }
  };
  // A decimal number up to `max` (no sign: PNM has no negative values).
  auto number = [&](const std::string& what, int64_t max) {
    skip();
    if (pos >= b.size()) Fail(path, kPnm, "truncated: " + what + " missing");
    if (!std::isdigit(static_cast<unsigned char>(b[pos]))) {
      Fail(path, kPnm, "bad " + what + ": a number expected at byte " + std::to_string(pos));
    }
    int64_t v = 0;
    while (pos < b.size() && std::isdigit(static_cast<unsigned char>(b[pos]))) {
      v = v * 10 + (b[pos] - '0');
      if (v > max) {
        Fail(path, kPnm,
             "bad " + what + ": over " + std::to_string(max) + " at byte " + std::to_string(pos));
      }
      ++pos;
    }
    return v;
  };
  const bool bitmap = kind == '1' || kind == '4';
  const int64_t width = number("header width", int64_t{1} << 31);
  const int64_t height = number("header height", int64_t{1} << 31);
  const int64_t maxval = bitmap ? 1 : number("header maximum value", 65535);
  if (maxval == 0) Fail(path, kPnm, "bad header: maximum value 0");
  CheckDimensions(path, kPnm, width, height);
  const int channels = (kind == '3' || kind == '6') ? 3 : 1;
  const int64_t samples = width * height * channels;  // within kMaxImagePixels * 3
  if (kind >= '4') {
    // Exactly one whitespace byte ends the header of a binary raster.
    if (pos >= b.size() || !std::isspace(static_cast<unsigned char>(b[pos]))) {
      Fail(path, kPnm, "truncated or bad header: whitespace expected before the raster");
    }
    ++pos;
    const int64_t needed =
        kind == '4' ? (width + 7) / 8 * height : samples * (maxval > 255 ? 2 : 1);
    const int64_t present = static_cast<int64_t>(b.size() - pos);
    if (present < needed) {
      Fail(path, kPnm,
           "truncated: the raster of " + std::to_string(width) + "x" + std::to_string(height) +
               " needs " + std::to_string(needed) + " bytes, " + std::to_string(present) +
               " present");
    }
    return {kPnm, width, height};
  }
  // ASCII: every sample a number up to maxval (P1 digits need no spaces).
  for (int64_t k = 0; k < samples; ++k) {
    skip();
    if (pos >= b.size()) {
      Fail(path, kPnm,
           "truncated: " + std::to_string(k) + " of " + std::to_string(samples) + " samples");
    }
    if (kind == '1') {
      if (b[pos] != '0' && b[pos] != '1') {
        Fail(path, kPnm, "bad sample at byte " + std::to_string(pos) + " (0 or 1 expected)");
      }
      ++pos;
    } else {
      number("sample " + std::to_string(k), maxval);
    }
  }
  return {kPnm, width, height};
}

}  // namespace image_check_internal
}  // namespace citymatch
