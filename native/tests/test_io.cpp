// io/: read_mesh and read_vrml on good files and on damaged ones that they already refuse cleanly
// (the cases of tests/native/test_bad_files.py): an InputError (FileError when missing) naming the file
// and the problem, never a crash.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "facetensor/core/errors.h"
#include "facetensor/io/read_mesh.h"
#include "facetensor/io/read_vrml.h"

using namespace facetensor;
namespace fs = std::filesystem;

namespace {

const std::string OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n";
const std::string OFF = "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n";
const std::string STL =
    "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
    "endloop\nendfacet\nendsolid t\n";
const std::string WRL =
    "#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] }"
    " coordIndex [ 0 1 2 -1 ] } }\n";
const std::string PLY_BODY = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n";

std::string ply_header(const std::string& format, long long nv, long long nf) {
  return "ply\nformat " + format + " 1.0\nelement vertex " + std::to_string(nv) +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face " + std::to_string(nf) +
         "\nproperty list uchar int vertex_indices\nend_header\n";
}

std::string ply_ascii(long long nv = 4, long long nf = 2, const std::string& body = PLY_BODY) {
  return ply_header("ascii", nv, nf) + body;
}

template <typename T>
void append(std::string& s, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // little-endian on the machines this builds for
  s.append(bytes, sizeof(T));
}

std::string ply_binary(long long nv = 4, long long nf = 2, size_t cut = 0, float x1 = 1) {
  std::string s = ply_header("binary_little_endian", nv, nf);
  for (float v : {0.f, 0.f, 0.f, x1, 0.f, 0.f, 0.f, 1.f, 0.f, 1.f, 1.f, 0.f}) append(s, v);
  for (const auto& f : {std::vector<int32_t>{0, 1, 2}, std::vector<int32_t>{1, 3, 2}}) {
    s += char(3);
    for (int32_t i : f) append(s, i);
  }
  return s.substr(0, s.size() - cut);
}

std::string stl_binary(uint32_t count = 1, int triangles = 1, float x1 = 1) {
  std::string s(80, '\0');
  append(s, count);
  for (int t = 0; t < triangles; ++t) {
    for (float v : {0.f, 0.f, 1.f, 0.f, 0.f, 0.f, x1, 0.f, 0.f, 0.f, 1.f, 0.f}) append(s, v);
    s += std::string(2, '\0');
  }
  return s;
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  REQUIRE(at != std::string::npos);
  return s.replace(at, from.size(), to);
}

// A folder of its own for each test case, removed afterwards.
struct TempDir {
  fs::path path;
  TempDir() {
    static int counter = 0;
    path = fs::temp_directory_path() /
           ("facetensor_tests_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string write(const std::string& name, const std::string& data) const {
    const fs::path p = path / name;
    std::ofstream(p, std::ios::binary) << data;
    return p.string();
  }
};

// Reads path with reader and expects an InputError that names the file and contains every fragment.
template <typename Reader>
void expect_input_error(const std::string& path, const std::vector<std::string>& fragments, Reader reader) {
  CAPTURE(path);
  try {
    reader(path);
    FAIL("read without an error");
  } catch (const InputError& e) {
    const std::string message = e.what();
    CAPTURE(message);
    CHECK(message.find(fs::path(path).filename().string()) != std::string::npos);
    for (const std::string& f : fragments) {
      CAPTURE(f);
      CHECK(message.find(f) != std::string::npos);
    }
  }
}

void expect_input_error(const std::string& path, const std::vector<std::string>& fragments) {
  expect_input_error(path, fragments, [](const std::string& p) { return read_mesh(p); });
}

struct Case {
  std::string name, data;
  std::vector<std::string> fragments;
};

void check_cases(const std::vector<Case>& cases) {
  TempDir dir;
  for (const Case& c : cases) expect_input_error(dir.write(c.name, c.data), c.fragments);
}

}  // namespace

TEST_CASE("read_mesh: the good files the damaged ones are made from") {
  TempDir dir;
  struct Good {
    std::string name, data;
    Eigen::Index vertices;
    int64_t faces;
  };
  for (const Good& g : std::vector<Good>{{"a.obj", OBJ, 4, 2},
                                         {"a.off", OFF, 4, 2},
                                         {"a.stl", STL, 3, 1},
                                         {"b.stl", stl_binary(), 3, 1},
                                         {"a.wrl", WRL, 3, 1},
                                         {"a.ply", ply_ascii(), 4, 2},
                                         {"b.ply", ply_binary(), 4, 2}}) {
    CAPTURE(g.name);
    const MeshArrays m = read_mesh(dir.write(g.name, g.data));
    CHECK(m.V.rows() == g.vertices);
    CHECK(m.n_faces() == g.faces);
    CHECK(m.V.allFinite());
  }
  // The vertex order and the faces are the file's.
  const MeshArrays obj = read_mesh(dir.write("order.obj", OBJ));
  CHECK(obj.V.row(3) == Eigen::RowVector3d(1, 1, 0));
  CHECK(obj.face_indices == std::vector<int32_t>{0, 1, 2, 1, 3, 2});
  CHECK(obj.face_offsets == std::vector<int32_t>{0, 3, 6});
  const MeshArrays wrl = read_vrml(dir.write("v.wrl", WRL));
  CHECK(wrl.V.row(1) == Eigen::RowVector3d(1, 0, 0));
  CHECK(wrl.face_indices == std::vector<int32_t>{0, 1, 2});
}

TEST_CASE("read_mesh: truncated files") {
  check_cases({
      {"trunc.obj", OBJ.substr(0, OBJ.size() - 3), {"line 6", "not a face"}},
      {"trunc_vertex.obj", "v 0 0 0\nv 1 0 0\nv 0 1", {"line 3", "not a vertex of three finite numbers"}},
      {"trunc_ascii.ply", ply_ascii().substr(0, ply_ascii().size() - 8), {"the file ends in face 1 of the 2"}},
      {"trunc_header.ply", ply_ascii().substr(0, 40), {"no end_header"}},
      {"trunc_binary.ply", ply_binary(4, 2, 10), {"truncated file"}},
      {"trunc_binary2.ply", ply_binary(4, 2, 40), {"4 vertex elements", "truncated"}},
      {"trunc.off", OFF.substr(0, OFF.size() - 10), {"line 7", "face 0"}},
      {"trunc.stl", STL.substr(0, 60), {"line 5", "not a vertex"}},
      {"trunc_end.stl", STL.substr(0, STL.find("endsolid")), {"without 'endsolid'"}},
      {"trunc_binary.stl", stl_binary().substr(0, stl_binary().size() - 20),
       {"1 triangles", "134 bytes", "the file has 114"}},
      {"trunc.wrl", WRL.substr(0, 70), {"never closed"}},
  });
}

TEST_CASE("read_mesh: counts in the header that the file does not hold") {
  check_cases({
      {"vcount.ply", ply_ascii(40), {"40 vertex elements", "wrong counts"}},
      {"fcount.ply", ply_ascii(4, 20), {"face 2 of the 20"}},
      {"fcount_small.ply", ply_ascii(4, 1), {"more data after the elements"}},
      {"vcount_binary.ply", ply_binary(400000), {"400000 vertex elements"}},
      {"fcount_binary.ply", ply_binary(4, 1000), {"1000 face elements"}},
      {"huge_count.ply", ply_binary(2147483647), {"2147483647 vertex elements"}},
      {"huge_count_ascii.ply", ply_ascii(4000000000LL), {"4000000000 vertex elements"}},
      {"negative_count.ply", ply_ascii(-4), {"not a whole number >= 0"}},
      {"vcount.off", replace(OFF, "4 2 0", "40 2 0"), {"says 40 vertices", "more than the file"}},
      {"fcount.off", replace(OFF, "4 2 0", "4 20 0"), {"20 faces", "more than the file"}},
      {"fcount_small.off", replace(OFF, "4 2 0", "4 1 0"), {"more lines than"}},
      {"huge.off", replace(OFF, "4 2 0", "4000000000 2 0"), {"4000000000 vertices"}},
      {"negative.off", replace(OFF, "4 2 0", "-4 2 0"), {"not whole numbers >= 0"}},
      {"count.stl", stl_binary(1000), {"1000 triangles"}},
      {"huge.stl", stl_binary(4294967295u), {"4294967295 triangles"}},
  });
}

TEST_CASE("read_mesh: NaN and infinite coordinates") {
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  check_cases({
      {"nan.obj", replace(OBJ, "v 1 0 0", "v nan 0 0"), {"line 2", "finite"}},
      {"inf.obj", replace(OBJ, "v 1 0 0", "v inf 0 0"), {"line 2", "finite"}},
      {"nan.ply", ply_ascii(4, 2, replace(PLY_BODY, "1 0 0", "nan 0 0")), {"vertex 1", "non-finite", "'nan'"}},
      {"inf.ply", ply_ascii(4, 2, replace(PLY_BODY, "1 0 0", "1 -inf 0")), {"vertex 1", "non-finite"}},
      {"nan_binary.ply", ply_binary(4, 2, 0, nan), {"vertex 1", "non-finite"}},
      {"nan.off", replace(OFF, "1 0 0\n", "nan 0 0\n"), {"vertex 1", "non-finite"}},
      {"inf.off", replace(OFF, "1 0 0\n", "1 0 inf\n"), {"vertex 1", "non-finite"}},
      {"nan.stl", replace(STL, "vertex 1 0 0", "vertex nan 0 0"), {"line 5", "non-finite"}},
      {"nan_binary.stl", stl_binary(1, 1, nan), {"triangle 0", "non-finite"}},
      {"inf_binary.stl", stl_binary(1, 1, inf), {"triangle 0", "non-finite"}},
      {"nan.wrl", replace(WRL, "1 0 0,", "nan 0 0,"), {"non-finite"}},
  });
}

TEST_CASE("read_mesh: face indices out of range") {
  check_cases({
      {"range.obj", replace(OBJ, "f 2 4 3", "f 2 9 3"), {"refers to vertex 9", "4 vertices"}},
      {"zero.obj", replace(OBJ, "f 2 4 3", "f 2 0 3"), {"refers to vertex 0"}},
      {"range.ply", ply_ascii(4, 2, replace(PLY_BODY, "3 1 3 2", "3 1 9 2")), {"face 1 refers to vertex 9", "0 to 3"}},
      {"range.off", replace(OFF, "3 1 3 2", "3 1 7 2"), {"face 1 refers to vertex '7'", "0 to 3"}},
      {"range.wrl", replace(WRL, "0 1 2 -1", "0 1 5 -1"), {"refers to point 5 of 3"}},
  });
}

TEST_CASE("read_mesh: empty files and headers without a mesh") {
  check_cases({
      {"empty.obj", "", {"the file is empty"}},
      {"empty.ply", "", {"the file is empty"}},
      {"empty.off", "", {"the file is empty"}},
      {"empty.stl", "", {"the file is empty"}},
      {"empty.wrl", "", {"not a VRML 2.0 file"}},
      {"header_only.ply", ply_ascii(0, 0, ""), {"no vertices"}},
      {"header_only.off", "OFF\n0 0 0\n", {"no vertices"}},
      {"header_only.stl", "solid t\nendsolid t\n", {"no vertices"}},
      {"header_only_binary.stl", stl_binary(0, 0), {"no vertices"}},
      {"header_only.wrl", "#VRML V2.0 utf8\n", {"no IndexedFaceSet"}},
      {"comments_only.obj", "# nothing\n", {"no vertices"}},
  });
}

TEST_CASE("read_vrml on its own: the same damaged files") {
  TempDir dir;
  const auto vrml = [](const std::string& p) { return read_vrml(p); };
  expect_input_error(dir.write("t.wrl", WRL.substr(0, 70)), {"never closed"}, vrml);
  expect_input_error(dir.write("n.wrl", replace(WRL, "1 0 0,", "nan 0 0,")), {"non-finite"}, vrml);
  expect_input_error(dir.write("r.wrl", replace(WRL, "0 1 2 -1", "0 1 5 -1")), {"refers to point 5 of 3"}, vrml);
  expect_input_error(dir.write("h.wrl", "#VRML V2.0 utf8\n"), {"no IndexedFaceSet"}, vrml);
  expect_input_error(dir.write("e.wrl", ""), {"not a VRML 2.0 file"}, vrml);
}

TEST_CASE("read_mesh: a missing file and a folder are FileErrors with the path") {
  TempDir dir;
  const std::string missing = (dir.path / "missing.ply").string();
  try {
    read_mesh(missing);
    FAIL("read a missing file");
  } catch (const FileError& e) {
    CHECK(e.path == missing);
    CHECK(e.missing);
    CHECK(std::string(e.what()).find("no such file") != std::string::npos);
  }
  fs::create_directories(dir.path / "dir.obj");
  try {
    read_mesh((dir.path / "dir.obj").string());
    FAIL("read a folder");
  } catch (const FileError& e) {
    CHECK_FALSE(e.missing);
    CHECK(std::string(e.what()).find("folder") != std::string::npos);
  }
}

// One case per reader file (read_obj.cpp, read_off.cpp, read_ply.cpp, read_stl.cpp; read_vrml.cpp above),
// each on what only that format has, and the dispatch of read_mesh.cpp.

TEST_CASE("read_obj.cpp: polygons, texture coordinates per corner, negative indices") {
  TempDir dir;
  const MeshArrays m = read_mesh(dir.write(
      "uv.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\nf -4/-4 -2/-2 -1/-1\n"));
  CHECK(m.V.rows() == 4);
  CHECK(m.face_offsets == std::vector<int32_t>{0, 4, 7});
  CHECK(m.face_indices == std::vector<int32_t>{0, 1, 2, 3, 0, 2, 3});
  REQUIRE(m.uvs.size() == 14);
  CHECK(m.uvs[4] == 1.0f);   // the third corner's u
  CHECK(m.uvs[13] == 1.0f);  // the last corner's v
  expect_input_error(dir.write("corner.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1 2 3\n"), {"line 4"});
}

TEST_CASE("read_off.cpp: the keyword's layouts and binary OFF") {
  TempDir dir;
  const MeshArrays c = read_mesh(dir.write("c.off", "COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2\n"));
  CHECK(c.V.rows() == 3);
  CHECK(c.V.row(1) == Eigen::RowVector3d(1, 0, 0));
  std::string b = "OFF BINARY\n";
  for (int32_t v : {3, 1, 0}) append(b, v);
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}) append(b, v);
  for (int32_t v : {3, 0, 2, 1}) append(b, v);
  const MeshArrays m = read_mesh(dir.write("b.off", b));
  CHECK(m.V.row(2) == Eigen::RowVector3d(0, 1, 0));
  CHECK(m.face_indices == std::vector<int32_t>{0, 2, 1});
  expect_input_error(dir.write("k.off", "4OFF\n"), {"is not [ST][C][N]OFF"});
}

