#include "facetensor/io/read_mesh.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>
#include <string_view>

#include "facetensor/core/errors.h"
#include "facetensor/io/read_vrml.h"

namespace facetensor {
namespace {

using namespace OpenMesh;

// Collects exactly what the file says, in file order: no halfedge structure,
// so non-manifold faces neither fail nor duplicate vertices.
class ArrayImporter final : public IO::BaseImporter {
 public:
  std::vector<double> points;
  std::vector<int32_t> face_indices;
  std::vector<int32_t> face_offsets{0};
  std::vector<float> uvs;            // per corner, filled once the first face has UVs
  int64_t faces_with_uv = 0;
  std::string problem;               // first structural problem met

  VertexHandle add_vertex(const Vec3f& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex(const Vec3d& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex() override { return push(0, 0, 0); }
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }

  FaceHandle add_face(const VHandles& idx) override {
    const int64_t nv = int64_t(points.size() / 3);
    for (auto vh : idx)
      if (vh.idx() < 0 || vh.idx() >= nv) {
        note("face " + std::to_string(face_offsets.size()) + " refers to vertex " +
             std::to_string(vh.idx()) + " but the file has " + std::to_string(nv) +
             " vertices before it");
        return FaceHandle();
      }
    if (idx.size() < 3) {
      note("face " + std::to_string(face_offsets.size()) + " has fewer than 3 corners");
      return FaceHandle();
    }
    for (auto vh : idx) face_indices.push_back(vh.idx());
    face_offsets.push_back(int32_t(face_indices.size()));
    if (!uvs.empty()) uvs.resize(face_indices.size() * 2, 0.f);
    return FaceHandle(int(face_offsets.size()) - 2);
  }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }

  void add_face_texcoords(FaceHandle fh, VertexHandle, const std::vector<Vec2f>& tc) override {
    set_corner_uvs(fh, tc.size(), [&](size_t i, int c) { return tc[i][c]; });
  }
  void add_face_texcoords(FaceHandle fh, VertexHandle, const std::vector<Vec3f>& tc) override {
    set_corner_uvs(fh, tc.size(), [&](size_t i, int c) { return tc[i][c]; });
  }

  // Per-vertex data the arrays do not carry (yet): accepted and dropped.
  void set_face_texindex(FaceHandle, int) override {}
  void set_point(VertexHandle vh, const Vec3f& p) override {
    if (vh.idx() >= 0 && size_t(vh.idx()) * 3 < points.size())
      for (int c = 0; c < 3; ++c) points[size_t(vh.idx()) * 3 + c] = p[c];
  }
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_normal(VertexHandle, const Vec3f&) override {}
  void set_normal(VertexHandle, const Vec3d&) override {}
  void set_color(VertexHandle, const Vec3uc&) override {}
  void set_color(VertexHandle, const Vec4uc&) override {}
  void set_color(VertexHandle, const Vec3f&) override {}
  void set_color(VertexHandle, const Vec4f&) override {}
  void set_texcoord(VertexHandle, const Vec2f&) override {}
  void set_status(VertexHandle, const Attributes::StatusInfo&) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const Vec2f&) override {}
  void set_texcoord(VertexHandle, const Vec3f&) override {}
  void set_texcoord(HalfedgeHandle, const Vec3f&) override {}
  void set_status(HalfedgeHandle, const Attributes::StatusInfo&) override {}
  void set_color(EdgeHandle, const Vec3uc&) override {}
  void set_color(EdgeHandle, const Vec4uc&) override {}
  void set_color(EdgeHandle, const Vec3f&) override {}
  void set_color(EdgeHandle, const Vec4f&) override {}
  void set_status(EdgeHandle, const Attributes::StatusInfo&) override {}
  void set_normal(FaceHandle, const Vec3f&) override {}
  void set_normal(FaceHandle, const Vec3d&) override {}
  void set_color(FaceHandle, const Vec3uc&) override {}
  void set_color(FaceHandle, const Vec4uc&) override {}
  void set_color(FaceHandle, const Vec3f&) override {}
  void set_color(FaceHandle, const Vec4f&) override {}
  void set_status(FaceHandle, const Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}

