#pragma once
// Cleaning of raw triangle meshes (scans) before registration: degenerate
// faces, small disconnected pieces, spikes, small holes.
//
// Every step takes vertices (n x 3, finite) and triangles (m x 3, indices in
// [0, n)), and returns the cleaned arrays with the maps back to the input:
// kept_vertex[new] = old vertex (-1 for a vertex the step added) and
// kept_face[new] = old triangle (-1 for an added one), plus a count of what it
// removed (or filled). Bad input throws InputError.
#include <cstdint>
#include <string>
#include <vector>

#include "facetensor/core/triangle_mesh.h"  // TriangleIndices, validate_triangle_mesh
#include "facetensor/core/types.h"
#include "facetensor/io/mesh_arrays.h"

namespace facetensor {

struct CleanedMesh {
  RowMatrixXd vertices;
  TriangleIndices triangles;
  std::vector<int64_t> kept_vertex;  // new -> old vertex, -1 for added vertices
  std::vector<int64_t> kept_face;    // new -> old triangle, -1 for added triangles
  int64_t count = 0;                 // what the step removed (faces, components, vertices) or filled (holes)
  int64_t removed_vertices = 0;      // input vertices not kept
};

// The triangles with keep_face set (one flag per triangle); with drop_unreferenced, only the vertices
// they use (in their order), indices compacted; else every vertex (count = 0).
CleanedMesh keep_faces(const Eigen::Ref<const RowMatrixXd>& vertices,
                       const Eigen::Ref<const TriangleIndices>& triangles, const std::vector<char>& keep_face,
                       bool drop_unreferenced);

// Drops triangles with a repeated vertex or area < relative_area x (mean edge length)^2.
// Vertices are kept as they are (count = triangles removed).
CleanedMesh remove_degenerate_faces(const Eigen::Ref<const RowMatrixXd>& vertices,
                                    const Eigen::Ref<const TriangleIndices>& triangles,
                                    double relative_area = 1e-8);

// Connected components through shared vertices. A component is removed when it has fewer than
// min_vertices vertices or fewer than min_fraction x the largest's. Unreferenced vertices are
// dropped, indices compacted (count = components removed).
CleanedMesh remove_small_components(const Eigen::Ref<const RowMatrixXd>& vertices,
                                    const Eigen::Ref<const TriangleIndices>& triangles, int64_t min_vertices = 100,
                                    double min_fraction = 0.05);

// Per referenced vertex, d = |v - mean of its 1-ring (mesh neighbours)| and s = its mean edge length.
// Vertices with d > factor x median(s) are spike candidates; worst first, each is measured again
// against its neighbours not already taken as spikes, so a good vertex pulled up by a spike beside it
// is cleared. Spikes, the triangles using them and vertices left unreferenced are removed
// (count = spike vertices). The threshold uses the median spacing, not the median of d, so boundary
// vertices (d about half the spacing) stay while points several spacings off their surface go.
// The 1-ring, not Euclidean nearest neighbours: a spike that lands near another part of the surface
// is still far from its own neighbours.
CleanedMesh remove_spikes(const Eigen::Ref<const RowMatrixXd>& vertices,
                          const Eigen::Ref<const TriangleIndices>& triangles, double factor = 4.0);

// Boundary loops: chains of edges used by one triangle, each in the direction its triangle uses
// it (a loop's vertices, first not repeated). Longest first; ties by the smallest first vertex.
std::vector<std::vector<int32_t>> boundary_loops(const Eigen::Ref<const TriangleIndices>& triangles, int64_t n_vertices);

// Fills every boundary loop of at most max_edges edges except the longest (the outer boundary):
// a 3-edge loop by one triangle, a longer one by a fan around a new vertex at the loop's centroid,
// oriented like the surrounding triangles (count = holes filled). A loop that is not a closed chain of
// boundary edges (where neighbouring triangles disagree in orientation) is left open.
CleanedMesh fill_small_holes(const Eigen::Ref<const RowMatrixXd>& vertices,
                             const Eigen::Ref<const TriangleIndices>& triangles, int max_edges = 30);

// The steps above in a row, each switchable: degenerate faces, then spikes, then small components,
// then small holes, with their parameters' defaults.
struct CleanMeshOptions {
  bool degenerate = true;
  double relative_area = 1e-8;
  bool spikes = true;
  double spike_factor = 4.0;
  bool components = true;
  int64_t min_vertices = 100;
  double min_fraction = 0.05;
  bool holes = true;
  int max_hole_edges = 30;
};

struct CleaningStep {
  std::string name;  // "degenerate_faces", "spikes", "small_components" or "holes_filled"
  int64_t count = 0;  // that step's CleanedMesh::count
};

struct MeshCleaning {
  RowMatrixXd vertices;
  TriangleIndices triangles;
  std::vector<int64_t> kept_vertex;  // new -> input vertex, -1 for vertices a hole fill added
  std::vector<int64_t> kept_face;    // new -> input triangle, -1 for added triangles
  std::vector<int64_t> vertex_map;   // input -> new vertex, -1 if removed
  std::vector<CleaningStep> steps;   // the steps run, in order
};

// Runs the steps the options switch on, composing their index maps back to the input. Throws
// InputError for a bad mesh, or when no triangle is left before a step.
MeshCleaning clean_mesh(const Eigen::Ref<const RowMatrixXd>& vertices,
                        const Eigen::Ref<const TriangleIndices>& triangles,
                        const CleanMeshOptions& options = CleanMeshOptions());

// A polygon mesh (quads and n-gons kept, UVs and colours carried along) without the faces Blender
// refuses or that bound no surface, before a mesh object is built from it: faces with a repeated vertex
// or an area below relative_area x (mean edge length)^2 (as remove_degenerate_faces), faces using the
// same vertices as an earlier face in any order or direction (Blender's duplicate test; the first is
// kept), then, with drop_unused_vertices, the vertices that only removed faces used (a vertex the file
// itself leaves loose stays, so a clean mesh keeps its vertex count). What is kept keeps its order. A
// mesh without faces is returned as it is; throws InputError for a bad mesh or when no face is left.
struct FaceCleaning {
  MeshArrays mesh;
  std::vector<int64_t> kept_vertex;  // new -> input vertex
  std::vector<int64_t> kept_face;    // new -> input face
  int64_t degenerate_faces = 0;      // repeated vertex or (near) zero area
  int64_t duplicate_faces = 0;
  int64_t unused_vertices = 0;       // removed: used by removed faces only (0 when drop_unused_vertices is off)
};

FaceCleaning clean_faces(const MeshArrays& mesh, double relative_area = 1e-8, bool drop_unused_vertices = true);

}  // namespace facetensor
