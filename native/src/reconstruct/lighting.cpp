#include "facetensor/reconstruct/lighting.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Dense>

#include "facetensor/core/errors.h"
#include "facetensor/core/threads.h"

namespace facetensor {

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

void check_rows(const Eigen::Ref<const RowMatrixXf>& a, const Eigen::Ref<const RowMatrixXf>& normals, const char* what) {
  if (a.cols() != 3 || normals.cols() != 3 || a.rows() != normals.rows())
    throw InputError(std::string(what) + ": colours and normals must both be k x 3 (got " + std::to_string(a.rows()) +
                     " x " + std::to_string(a.cols()) + " and " + std::to_string(normals.rows()) + " x " +
                     std::to_string(normals.cols()) + ")");
  if (!a.allFinite() || !normals.allFinite()) throw InputError(std::string(what) + ": colours and normals must be finite");
}

constexpr double kY0 = 0.282094791773878;

}  // namespace

Eigen::Matrix<double, 9, 1> sh_basis(const Eigen::Vector3d& n) {
  const double x = n.x(), y = n.y(), z = n.z();
  Eigen::Matrix<double, 9, 1> b;
  b << kY0, 0.488602511902920 * y, 0.488602511902920 * z, 0.488602511902920 * x, 1.092548430592079 * x * y,
      1.092548430592079 * y * z, 0.315391565252520 * (3 * z * z - 1), 1.092548430592079 * x * z,
      0.546274215296040 * (x * x - y * y);
  return b;
}

ShCoefficients neutral_lighting() {
  ShCoefficients l = ShCoefficients::Zero();
  l.row(0).setConstant(1 / kY0);
  return l;
}

namespace {

using Basis = std::vector<Eigen::Matrix<double, 9, 1>>;
using Colours = std::vector<Eigen::Vector3d>;

void check_lighting_inputs(const Eigen::Ref<const RowMatrixXf>& colours, const Eigen::Ref<const RowMatrixXf>& normals,
                           const ShLightingOptions& o) {
  check_rows(colours, normals, "fit_sh_lighting");
  const Eigen::Index k = colours.rows();
  if (k < 50) throw InputError("fit_sh_lighting: needs at least 50 skin samples, got " + std::to_string(k));
  if (!(o.trim > 0) || o.trim_rounds < 0 || !(o.regularisation >= 0))
    throw InputError("fit_sh_lighting: trim must be > 0, trim_rounds and regularisation >= 0");
}

// The per-channel median colour, kept above 0: the one albedo the fit starts from.
Eigen::Vector3d median_albedo(const Colours& y) {
  Eigen::Vector3d albedo;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> v(y.size());
    for (size_t i = 0; i < y.size(); ++i) v[i] = y[i][c];
    albedo[c] = std::max(median(v), 1e-6);
  }
  return albedo;
}

// The least-squares SH fit (colour = basis^T fit, albedo folded in) on the kept samples, the 8
// non-constant coefficients ridged relative to the constant one's normal-matrix entry.
Eigen::Matrix<double, 9, 3> solve_sh(const Basis& basis, const Colours& y, const std::vector<char>& keep,
                                     double regularisation) {
  Eigen::Matrix<double, 9, 9> normal_matrix = Eigen::Matrix<double, 9, 9>::Zero();
  Eigen::Matrix<double, 9, 3> rhs = Eigen::Matrix<double, 9, 3>::Zero();
  for (size_t i = 0; i < basis.size(); ++i)
    if (keep[i]) {
      const auto& b = basis[i];
      for (int r = 0; r < 9; ++r) {
        for (int q = 0; q <= r; ++q) normal_matrix(r, q) += b[r] * b[q];
        for (int c = 0; c < 3; ++c) rhs(r, c) += b[r] * y[i][c];
      }
    }
  for (int r = 0; r < 9; ++r)
    for (int q = r + 1; q < 9; ++q) normal_matrix(r, q) = normal_matrix(q, r);
  const double ridge = regularisation * normal_matrix(0, 0);
  for (int j = 1; j < 9; ++j) normal_matrix(j, j) += ridge;
  return normal_matrix.ldlt().solve(rhs);
}

