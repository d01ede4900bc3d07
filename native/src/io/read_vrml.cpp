#include "facetensor/io/read_vrml.h"

#include <Eigen/Geometry>

#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>

#include "facetensor/core/errors.h"

namespace facetensor {
namespace {

enum class Tok { End, Word, Open, Close, OpenList, CloseList, String };

struct Token {
  Tok kind = Tok::End;
  const char* begin = nullptr;
  const char* end = nullptr;
  int64_t line = 0;
  std::string text() const { return std::string(begin, size_t(std::min<ptrdiff_t>(end - begin, 40))); }
  bool is(const char* w) const {
    return kind == Tok::Word && size_t(end - begin) == std::strlen(w) && std::memcmp(begin, w, size_t(end - begin)) == 0;
  }
};

// An array node's values (Coordinate / TextureCoordinate / Color), shared for DEF/USE.
struct ArrayNode {
  std::string type;
  std::vector<double> values;
  int64_t line = 0;
};
using ArrayPtr = std::shared_ptr<const ArrayNode>;

struct IndexList {
  std::vector<int32_t> values;
  std::vector<int64_t> lines;  // line of every value, for messages
  bool present = false;
  int64_t line = 0;
};

class Parser {
 public:
  Parser(const std::string& path, const std::string& text) : path_(path), p_(text.data()), e_(text.data() + text.size()) {}

  MeshArrays run() {
    check_header();
    advance();
    while (cur_.kind != Tok::End) generic_value();
    if (n_ifs_ == 0) fail_file("no IndexedFaceSet in the file");
    if (points_.empty()) fail_file("the file has no vertices");
    MeshArrays out;
    const Eigen::Index n = Eigen::Index(points_.size() / 3);
    out.V = Eigen::Map<const RowMatrixXd>(points_.data(), n, 3);
    out.face_indices = std::move(indices_);
    out.face_offsets = std::move(offsets_);
    if (all_uv_ && out.n_faces() > 0) out.uvs = std::move(uvs_);
    if (all_color_) out.colors = std::move(colors_);
    validate_mesh(out, path_);
    return out;
  }

 private:
  const std::string& path_;
  const char* p_;
  const char* e_;
  int64_t line_ = 1;
  Token cur_;
  std::map<std::string, ArrayPtr> defs_;

  std::vector<double> points_;
  std::vector<int32_t> indices_;
  std::vector<int32_t> offsets_{0};
  std::vector<float> uvs_;
  std::vector<float> colors_;
  bool all_uv_ = true, all_color_ = true;
  int64_t n_ifs_ = 0;

  [[noreturn]] void fail(int64_t line, const std::string& what) const {
    throw InputError(path_ + ": line " + std::to_string(line) + ": " + printable(what));
  }
  [[noreturn]] void fail_file(const std::string& what) const { throw InputError(path_ + ": " + printable(what)); }

  void check_header() {
    if (e_ - p_ >= 3 && std::memcmp(p_, "\xEF\xBB\xBF", 3) == 0) p_ += 3;  // a UTF-8 byte-order mark
    const char* nl = static_cast<const char*>(std::memchr(p_, '\n', size_t(e_ - p_)));
    std::string first(p_, nl ? nl : e_);
    if (first.size() > 60) first = first.substr(0, 60) + "...";
    if (first.rfind("#VRML V2.0", 0) != 0) {
      if (first.rfind("#VRML", 0) == 0)
        fail_file("only VRML 2.0 is read, the header says '" + first + "'");
      fail_file("not a VRML 2.0 file (the first line is not '#VRML V2.0 utf8' but '" + first + "')");
    }
  }

  // --- tokenizer ---------------------------------------------------------
  static bool ends_word(char d) {
    return d == ' ' || d == '\t' || d == '\n' || d == '\r' || d == ',' || d == '#' || d == '{' || d == '}' ||
           d == '[' || d == ']' || d == '"';
  }

