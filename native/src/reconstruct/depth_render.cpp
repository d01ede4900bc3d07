#include "facetensor/reconstruct/depth_render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "facetensor/core/errors.h"
#include "facetensor/core/rasterise.h"

namespace facetensor {

namespace {

constexpr int kMaxRenderSide = 8192;

std::uint8_t to_byte(double x) { return std::uint8_t(std::lround(std::clamp(x, 0.0, 1.0) * 255.0)); }

void check_render(const Eigen::Ref<const RowMatrixXd>& vertices, const Eigen::Ref<const TriangleIndices>& triangles,
                  const Camera& camera, const Eigen::Ref<const RowMatrixXd>& vertex_colours,
                  const DepthRenderOptions& options) {
  validate_triangle_mesh(vertices, triangles, "render_depth");
  const int w = options.width, h = options.height;
  if (w < 1 || h < 1 || w > kMaxRenderSide || h > kMaxRenderSide)
    throw InputError("render_depth: width and height must be in 1.." + std::to_string(kMaxRenderSide) + ", got " +
                     std::to_string(w) + " x " + std::to_string(h));
  if (vertex_colours.rows() > 0 && (vertex_colours.rows() != vertices.rows() || vertex_colours.cols() != 3))
    throw InputError("render_depth: vertex_colours must be n x 3 (n = " + std::to_string(vertices.rows()) +
                     ") or empty, got " + std::to_string(vertex_colours.rows()) + " x " +
                     std::to_string(vertex_colours.cols()));
  if (camera.perspective) throw InputError("render_depth: the camera must be scaled orthographic");
  if (!(camera.s > 0) || !std::isfinite(camera.s)) throw InputError("render_depth: the camera scale must be > 0");
}

// The shade of pixel k, drawn with triangle `tri` at barycentric coordinates bary[3k..3k+2].
Eigen::Vector3d shade(const Eigen::Ref<const TriangleIndices>::ConstRowXpr& tri, const float* bary,
                      const RowMatrixXd& normals, const Eigen::Ref<const RowMatrixXd>& vertex_colours,
                      const Eigen::Vector3d& light, const DepthRenderOptions& options) {
  const bool coloured = vertex_colours.rows() > 0;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero(), albedo = Eigen::Vector3d::Zero();
  for (int j = 0; j < 3; ++j) {
    normal += double(bary[j]) * normals.row(tri[j]).transpose();
    albedo += double(bary[j]) * (coloured ? Eigen::Vector3d(vertex_colours.row(tri[j]).transpose()) : options.albedo);
  }
  const double norm = normal.norm();
  // two-sided: a scan's triangles need not be wound consistently
  const double lambert = norm > 0 ? std::abs(normal.dot(light)) / norm : 0.0;
  return albedo * (options.ambient + (1 - options.ambient) * lambert);
}

void check_lift(const DepthRender& render, const Eigen::Ref<const RowMatrixXd>& vertices,
                const Eigen::Ref<const TriangleIndices>& triangles, const Camera& camera,
                const Eigen::Ref<const RowMatrixXd>& points, const LiftOptions& options) {
  const int w = render.width, h = render.height;
  if (render.depth.size() != size_t(w) * size_t(h) || render.triangle.size() != render.depth.size())
    throw InputError("lift_points: the render is empty or inconsistent");
  validate_triangle_mesh(vertices, triangles, "lift_points");
  if (points.cols() != 2) throw InputError("lift_points: points must be k x 2 pixels");
  if (camera.perspective) throw InputError("lift_points: the camera must be scaled orthographic");
  if (options.radius < 0 || !(options.max_slope > 0)) throw InputError("lift_points: radius >= 0 and max_slope > 0");
}

// Whether every pixel within options.radius of pixel (x, y) is drawn at a depth within max_slope x
// the distance (model units) of d, the depth of the point p lands on.
bool smooth_around(const DepthRender& render, int x, int y, const Eigen::Vector2d& p, double d,
                   const LiftOptions& options, double unit_per_pixel) {
  const int w = render.width, h = render.height;
  for (int dy = -options.radius; dy <= options.radius; ++dy)
    for (int dx = -options.radius; dx <= options.radius; ++dx) {
      const int xx = x + dx, yy = y + dy;
      if (xx < 0 || yy < 0 || xx >= w || yy >= h) return false;
      const float dz = render.depth[size_t(yy) * w + xx];
      const double reach = std::hypot(xx + 0.5 - p.x(), yy + 0.5 - p.y()) + 1.0;  // pixels
      if (!std::isfinite(dz) || std::abs(double(dz) - d) > options.max_slope * reach * unit_per_pixel) return false;
    }
  return true;
}

}  // namespace

DepthRender render_depth(const Eigen::Ref<const RowMatrixXd>& vertices, const Eigen::Ref<const TriangleIndices>& triangles,
                         const Camera& camera, const Eigen::Ref<const RowMatrixXd>& vertex_colours,
                         const DepthRenderOptions& options) {
  check_render(vertices, triangles, camera, vertex_colours, options);
  const int w = options.width, h = options.height;
  const RowMatrixXd pixels = project(camera, vertices);
  const Eigen::VectorXd depths = vertices * camera.R.row(2).transpose();
  const RowMatrixXd normals = vertex_normals(vertices, triangles);

  DepthRaster raster = rasterise_depth(pixels, depths, triangles, w, h);
  DepthRender out;
  out.width = w;
  out.height = h;
  out.depth = std::move(raster.depth);
  out.triangle = std::move(raster.triangle);
  const std::vector<float>& bary = raster.barycentric;
  const size_t n_pixels = size_t(w) * size_t(h);

  const Eigen::Vector3d light = (camera.R.transpose() * options.light).normalized();  // model axes
  out.image.resize(3 * n_pixels);
  for (size_t k = 0; k < n_pixels; ++k) {
    const Eigen::Vector3d rgb = out.triangle[k] >= 0 ? shade(triangles.row(out.triangle[k]), &bary[3 * k], normals,
                                                             vertex_colours, light, options)
                                                     : options.background;
    for (int j = 0; j < 3; ++j) out.image[3 * k + j] = to_byte(rgb[j]);
  }
  return out;
}

RowMatrixXd lift_points(const DepthRender& render, const Eigen::Ref<const RowMatrixXd>& vertices,
                        const Eigen::Ref<const TriangleIndices>& triangles, const Camera& camera,
                        const Eigen::Ref<const RowMatrixXd>& points, const LiftOptions& options) {
  check_lift(render, vertices, triangles, camera, points, options);
  const int w = render.width, h = render.height;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  RowMatrixXd out = RowMatrixXd::Constant(points.rows(), 3, nan);
  const double unit_per_pixel = 1.0 / camera.s;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::Vector2d p = points.row(i).transpose();
    if (!(p.x() >= 0 && p.y() >= 0 && p.x() < w && p.y() < h)) continue;  // off the image, or NaN
    const int x = int(p.x()), y = int(p.y());
    const std::int32_t f = render.triangle[size_t(y) * w + x];
    if (f < 0 || f >= triangles.rows()) continue;
    const auto tri = triangles.row(f);
    const Eigen::Vector2d pa = camera.project(vertices.row(tri[0]).transpose());
    const Eigen::Vector2d pb = camera.project(vertices.row(tri[1]).transpose());
    const Eigen::Vector2d pc = camera.project(vertices.row(tri[2]).transpose());
    const double area = signed_area2(pa, pb, pc);
    if (std::abs(area) < 1e-12) continue;
    // The ray meets the plane of the drawn triangle (the point may lie a fraction of a pixel outside it).
    const Eigen::Vector3d wt = barycentric2(p, pa, pb, pc, area);
    const Eigen::Vector3d X = wt[0] * vertices.row(tri[0]).transpose() + wt[1] * vertices.row(tri[1]).transpose() +
                              wt[2] * vertices.row(tri[2]).transpose();
    if (smooth_around(render, x, y, p, camera.R.row(2).dot(X), options, unit_per_pixel)) out.row(i) = X.transpose();
  }
  return out;
}

}  // namespace facetensor
