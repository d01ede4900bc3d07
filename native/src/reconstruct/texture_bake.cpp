#include "facetensor/reconstruct/texture_bake.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <thread>

#include <Eigen/Geometry>

#include "facetensor/core/checks.h"
#include "facetensor/core/errors.h"
#include "facetensor/core/rasterise.h"
#include "facetensor/core/threads.h"

namespace facetensor {

namespace {

// fn(begin, end) over [0, n) split into `threads` contiguous blocks.
template <typename Fn>
void parallel_blocks(long long n, int threads, Fn fn) {
  threads = int(std::max<long long>(1, std::min<long long>(threads, n / 4096 + 1)));
  if (threads == 1) return fn(0LL, n);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(fn, n * t / threads, n * (t + 1) / threads);
  for (auto& th : pool) th.join();
}

double smoothstep(double lo, double hi, double x) {
  const double t = std::clamp((x - lo) / (hi - lo), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Bilinear RGB in [0, 1] at pixel position p (pixel centres at + 0.5).
Eigen::Vector3f sample(const Image& im, const Eigen::Vector2d& p) {
  const double x = std::clamp(p.x() - 0.5, 0.0, double(im.width - 1));
  const double y = std::clamp(p.y() - 0.5, 0.0, double(im.height - 1));
  const int x0 = int(x), y0 = int(y);
  const int x1 = std::min(x0 + 1, im.width - 1), y1 = std::min(y0 + 1, im.height - 1);
  const float fx = float(x - x0), fy = float(y - y0);
  auto at = [&](int xx, int yy) {
    const std::uint8_t* px = &im.pixels[(size_t(yy) * im.width + xx) * im.channels];
    return im.channels >= 3 ? Eigen::Vector3f(px[0], px[1], px[2]) : Eigen::Vector3f(px[0], px[0], px[0]);
  };
  const Eigen::Vector3f top = (1 - fx) * at(x0, y0) + fx * at(x1, y0);
  const Eigen::Vector3f bottom = (1 - fx) * at(x0, y1) + fx * at(x1, y1);
  return ((1 - fy) * top + fy * bottom) / 255.0f;
}

// A box average of `values` over the texels inside the layout only (radius r), by summed areas.
std::vector<float> masked_box_blur(const std::vector<float>& values, const std::vector<std::int32_t>& triangle, int n,
                                   int r) {
  std::vector<double> sum(size_t(n + 1) * (n + 1), 0.0), count(size_t(n + 1) * (n + 1), 0.0);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const size_t k = size_t(i) * n + j, s = size_t(i + 1) * (n + 1) + j + 1;
      const bool inside = triangle[k] >= 0;
      sum[s] = (inside ? values[k] : 0.0) + sum[s - 1] + sum[s - n - 1] - sum[s - n - 2];
      count[s] = (inside ? 1.0 : 0.0) + count[s - 1] + count[s - n - 1] - count[s - n - 2];
    }
  std::vector<float> out(values.size(), 0.0f);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const int i0 = std::max(0, i - r), i1 = std::min(n, i + r + 1), j0 = std::max(0, j - r), j1 = std::min(n, j + r + 1);
      auto box = [&](const std::vector<double>& t) {
        return t[size_t(i1) * (n + 1) + j1] - t[size_t(i0) * (n + 1) + j1] - t[size_t(i1) * (n + 1) + j0] +
               t[size_t(i0) * (n + 1) + j0];
      };
      const double c = box(count);
      out[size_t(i) * n + j] = c > 0 ? float(box(sum) / c) : 0.0f;
    }
  return out;
}

void check_mesh(const Eigen::Ref<const RowMatrixXd>& vertices, const Eigen::Ref<const TriangleIndices>& triangles,
                const Eigen::Ref<const RowMatrixXd>& triangle_uvs, const Eigen::Ref<const TriangleIndices>& occluders) {
  if (vertices.rows() == 0 || !vertices.allFinite()) throw InputError("bake_texture: vertices must be finite and not empty");
  if (triangle_uvs.rows() != triangles.rows() || triangle_uvs.cols() != 6)
    throw InputError("bake_texture: triangle_uvs must be m x 6 (u, v of each corner) for the m = " +
                     std::to_string(triangles.rows()) + " triangles, got " + std::to_string(triangle_uvs.rows()) +
                     " x " + std::to_string(triangle_uvs.cols()));
  if (!triangle_uvs.allFinite()) throw InputError("bake_texture: triangle_uvs must be finite");
  for (const auto* t : {&triangles, &occluders})
    if (t->size() && (t->minCoeff() < 0 || t->maxCoeff() >= vertices.rows()))
      throw InputError("bake_texture: triangle indices must be in [0, " + std::to_string(vertices.rows()) + ")");
}

void check_image_and_options(const Image& image, const TextureBakeOptions& o) {
  if (image.width <= 0 || image.height <= 0 || image.channels < 1 || image.channels > 4 ||
      image.pixels.size() != size_t(image.width) * image.height * image.channels)
    throw InputError("bake_texture: the image must be H x W x C with 1-4 channels");
  if (o.size < 8 || o.size > 16384) throw InputError("bake_texture: size must be in [8, 16384], got " + std::to_string(o.size));
  if (!(o.grazing_cos >= 0 && o.grazing_cos < o.full_cos && o.full_cos <= 1))
    throw InputError("bake_texture: need 0 <= grazing_cos < full_cos <= 1");
  if (o.feather < 0 || o.dilate < 0 || !(o.depth_tolerance >= 0))
    throw InputError("bake_texture: feather, dilate and depth_tolerance must be >= 0");
}

// The mesh as the camera sees it: the vertices' pixels, depths, normals and directions to the
// camera, and the occluders' z-buffer with its depth slack.
struct View {
  RowMatrixXd pixels;
  Eigen::VectorXd depths;
  RowMatrixXd normals, to_camera;
  std::vector<float> zbuffer;  // the smallest depth of the occluders at every pixel (screen-space linear depth)
  double slack = 0;
};

View view_of(const Eigen::Ref<const RowMatrixXd>& vertices, const Eigen::Ref<const TriangleIndices>& triangles,
             const Eigen::Ref<const TriangleIndices>& occluders, const Camera& camera, const Image& image,
             const TextureBakeOptions& o) {
  View view;
  project(camera, vertices, view.pixels, view.depths);
  view.normals = vertex_normals(vertices, triangles);
  view.to_camera = directions_to_camera(camera, vertices);
  view.zbuffer = rasterise_depth(view.pixels, view.depths, occluders, image.width, image.height, /*keep_triangles=*/false).depth;
  const double diagonal = (vertices.colwise().maxCoeff() - vertices.colwise().minCoeff()).norm();
  view.slack = o.depth_tolerance * diagonal;
  return view;
}

// Which triangle covers each texel centre (u = (j + 0.5) / n, v = 1 - (i + 0.5) / n), and where in it.
void cover_texels(const Eigen::Ref<const TriangleIndices>& triangles, const Eigen::Ref<const RowMatrixXd>& triangle_uvs,
                  BakedTexture& t) {
  const int n = t.size;
  t.triangle.assign(size_t(n) * n, -1);
  t.barycentric.assign(size_t(n) * n * 3, 0.0f);
  for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
    Eigen::Vector2d q[3];
    for (int k = 0; k < 3; ++k) q[k] = {triangle_uvs(f, 2 * k) * n - 0.5, (1 - triangle_uvs(f, 2 * k + 1)) * n - 0.5};
    const double area = signed_area2(q[0], q[1], q[2]);
    if (std::abs(area) < 1e-14) continue;
    const int j0 = pixel_bound(std::floor(std::min({q[0].x(), q[1].x(), q[2].x()})), 0, n);
    const int j1 = pixel_bound(std::ceil(std::max({q[0].x(), q[1].x(), q[2].x()})), -1, n - 1);
    const int i0 = pixel_bound(std::floor(std::min({q[0].y(), q[1].y(), q[2].y()})), 0, n);
    const int i1 = pixel_bound(std::ceil(std::max({q[0].y(), q[1].y(), q[2].y()})), -1, n - 1);
    for (int i = i0; i <= i1; ++i)
      for (int j = j0; j <= j1; ++j) {
        const Eigen::Vector3d w = barycentric2(Eigen::Vector2d(j, i), q[0], q[1], q[2], area);
        if (w[0] < -1e-7 || w[1] < -1e-7 || w[2] < -1e-7) continue;
        const size_t k = size_t(i) * n + j;
        t.triangle[k] = std::int32_t(f);
        for (int c = 0; c < 3; ++c) t.barycentric[3 * k + c] = float(w[c]);
      }
  }
}

// Texel k's own view of the photo: its normal, and where the photo shows it its weight and colour.
void observe_texel(long long k, const Eigen::Ref<const TriangleIndices>& triangles, const View& view,
                   const Camera& camera, const Image& image, const TextureBakeOptions& o, BakedTexture& t,
                   std::vector<float>& seen) {
  const int f = t.triangle[k];
  if (f < 0) return;
  const float* w = &t.barycentric[3 * k];
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero(), towards = Eigen::Vector3d::Zero();
  double depth = 0;
  for (int c = 0; c < 3; ++c) {
    const int v = triangles(f, c);
    p += w[c] * view.pixels.row(v).transpose();
    depth += w[c] * view.depths[v];
    normal += w[c] * view.normals.row(v).transpose();
    towards += w[c] * view.to_camera.row(v).transpose();
  }
  if (normal.norm() == 0) return;
  normal.normalize();
  for (int c = 0; c < 3; ++c) t.normal[3 * k + c] = float(normal[c]);
  const double cosine = (camera.R * normal).dot(towards.normalized());
  const double weight = smoothstep(o.grazing_cos, o.full_cos, cosine);
  if (weight <= 0 || p.x() < 0 || p.y() < 0 || p.x() >= image.width || p.y() >= image.height) return;
  if (depth > view.zbuffer[size_t(p.y()) * image.width + size_t(p.x())] + view.slack) return;
  t.observed[k] = float(weight);
  const Eigen::Vector3f rgb = sample(image, p);
  for (int c = 0; c < 3; ++c) seen[3 * k + c] = rgb[c];
}

// The median colour of the well seen texels (weight >= 1/2, else any seen).
Eigen::Vector3d median_seen_colour(const std::vector<float>& observed, const std::vector<float>& seen) {
  Eigen::Vector3d out;
  std::vector<float> channel;
  for (int c = 0; c < 3; ++c) {
    channel.clear();
    for (size_t k = 0; k < observed.size(); ++k)
      if (observed[k] >= 0.5f) channel.push_back(seen[3 * k + c]);
    if (channel.empty())
      for (size_t k = 0; k < observed.size(); ++k)
        if (observed[k] > 0) channel.push_back(seen[3 * k + c]);
    if (channel.empty()) throw InputError("bake_texture: the photo shows none of the baked triangles (check the camera)");
    std::nth_element(channel.begin(), channel.begin() + channel.size() / 2, channel.end());
    out[c] = channel[channel.size() / 2];
  }
  return out;
}

}  // namespace

