#pragma once
// Error types of the core. The Python bindings translate them into facetensor.errors:
//   InputError -> InputError (a ValueError), FileError -> FileError (an OSError), or
//   MissingFileError (a FileNotFoundError) when missing; `.path` carries `path`.
#include <stdexcept>
#include <string>

namespace facetensor {

// Bad arguments or data: wrong shapes, NaN, too few samples, malformed file content.
struct InputError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
  InputError(const std::string& what, const std::string& path) : std::invalid_argument(what), path(path) {}
  std::string path;  // the file whose content is at fault; empty when the problem is not a file's
};

// A file that cannot be opened, read or written.
struct FileError : std::runtime_error {
  FileError(const std::string& path, const std::string& what, bool missing = false)
      : std::runtime_error(path + ": " + what), path(path), missing(missing) {}
  std::string path;
  bool missing;
};

// Bytes outside printable ASCII, escaped (\xNN), so that a message quoting a file's content is
// valid UTF-8 for Python.
inline std::string printable(const std::string& s) {
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned char c : s) {
    if (c >= 0x20 && c < 0x7f) out += char(c);
    else if (c == '\t') out += ' ';
    else out += std::string("\\x") + hex[c >> 4] + hex[c & 15];
  }
  return out;
}

}  // namespace facetensor