// Keeps the samples whose luminance residual lies within trim robust sigmas (MAD) of the kept
// ones' median, both ways: highlights above, shadows below. False (keep unchanged) when the
// residuals have no spread; InputError when fewer than 50 samples would be left.
bool trim_samples(const std::vector<double>& residual, double trim, std::vector<char>& keep) {
  std::vector<double> kept;
  for (size_t i = 0; i < residual.size(); ++i)
    if (keep[i]) kept.push_back(residual[i]);
  const double centre = median(kept);
  for (double& r : kept) r = std::abs(r - centre);
  const double sigma = 1.4826 * median(kept);
  if (!(sigma > 0)) return false;
  long long used = 0;
  for (size_t i = 0; i < residual.size(); ++i) used += keep[i] = std::abs(residual[i] - centre) <= trim * sigma;
  if (used < 50) throw InputError("fit_sh_lighting: trimming left fewer than 50 samples");
  return true;
}

// R^2 of the fit per channel and pooled, on the kept samples and on all of them, and the count kept.
void goodness_of_fit(const Eigen::Matrix<double, 9, 3>& fit, const Basis& basis, const Colours& y,
                     const std::vector<char>& keep, ShLighting& out) {
  const size_t k = y.size();
  double ss_res = 0, ss_tot = 0, ss_res_all = 0, ss_tot_all = 0;
  for (int c = 0; c < 3; ++c) {
    double mean = 0, mean_all = 0;
    long long used = 0;
    for (size_t i = 0; i < k; ++i) {
      mean_all += y[i][c];
      if (keep[i]) mean += y[i][c], ++used;
    }
    mean /= double(std::max(1LL, used));
    mean_all /= double(k);
    double res = 0, tot = 0;
    for (size_t i = 0; i < k; ++i) {
      const double yi = y[i][c];
      const double e = yi - fit.col(c).dot(basis[i]);
      ss_res_all += e * e;
      ss_tot_all += (yi - mean_all) * (yi - mean_all);
      if (!keep[i]) continue;
      res += e * e;
      tot += (yi - mean) * (yi - mean);
    }
    ss_res += res, ss_tot += tot;
    out.r2_channel[c] = tot > 0 ? 1 - res / tot : 1.0;
    out.n_used = used;
  }
  out.r2 = ss_tot > 0 ? 1 - ss_res / ss_tot : 1.0;
  out.r2_all = ss_tot_all > 0 ? 1 - ss_res_all / ss_tot_all : 1.0;
}

// The direction: a first-order fit (constant + linear) of the luminance on the kept samples.
// On one face's hemisphere of normals the joint fit's first-order terms trade off against the
// second-order ones (z against 3z^2 - 1, x against xz), so they do not point at the light.
void light_direction(const Basis& basis, const Colours& y, const std::vector<char>& keep, ShLighting& out) {
  Eigen::Matrix4d n4 = Eigen::Matrix4d::Zero();
  Eigen::Vector4d r4 = Eigen::Vector4d::Zero();
  for (size_t i = 0; i < y.size(); ++i)
    if (keep[i]) {
      const Eigen::Vector4d b = basis[i].head<4>();
      n4 += b * b.transpose();
      r4 += b * (y[i].cwiseQuotient(out.albedo).mean());
    }
  const Eigen::Vector4d first_order = n4.ldlt().solve(r4);
  const Eigen::Vector3d first(first_order[3], first_order[1], first_order[2]);
  if (first.norm() > 0) out.direction = first.normalized();
  out.directional_ratio = std::abs(first_order[0]) > 0 ? first.norm() / std::abs(first_order[0]) : 0.0;
}

}  // namespace

