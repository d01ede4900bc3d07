// PLY (ASCII and binary), checked in full before OpenMesh reads it.
#include "read_common.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "facetensor/core/errors.h"

namespace facetensor::mesh_reading {
namespace {

// OpenMesh loops forever on a header without end_header (or with a line it does not expect),
// allocates whatever the counts say, and (ASCII) fills a short body with stale values. So:
// the header is parsed here, its element model checked against the file's size, and the body
// walked value by value as the header describes it.

struct PlyProp {
  std::string name, type, count_type;
  bool list = false;
};
struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProp> props;
};

// PLY's scalar types, and one binary value of each as a double.
enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

PlyType ply_type(const std::string& t) {
  if (t == "char" || t == "int8") return PlyType::Int8;
  if (t == "uchar" || t == "uint8") return PlyType::UInt8;
  if (t == "short" || t == "int16") return PlyType::Int16;
  if (t == "ushort" || t == "uint16") return PlyType::UInt16;
  if (t == "int" || t == "int32") return PlyType::Int32;
  if (t == "uint" || t == "uint32") return PlyType::UInt32;
  if (t == "float" || t == "float32") return PlyType::Float32;
  return PlyType::Float64;
}

double ply_value(PlyType type, const char* at, bool big_endian) {
  unsigned char b[8];
  const size_t n = type <= PlyType::UInt8 ? 1 : type <= PlyType::UInt16 ? 2 : type == PlyType::Float64 ? 8 : 4;
  std::memcpy(b, at, n);
  if (big_endian) std::reverse(b, b + n);  // the host is little-endian (x86, arm64)
  auto as = [&](auto v) {
    std::memcpy(&v, b, sizeof v);
    return double(v);
  };
  switch (type) {
    case PlyType::Int8: return as(int8_t());
    case PlyType::UInt8: return as(uint8_t());
    case PlyType::Int16: return as(int16_t());
    case PlyType::UInt16: return as(uint16_t());
    case PlyType::Int32: return as(int32_t());
    case PlyType::UInt32: return as(uint32_t());
    case PlyType::Float32: return as(float());
    default: return as(double());
  }
}

int64_t ply_bytes(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "double" || t == "float64") return 8;
  return 4;
}

bool is_ply_type(const std::string& t) {
  static const std::vector<std::string> types = {
      "char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8", "uint8",
      "int16", "uint16", "int32", "uint32", "float32", "float64"};
  return std::find(types.begin(), types.end(), t) != types.end();
}

bool is_integer_ply_type(const std::string& t) {
  return t != "float" && t != "double" && t != "float32" && t != "float64";
}

// The properties the checks look into: a vertex's coordinates and a face's corner indices.
bool is_ply_coordinate(const PlyElement& el, const PlyProp& pr) {
  return el.name == "vertex" && !pr.list && (pr.name == "x" || pr.name == "y" || pr.name == "z");
}

bool is_ply_face_indices(const PlyElement& el, const PlyProp& pr) {
  return el.name == "face" && pr.list && (pr.name == "vertex_indices" || pr.name == "vertex_index");
}

struct PlyHeader {
  std::vector<PlyElement> elements;
  std::string format;  // ascii, binary_little_endian or binary_big_endian
  size_t body = 0;     // the body's first byte
  int64_t lines = 0;   // lines in the header (the ASCII body's line numbers go on from there)
  bool ascii() const { return format == "ascii"; }
};

// The header's text: a 'ply' first line to an end_header line (and its newline) in the first kHead bytes.
std::string ply_header_text(const std::string& path) {
  const std::string head = head_of(path, kHead);
  if (head.rfind("ply\n", 0) != 0 && head.rfind("ply\r\n", 0) != 0)
    throw InputError(path + ": not a PLY file (it does not start with a 'ply' line)");
  size_t end = std::string::npos;
  for (size_t pos = 0; (pos = head.find("end_header", pos)) != std::string::npos; pos += 10)
    if (pos > 0 && head[pos - 1] == '\n') {
      end = head.find('\n', pos);
      break;
    }
  if (end == std::string::npos)
    throw InputError(path + ": the PLY header has no end_header line in its first " + std::to_string(kHead / 1024) +
                     " KB (truncated file, or not a PLY file)");
  std::string header = head.substr(0, end + 1);
  require_text(path, header, "PLY header");
  return header;
}