BakedTexture bake_texture(const Eigen::Ref<const RowMatrixXd>& vertices, const Eigen::Ref<const TriangleIndices>& triangles,
                          const Eigen::Ref<const RowMatrixXd>& triangle_uvs,
                          const Eigen::Ref<const TriangleIndices>& occluders, const Camera& camera, const Image& image,
                          const TextureBakeOptions& o) {
  check_mesh(vertices, triangles, triangle_uvs, occluders);
  check_image_and_options(image, o);
  const int threads = resolve_threads(o.threads, "bake_texture");
  const int n = o.size;
  const size_t texels = size_t(n) * n;
  const View view = view_of(vertices, triangles, occluders, camera, image, o);

  BakedTexture t;
  t.size = n;
  cover_texels(triangles, triangle_uvs, t);
  std::vector<float> seen(texels * 3, 0.0f);
  t.observed.assign(texels, 0.0f);
  t.normal.assign(texels * 3, 0.0f);
  parallel_blocks((long long)texels, threads, [&](long long begin, long long end) {
    for (long long k = begin; k < end; ++k) observe_texel(k, triangles, view, camera, image, o, t, seen);
  });
  // Fade the weight in from occlusion edges: inside a fully seen patch the local mean is 1; at its
  // edge it is 1/2, where the factor reaches 0.
  if (o.feather > 0) {
    const std::vector<float> mean = masked_box_blur(t.observed, t.triangle, n, o.feather);
    for (size_t k = 0; k < texels; ++k) t.observed[k] *= float(std::clamp(2.0 * mean[k] - 1.0, 0.0, 1.0));
  }
  t.fill_colour = median_seen_colour(t.observed, seen);
  t.seen = std::move(seen);
  t.colour = compose_texture(t, t.seen, t.fill_colour, o.mirror_fill, o.dilate, &t);
  return t;
}

