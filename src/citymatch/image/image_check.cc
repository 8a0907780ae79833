#include "citymatch/image/image_check.h"

#include <png.h>
#include <setjmp.h>

#include <cstdio>
#include <cstring>

// jpeglib.h needs size_t and FILE declared first.
#include <jpeglib.h>

#include "citymatch/core/error.h"

namespace citymatch {
namespace image_check_internal {

void Fail(const std::string& path, ImageFormat format, const std::string& what) {
  ThrowError(path + ": " + ImageFormatName(format) + ": " + what);
}

void CheckDimensions(const std::string& path, ImageFormat format, int64_t width, int64_t height) {
  if (width <= 0 || height <= 0) {
    Fail(path, format,
         "image of " + std::to_string(width) + "x" + std::to_string(height) + " pixels (empty)");
  }
  // Each side fits in int32 here, so the product cannot overflow.
  if (width > (int64_t{1} << 31) || height > (int64_t{1} << 31) ||
      width * height > kMaxImagePixels) {
    Fail(path, format,
         "declares " + std::to_string(width) + "x" + std::to_string(height) +
             " pixels, more than the limit of " + std::to_string(kMaxImagePixels) +
             " pixels; refused before decoding");
  }
}

// ---------------------------------------------------------------------------
// JPEG (libjpeg). libjpeg reports a problem by calling error_exit (fatal) or
// emit_message with level -1 (a warning: corrupt entropy data, premature end
// of file, ... after which it goes on and fills in grey). Both end the
// check through longjmp. The functions between setjmp and longjmp hold only
// plain C data, so nothing with a destructor is skipped.

namespace {

struct JpegJob {
  const unsigned char* data;
  unsigned long size;
  long long width;
  long long height;
  int too_large;
  char message[JMSG_LENGTH_MAX];
};

struct JpegErrorManager {
  jpeg_error_mgr pub;
  jmp_buf jump;
  char* message;
};

void JpegErrorExit(j_common_ptr cinfo) {
  auto* err = reinterpret_cast<JpegErrorManager*>(cinfo->err);
  cinfo->err->format_message(cinfo, err->message);
  longjmp(err->jump, 1);
}

void JpegEmitMessage(j_common_ptr cinfo, int msg_level) {
  if (msg_level >= 0) return;  // trace messages
  auto* err = reinterpret_cast<JpegErrorManager*>(cinfo->err);
  cinfo->err->format_message(cinfo, err->message);
  longjmp(err->jump, 1);
}

// 0: intact, 1: error or warning (message set), 2: over the pixel limit.
int RunJpegCheck(JpegJob* job) {
  jpeg_decompress_struct cinfo;
  JpegErrorManager err;
  cinfo.err = jpeg_std_error(&err.pub);
  err.pub.error_exit = JpegErrorExit;
  err.pub.emit_message = JpegEmitMessage;
  err.message = job->message;
  if (setjmp(err.jump)) {
    jpeg_destroy_decompress(&cinfo);
    return 1;
  }
  jpeg_create_decompress(&cinfo);
  jpeg_mem_src(&cinfo, job->data, job->size);
  jpeg_read_header(&cinfo, TRUE);
  job->width = cinfo.image_width;
  job->height = cinfo.image_height;
  if (job->width <= 0 || job->height <= 0 || job->width * job->height > kMaxImagePixels) {
    jpeg_destroy_decompress(&cinfo);
    return 2;
  }
  // Entropy decoding, where damage shows, is complete at every scale; at 1/8
  // the inverse DCT is the DC term alone, so the check costs a fraction of a
  // full decode.
  cinfo.scale_num = 1;
  cinfo.scale_denom = 8;
  cinfo.dct_method = JDCT_IFAST;
  cinfo.do_fancy_upsampling = FALSE;
  jpeg_start_decompress(&cinfo);
  JSAMPARRAY row = (*cinfo.mem->alloc_sarray)(reinterpret_cast<j_common_ptr>(&cinfo), JPOOL_IMAGE,
                                              cinfo.output_width * cinfo.output_components, 1);
  while (cinfo.output_scanline < cinfo.output_height) jpeg_read_scanlines(&cinfo, row, 1);
  // Reads on to the EOI marker, so damage after the last scan counts too.
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  return 0;
}

// ---------------------------------------------------------------------------
// PNG (libpng): errors and warnings both longjmp; every chunk's CRC, the
// zlib stream of IDAT and the IEND chunk are checked by reading all rows and
// then png_read_end.

struct PngJob {
  const unsigned char* data;
  size_t size;
  size_t pos;
  long long width;
  long long height;
  char message[256];
  jmp_buf jump;
  unsigned char* volatile row;
};

void PngError(png_structp png, png_const_charp msg) {
  auto* job = static_cast<PngJob*>(png_get_error_ptr(png));
  std::snprintf(job->message, sizeof(job->message), "%s", msg);
  longjmp(job->jump, 1);
}

void PngWarning(png_structp png, png_const_charp msg) {
  auto* job = static_cast<PngJob*>(png_get_error_ptr(png));
  std::snprintf(job->message, sizeof(job->message), "%s (a libpng warning)", msg);
  longjmp(job->jump, 1);
}

void PngRead(png_structp png, png_bytep out, png_size_t n) {
  auto* job = static_cast<PngJob*>(png_get_io_ptr(png));
  if (n > job->size - job->pos) png_error(png, "unexpected end of file (truncated)");
  std::memcpy(out, job->data + job->pos, n);
  job->pos += n;
}

int RunPngCheck(PngJob* job) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, job, PngError, PngWarning);
  if (png == nullptr) {
    std::snprintf(job->message, sizeof(job->message), "cannot create a libpng reader");
    return 1;
  }
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    std::snprintf(job->message, sizeof(job->message), "cannot create a libpng reader");
    return 1;
  }
  job->row = nullptr;
  if (setjmp(job->jump)) {
    if (job->row != nullptr) png_free(png, job->row);
    png_destroy_read_struct(&png, &info, nullptr);
    return 1;
  }
  png_set_read_fn(png, job, PngRead);
  png_set_crc_action(png, PNG_CRC_ERROR_QUIT, PNG_CRC_ERROR_QUIT);
#ifdef PNG_SKIP_sRGB_CHECK_PROFILE
  // "iCCP: known incorrect sRGB profile" is about colour metadata that many
  // intact files written by common tools carry; OpenCV ignores the profile.
  png_set_option(png, PNG_SKIP_sRGB_CHECK_PROFILE, PNG_OPTION_ON);
#endif
  png_set_user_limits(png, 0x7fffffff, 0x7fffffff);  // the pixel limit is checked below
  png_read_info(png, info);
  job->width = png_get_image_width(png, info);
  job->height = png_get_image_height(png, info);
  if (job->width <= 0 || job->height <= 0 || job->width * job->height > kMaxImagePixels) {
    png_destroy_read_struct(&png, &info, nullptr);
    return 2;
  }
  const int passes = png_set_interlace_handling(png);
  png_read_update_info(png, info);
  job->row = static_cast<unsigned char*>(png_malloc(png, png_get_rowbytes(png, info)));
  for (int pass = 0; pass < passes; ++pass) {
    for (long long y = 0; y < job->height; ++y) png_read_row(png, job->row, nullptr);
  }
  png_read_end(png, nullptr);
  png_free(png, job->row);
  job->row = nullptr;
  png_destroy_read_struct(&png, &info, nullptr);
  return 0;
}

}  // namespace

