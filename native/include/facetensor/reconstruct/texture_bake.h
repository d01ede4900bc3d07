#pragma once
// Baking a photo into a mesh's UV layout (one square texture tile, u and v in [0, 1]).
//
// Every texel of a baked triangle is traced to its point on the face, projected with the photo's
// camera and kept when (a) a z-buffer of the occluding triangles, drawn at the photo's
// resolution, shows that point and (b) the surface faces the camera: its weight ramps smoothly
// from 0 at `grazing_cos` (cosine of the viewing angle) to 1 at `full_cos`, and is feathered
// towards occlusion edges so that no hard seam is left. Texels the photo does not show take the
// mirror texel's colour (u -> 1 - u: ICT's face tile is left-right symmetric), blended by weight,
// and what is still unknown fades smoothly to the median colour of the seen texels.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "facetensor/core/types.h"
#include "facetensor/reconstruct/camera.h"
#include "facetensor/reconstruct/image.h"
#include "facetensor/register/rigid_icp.h"  // TriangleIndices

namespace facetensor {

struct TextureBakeOptions {
  int size = 1024;            // texels along each side
  double grazing_cos = 0.15;  // texels seen at a cosine below this (about 81 degrees) are dropped
  double full_cos = 0.5;      // and count fully from this cosine (60 degrees) on
  // Depth slack of the visibility test, as a fraction of the mesh's bounding-box diagonal.
  double depth_tolerance = 0.004;
  int feather = 8;            // texels over which the weight fades in from an occlusion edge
  bool mirror_fill = true;    // fill unseen texels from their mirror image u -> 1 - u
  int dilate = 4;             // texels the colours are grown beyond the UV islands (for filtering)
  int threads = 0;            // 0: all this process may use
};

struct BakedTexture {
  int size = 0;
  std::vector<float> colour;       // size x size x 3, RGB in [0, 1], row 0 at v = 1 (image order)
  std::vector<float> seen;         // size x size x 3, the texel's own photo colour (0 where unseen)
  std::vector<float> confidence;   // size x size, in [0, 1]: how much of the colour is the photo's
  std::vector<float> observed;     // size x size, the texel's own view weight (before mirroring)
  std::vector<float> normal;       // size x size x 3, the unit surface normal (model axes)
  std::vector<std::int32_t> triangle;  // size x size, the baked triangle under the texel, or -1
  std::vector<float> barycentric;  // size x size x 3, the texel's barycentric coordinates in it
  Eigen::Vector3d fill_colour = Eigen::Vector3d::Zero();  // the median colour of the seen texels
  long long n_texels = 0;    // texels inside the layout
  long long n_observed = 0;  // of them, seen in the photo (weight > 0)
  long long n_mirrored = 0;  // not seen, but filled from their mirror
  long long n_filled = 0;    // neither: the fill colour
};

// vertices: n x 3 (model units); triangles: m x 3, the ones baked; triangle_uvs: m x 6 (u0 v0 u1
// v1 u2 v2, per corner, in [0, 1]); occluders: the triangles that may hide others (usually all of
// the mesh's); image: 1-4 channels (grey is repeated, alpha ignored).
BakedTexture bake_texture(const Eigen::Ref<const RowMatrixXd>& vertices, const Eigen::Ref<const TriangleIndices>& triangles,
                          const Eigen::Ref<const RowMatrixXd>& triangle_uvs,
                          const Eigen::Ref<const TriangleIndices>& occluders, const Camera& camera, const Image& image,
                          const TextureBakeOptions& options = {});

// A texture from per-texel colours the way the bake composes its own (size x size x 3): each
// texel's colour by its view weight, the mirror texel's where that falls short, `fill_colour`
// where neither saw it, grown `dilate` texels past the islands. For the albedo: the shading is
// divided out of `seen` with each texel's own normal, then mirrored, so a mirrored cheek does not
// carry the other cheek's light. With `counts`, its confidence and texel counts are set too.
std::vector<float> compose_texture(const BakedTexture& texture, const std::vector<float>& own,
                                   const Eigen::Vector3d& fill_colour, bool mirror_fill, int dilate,
                                   BakedTexture* counts = nullptr);

// Per-vertex values (n x k) interpolated at every texel of a baked texture: size*size x k, zero
// outside the layout (for masks and other vertex attributes in texture space).
RowMatrixXf texel_values(const BakedTexture& texture, const Eigen::Ref<const TriangleIndices>& triangles,
                         const Eigen::Ref<const RowMatrixXf>& vertex_values);

}  // namespace facetensor
