#pragma once
// Images in and out: JPEG, PNG and binary PPM/PGM read with stb_image, PNG written with
// stb_image_write (Debian's libstb-dev, header-only, compiled into the core).
#include <cstdint>
#include <string>
#include <vector>

namespace facetensor {

// 8-bit pixels, row-major, top row first, channels interleaved (1 grey, 2 grey+alpha, 3 RGB, 4 RGBA).
struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<std::uint8_t> pixels;  // height * width * channels
};

// Images larger than this (width * height) are refused before any pixel memory is allocated.
constexpr long long kMaxImagePixels = 1LL << 28;  // 268 megapixels: 16384 x 16384

// Reads a JPEG, PNG or PPM/PGM file as it is stored (grey stays grey). Throws FileError when the
// file cannot be opened and InputError(path) when it is not an image, is truncated, or is too large.
Image read_image(const std::string& path);

// Writes 8-bit pixels (1-4 channels) as PNG, atomically (a temporary file renamed into place).
void write_png(const std::string& path, const std::uint8_t* pixels, int width, int height, int channels);

}  // namespace facetensor