ImageHeader CheckJpeg(const std::string& path, const std::string& bytes) {
  JpegJob job{};
  job.data = reinterpret_cast<const unsigned char*>(bytes.data());
  job.size = bytes.size();
  const int rc = RunJpegCheck(&job);
  if (rc == 1) Fail(path, ImageFormat::kJpeg, std::string("corrupt or truncated: ") + job.message);
  CheckDimensions(path, ImageFormat::kJpeg, job.width, job.height);
  return {ImageFormat::kJpeg, job.width, job.height};
}

ImageHeader CheckPng(const std::string& path, const std::string& bytes) {
  PngJob job{};
  job.data = reinterpret_cast<const unsigned char*>(bytes.data());
  job.size = bytes.size();
  const int rc = RunPngCheck(&job);
  if (rc == 1) Fail(path, ImageFormat::kPng, std::string("corrupt or truncated: ") + job.message);
  CheckDimensions(path, ImageFormat::kPng, job.width, job.height);
  return {ImageFormat::kPng, job.width, job.height};
}

}  // namespace image_check_internal

ImageFormat SniffImageFormat(const std::string& b) {
  auto starts = [&](const char* magic, size_t n) {
    return b.size() >= n && std::memcmp(b.data(), magic, n) == 0;
  };
  if (starts("\xff\xd8", 2)) return ImageFormat::kJpeg;  // SOI
  if (starts("\x89PNG\r\n\x1a\n", 8)) return ImageFormat::kPng;
  if (starts("II*\0", 4) || starts("MM\0*", 4) || starts("II+\0", 4) || starts("MM\0+", 4)) {
    return ImageFormat::kTiff;
  }
  if (b.size() >= 2 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6') return ImageFormat::kPnm;
  return ImageFormat::kOther;
}

const char* ImageFormatName(ImageFormat format) {
  switch (format) {
    case ImageFormat::kJpeg:
      return "JPEG";
    case ImageFormat::kPng:
      return "PNG";
    case ImageFormat::kTiff:
      return "TIFF";
    case ImageFormat::kPnm:
      return "PNM";
    case ImageFormat::kOther:
      return "image";
  }
  return "image";
}

ImageHeader CheckImageBytes(const std::string& path, const std::string& bytes) {
  using namespace image_check_internal;
  switch (SniffImageFormat(bytes)) {
    case ImageFormat::kJpeg:
      return CheckJpeg(path, bytes);
    case ImageFormat::kPng:
      return CheckPng(path, bytes);
    case ImageFormat::kTiff:
      return CheckTiff(path, bytes);
    case ImageFormat::kPnm:
      return CheckPnm(path, bytes);
    case ImageFormat::kOther:
      break;
  }
  return {};
}

}  // namespace citymatch
