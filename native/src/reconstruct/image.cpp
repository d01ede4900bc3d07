// stb_image's decoders, limited to the formats we take, compiled here once.
#include "facetensor/reconstruct/image.h"

#include <cstdio>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "facetensor/core/errors.h"

#define STBI_ONLY_JPEG
#define STBI_ONLY_PNG
#define STBI_ONLY_PNM
#define STBI_NO_STDIO
#define STBI_MAX_DIMENSIONS 65536
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STBI_WRITE_NO_STDIO
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>
#pragma GCC diagnostic pop

namespace facetensor {

namespace {

enum class Format { jpeg, png, pnm, unknown };

Format sniff(const std::vector<unsigned char>& b) {
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return Format::jpeg;
  if (b.size() >= 8 && std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) == 0) return Format::png;
  if (b.size() >= 2 && b[0] == 'P' && (b[1] == '5' || b[1] == '6')) return Format::pnm;
  return Format::unknown;
}

// stb decodes a JPEG cut short without complaint (the rest comes out grey), so look for the end
// marker after the last start of scan: inside entropy-coded data 0xFF is always followed by 0x00
// or a restart marker, so FF D9 there is the real end.
bool jpeg_complete(const std::vector<unsigned char>& b) {
  size_t last_scan = 0;
  for (size_t i = 0; i + 1 < b.size(); ++i)
    if (b[i] == 0xFF && b[i + 1] == 0xDA) last_scan = i;
  for (size_t i = last_scan; i + 1 < b.size(); ++i)
    if (b[i] == 0xFF && b[i + 1] == 0xD9) return true;
  return false;
}

// stb reads a binary PNM's pixels without checking that they are all there: the header is
// magic, width, height, maxval (whitespace and # comments between), then one whitespace byte.
size_t pnm_header_size(const std::vector<unsigned char>& b) {
  size_t i = 2;
  for (int field = 0; field < 3; ++field) {
    for (;;) {
      while (i < b.size() && std::isspace(b[i])) ++i;
      if (i < b.size() && b[i] == '#')
        while (i < b.size() && b[i] != '\n') ++i;
      else
        break;
    }
    while (i < b.size() && std::isdigit(b[i])) ++i;
  }
  return i + 1;
}

void write_to_vector(void* context, void* data, int size) {
  auto* out = static_cast<std::vector<unsigned char>*>(context);
  out->insert(out->end(), static_cast<unsigned char*>(data), static_cast<unsigned char*>(data) + size);
}

// The file's bytes; FileError when it is missing, a folder or unreadable.
std::vector<unsigned char> read_bytes(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw FileError(path, "no such image file", true);
  if (std::filesystem::is_directory(path, ec)) throw FileError(path, "is a folder, not an image file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot be opened");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw FileError(path, "cannot read the image file");
  return bytes;
}

// Throws InputError unless the bytes are a complete JPEG, PNG or PPM/PGM of 8 bits a channel within
// the size limit; w, h, c: its header's size and channels.
void check_image_bytes(const std::string& path, const std::vector<unsigned char>& bytes, int& w, int& h, int& c) {
  if (bytes.empty()) throw InputError(path + ": the image file is empty", path);
  const Format format = sniff(bytes);
  if (format == Format::unknown)
    throw InputError(path + ": not a JPEG, PNG or binary PPM/PGM image", path);
  if (bytes.size() > size_t(1) << 31) throw InputError(path + ": the image file is larger than 2 GB", path);
  if (!stbi_info_from_memory(bytes.data(), int(bytes.size()), &w, &h, &c))
    throw InputError(path + ": unreadable image header (" + stbi_failure_reason() + ")", path);
  if (w <= 0 || h <= 0 || (long long)w * h > kMaxImagePixels)
    throw InputError(path + ": image size " + std::to_string(w) + " x " + std::to_string(h) +
                         " is beyond the limit of " + std::to_string(kMaxImagePixels) + " pixels",
                     path);
  if (stbi_is_16_bit_from_memory(bytes.data(), int(bytes.size())))
    throw InputError(path + ": 16-bit images are not supported; save it with 8 bits a channel", path);
  if (format == Format::jpeg && !jpeg_complete(bytes))
    throw InputError(path + ": the JPEG file is truncated (no end-of-image marker)", path);
  if (format == Format::pnm && bytes.size() < pnm_header_size(bytes) + size_t(w) * h * c)
    throw InputError(path + ": the PPM/PGM file is truncated (" + std::to_string(bytes.size()) + " bytes for " +
                         std::to_string(w) + " x " + std::to_string(h) + " x " + std::to_string(c) + ")",
                     path);
}

}  // namespace

Image read_image(const std::string& path) {
  const std::vector<unsigned char> bytes = read_bytes(path);
  int w = 0, h = 0, c = 0;
  check_image_bytes(path, bytes, w, h, c);
  stbi_uc* decoded = stbi_load_from_memory(bytes.data(), int(bytes.size()), &w, &h, &c, 0);
  if (!decoded) throw InputError(path + ": cannot decode the image (" + stbi_failure_reason() + ")", path);
  Image image;
  image.width = w;
  image.height = h;
  image.channels = c;
  image.pixels.assign(decoded, decoded + size_t(w) * h * c);
  stbi_image_free(decoded);
  return image;
}

void write_png(const std::string& path, const std::uint8_t* pixels, int width, int height, int channels) {
  if (width <= 0 || height <= 0 || channels < 1 || channels > 4)
    throw InputError(path + ": cannot write a " + std::to_string(width) + " x " + std::to_string(height) + " x " +
                         std::to_string(channels) + " image as PNG",
                     path);
  std::vector<unsigned char> png;
  if (!stbi_write_png_to_func(write_to_vector, &png, width, height, channels, pixels, width * channels))
    throw FileError(path, "cannot encode the PNG");
  const std::string temporary = path + ".tmp";
  {
    std::ofstream out(temporary, std::ios::binary);
    if (!out) throw FileError(path, "cannot write the file");
    out.write(reinterpret_cast<const char*>(png.data()), std::streamsize(png.size()));
    if (!out) {
      std::remove(temporary.c_str());
      throw FileError(path, "cannot write the file");
    }
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    std::remove(temporary.c_str());
    throw FileError(path, "cannot write the file");
  }
}

}  // namespace facetensor
