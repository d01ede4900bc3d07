#pragma once
// Illumination: second-order spherical-harmonic (SH) lighting of a Lambertian face
// (Ramamoorthi & Hanrahan 2001; Basri & Jacobs 2003). A texel's colour is
//     colour_c = albedo_c * shading_c(n),   shading_c(n) = sum_k l_kc Y_k(n),
// the 9 real SH functions Y_k of the unit normal n (order: 1; y, z, x; xy, yz, 3z^2 - 1, xz,
// x^2 - y^2, with their usual constants), so the coefficients l (9 x 3) fold in the Lambertian
// convolution. The fit starts from one albedo colour for all of the skin (the median), so the
// lighting is the smooth part of the shading; outliers (specular highlights above, cast shadows
// below) are trimmed by a robust threshold and the fit repeated.
#include <Eigen/Core>

#include "facetensor/core/types.h"

namespace facetensor {

using ShCoefficients = Eigen::Matrix<double, 9, 3>;

// The 9 SH functions at a unit normal.
Eigen::Matrix<double, 9, 1> sh_basis(const Eigen::Vector3d& n);

struct ShLightingOptions {
  double trim = 2.5;        // drop samples whose residual exceeds this many robust sigmas (MAD)
  int trim_rounds = 3;      // fit, trim, refit
  double regularisation = 1e-6;  // ridge on the 8 non-constant coefficients (relative), for thin normal spreads
};

struct ShLighting {
  ShCoefficients coefficients = ShCoefficients::Zero();  // shading per unit albedo
  Eigen::Vector3d albedo = Eigen::Vector3d::Zero();      // the one skin colour the fit assumes
  double r2 = 0;            // of the colours on the kept samples, all channels pooled
  Eigen::Vector3d r2_channel = Eigen::Vector3d::Zero();
  double r2_all = 0;        // on every sample, the trimmed ones included
  long long n_samples = 0;
  long long n_used = 0;     // after trimming
  // Where the light comes from (unit, model axes): of a first-order fit (constant + linear) of the
  // luminance on the kept samples, since on a face's hemisphere of normals the joint fit's
  // first-order terms trade off against its second-order ones.
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  double directional_ratio = 0;  // |linear| / constant of that first-order fit
};

// colours: k x 3 (linear or not: the fit is the same), normals: k x 3 unit, of the skin samples.
ShLighting fit_sh_lighting(const Eigen::Ref<const RowMatrixXf>& colours, const Eigen::Ref<const RowMatrixXf>& normals,
                           const ShLightingOptions& options = {});

// shading_c(n) for every normal: k x 3.
RowMatrixXf sh_shading(const ShCoefficients& coefficients, const Eigen::Ref<const RowMatrixXf>& normals);

// colour / shading (the albedo), shading clamped from below at `floor` times its median so that
// dark, badly lit texels do not blow up; rows whose normal is zero are copied.
RowMatrixXf remove_shading(const Eigen::Ref<const RowMatrixXf>& colours, const Eigen::Ref<const RowMatrixXf>& normals,
                           const ShCoefficients& coefficients, double floor = 0.2);

// albedo * shading: re-lit colours (k x 3), clipped to [0, 1]; rows whose normal is zero are copied.
RowMatrixXf apply_lighting(const Eigen::Ref<const RowMatrixXf>& albedo, const Eigen::Ref<const RowMatrixXf>& normals,
                           const ShCoefficients& coefficients);

// Light that shades every normal by 1 (re-lighting with it gives the albedo itself).
ShCoefficients neutral_lighting();

}  // namespace facetensor