ShLighting fit_sh_lighting(const Eigen::Ref<const RowMatrixXf>& colours, const Eigen::Ref<const RowMatrixXf>& normals,
                           const ShLightingOptions& o) {
  check_lighting_inputs(colours, normals, o);
  const Eigen::Index k = colours.rows();
  // Row-major samples and plain loops: the sums are 9 x 9, far too small to be worth a BLAS call.
  Basis basis(static_cast<size_t>(k));
  Colours y(static_cast<size_t>(k));
  for (Eigen::Index i = 0; i < k; ++i) {
    basis[size_t(i)] = sh_basis(normals.row(i).cast<double>().normalized());
    y[size_t(i)] = colours.row(i).cast<double>().transpose();
  }

  ShLighting out;
  out.n_samples = k;
  out.albedo = median_albedo(y);
  std::vector<char> keep(k, 1);
  Eigen::Matrix<double, 9, 3> fit;
  std::vector<double> residual(static_cast<size_t>(k));
  for (int round = 0; round <= o.trim_rounds; ++round) {
    fit = solve_sh(basis, y, keep, o.regularisation);
    for (Eigen::Index i = 0; i < k; ++i)
      residual[size_t(i)] = (y[size_t(i)] - fit.transpose() * basis[size_t(i)]).mean();
    if (round == o.trim_rounds || !trim_samples(residual, o.trim, keep)) break;
  }
  goodness_of_fit(fit, basis, y, keep, out);
  for (int c = 0; c < 3; ++c) out.coefficients.col(c) = fit.col(c) / out.albedo[c];
  light_direction(basis, y, keep, out);
  return out;
}

RowMatrixXf sh_shading(const ShCoefficients& l, const Eigen::Ref<const RowMatrixXf>& normals) {
  if (normals.cols() != 3) throw InputError("sh_shading: normals must be k x 3");
  if (!l.allFinite()) throw InputError("sh_shading: the lighting coefficients must be finite");
  RowMatrixXf out(normals.rows(), 3);
  const Eigen::Index k = normals.rows();
  const int threads = int(std::max<Eigen::Index>(1, std::min<Eigen::Index>(available_threads(), k / 65536 + 1)));
  auto block = [&](Eigen::Index begin, Eigen::Index end) {
    for (Eigen::Index i = begin; i < end; ++i) {
      const Eigen::Vector3d n = normals.row(i).cast<double>();
      if (n.squaredNorm() > 0)
        out.row(i) = (sh_basis(n.normalized()).transpose() * l).cast<float>();
      else
        out.row(i).setOnes();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(block, k * t / threads, k * (t + 1) / threads);
  block(0, k / threads);
  for (auto& th : pool) th.join();
  return out;
}

RowMatrixXf remove_shading(const Eigen::Ref<const RowMatrixXf>& colours, const Eigen::Ref<const RowMatrixXf>& normals,
                           const ShCoefficients& l, double floor) {
  check_rows(colours, normals, "remove_shading");
  if (!(floor > 0)) throw InputError("remove_shading: floor must be > 0");
  RowMatrixXf shading = sh_shading(l, normals);
  for (int c = 0; c < 3; ++c) {
    // the median of an evenly spaced subsample: a floor needs no exact median
    const Eigen::Index step = std::max<Eigen::Index>(1, shading.rows() / 65536);
    std::vector<double> v;
    for (Eigen::Index i = 0; i < shading.rows(); i += step) v.push_back(shading(i, c));
    const float low = float(floor * std::max(median(v), 1e-6));
    shading.col(c) = shading.col(c).cwiseMax(low);
  }
  return colours.cwiseQuotient(shading);
}

RowMatrixXf apply_lighting(const Eigen::Ref<const RowMatrixXf>& albedo, const Eigen::Ref<const RowMatrixXf>& normals,
                           const ShCoefficients& l) {
  check_rows(albedo, normals, "apply_lighting");
  return albedo.cwiseProduct(sh_shading(l, normals)).cwiseMax(0.0f).cwiseMin(1.0f);
}

}  // namespace facetensor