// One header line split into words, and the error that quotes it.
struct PlyHeaderLine {
  const std::string& path;
  int64_t number;
  std::string text;
  std::vector<std::string> words;
  [[noreturn]] void bad(const std::string& why) const {
    throw InputError(path + ": PLY header line " + std::to_string(number) + " '" + printable(text.substr(0, 60)) +
                     "': " + why);
  }
};

std::string parse_ply_format(const PlyHeaderLine& line) {
  const auto& w = line.words;
  double version;
  if (w.size() != 3 || !parse_number(w[2], version) || version != 1.0)
    line.bad("expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
  return w[1];
}

PlyElement parse_ply_element(const PlyHeaderLine& line, const std::vector<PlyElement>& earlier) {
  const auto& w = line.words;
  if (w.size() != 3) line.bad("expected 'element <name> <count>'");
  PlyElement el;
  el.name = printable(w[1]);  // quoted in messages
  if (!parse_count(w[2], el.count)) line.bad("the element count is not a whole number >= 0");
  if (std::any_of(earlier.begin(), earlier.end(), [&](const PlyElement& e) { return e.name == el.name; }))
    line.bad("a second element of this name");
  return el;
}

PlyProp parse_ply_property(const PlyHeaderLine& line) {
  const auto& w = line.words;
  PlyProp pr;
  if (w.size() == 3 && is_ply_type(w[1])) {
    pr.type = w[1], pr.name = printable(w[2]);
  } else if (w.size() == 5 && w[1] == "list" && is_ply_type(w[2]) && is_ply_type(w[3])) {
    pr.list = true, pr.count_type = w[2], pr.type = w[3], pr.name = printable(w[4]);
  } else {
    line.bad("expected 'property <type> <name>' or 'property list <count type> <type> <name>'");
  }
  return pr;
}

// One header line into the header: its format, an element or a property of the last element.
void add_ply_header_line(const PlyHeaderLine& line, PlyHeader& h) {
  if (line.words.empty()) line.bad("an empty line");
  const std::string& key = line.words[0];
  if (line.number == 1 || key == "comment" || key == "obj_info" || key == "end_header") return;
  if (key == "format") {
    h.format = parse_ply_format(line);
  } else if (key == "element") {
    h.elements.push_back(parse_ply_element(line, h.elements));
  } else if (key == "property") {
    if (h.elements.empty()) line.bad("a property before any element");
    h.elements.back().props.push_back(parse_ply_property(line));
  } else {
    line.bad("not a PLY header line (format, element, property, comment, obj_info, end_header)");
  }
}

// The header: only PLY's own lines (OpenMesh's parser can loop forever on one it does not
// expect), and a format this reader knows.
PlyHeader parse_ply_header(const std::string& path) {
  const std::string text = ply_header_text(path);
  PlyHeader h;
  h.body = text.size();
  std::istringstream lines(text);
  for (std::string s; std::getline(lines, s);) {
    if (!s.empty() && s.back() == '\r') s.pop_back();
    PlyHeaderLine line{path, ++h.lines, s, {}};
    std::istringstream f(line.text);
    for (std::string x; f >> x;) line.words.push_back(x);
    add_ply_header_line(line, h);
  }
  if (!h.ascii() && h.format != "binary_little_endian" && h.format != "binary_big_endian")
    throw InputError(path + ": the PLY header's format is '" + printable(h.format) +
                     "' (readable: ascii, binary_little_endian, binary_big_endian)");
  return h;
}

// An element's properties: a count needs some (an element without properties takes no bytes, so
// no file size bounds its count), a vertex needs x, y and z, list lengths and face indices are integers.
void check_ply_properties(const std::string& path, const PlyElement& el) {
  if (el.count > 0 && el.props.empty())
    throw InputError(path + ": the PLY header says " + std::to_string(el.count) + " " + el.name +
                     " elements but gives them no properties");
  if (el.name == "vertex" && el.count > 0)
    for (const char* axis : {"x", "y", "z"})
      if (std::none_of(el.props.begin(), el.props.end(), [&](const PlyProp& pr) { return !pr.list && pr.name == axis; }))
        throw InputError(path + ": the PLY vertex element has no '" + axis + "' property");
  for (const auto& pr : el.props)
    if (pr.list && (!is_integer_ply_type(pr.count_type) ||
                    (is_ply_face_indices(el, pr) && !is_integer_ply_type(pr.type))))
      throw InputError(path + ": the PLY property list '" + pr.name + "' of " + el.name +
                       " has a count or index type that is not an integer");
}

// The fewest bytes one element takes in the body: a character per value in ASCII, every value
// (or list length) in binary.
int64_t least_ply_element_bytes(const PlyElement& el, bool ascii) {
  int64_t per = 0;
  for (const auto& pr : el.props) per += ascii ? 1 : ply_bytes(pr.list ? pr.count_type : pr.type);
  return per;
}

// The element model against the file: every element's properties, and counts that the bytes
// after the header can hold (so nothing is sized from a count the file cannot back).
Expected check_ply_elements(const std::string& path, const PlyHeader& h, uintmax_t size) {
  const int64_t body = int64_t(size) - int64_t(h.body);
  int64_t least = 0;
  Expected ex;
  for (const auto& el : h.elements) {
    check_ply_properties(path, el);
    const int64_t per = least_ply_element_bytes(el, h.ascii());
    if (el.count > 0 && per > 0 && el.count > (body - least) / per)
      throw InputError(path + ": the PLY header says " + std::to_string(el.count) + " " + printable(el.name) +
                       " elements, more than the " + std::to_string(body) +
                       " bytes after the header can hold (truncated file, or wrong counts in the header)");
    least += el.count * per;
    if (el.name == "vertex") ex.vertices = el.count;
    if (el.name == "face") ex.faces = el.count;
  }
  return ex;
}

// How the binary walk reads one property: its value (or a list's length), then a list's items.
struct BinaryPlyProperty {
  PlyType type, item_type;
  int64_t bytes, item_bytes;
  bool list, coordinate, indices;
  const PlyProp* prop;
};

std::vector<BinaryPlyProperty> binary_ply_layout(const PlyElement& el) {
  std::vector<BinaryPlyProperty> layout;
  for (const auto& pr : el.props)
    layout.push_back({ply_type(pr.list ? pr.count_type : pr.type), ply_type(pr.type),
                      ply_bytes(pr.list ? pr.count_type : pr.type), pr.list ? ply_bytes(pr.type) : 0, pr.list,
                      is_ply_coordinate(el, pr), is_ply_face_indices(el, pr), &pr});
  return layout;
}

// Binary PLY: every list's length against the bytes left, every coordinate finite and every
// face index in range, before OpenMesh sizes anything from them.
void check_binary_ply_body(const std::string& path, const std::string& data, const PlyHeader& h, const Expected& ex) {
  const bool big_endian = h.format == "binary_big_endian";
  const char* q = data.data() + h.body;
  const char* const e = data.data() + data.size();
  for (const auto& el : h.elements) {
    const std::vector<BinaryPlyProperty> layout = binary_ply_layout(el);
    for (int64_t i = 0; i < el.count; ++i)
      for (const BinaryPlyProperty& st : layout) {
        if (e - q < st.bytes)
          throw InputError(path + ": the file ends in " + el.name + " " + std::to_string(i) + " of the " +
                           std::to_string(el.count) + " its header says (truncated file, or wrong counts)");
        const double v = ply_value(st.type, q, big_endian);
        q += st.bytes;
        if (st.coordinate && !std::isfinite(v))
          throw InputError(path + ": vertex " + std::to_string(i) + " has a non-finite coordinate");
        if (!st.list) continue;
        if (v < 0 || v > double(e - q) / double(st.item_bytes))
          throw InputError(path + ": " + el.name + " " + std::to_string(i) + " has a list '" + st.prop->name +
                           "' of " + std::to_string(int64_t(v)) + " values, more than the " +
                           std::to_string(e - q) + " bytes left in the file hold (truncated file?)");
        const int64_t k = int64_t(v);
        if (st.indices)
          for (int64_t j = 0; j < k; ++j) {
            const double index = ply_value(st.item_type, q + j * st.item_bytes, big_endian);
            if (index < 0 || index >= double(ex.vertices))
              throw InputError(path + ": face " + std::to_string(i) + " refers to vertex " +
                               std::to_string(int64_t(index)) + " but the file has " + std::to_string(ex.vertices) +
                               " vertices (0 to " + std::to_string(ex.vertices - 1) + ")");
          }
        q += k * st.item_bytes;
      }
  }
  if (q != e)
    throw InputError(path + ": " + std::to_string(e - q) +
                     " bytes after the elements the header declares (wrong counts in the header?)");
}

// The ASCII body's values one by one, each a number, with the line it is on for messages.
struct AsciiPlyValues {
  const std::string& path;
  Tokens tokens;
  std::string tok;  // the last value read, as written
  std::string shown() const { return printable(tok.substr(0, 40)); }
  std::string at_line() const { return path + ": line " + std::to_string(tokens.line) + ": "; }
  // The next value: `what` of element i of el.
  double next(const PlyElement& el, int64_t i, const char* what) {
    if (!tokens.next(tok))
      throw InputError(path + ": the file ends in " + el.name + " " + std::to_string(i) + " of the " +
                       std::to_string(el.count) + " its header says (truncated file, or wrong counts)");
    double v;
    if (!parse_number(tok, v))
      throw InputError(at_line() + "'" + shown() + "' is not a number (" + what + " of " + el.name + " " +
                       std::to_string(i) + ")");
    return v;
  }
};

// One property of element i of el: a finite coordinate, or a whole list length and its values (face
// indices in range).
void check_ascii_ply_property(AsciiPlyValues& values, const PlyElement& el, int64_t i, const PlyProp& pr,
                              const Expected& ex) {
  if (!pr.list) {
    const double v = values.next(el, i, pr.name.c_str());
    if (is_ply_coordinate(el, pr) && !std::isfinite(v))
      throw InputError(values.at_line() + "vertex " + std::to_string(i) + " has a non-finite coordinate '" +
                       values.shown() + "'");
    return;
  }
  const double k = values.next(el, i, "list length");
  if (k < 0 || k != std::floor(k) || k > 1e6)
    throw InputError(values.at_line() + el.name + " " + std::to_string(i) + " has a list of length '" +
                     values.shown() + "'");
  const bool indices = is_ply_face_indices(el, pr);
  for (int64_t j = 0; j < int64_t(k); ++j) {
    const double v = values.next(el, i, pr.name.c_str());
    if (indices && ex.vertices >= 0 && (v < 0 || v >= double(ex.vertices) || v != std::floor(v)))
      throw InputError(values.at_line() + "face " + std::to_string(i) + " refers to vertex " + values.shown() +
                       " but the file has " + std::to_string(ex.vertices) + " vertices (0 to " +
                       std::to_string(ex.vertices - 1) + ")");
  }
}

// ASCII PLY: the body token by token, as the header describes it: every coordinate finite,
// every list length whole, every face index in range, and nothing after the last element.
void check_ascii_ply_body(const std::string& path, const std::string& text, const PlyHeader& h, const Expected& ex) {
  AsciiPlyValues values{path, Tokens{text.data() + h.body, text.data() + text.size(), h.lines + 1}, {}};
  for (const auto& el : h.elements)
    for (int64_t i = 0; i < el.count; ++i)
      for (const auto& pr : el.props) check_ascii_ply_property(values, el, i, pr, ex);
  std::string tok;
  if (values.tokens.next(tok))
    throw InputError(values.at_line() + "more data after the elements the header declares (wrong counts in the header?)");
}

Expected check_ply(const std::string& path, uintmax_t size) {
  const PlyHeader header = parse_ply_header(path);
  const Expected ex = check_ply_elements(path, header, size);
  const std::string data = read_all(path);
  if (header.ascii())
    check_ascii_ply_body(path, data, header, ex);
  else
    check_binary_ply_body(path, data, header, ex);
  return ex;
}

}  // namespace

MeshArrays read_ply(const std::string& path, uintmax_t size) { return read_with_openmesh(path, ".ply", check_ply(path, size)); }

}  // namespace facetensor::mesh_reading
