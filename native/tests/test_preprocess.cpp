// preprocess/: clean_faces, the polygon cleaning before a Blender mesh is built.
#include <doctest/doctest.h>

#include <vector>

#include "facetensor/core/errors.h"
#include "facetensor/preprocess/clean_mesh.h"

using namespace facetensor;

namespace {

// A unit square of two triangles and a quad beside it (vertices 0-5), vertex 6 used by no face,
// vertex 7 on the edge 0-1; the faces given, with a UV per corner (its corner number twice).
MeshArrays square_mesh(const std::vector<std::vector<int32_t>>& faces) {
  MeshArrays m;
  m.face_offsets = {0};
  m.V.resize(8, 3);
  m.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 2, 0, 0, 2, 1, 0, 9, 9, 9, 0.5, 0, 0;
  for (const auto& f : faces) {
    for (int32_t v : f) {
      const float corner = float(m.face_indices.size());
      m.face_indices.push_back(v);
      m.uvs.insert(m.uvs.end(), {corner, corner});
    }
    m.face_offsets.push_back(int32_t(m.face_indices.size()));
  }
  return m;
}

}  // namespace

TEST_CASE("clean_faces: duplicates in any order, repeated vertices, no area and the vertices only they used go, the rest stays") {
  const MeshArrays m = square_mesh({{0, 1, 2}, {0, 2, 3}, {1, 4, 5, 2},  // the good faces
                                    {2, 1, 0},                            // the first, reversed
                                    {5, 2, 1, 4},                         // the quad, rotated
                                    {0, 0, 3},                            // a repeated vertex
                                    {0, 7, 1}});                          // collinear: no area
  const FaceCleaning c = clean_faces(m);
  CHECK(c.duplicate_faces == 2);
  CHECK(c.degenerate_faces == 2);
  CHECK(c.unused_vertices == 1);  // 7 (only by the collinear face); 6, loose in the input, stays
  CHECK(c.kept_face == std::vector<int64_t>{0, 1, 2});
  CHECK(c.kept_vertex == std::vector<int64_t>{0, 1, 2, 3, 4, 5, 6});
  CHECK(c.mesh.face_indices == std::vector<int32_t>{0, 1, 2, 0, 2, 3, 1, 4, 5, 2});
  CHECK(c.mesh.face_offsets == std::vector<int32_t>{0, 3, 6, 10});
  REQUIRE(c.mesh.uvs.size() == 20);
  CHECK(c.mesh.uvs[19] == 9.f);  // the quad's last corner is corner 9 of the input, as it was
  CHECK(c.mesh.V.rows() == 7);

  const FaceCleaning keep = clean_faces(m, 1e-8, false);
  CHECK(keep.unused_vertices == 0);
  CHECK(keep.mesh.V.rows() == 8);
  CHECK(keep.mesh.face_indices == c.mesh.face_indices);
}

TEST_CASE("clean_faces: nothing left, bad arguments and bad meshes throw InputError") {
  CHECK_THROWS_WITH_AS(clean_faces(square_mesh({{0, 0, 3}, {0, 7, 1}})),
                       "clean_faces: no face is left: 2 degenerate and 0 duplicate faces of 2", InputError);
  CHECK_THROWS_AS(clean_faces(square_mesh({{0, 1, 2}}), -1.0), InputError);
  MeshArrays bad = square_mesh({{0, 1, 8}});
  CHECK_THROWS_AS(clean_faces(bad), InputError);
  const FaceCleaning none = clean_faces(square_mesh({}));  // no faces: returned as it is
  CHECK(none.mesh.V.rows() == 8);
  CHECK(none.unused_vertices == 0);
}