  void reserve(unsigned int nv, unsigned int, unsigned int nf) override {
    points.reserve(size_t(nv) * 3);
    face_offsets.reserve(size_t(nf) + 1);
  }
  size_t n_vertices() const override { return points.size() / 3; }
  size_t n_faces() const override { return face_offsets.size() - 1; }
  size_t n_edges() const override { return 0; }

 private:
  VertexHandle push(double x, double y, double z) {
    points.insert(points.end(), {x, y, z});
    return VertexHandle(int(points.size() / 3) - 1);
  }
  void note(const std::string& s) {
    if (problem.empty()) problem = s;
  }
  template <typename Get>
  void set_corner_uvs(FaceHandle fh, size_t count, Get get) {
    if (!fh.is_valid() || count == 0) return;
    const int32_t begin = face_offsets[size_t(fh.idx())], end = face_offsets[size_t(fh.idx()) + 1];
    if (count != size_t(end - begin)) {
      note("face " + std::to_string(fh.idx() + 1) + " has " + std::to_string(end - begin) +
           " corners but " + std::to_string(count) + " texture coordinates");
      return;
    }
    if (uvs.empty()) uvs.assign(face_indices.size() * 2, 0.f);
    for (size_t i = 0; i < count; ++i)
      for (int c = 0; c < 2; ++c) uvs[(size_t(begin) + i) * 2 + c] = get(i, c);
    ++faces_with_uv;
  }
};

// OpenMesh reports problems on its omerr() stream; collect them for the error message. The
// stream is redirected once and for good (OpenMesh's connect() leaks a holder every time, and
// nothing else in the process uses its streams); reads take turns on it.
class CaptureOpenMeshErrors {
 public:
  CaptureOpenMeshErrors() : lock_(mutex()) {
    static const bool redirected = [] {
      omerr().disconnect(std::cerr);
      omerr().connect(log());
      omlog().disable();
      return true;
    }();
    (void)redirected;
    log().str("");
  }
  std::string text() const {
    std::string s = log().str();
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
  }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static std::ostringstream& log() {
    static std::ostringstream s;
    return s;
  }
  std::lock_guard<std::mutex> lock_;
};

std::string head_of(const std::string& path, size_t n) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot be opened");
  std::string s(n, '\0');
  in.read(s.data(), std::streamsize(n));
  s.resize(size_t(in.gcount()));
  return s;
}

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot be opened");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

constexpr size_t kHead = 1 << 16;

// A text format must not hold NUL bytes; checking the start keeps a file of
// zeros (a sparse or never-written file) from being scanned to its end.
void require_text(const std::string& path, const std::string& head, const char* format) {
  const size_t nul = head.find('\0');
  if (nul == std::string::npos) return;
  if (head.find_first_not_of('\0') == std::string::npos)
    throw InputError(path + ": the file starts with " + std::to_string(head.size()) +
                     " zero bytes, not " + format + " data (a sparse or unwritten file?)");
  throw InputError(path + ": binary data (a NUL byte at byte " + std::to_string(nul) + ") in what should be a text " +
                   format + " file, so no vertices can be read");
}

// What the checks before OpenMesh learn from the header: -1 where unknown.
struct Expected {
  int64_t vertices = -1, faces = -1;
};

bool parse_count(const std::string& tok, int64_t& out) {
  if (tok.empty() || tok.size() > 18 || tok.find_first_not_of("0123456789") != std::string::npos) return false;
  out = std::stoll(tok);
  return true;
}

// A cursor over whitespace-separated tokens, counting lines.
struct Tokens {
  const char* p;
  const char* e;
  int64_t line = 1;
  bool next(std::string& tok) {
    while (p < e && std::isspace(static_cast<unsigned char>(*p))) {
      if (*p == '\n') ++line;
      ++p;
    }
    if (p >= e) return false;
    const char* b = p;
    while (p < e && !std::isspace(static_cast<unsigned char>(*p))) ++p;
    tok.assign(b, p);
    return true;
  }
};

bool parse_number(const std::string& tok, double& out) {
  if (tok.empty()) return false;
  char* end = nullptr;
  out = std::strtod(tok.c_str(), &end);
  return end == tok.c_str() + tok.size();
}

// --- PLY, checked in full before OpenMesh reads it ---------------------------------------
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
    if (line.words.empty()) line.bad("an empty line");
    const std::string& key = line.words[0];
    if (line.number == 1 || key == "comment" || key == "obj_info" || key == "end_header") continue;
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

