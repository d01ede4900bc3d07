#include "facetensor/reconstruct/depth_render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "facetensor/core/errors.h"

namespace facetensor {

namespace {

constexpr int kMaxRenderSide = 8192;

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

// Barycentric coordinates of p in the 2D triangle (a, b, c) of signed double area `area`.
Eigen::Vector3d barycentric(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                            const Eigen::Vector2d& c, double area) {
  const double w0 = cross2(b - p, c - p) / area;
  const double w1 = cross2(c - p, a - p) / area;
  return {w0, w1, 1 - w0 - w1};
}

std::uint8_t to_byte(double x) { return std::uint8_t(std::lround(std::clamp(x, 0.0, 1.0) * 255.0)); }

// A pixel bound as an int within [lo, hi], clamped as a double first: a far-off vertex (a huge
// camera scale) must not overflow the cast.
int pixel_bound(double v, int lo, int hi) {
  return int(std::clamp(v, double(lo), double(hi)));
}

}  // namespace

DepthRender render_depth(const Eigen::Ref<const RowMatrixXd>& vertices, const Eigen::Ref<const TriangleIndices>& triangles,
                         const ScaledOrthographicCamera& camera, const Eigen::Ref<const RowMatrixXd>& vertex_colours,
                         const DepthRenderOptions& options) {
  validate_triangle_mesh(vertices, triangles, "render_depth");
  const int w = options.width, h = options.height;
  if (w < 1 || h < 1 || w > kMaxRenderSide || h > kMaxRenderSide)
    throw InputError("render_depth: width and height must be in 1.." + std::to_string(kMaxRenderSide) + ", got " +
                     std::to_string(w) + " x " + std::to_string(h));
  const bool coloured = vertex_colours.rows() > 0;
  if (coloured && (vertex_colours.rows() != vertices.rows() || vertex_colours.cols() != 3))
    throw InputError("render_depth: vertex_colours must be n x 3 (n = " + std::to_string(vertices.rows()) +
                     ") or empty, got " + std::to_string(vertex_colours.rows()) + " x " +
                     std::to_string(vertex_colours.cols()));
  if (!(camera.s > 0) || !std::isfinite(camera.s)) throw InputError("render_depth: the camera scale must be > 0");

  const RowMatrixXd pixels = project(camera, vertices);
  const Eigen::VectorXd depths = vertices * camera.R.row(2).transpose();
  const RowMatrixXd normals = vertex_normals(vertices, triangles);

  DepthRender out;
  out.width = w;
  out.height = h;
  const size_t n_pixels = size_t(w) * size_t(h);
  out.depth.assign(n_pixels, std::numeric_limits<float>::infinity());
  out.triangle.assign(n_pixels, -1);
  std::vector<float> bary(3 * n_pixels, 0.0f);
  for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
    const int a = triangles(f, 0), b = triangles(f, 1), c = triangles(f, 2);
    const Eigen::Vector2d pa = pixels.row(a), pb = pixels.row(b), pc = pixels.row(c);
    const double area = cross2(pb - pa, pc - pa);
    if (std::abs(area) < 1e-12) continue;
    // pixel (x, y) covers [x, x+1) x [y, y+1); its centre is at x + 0.5
    const int x0 = pixel_bound(std::floor(std::min({pa.x(), pb.x(), pc.x()}) - 0.5), 0, w);
    const int x1 = pixel_bound(std::ceil(std::max({pa.x(), pb.x(), pc.x()}) - 0.5), -1, w - 1);
    const int y0 = pixel_bound(std::floor(std::min({pa.y(), pb.y(), pc.y()}) - 0.5), 0, h);
    const int y1 = pixel_bound(std::ceil(std::max({pa.y(), pb.y(), pc.y()}) - 0.5), -1, h - 1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector3d wt = barycentric({x + 0.5, y + 0.5}, pa, pb, pc, area);
        if (wt.minCoeff() < -1e-9) continue;
        const float d = float(wt[0] * depths[a] + wt[1] * depths[b] + wt[2] * depths[c]);
        const size_t k = size_t(y) * w + x;
        if (!(d < out.depth[k])) continue;
        out.depth[k] = d;
        out.triangle[k] = std::int32_t(f);
        for (int j = 0; j < 3; ++j) bary[3 * k + j] = float(wt[j]);
      }
  }

  const Eigen::Vector3d light = (camera.R.transpose() * options.light).normalized();  // model axes
  out.image.resize(3 * n_pixels);
  for (size_t k = 0; k < n_pixels; ++k) {
    Eigen::Vector3d rgb = options.background;
    if (out.triangle[k] >= 0) {
      const auto tri = triangles.row(out.triangle[k]);
      Eigen::Vector3d normal = Eigen::Vector3d::Zero(), albedo = Eigen::Vector3d::Zero();
      for (int j = 0; j < 3; ++j) {
        normal += double(bary[3 * k + j]) * normals.row(tri[j]).transpose();
        albedo += double(bary[3 * k + j]) * (coloured ? Eigen::Vector3d(vertex_colours.row(tri[j]).transpose())
                                                      : options.albedo);
      }
      const double norm = normal.norm();
      // two-sided: a scan's triangles need not be wound consistently
      const double lambert = norm > 0 ? std::abs(normal.dot(light)) / norm : 0.0;
      rgb = albedo * (options.ambient + (1 - options.ambient) * lambert);
    }
    for (int j = 0; j < 3; ++j) out.image[3 * k + j] = to_byte(rgb[j]);
  }
  return out;
}

RowMatrixXd lift_points(const DepthRender& render, const Eigen::Ref<const RowMatrixXd>& vertices,
                        const Eigen::Ref<const TriangleIndices>& triangles, const ScaledOrthographicCamera& camera,
                        const Eigen::Ref<const RowMatrixXd>& points, const LiftOptions& options) {
  const int w = render.width, h = render.height;
  if (render.depth.size() != size_t(w) * size_t(h) || render.triangle.size() != render.depth.size())
    throw InputError("lift_points: the render is empty or inconsistent");
  validate_triangle_mesh(vertices, triangles, "lift_points");
  if (points.cols() != 2) throw InputError("lift_points: points must be k x 2 pixels");
  if (options.radius < 0 || !(options.max_slope > 0)) throw InputError("lift_points: radius >= 0 and max_slope > 0");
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
    const double area = cross2(pb - pa, pc - pa);
    if (std::abs(area) < 1e-12) continue;
    // The ray meets the plane of the drawn triangle (the point may lie a fraction of a pixel outside it).
    const Eigen::Vector3d wt = barycentric(p, pa, pb, pc, area);
    const Eigen::Vector3d X = wt[0] * vertices.row(tri[0]).transpose() + wt[1] * vertices.row(tri[1]).transpose() +
                              wt[2] * vertices.row(tri[2]).transpose();
    const double d = camera.R.row(2).dot(X);
    bool smooth = true;
    for (int dy = -options.radius; dy <= options.radius && smooth; ++dy)
      for (int dx = -options.radius; dx <= options.radius && smooth; ++dx) {
        const int xx = x + dx, yy = y + dy;
        if (xx < 0 || yy < 0 || xx >= w || yy >= h) { smooth = false; break; }
        const float dz = render.depth[size_t(yy) * w + xx];
        const double reach = std::hypot(xx + 0.5 - p.x(), yy + 0.5 - p.y()) + 1.0;  // pixels
        if (!std::isfinite(dz) || std::abs(double(dz) - d) > options.max_slope * reach * unit_per_pixel) smooth = false;
      }
    if (smooth) out.row(i) = X.transpose();
  }
  return out;
}

}  // namespace facetensor