namespace {

void check_compose(const BakedTexture& t, const std::vector<float>& own, int dilate) {
  const size_t texels = size_t(t.size) * t.size;
  if (t.triangle.size() != texels || t.observed.size() != texels)
    throw InputError("compose_texture: not a baked texture");
  if (own.size() != texels * 3)
    throw InputError("compose_texture: the colours must be size x size x 3 (" + std::to_string(texels * 3) +
                     " values), got " + std::to_string(own.size()));
  if (dilate < 0) throw InputError("compose_texture: dilate must be >= 0");
}

// Texel (i, j)'s colour: its own by its view weight w, its mirror's (weight wm) where that falls
// short, the fill colour for the rest. Returns w + wm, the photo's share.
double blend_texel(const BakedTexture& t, const std::vector<float>& own, const Eigen::Vector3d& fill_colour,
                   bool mirror_fill, int i, int j, Eigen::Vector3d& rgb, double& w, double& wm) {
  const int n = t.size;
  const size_t k = size_t(i) * n + j;
  w = t.observed[k];
  const size_t m = size_t(i) * n + (n - 1 - j);
  wm = mirror_fill && t.triangle[m] >= 0 ? (1 - w) * t.observed[m] : 0.0;
  const double total = w + wm;
  rgb = fill_colour;
  if (total > 0) {
    for (int c = 0; c < 3; ++c) rgb[c] = (w * own[3 * k + c] + wm * own[3 * m + c]) / total;
    rgb = total * rgb + (1 - total) * fill_colour;
  }
  return total;
}

// The mean colour of texel (i, j)'s known neighbours (8-connected); false when none is known.
bool known_neighbours_mean(const std::vector<float>& colour, const std::vector<char>& known, int n, int i, int j,
                           Eigen::Vector3f& mean) {
  Eigen::Vector3f sum = Eigen::Vector3f::Zero();
  int count = 0;
  for (int di = -1; di <= 1; ++di)
    for (int dj = -1; dj <= 1; ++dj) {
      const int ii = i + di, jj = j + dj;
      if (ii < 0 || jj < 0 || ii >= n || jj >= n || !known[size_t(ii) * n + jj]) continue;
      sum += Eigen::Map<const Eigen::Vector3f>(&colour[3 * (size_t(ii) * n + jj)]);
      ++count;
    }
  if (count) mean = sum / float(count);
  return count > 0;
}

// Grows the colours `dilate` texels past the islands' borders, then the fill colour everywhere
// else, so that filtered look-ups near a border do not mix in black.
void dilate_colours(std::vector<float>& colour, const std::vector<std::int32_t>& triangle, int n, int dilate,
                    const Eigen::Vector3d& fill_colour) {
  const size_t texels = size_t(n) * n;
  std::vector<char> known(texels);
  for (size_t k = 0; k < texels; ++k) known[k] = triangle[k] >= 0;
  for (int step = 0; step < dilate; ++step) {
    std::vector<char> next = known;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const size_t k = size_t(i) * n + j;
        Eigen::Vector3f mean;
        if (known[k] || !known_neighbours_mean(colour, known, n, i, j, mean)) continue;
        Eigen::Map<Eigen::Vector3f> target(&colour[3 * k]);
        target = mean;
        next[k] = 1;
      }
    known.swap(next);
  }
  for (size_t k = 0; k < texels; ++k)
    if (!known[k])
      for (int c = 0; c < 3; ++c) colour[3 * k + c] = float(fill_colour[c]);
}

}  // namespace