  // Blanks (space, tab, CR, comma), newlines (counted) and comments before the next token.
  void skip_blanks() {
    while (p_ < e_) {
      const char c = *p_;
      if (c == '\n') { ++line_; ++p_; }
      else if (c == ' ' || c == '\t' || c == '\r' || c == ',') ++p_;
      else if (c == '#') { while (p_ < e_ && *p_ != '\n') ++p_; }
      else break;
    }
  }

  void read_string() {
    cur_.kind = Tok::String;
    ++p_;
    while (p_ < e_ && *p_ != '"') {
      if (*p_ == '\\' && p_ + 1 < e_) ++p_;
      if (*p_ == '\n') ++line_;
      ++p_;
    }
    if (p_ >= e_) fail(cur_.line, "a string that is never closed (truncated file?)");
    ++p_;
  }

  void read_word() {
    cur_.kind = Tok::Word;
    while (p_ < e_ && !ends_word(*p_)) ++p_;
  }

  void advance() {
    skip_blanks();
    cur_.line = line_;
    cur_.begin = p_;
    if (p_ >= e_) { cur_.kind = Tok::End; cur_.end = p_; return; }
    switch (*p_) {
      case '{': cur_.kind = Tok::Open; ++p_; break;
      case '}': cur_.kind = Tok::Close; ++p_; break;
      case '[': cur_.kind = Tok::OpenList; ++p_; break;
      case ']': cur_.kind = Tok::CloseList; ++p_; break;
      case '"': read_string(); break;
      default: read_word();
    }
    cur_.end = p_;
  }

  std::string describe(const Token& t) const {
    switch (t.kind) {
      case Tok::End: return "the end of the file";
      case Tok::Open: return "'{'";
      case Tok::Close: return "'}'";
      case Tok::OpenList: return "'['";
      case Tok::CloseList: return "']'";
      case Tok::String: return "a string";
      default: return "'" + t.text() + "'";
    }
  }

  [[noreturn]] void unexpected(const std::string& wanted) const {
    if (cur_.kind == Tok::End) fail(cur_.line, "the file ends where " + wanted + " should follow (truncated file or unbalanced brackets)");
    fail(cur_.line, "expected " + wanted + ", found " + describe(cur_));
  }

  void expect(Tok kind, const char* what) {
    if (cur_.kind != kind) unexpected(what);
    advance();
  }

  std::string word(const char* what) {
    if (cur_.kind != Tok::Word) unexpected(what);
    std::string s(cur_.begin, cur_.end);
    advance();
    return s;
  }

  double number(const char* field) {
    if (cur_.kind != Tok::Word) unexpected(std::string("a number in ") + field);
    const char* b = cur_.begin;
    if (b < cur_.end && *b == '+') ++b;
    double v = 0;
    auto r = std::from_chars(b, cur_.end, v);
    if (r.ec != std::errc() || r.ptr != cur_.end)
      fail(cur_.line, std::string("expected a number in ") + field + ", found '" + cur_.text() + "'");
    if (!std::isfinite(v)) fail(cur_.line, std::string(field) + " has a non-finite value '" + cur_.text() + "'");
    advance();
    return v;
  }

  int32_t integer(const char* field) {
    if (cur_.kind != Tok::Word) unexpected(std::string("an index in ") + field);
    const char* b = cur_.begin;
    if (b < cur_.end && *b == '+') ++b;
    int64_t v = 0;
    auto r = std::from_chars(b, cur_.end, v);
    if (r.ec != std::errc() || r.ptr != cur_.end || v < -1 || v > INT32_MAX)
      fail(cur_.line, std::string("expected an index (a whole number >= -1) in ") + field + ", found '" + cur_.text() + "'");
    advance();
    return int32_t(v);
  }

  bool boolean(const char* field) {
    if (cur_.is("TRUE")) { advance(); return true; }
    if (cur_.is("FALSE")) { advance(); return false; }
    unexpected(std::string("TRUE or FALSE for ") + field);
  }

