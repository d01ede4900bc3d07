#pragma once
// A mesh rendered through a scaled-orthographic camera into a shaded image with a depth buffer, and
// 2D image points lifted back onto the mesh through that buffer (dense landmarks from a 2D detector
// run on the render: registration's "dense-mediapipe" cue).
//
// The render is a plain z-buffer of the triangles: every pixel centre keeps the nearest triangle,
// its barycentric coordinates and its camera depth d = R.row(2) . X (the camera's forward axis, so
// smaller is nearer). The shade is two-sided Lambert of the interpolated vertex normals under a
// light from the camera's side (tilted up a little so that the brows and nose cast relief),
// times a per-vertex albedo (the scan's vertex colour, or one skin tone).
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "facetensor/core/triangle_mesh.h"
#include "facetensor/core/types.h"
#include "facetensor/reconstruct/camera.h"

namespace facetensor {

struct DepthRenderOptions {
  int width = 512;
  int height = 512;
  double ambient = 0.25;  // the shade of a surface at a right angle to the light
  // Direction towards the light in camera axes (right, down, forward): in front, a little above.
  Eigen::Vector3d light = Eigen::Vector3d(0.0, -0.35, -1.0);
  Eigen::Vector3d albedo = Eigen::Vector3d(0.85, 0.68, 0.58);     // without vertex colours: a skin tone
  Eigen::Vector3d background = Eigen::Vector3d(0.2, 0.2, 0.2);
};

struct DepthRender {
  int width = 0;
  int height = 0;
  std::vector<float> depth;            // height x width camera depths, +inf where no triangle is drawn
  std::vector<std::int32_t> triangle;  // height x width, the triangle drawn at the pixel centre, or -1
  std::vector<std::uint8_t> image;     // height x width x 3, RGB
};

// vertices n x 3, triangles m x 3; vertex_colours: n x 3 RGB in [0, 1], or 0 rows for the options'
// albedo. Throws InputError for a bad mesh, colours of the wrong shape, or a size outside 1..8192.
DepthRender render_depth(const Eigen::Ref<const RowMatrixXd>& vertices, const Eigen::Ref<const TriangleIndices>& triangles,
                         const Camera& camera, const Eigen::Ref<const RowMatrixXd>& vertex_colours,
                         const DepthRenderOptions& options = {});

struct LiftOptions {
  // A point is kept only where every pixel within `radius` of it is drawn, and no depth there differs
  // from the point's by more than `max_slope` x the distance in model units (tan 76 degrees: steeper is
  // a silhouette or a fold, where a pixel's error moves the 3D point far).
  int radius = 2;
  double max_slope = 4.0;
};

// Image points (k x 2 pixels, x right, y down, pixel centres at + 0.5) lifted onto the rendered mesh:
// k x 3 model points, the exact intersection of each point's viewing ray with the triangle drawn there;
// rows of NaN where a point is off the image, off the mesh or at a depth discontinuity, or not finite.
// `vertices`, `triangles` and `camera` must be those of the render.
RowMatrixXd lift_points(const DepthRender& render, const Eigen::Ref<const RowMatrixXd>& vertices,
                        const Eigen::Ref<const TriangleIndices>& triangles, const Camera& camera,
                        const Eigen::Ref<const RowMatrixXd>& points, const LiftOptions& options = {});

}  // namespace facetensor
