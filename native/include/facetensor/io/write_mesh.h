#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "facetensor/io/mesh_arrays.h"

namespace facetensor {

// An OBJ's materials: the `mtllib` line naming the MTL file beside it (empty: none) and, per face,
// its material, an index into `names` (empty: no `usemtl` lines). The MTL file is the caller's.
struct ObjMaterials {
  std::string mtllib;
  std::vector<std::string> names;
  std::vector<int32_t> face_material;
};

// Wavefront OBJ, text: `v`, `vt` (deduplicated) and `f v/vt` lines. Positions are
// written with the shortest decimal form that reads back to the same float32. With materials, the
// faces are written material by material (in the order of their names, a `usemtl` line before
// each), in mesh order within one. Throws InputError for a face material that names none.
void write_obj(const std::string& path, const MeshArrays& mesh, const ObjMaterials& materials = {});

// PLY, binary little endian: float x y z per vertex, uchar/int face lists.
void write_ply(const std::string& path, const MeshArrays& mesh);

}  // namespace facetensor