  // MF field of numbers: '[' values ']' or a single value of `arity` numbers.
  void numbers(const char* field, int arity, std::vector<double>& out) {
    if (cur_.kind == Tok::OpenList) {
      const int64_t line = cur_.line;
      advance();
      while (cur_.kind != Tok::CloseList) {
        if (cur_.kind == Tok::End) fail(line, std::string(field) + " [ is never closed (truncated file?)");
        out.push_back(number(field));
      }
      advance();
      if (out.size() % size_t(arity) != 0)
        fail(line, std::string(field) + " has " + std::to_string(out.size()) + " numbers, not a multiple of " +
                       std::to_string(arity));
    } else {
      for (int i = 0; i < arity; ++i) out.push_back(number(field));
    }
  }

  void indices(const char* field, IndexList& out) {
    out.present = true;
    out.line = cur_.line;
    auto one = [&] {
      out.lines.push_back(cur_.line);
      out.values.push_back(integer(field));
    };
    if (cur_.kind == Tok::OpenList) {
      advance();
      while (cur_.kind != Tok::CloseList) {
        if (cur_.kind == Tok::End) fail(out.line, std::string(field) + " [ is never closed (truncated file?)");
        one();
      }
      advance();
    } else {
      one();
    }
  }

  // --- generic structure -------------------------------------------------
  // One value in an unknown context: a node, a list, or a plain token.
  void generic_value() {
    switch (cur_.kind) {
      case Tok::Word:
        if (cur_.is("DEF")) {
          advance();
          std::string name = word("a name after DEF");
          node(name);
        } else if (cur_.is("USE")) {
          advance();
          word("a name after USE");  // instancing of non-array nodes is not followed
        } else if (peek_is_open()) {
          node("");
        } else {
          advance();
        }
        break;
      case Tok::Open: {  // an anonymous body, e.g. after PROTO's interface
        generic_body(cur_.line);
        break;
      }
      case Tok::OpenList: {
        const int64_t line = cur_.line;
        advance();
        while (cur_.kind != Tok::CloseList) {
          if (cur_.kind == Tok::End) fail(line, "'[' is never closed (truncated file or unbalanced brackets)");
          if (cur_.kind == Tok::Close) fail(cur_.line, "'}' inside a '[' opened on line " + std::to_string(line));
          generic_value();
        }
        advance();
        break;
      }
      case Tok::String: advance(); break;
      case Tok::Close: fail(cur_.line, "'}' without a matching '{'");
      case Tok::CloseList: fail(cur_.line, "']' without a matching '['");
      case Tok::End: break;
    }
  }

  bool peek_is_open() {
    const char* q = cur_.end;
    while (q < e_) {
      const char c = *q;
      if (c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == ',') ++q;
      else if (c == '#') { while (q < e_ && *q != '\n') ++q; }
      else return c == '{';
    }
    return false;
  }

  // '{' fields '}', all skipped (nodes inside still visited).
  void generic_body(int64_t line) {
    expect(Tok::Open, "'{'");
    while (cur_.kind != Tok::Close) {
      if (cur_.kind == Tok::End) fail(line, "'{' is never closed (truncated file or unbalanced brackets)");
      if (cur_.kind == Tok::CloseList) fail(cur_.line, "']' inside a '{' opened on line " + std::to_string(line));
      generic_value();
    }
    advance();
  }

  // A node whose type word is current and followed by '{'.
  void node(const std::string& def_name) {
    const int64_t line = cur_.line;
    const std::string type = word("a node type");
    if (type == "IndexedFaceSet") return indexed_face_set(line);
    if (type == "Transform") return transform(line);
    if (type == "Coordinate" || type == "TextureCoordinate" || type == "Color") {
      ArrayPtr a = array_body(type, line);
      if (!def_name.empty()) defs_[def_name] = a;
      return;
    }
    generic_body(line);
  }

