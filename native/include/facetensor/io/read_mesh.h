#pragma once
// Mesh files: OBJ and OFF (ASCII and binary) read here; PLY and STL through OpenMesh's format
// readers once the file has been checked in full (header counts against the file's size, every
// list length, index and coordinate); VRML 2.0 (.wrl) through read_vrml.h.
//
// OpenMesh never sees a file that has not passed those checks: its readers assert, hang or
// allocate whatever a header claims on files of a few bytes. Memory is bounded by the file's
// size. OpenMesh's own mesh kernel would re-order or duplicate vertices of non-manifold faces;
// correspondence work needs the file's vertex order kept exactly, so the readers feed a
// plain-array importer instead.
#include <string>
#include <vector>

#include "facetensor/io/mesh_arrays.h"

namespace facetensor {

// Throws FileError (missing, unreadable, or more than the memory there is) or InputError
// (malformed content), both naming the file; nothing else.
MeshArrays read_mesh(const std::string& path);

// The extensions read_mesh reads, lower case with the dot (".obj", ...), in one order: the one list
// of mesh formats (bound as _native.io.mesh_extensions(), facetensor.io.mesh.MESH_EXTENSIONS).
std::vector<std::string> mesh_extensions();

}  // namespace facetensor