std::vector<float> compose_texture(const BakedTexture& t, const std::vector<float>& own,
                                   const Eigen::Vector3d& fill_colour, bool mirror_fill, int dilate,
                                   BakedTexture* counts) {
  check_compose(t, own, dilate);
  const int n = t.size;
  const size_t texels = size_t(n) * n;
  std::vector<float> colour(texels * 3, 0.0f);
  std::vector<float> confidence(texels, 0.0f);
  long long n_texels = 0, n_observed = 0, n_mirrored = 0, n_filled = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const size_t k = size_t(i) * n + j;
      if (t.triangle[k] < 0) continue;
      ++n_texels;
      Eigen::Vector3d rgb;
      double w, wm;
      confidence[k] = float(blend_texel(t, own, fill_colour, mirror_fill, i, j, rgb, w, wm));
      for (int c = 0; c < 3; ++c) colour[3 * k + c] = float(rgb[c]);
      n_observed += w > 0;
      n_mirrored += !(w > 0) && wm > 0;
      n_filled += !(w > 0) && !(wm > 0);
    }
  dilate_colours(colour, t.triangle, n, dilate, fill_colour);
  if (counts) {
    counts->confidence = std::move(confidence);
    counts->n_texels = n_texels, counts->n_observed = n_observed;
    counts->n_mirrored = n_mirrored, counts->n_filled = n_filled;
  }
  return colour;
}

RowMatrixXf texel_values(const BakedTexture& t, const Eigen::Ref<const TriangleIndices>& triangles,
                         const Eigen::Ref<const RowMatrixXf>& vertex_values) {
  const size_t texels = size_t(t.size) * t.size;
  if (t.triangle.size() != texels) throw InputError("texel_values: not a baked texture");
  RowMatrixXf out = RowMatrixXf::Zero(Eigen::Index(texels), vertex_values.cols());
  for (size_t k = 0; k < texels; ++k) {
    const int f = t.triangle[k];
    if (f < 0) continue;
    if (f >= triangles.rows()) throw InputError("texel_values: the triangles are not the ones baked");
    for (int c = 0; c < 3; ++c) {
      const int v = triangles(f, c);
      if (v < 0 || v >= vertex_values.rows())
        throw InputError("texel_values: vertex_values has " + std::to_string(vertex_values.rows()) +
                         " rows, the triangles index vertex " + std::to_string(v));
      out.row(Eigen::Index(k)) += t.barycentric[3 * k + c] * vertex_values.row(v);
    }
  }
  return out;
}

}  // namespace facetensor