  ArrayPtr array_body(const std::string& type, int64_t line) {
    auto a = std::make_shared<ArrayNode>();
    a->type = type;
    a->line = line;
    const char* field = type == "Color" ? "color" : "point";
    const int arity = type == "Coordinate" ? 3 : type == "Color" ? 3 : 2;
    expect(Tok::Open, "'{'");
    while (cur_.kind != Tok::Close) {
      if (cur_.kind == Tok::End) fail(line, type + " { is never closed (truncated file?)");
      if (cur_.is(field)) {
        advance();
        a->values.clear();
        numbers(field, arity, a->values);
      } else {
        generic_value();
      }
    }
    advance();
    return a;
  }

  // The value of coord / texCoord / color: DEF n T {...}, USE n, T {...} or NULL.
  ArrayPtr array_value(const std::string& type) {
    if (cur_.is("NULL")) { advance(); return nullptr; }
    std::string def_name;
    if (cur_.is("USE")) {
      const int64_t line = cur_.line;
      advance();
      const std::string name = word("a name after USE");
      auto it = defs_.find(name);
      if (it == defs_.end()) fail(line, "USE " + name + ": no " + type + " was DEF'd with that name before");
      if (it->second->type != type) fail(line, "USE " + name + " is a " + it->second->type + ", not a " + type);
      return it->second;
    }
    if (cur_.is("DEF")) {
      advance();
      def_name = word("a name after DEF");
    }
    const int64_t line = cur_.line;
    const std::string t = word(("a " + type + " node").c_str());
    if (t != type) fail(line, "expected a " + type + " node, found '" + t + "'");
    ArrayPtr a = array_body(type, line);
    if (!def_name.empty()) defs_[def_name] = a;
    return a;
  }

  void transform(int64_t line) {
    const size_t first = points_.size();
    Eigen::Vector3d translation = Eigen::Vector3d::Zero(), scale = Eigen::Vector3d::Ones(), center = Eigen::Vector3d::Zero();
    Eigen::Vector4d rotation(0, 0, 1, 0), scale_orientation(0, 0, 1, 0);
    auto vec = [&](const char* f, int k, double* dst) {
      std::vector<double> v;
      advance();
      for (int i = 0; i < k; ++i) v.push_back(number(f));
      std::copy(v.begin(), v.end(), dst);
    };
    expect(Tok::Open, "'{'");
    while (cur_.kind != Tok::Close) {
      if (cur_.kind == Tok::End) fail(line, "Transform { is never closed (truncated file?)");
      if (cur_.is("translation")) vec("translation", 3, translation.data());
      else if (cur_.is("scale")) vec("scale", 3, scale.data());
      else if (cur_.is("center")) vec("center", 3, center.data());
      else if (cur_.is("rotation")) vec("rotation", 4, rotation.data());
      else if (cur_.is("scaleOrientation")) vec("scaleOrientation", 4, scale_orientation.data());
      else generic_value();
    }
    advance();
    auto rot = [](const Eigen::Vector4d& r) -> Eigen::Matrix3d {
      const Eigen::Vector3d axis = r.head<3>();
      if (axis.norm() == 0) return Eigen::Matrix3d::Identity();
      return Eigen::AngleAxisd(r[3], axis.normalized()).toRotationMatrix();
    };
    const Eigen::Matrix3d R = rot(rotation), SR = rot(scale_orientation);
    const Eigen::Matrix3d A = R * SR * scale.asDiagonal() * SR.transpose();
    const Eigen::Vector3d t = translation + center - A * center;
    if (A.isIdentity(0) && t.isZero(0)) return;
    for (size_t i = first; i < points_.size(); i += 3) {
      Eigen::Map<Eigen::Vector3d> p(points_.data() + i);
      p = A * p + t;
    }
  }

  // Polygons of an index list: (start, size) pairs, -1 separated, empty ones skipped.
  std::vector<std::pair<size_t, size_t>> polygons(const IndexList& l) const {
    std::vector<std::pair<size_t, size_t>> out;
    size_t start = 0;
    for (size_t i = 0; i <= l.values.size(); ++i)
      if (i == l.values.size() || l.values[i] == -1) {
        if (i > start) out.emplace_back(start, i - start);
        start = i + 1;
      }
    return out;
  }