TEST_CASE("read_ply.cpp: ASCII, little- and big-endian binary give the same mesh") {
  TempDir dir;
  std::string big = ply_header("binary_big_endian", 4, 2);
  auto append_big = [&](auto value) {
    char bytes[sizeof(value)];
    std::memcpy(bytes, &value, sizeof(value));
    for (size_t i = sizeof(value); i-- > 0;) big += bytes[i];
  };
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 1.f, 1.f, 0.f}) append_big(v);
  for (const auto& f : {std::vector<int32_t>{0, 1, 2}, std::vector<int32_t>{1, 3, 2}}) {
    big += char(3);
    for (int32_t i : f) append_big(i);
  }
  const MeshArrays a = read_mesh(dir.write("a.ply", ply_ascii()));
  for (const std::string& name : {std::string("le.ply"), std::string("be.ply")}) {
    CAPTURE(name);
    const MeshArrays m = read_mesh(dir.write(name, name == "le.ply" ? ply_binary() : big));
    CHECK(m.V == a.V);
    CHECK(m.face_indices == a.face_indices);
    CHECK(m.face_offsets == a.face_offsets);
  }
  expect_input_error(dir.write("f.ply", replace(ply_ascii(), "ascii", "binary_middle_endian")), {"format"});
}

TEST_CASE("read_stl.cpp: ASCII and binary give the same triangle") {
  TempDir dir;
  const MeshArrays a = read_mesh(dir.write("a.stl", STL)), b = read_mesh(dir.write("b.stl", stl_binary()));
  CHECK(a.V == b.V);
  CHECK(a.face_indices == b.face_indices);
  CHECK(a.face_offsets == std::vector<int32_t>{0, 3});
}

TEST_CASE("read_mesh.cpp: the dispatch by extension, whatever its case, and the one list of extensions") {
  CHECK(mesh_extensions() == std::vector<std::string>{".obj", ".ply", ".off", ".stl", ".wrl", ".vrml"});
  TempDir dir;
  CHECK(read_mesh(dir.write("UPPER.OBJ", OBJ)).V.rows() == 4);
  CHECK(read_mesh(dir.write("a.VRML", WRL)).V.rows() == 3);
  expect_input_error(dir.write("a.xyz", OBJ), {"unsupported mesh format '.xyz'", "(readable: .obj, .ply, .off, .stl, .wrl, .vrml)"});
  expect_input_error(dir.write("empty.off", ""), {"the file is empty"});
}
