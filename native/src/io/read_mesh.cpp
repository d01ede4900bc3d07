#include "facetensor/io/read_mesh.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>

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
  int index_base = 0;                // how the format numbers vertices in messages (OBJ: 1)

  VertexHandle add_vertex(const Vec3f& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex(const Vec3d& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex() override { return push(0, 0, 0); }
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }

  FaceHandle add_face(const VHandles& idx) override {
    const int64_t nv = int64_t(points.size() / 3);
    for (auto vh : idx)
      if (vh.idx() < 0 || vh.idx() >= nv) {
        note("face " + std::to_string(face_offsets.size()) + " refers to vertex " +
             std::to_string(vh.idx() + index_base) + " but the file has " + std::to_string(nv) +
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

// OpenMesh reports problems on its omerr() stream; collect them for the error message.
class CaptureOpenMeshErrors {
 public:
  CaptureOpenMeshErrors() : lock_(mutex()) {
    omerr().disconnect(std::cerr);
    omerr().connect(log_);
    omlog().disable();
  }
  ~CaptureOpenMeshErrors() {
    omerr().disconnect(log_);
    omerr().connect(std::cerr);
  }
  std::string text() const {
    std::string s = log_.str();
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
  }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
  std::ostringstream log_;
};

// OpenMesh's OBJ reader skips `v` lines it cannot parse, which would silently
// shift every later vertex index, and drops faces with repeated vertices.
// Count both kinds of line and name the first one that went missing.
void check_obj_counts(const std::string& path, size_t n_vertices, size_t n_faces, const std::string& problem) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  size_t vertices = 0, faces = 0, lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.size() < 2 || (line[1] != ' ' && line[1] != '\t')) continue;
    if (line[0] == 'v') {
      ++vertices;
      std::istringstream fields(line.substr(2));
      double x, y, z;
      if (!(fields >> x >> y >> z) || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
        throw InputError(path + ": line " + std::to_string(lineno) +
                         " is not a vertex of three finite numbers: '" + printable(line.substr(0, 80)) + "'");
    } else if (line[0] == 'f') {
      ++faces;
      std::istringstream fields(line.substr(2));
      std::vector<std::string> corners;
      for (std::string c; fields >> c;) corners.push_back(c.substr(0, c.find('/')));
      std::sort(corners.begin(), corners.end());
      if (corners.size() < 3 || std::adjacent_find(corners.begin(), corners.end()) != corners.end())
        throw InputError(path + ": line " + std::to_string(lineno) +
                         " is not a face of 3 or more distinct vertices: '" + printable(line.substr(0, 80)) + "'");
    }
  }
  if (!problem.empty()) throw InputError(path + ": " + problem);
  if (vertices != n_vertices || faces != n_faces)
    throw InputError(path + ": " + std::to_string(vertices) + " vertex and " + std::to_string(faces) +
                     " face lines, but " + std::to_string(n_vertices) + " vertices and " +
                     std::to_string(n_faces) + " faces could be read");
}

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

// PLY: OpenMesh loops forever on a header without end_header, allocates
// whatever the counts say, and (ASCII) fills a short body with stale values.
Expected check_ply(const std::string& path, uintmax_t size) {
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
  const std::string header = head.substr(0, end + 1);
  require_text(path, header, "PLY header");

  struct Prop { std::string name, type, count_type; bool list = false; };
  struct Element { std::string name; int64_t count = 0; std::vector<Prop> props; };
  std::vector<Element> elements;
  std::string format;
  std::istringstream lines(header);
  int64_t lineno = 0;
  static const std::vector<std::string> types = {
      "char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8", "uint8",
      "int16", "uint16", "int32", "uint32", "float32", "float64"};
  auto known = [&](const std::string& t) { return std::find(types.begin(), types.end(), t) != types.end(); };
  // OpenMesh's header parser can loop forever on a line it does not expect: accept only PLY's own lines.
  for (std::string line; std::getline(lines, line);) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream f(line);
    std::vector<std::string> w;
    for (std::string x; f >> x;) w.push_back(x);
    auto bad = [&](const std::string& why) {
      throw InputError(path + ": PLY header line " + std::to_string(lineno) + " '" + printable(line.substr(0, 60)) +
                       "': " + why);
    };
    if (w.empty()) bad("an empty line");
    const std::string& key = w[0];
    if (lineno == 1 || key == "comment" || key == "obj_info" || key == "end_header") continue;
    if (key == "format") {
      double version;
      if (w.size() != 3 || !parse_number(w[2], version) || version != 1.0)
        bad("expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
      format = w[1];
    } else if (key == "element") {
      Element el;
      if (w.size() != 3) bad("expected 'element <name> <count>'");
      el.name = printable(w[1]);  // quoted in messages
      if (!parse_count(w[2], el.count)) bad("the element count is not a whole number >= 0");
      elements.push_back(el);
    } else if (key == "property") {
      if (elements.empty()) bad("a property before any element");
      Prop pr;
      if (w.size() == 3 && known(w[1])) {
        pr.type = w[1], pr.name = printable(w[2]);
      } else if (w.size() == 5 && w[1] == "list" && known(w[2]) && known(w[3])) {
        pr.list = true, pr.count_type = w[2], pr.type = w[3], pr.name = printable(w[4]);
      } else {
        bad("expected 'property <type> <name>' or 'property list <count type> <type> <name>'");
      }
      elements.back().props.push_back(pr);
    } else {
      bad("not a PLY header line (format, element, property, comment, obj_info, end_header)");
    }
  }
  auto bytes_of = [](const std::string& t) -> int64_t {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "double" || t == "float64" || t == "int64" || t == "uint64") return 8;
    return 4;
  };
  const bool ascii = format == "ascii";
  if (!ascii && format != "binary_little_endian" && format != "binary_big_endian")
    throw InputError(path + ": the PLY header's format is '" + printable(format) +
                     "' (readable: ascii, binary_little_endian, binary_big_endian)");
  // Every element needs at least this many bytes: the counts cannot claim more than the file holds.
  const int64_t body = int64_t(size) - int64_t(end + 1);
  int64_t least = 0;
  Expected ex;
  for (const auto& el : elements) {
    int64_t per = 0;
    for (const auto& pr : el.props) per += ascii ? 1 : bytes_of(pr.list ? pr.count_type : pr.type);
    if (el.count > 0 && per > 0 && el.count > (body - least) / per)
      throw InputError(path + ": the PLY header says " + std::to_string(el.count) + " " + printable(el.name) +
                       " elements, more than the " + std::to_string(body) +
                       " bytes after the header can hold (truncated file, or wrong counts in the header)");
    least += el.count * per;
    if (el.name == "vertex") ex.vertices = el.count;
    if (el.name == "face") ex.faces = el.count;
  }
  if (!ascii) return ex;

  // ASCII: walk the body token by token, as the header describes it.
  const std::string text = read_all(path);
  Tokens t{text.data() + end + 1, text.data() + text.size(), lineno + 1};
  std::string tok;
  for (const auto& el : elements) {
    const bool is_vertex = el.name == "vertex", is_face = el.name == "face";
    for (int64_t i = 0; i < el.count; ++i) {
      for (const auto& pr : el.props) {
        auto need = [&](const char* what) {
          if (!t.next(tok))
            throw InputError(path + ": the file ends in " + el.name + " " + std::to_string(i) + " of the " +
                             std::to_string(el.count) + " its header says (truncated file, or wrong counts)");
          double v;
          if (!parse_number(tok, v))
            throw InputError(path + ": line " + std::to_string(t.line) + ": '" + printable(tok.substr(0, 40)) +
                             "' is not a number (" + what + " of " + el.name + " " + std::to_string(i) + ")");
          return v;
        };
        if (!pr.list) {
          const double v = need(pr.name.c_str());
          if (is_vertex && (pr.name == "x" || pr.name == "y" || pr.name == "z") && !std::isfinite(v))
            throw InputError(path + ": line " + std::to_string(t.line) + ": vertex " + std::to_string(i) +
                             " has a non-finite coordinate '" + printable(tok.substr(0, 40)) + "'");
          continue;
        }
        const double k = need("list length");
        if (k < 0 || k != std::floor(k) || k > 1e6)
          throw InputError(path + ": line " + std::to_string(t.line) + ": " + el.name + " " + std::to_string(i) +
                           " has a list of length '" + printable(tok.substr(0, 40)) + "'");
        const bool indices = is_face && (pr.name == "vertex_indices" || pr.name == "vertex_index");
        for (int64_t j = 0; j < int64_t(k); ++j) {
          const double v = need(pr.name.c_str());
          if (indices && ex.vertices >= 0 && (v < 0 || v >= double(ex.vertices) || v != std::floor(v)))
            throw InputError(path + ": line " + std::to_string(t.line) + ": face " + std::to_string(i) +
                             " refers to vertex " + printable(tok.substr(0, 40)) + " but the file has " +
                             std::to_string(ex.vertices) + " vertices (0 to " + std::to_string(ex.vertices - 1) + ")");
        }
      }
    }
  }
  if (t.next(tok))
    throw InputError(path + ": line " + std::to_string(t.line) +
                     ": more data after the elements the header declares (wrong counts in the header?)");
  return ex;
}

// OFF: OpenMesh allocates a negative count as a huge one and repeats stale
// values when the file ends early or a number does not parse.
Expected check_off(const std::string& path, uintmax_t size) {
  const std::string head = head_of(path, kHead);
  Tokens h{head.data(), head.data() + head.size()};
  std::string tok;
  const bool has_keyword = h.next(tok) && tok.size() >= 3 && tok.compare(tok.size() - 3, 3, "OFF") == 0;
  if (!has_keyword) {
    require_text(path, head, "OFF");
    throw InputError(path + ": not an OFF file (it does not start with OFF)");
  }
  const size_t eol = head.find('\n');
  if (head.substr(0, eol).find("BINARY") != std::string::npos) return {};  // binary OFF: OpenMesh alone
  require_text(path, head, "OFF");
  const bool texture = tok.find("ST") != std::string::npos, colour = tok.find('C') != std::string::npos;
  const bool normal = tok.find('N') != std::string::npos && tok.find("nOFF") == std::string::npos;
  if (tok.find('4') != std::string::npos || tok.find("nOFF") != std::string::npos) return {};  // rare variants

  const std::string text = read_all(path);
  std::istringstream in(text);
  std::string line;
  int64_t lineno = 0;
  auto next_line = [&](std::vector<std::string>& fields) {
    while (std::getline(in, line)) {
      ++lineno;
      std::istringstream f(line.substr(0, line.find('#')));
      fields.clear();
      for (std::string x; f >> x;) fields.push_back(x);
      if (!fields.empty()) return true;
    }
    return false;
  };
  std::vector<std::string> fields;
  next_line(fields);
  fields.erase(fields.begin());  // the keyword; the counts may follow on its line
  if (fields.empty() && !next_line(fields)) throw InputError(path + ": the OFF file ends before its counts");
  int64_t nv, nf;
  if (fields.size() < 2 || !parse_count(fields[0], nv) || !parse_count(fields[1], nf))
    throw InputError(path + ": line " + std::to_string(lineno) + ": the OFF counts '" + printable(line.substr(0, 60)) +
                     "' are not whole numbers >= 0 (vertices faces edges)");
  if (nv + nf > int64_t(size))
    throw InputError(path + ": the OFF header says " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                     " faces, more than the file's " + std::to_string(size) + " bytes can hold (wrong counts?)");
  const size_t per_vertex = 3 + (normal ? 3 : 0) + (texture ? 2 : 0);
  (void)colour;
  for (int64_t i = 0; i < nv; ++i) {
    if (!next_line(fields))
      throw InputError(path + ": the file ends after " + std::to_string(i) + " of the " + std::to_string(nv) +
                       " vertices its header says (truncated file, or wrong counts)");
    double x[3];
    if (fields.size() < per_vertex || !parse_number(fields[0], x[0]) || !parse_number(fields[1], x[1]) ||
        !parse_number(fields[2], x[2]))
      throw InputError(path + ": line " + std::to_string(lineno) + ": vertex " + std::to_string(i) +
                       " is not three numbers: '" + printable(line.substr(0, 60)) + "'");
    if (!std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2]))
      throw InputError(path + ": line " + std::to_string(lineno) + ": vertex " + std::to_string(i) +
                       " has a non-finite coordinate: '" + printable(line.substr(0, 60)) + "'");
  }
  for (int64_t i = 0; i < nf; ++i) {
    if (!next_line(fields))
      throw InputError(path + ": the file ends after " + std::to_string(i) + " of the " + std::to_string(nf) +
                       " faces its header says (truncated file, or wrong counts)");
    int64_t k;
    if (!parse_count(fields[0], k) || k < 3 || int64_t(fields.size()) < k + 1)
      throw InputError(path + ": line " + std::to_string(lineno) + ": face " + std::to_string(i) +
                       " is not a corner count >= 3 and that many vertex indices: '" + printable(line.substr(0, 60)) + "'");
    for (int64_t j = 1; j <= k; ++j) {
      int64_t v;
      if (!parse_count(fields[size_t(j)], v) || v >= nv)
        throw InputError(path + ": line " + std::to_string(lineno) + ": face " + std::to_string(i) +
                         " refers to vertex '" + printable(fields[size_t(j)].substr(0, 20)) + "' but the file has " +
                         std::to_string(nv) + " vertices (0 to " + std::to_string(nv - 1) + ")");
    }
  }
  if (next_line(fields))
    throw InputError(path + ": line " + std::to_string(lineno) + ": more lines than the " + std::to_string(nv) +
                     " vertices and " + std::to_string(nf) + " faces the header says (wrong counts?)");
  return {nv, nf};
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

}  // namespace

MeshArrays read_mesh(const std::string& path) {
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
  Expected expected;
  if (ext == ".obj") require_text(path, head_of(path, kHead), "OBJ");
  if (ext == ".ply") expected = check_ply(path, size);
  if (ext == ".off") expected = check_off(path, size);
  if (ext == ".stl") expected = check_stl(path, size);

  ArrayImporter importer;
  importer.index_base = ext == ".obj" ? 1 : 0;
  IO::Options opt = IO::Options::FaceTexCoord;
  bool ok;
  std::string om_errors;
  try {
    CaptureOpenMeshErrors capture;
    ok = IO::IOManager().read(path, importer, opt);
    om_errors = capture.text();
  } catch (const std::bad_alloc&) {
    throw InputError(path + ": reading it needs more memory than there is (wrong counts in the header?)");
  }
  if (!ok)
    throw InputError(path + ": not a readable mesh" + (om_errors.empty() ? "" : " (" + printable(om_errors) + ")"));
  if (ext == ".obj") check_obj_counts(path, importer.n_vertices(), importer.n_faces(), importer.problem);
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
  validate_mesh(mesh, path);
  return mesh;
}

}  // namespace facetensor