  void same_layout(const IndexList& other, const char* name, const std::vector<std::pair<size_t, size_t>>& faces,
                   const std::vector<std::pair<size_t, size_t>>& theirs) const {
    if (theirs.size() != faces.size())
      fail(other.line, std::string(name) + " has " + std::to_string(theirs.size()) + " faces but coordIndex has " +
                           std::to_string(faces.size()) + "; the layouts must match");
    for (size_t f = 0; f < faces.size(); ++f)
      if (theirs[f].second != faces[f].second)
        fail(other.lines[theirs[f].first], std::string(name) + " face " + std::to_string(f) + " has " +
                                               std::to_string(theirs[f].second) + " corners but coordIndex has " +
                                               std::to_string(faces[f].second) + "; the layouts must match");
  }

  void check_range(const IndexList& l, size_t i, size_t n, const char* name, const char* what) const {
    if (size_t(l.values[i]) >= n)
      fail(l.lines[i], std::string(name) + " refers to " + what + " " + std::to_string(l.values[i]) + " of " +
                           std::to_string(n));
  }

  // The fields of one IndexedFaceSet that make the mesh; the others are skipped.
  struct FaceSetFields {
    ArrayPtr coord, tex, color;
    IndexList ci, ti, coli;
    bool per_vertex = true;
  };
  using Polygons = std::vector<std::pair<size_t, size_t>>;

  FaceSetFields face_set_fields(int64_t line) {
    FaceSetFields f;
    expect(Tok::Open, "'{'");
    while (cur_.kind != Tok::Close) {
      if (cur_.kind == Tok::End) fail(line, "IndexedFaceSet { is never closed (truncated file?)");
      if (cur_.is("coord")) { advance(); f.coord = array_value("Coordinate"); }
      else if (cur_.is("texCoord")) { advance(); f.tex = array_value("TextureCoordinate"); }
      else if (cur_.is("color")) { advance(); f.color = array_value("Color"); }
      else if (cur_.is("coordIndex")) { advance(); f.ci = IndexList(); indices("coordIndex", f.ci); }
      else if (cur_.is("texCoordIndex")) { advance(); f.ti = IndexList(); indices("texCoordIndex", f.ti); }
      else if (cur_.is("colorIndex")) { advance(); f.coli = IndexList(); indices("colorIndex", f.coli); }
      else if (cur_.is("colorPerVertex")) { advance(); f.per_vertex = boolean("colorPerVertex"); }
      else generic_value();
    }
    advance();
    return f;
  }

  // The points and polygons, appended to the mesh (vertex numbers after the earlier sets').
  Polygons add_faces(const FaceSetFields& f, size_t np, int64_t line) {
    if (!f.coord && !f.ci.values.empty()) fail(line, "IndexedFaceSet has a coordIndex but no coord");
    const size_t base = points_.size() / 3;
    if (base + np > size_t(INT32_MAX)) fail(line, "too many vertices");
    if (f.coord) points_.insert(points_.end(), f.coord->values.begin(), f.coord->values.end());
    const auto faces = polygons(f.ci);
    for (size_t k_face = 0; k_face < faces.size(); ++k_face) {
      const auto [s, k] = faces[k_face];
      if (k < 3)
        fail(f.ci.lines[s], "face " + std::to_string(k_face) + " of the IndexedFaceSet has " + std::to_string(k) +
                                " corner" + (k == 1 ? "" : "s") + ", fewer than 3");
      for (size_t i = s; i < s + k; ++i) {
        check_range(f.ci, i, np, "coordIndex", "point");
        indices_.push_back(int32_t(base + size_t(f.ci.values[i])));
      }
      offsets_.push_back(int32_t(indices_.size()));
    }
    return faces;
  }

