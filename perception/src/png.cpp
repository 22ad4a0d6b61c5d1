// PNG reading and writing with libpng (png.hpp).
#include "overstep/perception/png.hpp"

#include <png.h>
#include <zlib.h>

#include <bit>
#include <cstdio>
#include <stdexcept>

namespace overstep::perception {
namespace {

constexpr png_uint_32 kMaxSide = 16384;  // larger images are refused before anything is allocated

// libpng reports errors through a callback that must not return: it long-jumps back to the
// setjmp in decode()/encode(). Only trivially destructible locals live in those frames; what they
// fill (the image, the row pointers) belongs to the caller.
struct PngError {
  char message[200] = "";
};

[[noreturn]] void onError(png_structp png, png_const_charp msg) {
  auto* e = static_cast<PngError*>(png_get_error_ptr(png));
  std::snprintf(e->message, sizeof e->message, "%s", msg ? msg : "libpng error");
  png_longjmp(png, 1);
}
void onWarning(png_structp, png_const_charp) {}  // e.g. a bad CRC in an ancillary chunk: still decodable

bool decode(std::FILE* fp, PngImage& out, std::vector<png_bytep>& rows, PngError& err) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &err, onError, onWarning);
  if (!png) {
    std::snprintf(err.message, sizeof err.message, "out of memory");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    std::snprintf(err.message, sizeof err.message, "out of memory");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  png_set_user_limits(png, kMaxSide, kMaxSide);
  png_init_io(png, fp);
  png_read_info(png, info);
  const int color = png_get_color_type(png, info);
  const int depth = png_get_bit_depth(png, info);
  if (color == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  if (depth == 16 && std::endian::native == std::endian::little) png_set_swap(png);  // PNG stores big-endian
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  const png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
  const int channels = png_get_channels(png, info);
  const int bits = png_get_bit_depth(png, info);
  const std::size_t row_samples = static_cast<std::size_t>(w) * static_cast<std::size_t>(channels);
  if ((bits != 8 && bits != 16) || png_get_rowbytes(png, info) != row_samples * static_cast<std::size_t>(bits / 8))
    png_error(png, "unsupported sample layout");
  out.width = static_cast<int>(w);
  out.height = static_cast<int>(h);
  out.channels = channels;
  out.bit_depth = bits;
  rows.resize(h);
  if (bits == 16) {
    out.data8.clear();
    out.data16.resize(row_samples * h);
    for (png_uint_32 v = 0; v < h; ++v) rows[v] = reinterpret_cast<png_bytep>(out.data16.data() + v * row_samples);
  } else {
    out.data16.clear();
    out.data8.resize(row_samples * h);
    for (png_uint_32 v = 0; v < h; ++v) rows[v] = out.data8.data() + v * row_samples;
  }
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

struct Samples {
  int width, height, channels, bit_depth;
  const void* data;
};

bool encode(std::FILE* fp, const Samples& img, std::vector<png_bytep>& rows, PngError& err) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, onError, onWarning);
  if (!png) {
    std::snprintf(err.message, sizeof err.message, "out of memory");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    std::snprintf(err.message, sizeof err.message, "out of memory");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_init_io(png, fp);
  // The fastest zlib level with run-length matching: depth frames are written at frame rate.
  png_set_compression_level(png, 1);
  png_set_compression_strategy(png, Z_RLE);
  static constexpr int kColor[5] = {0, PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA, PNG_COLOR_TYPE_RGB,
                                    PNG_COLOR_TYPE_RGB_ALPHA};
  png_set_IHDR(png, info, static_cast<png_uint_32>(img.width), static_cast<png_uint_32>(img.height), img.bit_depth,
               kColor[img.channels], PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (img.bit_depth == 16 && std::endian::native == std::endian::little) png_set_swap(png);  // (on libpng's row copy)
  // libpng transforms a copy of each row; the caller's samples are only read.
  const std::size_t row_bytes = static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.channels) *
                                static_cast<std::size_t>(img.bit_depth / 8);
  auto* base = static_cast<png_bytep>(const_cast<void*>(img.data));
  rows.resize(static_cast<std::size_t>(img.height));
  for (std::size_t v = 0; v < rows.size(); ++v) rows[v] = base + v * row_bytes;
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

}  // namespace

bool readPng(const std::filesystem::path& file, PngImage& out, std::string* error) {
  std::FILE* fp = std::fopen(file.c_str(), "rb");
  if (!fp) {
    if (error) *error = "cannot open";
    return false;
  }
  png_byte sig[8];
  if (std::fread(sig, 1, sizeof sig, fp) != sizeof sig || png_sig_cmp(sig, 0, sizeof sig) != 0) {
    std::fclose(fp);
    if (error) *error = "not a PNG file";
    return false;
  }
  std::rewind(fp);
  PngError err;
  std::vector<png_bytep> rows;
  const bool ok = decode(fp, out, rows, err);
  std::fclose(fp);
  if (!ok) {
    out = PngImage{};
    if (error) *error = err.message;
  }
  return ok;
}

void writePng(const std::filesystem::path& file, int width, int height, int channels, int bit_depth,
              const void* samples) {
  const std::string where = file.string() + ": ";
  if (width <= 0 || height <= 0 || width > static_cast<int>(kMaxSide) || height > static_cast<int>(kMaxSide))
    throw std::runtime_error(where + "image size " + std::to_string(width) + "x" + std::to_string(height));
  if (channels < 1 || channels > 4 || (bit_depth != 8 && bit_depth != 16))
    throw std::runtime_error(where + std::to_string(channels) + " channels of " + std::to_string(bit_depth) +
                             " bits: PNG stores 1-4 channels of 8 or 16 bits");
  if (!samples) throw std::runtime_error(where + "no samples");
  std::FILE* fp = std::fopen(file.c_str(), "wb");
  if (!fp) throw std::runtime_error(where + "cannot write");
  PngError err;
  std::vector<png_bytep> rows;
  const bool ok = encode(fp, Samples{width, height, channels, bit_depth, samples}, rows, err);
  const bool closed = std::fclose(fp) == 0;
  if (!ok) throw std::runtime_error(where + err.message);
  if (!closed) throw std::runtime_error(where + "write error");
}

}  // namespace overstep::perception
