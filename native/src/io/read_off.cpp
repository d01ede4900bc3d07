// OFF (ASCII and binary), read here rather than by OpenMesh: its OFF reader takes counts on the
// keyword line for vertices (uninitialised when the file ends there) and believes a binary OFF's counts.
#include "read_common.h"

#include <algorithm>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "facetensor/core/errors.h"

namespace facetensor::mesh_reading {
namespace {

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

uint32_t u32_at(const char* at) {
  uint32_t v;
  std::memcpy(&v, at, 4);
  return v;
}

// Binary OFF's vertices from q on (q moves past them): float32 x y z, then per_vertex - 12 bytes not read.
void read_binary_off_vertices(const std::string& path, const char*& q, uint64_t nv, uint64_t per_vertex,
                              MeshArrays& mesh) {
  mesh.V.resize(Eigen::Index(nv), 3);
  for (uint64_t i = 0; i < nv; ++i, q += per_vertex)
    for (int c = 0; c < 3; ++c) {
      float x;
      std::memcpy(&x, q + 4 * c, 4);
      if (!std::isfinite(x))
        throw InputError(path + ": vertex " + std::to_string(i) + " has a non-finite coordinate");
      mesh.V(Eigen::Index(i), c) = x;
    }
}

// Binary OFF's faces from q on, up to e (q moves past them): an int32 count and that many indices each.
void read_binary_off_faces(const std::string& path, const char*& q, const char* const e, uint64_t nv, uint64_t nf,
                           MeshArrays& mesh) {
  mesh.face_offsets.reserve(nf + 1);
  mesh.face_offsets.push_back(0);
  for (uint64_t i = 0; i < nf; ++i) {
    const uint64_t k = e - q >= 4 ? u32_at(q) : 0;
    if (e - q < 4 || k < 3 || k * 4 > uint64_t(e - q - 4) ||
        mesh.face_indices.size() + k >= uint64_t(kMaxIndex))
      throw InputError(path + ": binary face " + std::to_string(i) + " of " + std::to_string(nf) +
                       (e - q < 4 ? ": the file ends before it (truncated file, or wrong counts)"
                                  : " has " + std::to_string(k) + " corners (at least 3, and no more than the " +
                                        std::to_string((e - q - 4) / 4) + " indices the rest of the file holds)"));
    q += 4;
    for (uint64_t j = 0; j < k; ++j, q += 4) {
      const uint32_t v = u32_at(q);
      if (v >= nv)
        throw InputError(path + ": binary face " + std::to_string(i) + " refers to vertex " + std::to_string(v) +
                         " but the file has " + std::to_string(nv) + " vertices (0 to " + std::to_string(nv - 1) + ")");
      mesh.face_indices.push_back(int32_t(v));
    }
    mesh.face_offsets.push_back(int32_t(mesh.face_indices.size()));
  }
}

// Binary OFF as OpenMesh laid it out: little-endian int32 counts, then per vertex float32
// x y z [normal] [r g b as int32] [s t], then per face an int32 count and that many indices.
MeshArrays read_binary_off(const std::string& path, const std::string& data, size_t body, const OffLayout& l) {
  const char* q = data.data() + body;
  const char* const e = data.data() + data.size();
  if (e - q < 12) throw InputError(path + ": the binary OFF file ends before its counts");
  const uint64_t nv = u32_at(q), nf = u32_at(q + 4);
  q += 12;
  const uint64_t per_vertex = 12 + (l.normal ? 12 : 0) + (l.colour ? 12 : 0) + (l.texture ? 8 : 0);
  if (nv * per_vertex + nf * 16 > uint64_t(e - q) || nv > uint64_t(kMaxIndex))
    throw InputError(path + ": the binary OFF header says " + std::to_string(nv) + " vertices and " +
                     std::to_string(nf) + " faces, more than the file's " + std::to_string(data.size()) +
                     " bytes can hold (truncated file, or wrong counts)");
  if (nv == 0) throw InputError(path + ": the file has no vertices");
  MeshArrays mesh;
  read_binary_off_vertices(path, q, nv, per_vertex, mesh);
  read_binary_off_faces(path, q, e, nv, nf, mesh);
  if (q != e)
    throw InputError(path + ": " + std::to_string(e - q) + " bytes after the " + std::to_string(nv) + " vertices and " +
                     std::to_string(nf) + " faces the binary OFF header says (wrong counts?)");
  return mesh;
}

// The lines of a text OFF file that hold fields, '#' starting a comment.
struct OffLines {
  OffLines(const char* begin, const char* stop) : p(begin), end(stop), line_begin(begin), line_end(begin) {}
  const char* p;
  const char* end;
  const char* line_begin;
  const char* line_end;
  int64_t lineno = 0;
  std::vector<std::pair<const char*, const char*>> fields;