  // Texture coordinates, per corner.
  void add_uvs(const FaceSetFields& f, const Polygons& faces) {
    const size_t nt = f.tex ? f.tex->values.size() / 2 : 0;
    if (!f.tex || faces.empty()) {
      if (!faces.empty()) all_uv_ = false;
      return;
    }
    const IndexList& tl = f.ti.present ? f.ti : f.ci;
    const char* name = f.ti.present ? "texCoordIndex" : "coordIndex";
    Polygons tf;
    if (f.ti.present) {
      tf = polygons(f.ti);
      same_layout(f.ti, "texCoordIndex", faces, tf);
    } else {
      tf = faces;
    }
    uvs_.reserve(indices_.size() * 2);
    for (const auto& [s, k] : tf)
      for (size_t i = s; i < s + k; ++i) {
        check_range(tl, i, nt, name, "texture coordinate");
        uvs_.push_back(float(f.tex->values[2 * size_t(tl.values[i])]));
        uvs_.push_back(float(f.tex->values[2 * size_t(tl.values[i]) + 1]));
      }
  }

  // Colours per vertex through colorIndex, corner by corner.
  void indexed_colours(const FaceSetFields& f, const Polygons& faces, size_t nc, std::vector<float>& c) const {
    const auto cf = polygons(f.coli);
    same_layout(f.coli, "colorIndex", faces, cf);
    for (size_t k_face = 0; k_face < faces.size(); ++k_face)
      for (size_t j = 0; j < faces[k_face].second; ++j) {
        const size_t i = cf[k_face].first + j;
        check_range(f.coli, i, nc, "colorIndex", "colour");
        const size_t v = size_t(f.ci.values[faces[k_face].first + j]);
        for (int d = 0; d < 3; ++d) c[3 * v + d] = float(f.color->values[3 * size_t(f.coli.values[i]) + d]);
      }
  }

  // One colour per point, in order; at least as many as the points the faces use.
  void ordered_colours(const FaceSetFields& f, size_t np, size_t nc, std::vector<float>& c) const {
    for (size_t i = 0; i < f.ci.values.size(); ++i)
      if (f.ci.values[i] >= 0 && size_t(f.ci.values[i]) >= nc)
        fail(f.ci.lines[i], "coordIndex uses point " + std::to_string(f.ci.values[i]) + " but Color has only " +
                                std::to_string(nc) + " colours (colorPerVertex without colorIndex)");
    for (size_t i = 0; i < std::min(np, nc) * 3; ++i) c[i] = float(f.color->values[i]);
  }

  // Colours, per vertex.
  void add_colours(const FaceSetFields& f, const Polygons& faces, size_t np) {
    if (!f.color || !f.per_vertex) {
      all_color_ = false;
      return;
    }
    const size_t nc = f.color->values.size() / 3;
    std::vector<float> c(np * 3, 0.f);
    if (f.coli.present)
      indexed_colours(f, faces, nc, c);
    else
      ordered_colours(f, np, nc, c);
    colors_.insert(colors_.end(), c.begin(), c.end());
  }

  void indexed_face_set(int64_t line) {
    ++n_ifs_;
    const FaceSetFields f = face_set_fields(line);
    const size_t np = f.coord ? f.coord->values.size() / 3 : 0;
    const Polygons faces = add_faces(f, np, line);
    add_uvs(f, faces);
    add_colours(f, faces, np);
  }
};

}  // namespace

MeshArrays read_vrml(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot be opened");
  // Check the first line before reading a file of any size into memory.
  char first[16] = {0};
  in.read(first, 16);
  const std::string start(first, size_t(in.gcount()));
  if (start.find('\0') != std::string::npos)
    throw InputError(path + ": binary data (a NUL byte at byte " + std::to_string(start.find('\0')) +
                     "), not a VRML 2.0 text file");
  in.clear();
  std::string text;
  in.seekg(0, std::ios::end);
  const auto size = in.tellg();
  if (size < 0) throw FileError(path, "cannot be read");
  text.resize(size_t(size));
  in.seekg(0);
  if (size > 0 && !in.read(text.data(), size)) throw FileError(path, "cannot be read");
  return Parser(path, text).run();
}

}  // namespace facetensor