// ASCII PLY: the body token by token, as the header describes it: every coordinate finite,
// every list length whole, every face index in range, and nothing after the last element.
void check_ascii_ply_body(const std::string& path, const std::string& text, const PlyHeader& h, const Expected& ex) {
  AsciiPlyValues values{path, Tokens{text.data() + h.body, text.data() + text.size(), h.lines + 1}, {}};
  for (const auto& el : h.elements)
    for (int64_t i = 0; i < el.count; ++i)
      for (const auto& pr : el.props) {
        if (!pr.list) {
          const double v = values.next(el, i, pr.name.c_str());
          if (is_ply_coordinate(el, pr) && !std::isfinite(v))
            throw InputError(values.at_line() + "vertex " + std::to_string(i) + " has a non-finite coordinate '" +
                             values.shown() + "'");
          continue;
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

// --- OBJ and OFF, read here rather than by OpenMesh -------------------------------------
// OpenMesh's OBJ reader asserts on a corner without a vertex ("f /1"), skips lines it cannot
// parse (shifting every later index) and opens whatever file an mtllib line names; its OFF
// reader takes counts on the keyword line for vertices (uninitialised when the file ends
// there) and believes a binary OFF's counts. Coordinates are parsed as floats, as OpenMesh
// parsed them, so the vertices read are the same; std::from_chars ignores the C locale.

// The whole of [b, e) as one float (a leading '+' allowed, as streams allow it).
bool to_float(const char* b, const char* e, float& out) {
  if (e - b > 1 && *b == '+' && b[1] != '-') ++b;
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e && b < e;
}

// The whole of [b, e) as one integer.
bool to_int(const char* b, const char* e, int64_t& out) {
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e && b < e;
}

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// The whitespace-separated fields of one line [p, e).
struct LineFields {
  const char* p;
  const char* e;
  bool next(const char*& b, const char*& f) {
    while (p < e && is_blank(*p)) ++p;
    if (p >= e) return false;
    b = p;
    while (p < e && !is_blank(*p)) ++p;
    f = p;
    return true;
  }
};

constexpr int64_t kMaxIndex = std::numeric_limits<int32_t>::max();

MeshArrays read_obj(const std::string& path, const std::string& text) {
  std::vector<double> points;
  std::vector<float> texcoords;      // 2 per vt line
  std::vector<int32_t> indices, offsets{0};
  std::vector<int64_t> corner_texcoord;  // vt of every corner of the faces that have them
  int64_t faces_with_texcoords = 0, lineno = 0;
  // Positive references may point forward (OpenMesh read all vertices first): the largest is
  // checked once the file is read.
  struct Reference { int64_t index = 0, line = 0, face = 0; } last_vertex, last_texcoord;
  const char* p = text.data();
  const char* const end = p + text.size();
  std::vector<int64_t> face, face_texcoords;
  while (p < end) {
    const char* nl = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
    const char* line_end = nl ? nl : end;
    const char* line_begin = p;
    p = nl ? nl + 1 : end;
    ++lineno;
    LineFields f{line_begin, line_end};
    const char *b, *e;
    if (!f.next(b, e) || *b == '#') continue;
    const std::string_view key(b, size_t(e - b));
    auto fail = [&](const std::string& why) {
      throw InputError(path + ": line " + std::to_string(lineno) + " " + why + ": '" +
                       printable(std::string(line_begin, std::min(line_end, line_begin + 80))) + "'");
    };
    if (key == "v") {
      float x[3];
      for (float& c : x)
        if (!f.next(b, e) || !to_float(b, e, c) || !std::isfinite(c)) fail("is not a vertex of three finite numbers");
      if (int64_t(points.size() / 3) >= kMaxIndex) fail("is one vertex more than can be indexed");
      points.insert(points.end(), {double(x[0]), double(x[1]), double(x[2])});
    } else if (key == "vt") {
      float uv[2];
      for (float& c : uv)
        if (!f.next(b, e) || !to_float(b, e, c)) fail("is not a texture coordinate (two or three numbers)");
      texcoords.insert(texcoords.end(), {uv[0], uv[1]});
    } else if (key == "f") {
      face.clear();
      face_texcoords.clear();
      const int64_t n_points = int64_t(points.size() / 3), n_texcoords = int64_t(texcoords.size() / 2);
      const int64_t face_number = int64_t(offsets.size()) - 1;
      // A corner is v, v/vt, v//vn or v/vt/vn, numbered from 1, or from the end when negative.
      auto resolve = [&](const char* rb, const char* re, int64_t count, Reference& last, const char* what) {
        int64_t i = 0;
        if (!to_int(rb, re, i) || i > kMaxIndex || i < -kMaxIndex)
          fail("has a corner that is not a " + std::string(what) + " number (from 1, or negative from the end)");
        if (i == 0) fail("refers to " + std::string(what) + " 0 (OBJ numbers them from 1)");
        if (i < 0) {
          if (-i > count)
            fail("refers to " + std::string(what) + " " + std::to_string(i) + " but only " + std::to_string(count) +
                 " come before it");
          return count + i;
        }
        if (i > last.index) last = {i, lineno, face_number};
        return i - 1;
      };
      while (f.next(b, e)) {
        const char* s1 = std::find(b, e, '/');
        face.push_back(resolve(b, s1, n_points, last_vertex, "vertex"));
        if (s1 == e) continue;
        const char* s2 = std::find(s1 + 1, e, '/');
        if (s2 > s1 + 1) face_texcoords.push_back(resolve(s1 + 1, s2, n_texcoords, last_texcoord, "texture coordinate"));
        int64_t normal;
        if (s2 != e && s2 + 1 != e && !to_int(s2 + 1, e, normal))  // the normal is not read, but must be a number
          fail("has a corner that is not v, v/vt, v//vn or v/vt/vn");
      }
      // A repeated vertex is read as the file says, as in PLY and OFF: the import and the
      // registration clean such faces away (preprocess/clean_mesh.h) rather than refuse a scan.
      if (face.size() < 3) fail("is not a face of 3 or more vertices");
      if (!face_texcoords.empty() && face_texcoords.size() != face.size())
        fail("gives texture coordinates for some of the face's corners only");
      if (int64_t(indices.size() + face.size()) >= kMaxIndex) fail("is one face corner more than can be indexed");
      for (int64_t v : face) indices.push_back(int32_t(v));
      offsets.push_back(int32_t(indices.size()));
      if (!face_texcoords.empty()) {
        corner_texcoord.insert(corner_texcoord.end(), face_texcoords.begin(), face_texcoords.end());
        ++faces_with_texcoords;
      }
    }
    // Everything else (vn, g, o, s, usemtl, mtllib, l, p, ...) carries nothing the arrays hold.
  }
  const int64_t n_points = int64_t(points.size() / 3), n_texcoords = int64_t(texcoords.size() / 2);
  if (last_vertex.index > n_points)
    throw InputError(path + ": line " + std::to_string(last_vertex.line) + ": face " + std::to_string(last_vertex.face) +
                     " refers to vertex " + std::to_string(last_vertex.index) + " but the file has " +
                     std::to_string(n_points) + " vertices");
  if (last_texcoord.index > n_texcoords)
    throw InputError(path + ": line " + std::to_string(last_texcoord.line) + ": face " +
                     std::to_string(last_texcoord.face) + " refers to texture coordinate " +
                     std::to_string(last_texcoord.index) + " but the file has " + std::to_string(n_texcoords));
  if (points.empty()) throw InputError(path + ": the file has no vertices");
  MeshArrays mesh;
  mesh.V = Eigen::Map<const RowMatrixXd>(points.data(), Eigen::Index(n_points), 3);
  mesh.face_indices = std::move(indices);
  mesh.face_offsets = std::move(offsets);
  if (faces_with_texcoords == mesh.n_faces() && mesh.n_faces() > 0) {
    mesh.uvs.reserve(corner_texcoord.size() * 2);
    for (int64_t t : corner_texcoord) mesh.uvs.insert(mesh.uvs.end(), {texcoords[2 * t], texcoords[2 * t + 1]});
  }
  return mesh;
}

// OFF's keyword: [ST][C][N]OFF, the parts saying what follows a vertex's coordinates.
struct OffLayout {
  bool texture = false, colour = false, normal = false;
};

OffLayout off_layout(const std::string& path, const std::string& keyword) {
  OffLayout l;
  std::string_view k(keyword);
  auto take = [&](std::string_view part) {
    if (k.substr(0, part.size()) != part) return false;
    k.remove_prefix(part.size());
    return true;
  };
  l.texture = take("ST");
  l.colour = take("C");
  l.normal = take("N");
  if (k != "OFF")
    throw InputError(path + ": the OFF keyword '" + printable(keyword.substr(0, 20)) +
                     "' is not [ST][C][N]OFF (4OFF and nOFF, other dimensions than 3, are not read)");
  return l;
}

// Binary OFF as OpenMesh laid it out: little-endian int32 counts, then per vertex float32
// x y z [normal] [r g b as int32] [s t], then per face an int32 count and that many indices.
MeshArrays read_binary_off(const std::string& path, const std::string& data, size_t body, const OffLayout& l) {
  const char* q = data.data() + body;
  const char* const e = data.data() + data.size();
  auto u32 = [&](const char* at) {
    uint32_t v;
    std::memcpy(&v, at, 4);
    return v;
  };
  if (e - q < 12) throw InputError(path + ": the binary OFF file ends before its counts");
  const uint64_t nv = u32(q), nf = u32(q + 4);
  q += 12;
  const uint64_t per_vertex = 12 + (l.normal ? 12 : 0) + (l.colour ? 12 : 0) + (l.texture ? 8 : 0);
  if (nv * per_vertex + nf * 16 > uint64_t(e - q) || nv > uint64_t(kMaxIndex))
    throw InputError(path + ": the binary OFF header says " + std::to_string(nv) + " vertices and " +
                     std::to_string(nf) + " faces, more than the file's " + std::to_string(data.size()) +
                     " bytes can hold (truncated file, or wrong counts)");
  if (nv == 0) throw InputError(path + ": the file has no vertices");
  MeshArrays mesh;
  mesh.V.resize(Eigen::Index(nv), 3);
  for (uint64_t i = 0; i < nv; ++i, q += per_vertex)
    for (int c = 0; c < 3; ++c) {
      float x;
      std::memcpy(&x, q + 4 * c, 4);
      if (!std::isfinite(x))
        throw InputError(path + ": vertex " + std::to_string(i) + " has a non-finite coordinate");
      mesh.V(Eigen::Index(i), c) = x;
    }
  mesh.face_offsets.reserve(nf + 1);
  mesh.face_offsets.push_back(0);
  for (uint64_t i = 0; i < nf; ++i) {
    const uint64_t k = e - q >= 4 ? u32(q) : 0;
    if (e - q < 4 || k < 3 || k * 4 > uint64_t(e - q - 4) ||
        mesh.face_indices.size() + k >= uint64_t(kMaxIndex))
      throw InputError(path + ": binary face " + std::to_string(i) + " of " + std::to_string(nf) +
                       (e - q < 4 ? ": the file ends before it (truncated file, or wrong counts)"
                                  : " has " + std::to_string(k) + " corners (at least 3, and no more than the " +
                                        std::to_string((e - q - 4) / 4) + " indices the rest of the file holds)"));
    q += 4;
    for (uint64_t j = 0; j < k; ++j, q += 4) {
      const uint32_t v = u32(q);
      if (v >= nv)
        throw InputError(path + ": binary face " + std::to_string(i) + " refers to vertex " + std::to_string(v) +
                         " but the file has " + std::to_string(nv) + " vertices (0 to " + std::to_string(nv - 1) + ")");
      mesh.face_indices.push_back(int32_t(v));
    }
    mesh.face_offsets.push_back(int32_t(mesh.face_indices.size()));
  }
  if (q != e)
    throw InputError(path + ": " + std::to_string(e - q) + " bytes after the " + std::to_string(nv) + " vertices and " +
                     std::to_string(nf) + " faces the binary OFF header says (wrong counts?)");
  return mesh;
}

MeshArrays read_off(const std::string& path, uintmax_t size) {
  const std::string head = head_of(path, kHead);
  Tokens h{head.data(), head.data() + head.size()};
  std::string keyword;
  if (!h.next(keyword) || keyword.size() < 3 || keyword.compare(keyword.size() - 3, 3, "OFF") != 0) {
    require_text(path, head, "OFF");
    throw InputError(path + ": not an OFF file (it does not start with OFF)");
  }
  const OffLayout layout = off_layout(path, keyword);
  const size_t eol = head.find('\n');
  std::string second;
  Tokens first_line{h.p, head.data() + std::min(eol, head.size())};
  if (first_line.next(second) && second == "BINARY") {
    if (eol == std::string::npos) throw InputError(path + ": the binary OFF file ends after its first line");
    return read_binary_off(path, read_all(path), eol + 1, layout);
  }
  require_text(path, head, "OFF");

  const std::string text = read_all(path);
  const char* p = text.data();
  const char* const end = p + text.size();
  const char* line_begin = p;
  const char* line_end = p;
  int64_t lineno = 0;
  // The next line with fields, '#' starting a comment.
  std::vector<std::pair<const char*, const char*>> fields;
  auto next_line = [&]() {
    while (p < end) {
      const char* nl = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
      line_begin = p;
      line_end = nl ? nl : end;
      p = nl ? nl + 1 : end;
      ++lineno;
      const char* hash = std::find(line_begin, line_end, '#');
      LineFields f{line_begin, hash};
      fields.clear();
      for (const char *b, *e; f.next(b, e);) fields.emplace_back(b, e);
      if (!fields.empty()) return true;
    }
    fields.clear();
    return false;
  };
  auto quote = [&] { return "'" + printable(std::string(line_begin, std::min(line_end, line_begin + 60))) + "'"; };
  auto field = [&](size_t i) { return std::string(fields[i].first, fields[i].second); };
  if (!next_line() || field(0) != keyword) throw InputError(path + ": not an OFF file (it does not start with OFF)");
  fields.erase(fields.begin());  // the counts may follow the keyword on its line
  if (fields.empty() && !next_line()) throw InputError(path + ": the OFF file ends before its counts");
  int64_t nv, nf;
  if (fields.size() < 2 || !parse_count(field(0), nv) || !parse_count(field(1), nf))
    throw InputError(path + ": line " + std::to_string(lineno) + ": the OFF counts " + quote() +
                     " are not whole numbers >= 0 (vertices faces edges)");
  // Every vertex takes at least "x y z\n", every face "3 a b c\n": counts the bytes cannot hold
  // are refused before anything is allocated.
  const size_t per_vertex = 3 + (layout.normal ? 3 : 0) + (layout.texture ? 2 : 0);
  if (nv > int64_t(size) || nf > int64_t(size) || nv * int64_t(2 * per_vertex) + nf * 8 > int64_t(size) ||
      nv > kMaxIndex)
    throw InputError(path + ": the OFF header says " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                     " faces, more than the file's " + std::to_string(size) + " bytes can hold (wrong counts?)");
  MeshArrays mesh;
  mesh.V.resize(Eigen::Index(nv), 3);
  for (int64_t i = 0; i < nv; ++i) {
    if (!next_line())
      throw InputError(path + ": the file ends after " + std::to_string(i) + " of the " + std::to_string(nv) +
                       " vertices its header says (truncated file, or wrong counts)");
    float x[3];
    if (fields.size() < per_vertex)
      throw InputError(path + ": line " + std::to_string(lineno) + ": vertex " + std::to_string(i) +
                       " is not three numbers: " + quote());
    for (int c = 0; c < 3; ++c) {
      if (!to_float(fields[size_t(c)].first, fields[size_t(c)].second, x[c]))
        throw InputError(path + ": line " + std::to_string(lineno) + ": vertex " + std::to_string(i) +
                         " is not three numbers: " + quote());
      if (!std::isfinite(x[c]))
        throw InputError(path + ": line " + std::to_string(lineno) + ": vertex " + std::to_string(i) +
                         " has a non-finite coordinate: " + quote());
      mesh.V(i, c) = x[c];
    }
  }
  mesh.face_offsets.reserve(size_t(nf) + 1);
  mesh.face_offsets.push_back(0);
  for (int64_t i = 0; i < nf; ++i) {
    if (!next_line())
      throw InputError(path + ": the file ends after " + std::to_string(i) + " of the " + std::to_string(nf) +
                       " faces its header says (truncated file, or wrong counts)");
    int64_t k;
    if (!parse_count(field(0), k) || k < 3 || int64_t(fields.size()) < k + 1)
      throw InputError(path + ": line " + std::to_string(lineno) + ": face " + std::to_string(i) +
                       " is not a corner count >= 3 and that many vertex indices: " + quote());
    for (int64_t j = 1; j <= k; ++j) {  // what follows the indices is the face's colour, not read
      int64_t v;
      if (!parse_count(field(size_t(j)), v) || v >= nv)
        throw InputError(path + ": line " + std::to_string(lineno) + ": face " + std::to_string(i) +
                         " refers to vertex '" + printable(field(size_t(j)).substr(0, 20)) + "' but the file has " +
                         std::to_string(nv) + " vertices (0 to " + std::to_string(nv - 1) + ")");
      mesh.face_indices.push_back(int32_t(v));
    }
    if (int64_t(mesh.face_indices.size()) >= kMaxIndex)
      throw InputError(path + ": line " + std::to_string(lineno) + ": more face corners than can be indexed");
    mesh.face_offsets.push_back(int32_t(mesh.face_indices.size()));
  }
  if (next_line())
    throw InputError(path + ": line " + std::to_string(lineno) + ": more lines than the " + std::to_string(nv) +
                     " vertices and " + std::to_string(nf) + " faces the header says (wrong counts?)");
  if (nv == 0) throw InputError(path + ": the file has no vertices");
  return mesh;
}

// STL: binary when the size is exactly 84 + 50 x the header's triangle count,
// ASCII when it starts with 'solid'. OpenMesh drops a triangle whose corners
// coincide or are NaN and reads a truncated ASCII file as far as it goes.
Expected check_stl(const std::string& path, uintmax_t size) {
  const std::string head = head_of(path, kHead);
  Expected ex;
  if (size >= 84) {
    uint32_t n = 0;
    std::memcpy(&n, head.data() + 80, 4);
    if (uintmax_t(84) + uintmax_t(50) * n == size) {
      std::ifstream in(path, std::ios::binary);
      in.seekg(84);
      char tri[50];
      for (uint32_t i = 0; i < n; ++i) {
        if (!in.read(tri, 50)) throw FileError(path, "cannot be read");
        for (int c = 3; c < 12; ++c) {
          float v;
          std::memcpy(&v, tri + 4 * c, 4);
          if (!std::isfinite(v))
            throw InputError(path + ": triangle " + std::to_string(i) + " has a non-finite coordinate");
        }
      }
      ex.faces = n;
      return ex;
    }
  }
  size_t start = head.find_first_not_of(" \t\r\n");
  if (start == std::string::npos || head.compare(start, 5, "solid") != 0) {
    if (head.find_first_not_of('\0') == std::string::npos) require_text(path, head, "STL");  // all zeros
    std::string why = "neither ASCII (it does not start with 'solid') nor binary (";
    if (size < 84) why += "shorter than the 84-byte header)";
    else {
      uint32_t n = 0;
      std::memcpy(&n, head.data() + 80, 4);
      why += "the header says " + std::to_string(n) + " triangles, which take " +
             std::to_string(uintmax_t(84) + uintmax_t(50) * n) + " bytes, but the file has " + std::to_string(size) + ")";
    }
    throw InputError(path + ": not an STL file: " + why);
  }
  require_text(path, head, "STL");
  const std::string text = read_all(path);
  std::istringstream in(text);
  int64_t lineno = 0, facets = 0, corners = -1;
  bool ended = false;
  for (std::string line; std::getline(in, line);) {
    ++lineno;
    std::istringstream f(line);
    std::string key;
    if (!(f >> key)) continue;
    if (key == "facet") {
      if (corners >= 0) throw InputError(path + ": line " + std::to_string(lineno) + ": a facet inside a facet");
      corners = 0;
    } else if (key == "vertex") {
      std::string a[3];
      double x[3];
      f >> a[0] >> a[1] >> a[2];
      if (corners < 0 || !parse_number(a[0], x[0]) || !parse_number(a[1], x[1]) || !parse_number(a[2], x[2]))
        throw InputError(path + ": line " + std::to_string(lineno) + ": not a vertex of a facet with three numbers: '" +
                         printable(line.substr(0, 60)) + "'");
      if (!std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2]))
        throw InputError(path + ": line " + std::to_string(lineno) + ": a vertex has a non-finite coordinate: '" +
                         printable(line.substr(0, 60)) + "'");
      ++corners;
    } else if (key == "endfacet") {
      if (corners != 3)
        throw InputError(path + ": line " + std::to_string(lineno) + ": facet " + std::to_string(facets) + " has " +
                         std::to_string(std::max<int64_t>(corners, 0)) + " vertices, not 3");
      ++facets;
      corners = -1;
    } else if (key == "endsolid") {
      ended = true;
      break;
    }
  }
  if (!ended)
    throw InputError(path + ": the file ends " + (corners >= 0 ? "inside facet " + std::to_string(facets) : std::string("")) +
                     " without 'endsolid' (truncated file?)");
  ex.faces = facets;
  return ex;
}

// PLY and STL, checked above in full, through OpenMesh.
MeshArrays read_with_openmesh(const std::string& path, const std::string& ext, const Expected& expected) {
  ArrayImporter importer;
  IO::Options opt = IO::Options::FaceTexCoord;
  bool ok;
  std::string om_errors;
  {
    CaptureOpenMeshErrors capture;
    ok = IO::IOManager().read(path, importer, opt);
    om_errors = capture.text();
  }
  if (!ok)
    throw InputError(path + ": not a readable mesh" + (om_errors.empty() ? "" : " (" + printable(om_errors) + ")"));
  if (!importer.problem.empty()) throw InputError(path + ": " + importer.problem);
  if (importer.points.empty()) throw InputError(path + ": the file has no vertices");
  if (expected.vertices >= 0 && int64_t(importer.n_vertices()) != expected.vertices)
    throw InputError(path + ": the header says " + std::to_string(expected.vertices) + " vertices, " +
                     std::to_string(importer.n_vertices()) + " could be read");
  if (expected.faces >= 0 && int64_t(importer.n_faces()) != expected.faces)
    throw InputError(path + ": the file has " + std::to_string(expected.faces) + " faces, " +
                     std::to_string(importer.n_faces()) + " could be read" +
                     (ext == ".stl" ? " (OpenMesh's STL reader drops triangles whose corners coincide)" : ""));
  MeshArrays mesh;
  const Eigen::Index n = Eigen::Index(importer.points.size() / 3);
  mesh.V = Eigen::Map<const RowMatrixXd>(importer.points.data(), n, 3);
  mesh.face_indices = std::move(importer.face_indices);
  mesh.face_offsets = std::move(importer.face_offsets);
  if (importer.faces_with_uv == mesh.n_faces() && mesh.n_faces() > 0) mesh.uvs = std::move(importer.uvs);
  return mesh;
}

MeshArrays read_mesh_file(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) throw FileError(path, "no such file", true);
  if (fs::is_directory(path, ec)) throw FileError(path, "is a folder, not a mesh file");
  std::string ext = fs::path(path).extension().string();
  for (auto& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".wrl" || ext == ".vrml") return read_vrml(path);
  if (ext != ".obj" && ext != ".ply" && ext != ".off" && ext != ".stl")
    throw InputError(path + ": unsupported mesh format '" + ext + "' (readable: .obj, .ply, .off, .stl, .wrl, .vrml)");

  const uintmax_t size = fs::file_size(path, ec);
  if (ec) throw FileError(path, "cannot be read (" + ec.message() + ")");
  if (size == 0) throw InputError(path + ": the file is empty (no vertices, no faces)");
  MeshArrays mesh;
  if (ext == ".obj") {
    require_text(path, head_of(path, kHead), "OBJ");
    mesh = read_obj(path, read_all(path));
  } else if (ext == ".off") {
    mesh = read_off(path, size);
  } else {
    mesh = read_with_openmesh(path, ext, ext == ".ply" ? check_ply(path, size) : check_stl(path, size));
  }
  validate_mesh(mesh, path);
  return mesh;
}

}  // namespace

MeshArrays read_mesh(const std::string& path) {
  // Memory is bounded by the file's size, but a large file can still need more than there is:
  // say which file, rather than let a bare std::bad_alloc out.
  try {
    return read_mesh_file(path);
  } catch (const std::bad_alloc&) {
    throw FileError(path, "cannot be read: not enough memory for its contents");
  } catch (const std::length_error&) {
    throw FileError(path, "cannot be read: not enough memory for its contents");
  }
}

}  // namespace facetensor
