#pragma once
// PNG images of RGB-D recordings (TUM layout: 16-bit single-channel depth, 8-bit colour), read and
// written with libpng. (OpenCV's imgcodecs did this before; on Debian it loads GDAL and about 120
// further shared libraries into every process that links perception — overstepd, overstep and
// the test programs paid ~0.1 s for them at each start, ~0.5 s under ASan.)
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace overstep::perception {

/// A decoded PNG: `channels` interleaved samples per pixel (1 gray, 2 gray + alpha, 3 RGB,
/// 4 RGBA) of `bit_depth` bits, rows top to bottom. Palette images are expanded to RGB(A), gray
/// images of 1, 2 or 4 bits to 8 bits; 16-bit samples are in host byte order.
struct PngImage {
  int width = 0, height = 0;
  int channels = 0;
  int bit_depth = 0;                  ///< 8 or 16
  std::vector<std::uint8_t> data8;    ///< bit_depth 8: width * height * channels samples
  std::vector<std::uint16_t> data16;  ///< bit_depth 16: width * height * channels samples
};

/// Reads a PNG file. False when the file cannot be opened or is not a complete, decodable PNG
/// (truncated, corrupt, not a PNG); `error` then says why.
bool readPng(const std::filesystem::path& file, PngImage& out, std::string* error = nullptr);

/// Writes an image of `channels` (1 to 4) interleaved samples per pixel of `bit_depth` bits (8:
/// `samples` points to width * height * channels bytes; 16: to as many std::uint16_t in host
/// order), rows top to bottom, as a PNG (the fastest zlib level: recordings are written at frame
/// rate). Throws std::runtime_error naming the file when it cannot.
void writePng(const std::filesystem::path& file, int width, int height, int channels, int bit_depth,
              const void* samples);

}  // namespace overstep::perception