  bool next() {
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
  }
  std::string quote() const { return "'" + printable(std::string(line_begin, std::min(line_end, line_begin + 60))) + "'"; }
  std::string field(size_t i) const { return std::string(fields[i].first, fields[i].second); }
};

void read_off_vertices(const std::string& path, OffLines& in, int64_t nv, size_t per_vertex, MeshArrays& mesh) {
  mesh.V.resize(Eigen::Index(nv), 3);
  for (int64_t i = 0; i < nv; ++i) {
    if (!in.next())
      throw InputError(path + ": the file ends after " + std::to_string(i) + " of the " + std::to_string(nv) +
                       " vertices its header says (truncated file, or wrong counts)");
    float x[3];
    if (in.fields.size() < per_vertex)
      throw InputError(path + ": line " + std::to_string(in.lineno) + ": vertex " + std::to_string(i) +
                       " is not three numbers: " + in.quote());
    for (int c = 0; c < 3; ++c) {
      if (!to_float(in.fields[size_t(c)].first, in.fields[size_t(c)].second, x[c]))
        throw InputError(path + ": line " + std::to_string(in.lineno) + ": vertex " + std::to_string(i) +
                         " is not three numbers: " + in.quote());
      if (!std::isfinite(x[c]))
        throw InputError(path + ": line " + std::to_string(in.lineno) + ": vertex " + std::to_string(i) +
                         " has a non-finite coordinate: " + in.quote());
      mesh.V(i, c) = x[c];
    }
  }
}

// One face line's vertex indices (what follows them is the face's colour, not read).
void read_off_face(const std::string& path, const OffLines& in, int64_t i, int64_t nv, MeshArrays& mesh) {
  int64_t k;
  if (!parse_count(in.field(0), k) || k < 3 || int64_t(in.fields.size()) < k + 1)
    throw InputError(path + ": line " + std::to_string(in.lineno) + ": face " + std::to_string(i) +
                     " is not a corner count >= 3 and that many vertex indices: " + in.quote());
  for (int64_t j = 1; j <= k; ++j) {
    int64_t v;
    if (!parse_count(in.field(size_t(j)), v) || v >= nv)
      throw InputError(path + ": line " + std::to_string(in.lineno) + ": face " + std::to_string(i) +
                       " refers to vertex '" + printable(in.field(size_t(j)).substr(0, 20)) + "' but the file has " +
                       std::to_string(nv) + " vertices (0 to " + std::to_string(nv - 1) + ")");
    mesh.face_indices.push_back(int32_t(v));
  }
  if (int64_t(mesh.face_indices.size()) >= kMaxIndex)
    throw InputError(path + ": line " + std::to_string(in.lineno) + ": more face corners than can be indexed");
  mesh.face_offsets.push_back(int32_t(mesh.face_indices.size()));
}

void read_off_faces(const std::string& path, OffLines& in, int64_t nv, int64_t nf, MeshArrays& mesh) {
  mesh.face_offsets.reserve(size_t(nf) + 1);
  mesh.face_offsets.push_back(0);
  for (int64_t i = 0; i < nf; ++i) {
    if (!in.next())
      throw InputError(path + ": the file ends after " + std::to_string(i) + " of the " + std::to_string(nf) +
                       " faces its header says (truncated file, or wrong counts)");
    read_off_face(path, in, i, nv, mesh);
  }
}

// The keyword line and the counts, which may follow the keyword on its line.
void read_off_counts(const std::string& path, const std::string& keyword, OffLines& in, int64_t& nv, int64_t& nf) {
  if (!in.next() || in.field(0) != keyword) throw InputError(path + ": not an OFF file (it does not start with OFF)");
  in.fields.erase(in.fields.begin());
  if (in.fields.empty() && !in.next()) throw InputError(path + ": the OFF file ends before its counts");
  if (in.fields.size() < 2 || !parse_count(in.field(0), nv) || !parse_count(in.field(1), nf))
    throw InputError(path + ": line " + std::to_string(in.lineno) + ": the OFF counts " + in.quote() +
                     " are not whole numbers >= 0 (vertices faces edges)");
}

// Text OFF: the keyword line (the counts may follow the keyword on it), the counts, the vertices,
// the faces, and nothing after them.
MeshArrays read_text_off(const std::string& path, uintmax_t size, const std::string& keyword, const OffLayout& layout) {
  const std::string text = read_all(path);
  OffLines in(text.data(), text.data() + text.size());
  int64_t nv = 0, nf = 0;
  read_off_counts(path, keyword, in, nv, nf);
  // Every vertex takes at least "x y z\n", every face "3 a b c\n": counts the bytes cannot hold
  // are refused before anything is allocated.
  const size_t per_vertex = 3 + (layout.normal ? 3 : 0) + (layout.texture ? 2 : 0);
  if (nv > int64_t(size) || nf > int64_t(size) || nv * int64_t(2 * per_vertex) + nf * 8 > int64_t(size) ||
      nv > kMaxIndex)
    throw InputError(path + ": the OFF header says " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                     " faces, more than the file's " + std::to_string(size) + " bytes can hold (wrong counts?)");
  MeshArrays mesh;
  read_off_vertices(path, in, nv, per_vertex, mesh);
  read_off_faces(path, in, nv, nf, mesh);
  if (in.next())
    throw InputError(path + ": line " + std::to_string(in.lineno) + ": more lines than the " + std::to_string(nv) +
                     " vertices and " + std::to_string(nf) + " faces the header says (wrong counts?)");
  if (nv == 0) throw InputError(path + ": the file has no vertices");
  return mesh;
}

}  // namespace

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
  return read_text_off(path, size, keyword, layout);
}

}  // namespace facetensor::mesh_reading
