// reconstruct (texture part): images, texture baking and SH lighting (the camera: bind_reconstruct.cpp).
#include "arrays.h"
#include "facetensor/reconstruct/camera.h"
#include "facetensor/reconstruct/image.h"
#include "facetensor/reconstruct/lighting.h"
#include "facetensor/reconstruct/texture_bake.h"

namespace facetensor::python {

namespace {

py::array_t<std::uint8_t> image_array(Image&& image) {
  const std::vector<py::ssize_t> shape{image.height, image.width, image.channels};
  return give<std::uint8_t>(std::move(image.pixels), shape);
}

// An H x W x C (or H x W) uint8 array as an Image (a copy: the bake reads it many times).
Image image_from(const Array<std::uint8_t>& a) {
  if (a.ndim() != 2 && a.ndim() != 3) throw InputError("image must be H x W or H x W x C uint8");
  Image im;
  im.height = int(a.shape(0));
  im.width = int(a.shape(1));
  im.channels = a.ndim() == 3 ? int(a.shape(2)) : 1;
  if (im.channels < 1 || im.channels > 4) throw InputError("image must have 1-4 channels, got " + std::to_string(im.channels));
  im.pixels.assign(a.data(), a.data() + a.size());
  return im;
}

Eigen::Map<const RowMatrixXf> rows3(const Array<float>& a, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != 3) throw InputError(std::string(what) + " must be k x 3");
  return {a.data(), a.shape(0), 3};
}

ShCoefficients coefficients_from(const Array<double>& a) {
  if (a.ndim() != 2 || a.shape(0) != 9 || a.shape(1) != 3)
    throw InputError("lighting coefficients must be 9 x 3 (9 SH coefficients per colour channel)");
  ShCoefficients l;
  for (int i = 0; i < 9; ++i)
    for (int c = 0; c < 3; ++c) l(i, c) = a.data()[3 * i + c];
  return l;
}

py::array_t<double> coefficients_array(const ShCoefficients& l) {
  RowMatrixXd out = l;
  return give(std::move(out));
}

py::array_t<float> give_rows(RowMatrixXf&& m) {
  const py::ssize_t r = m.rows(), c = m.cols();
  return give<float>(std::move(m), {r, c});
}

}  // namespace

void bind_reconstruct_texture(py::module_& m) {
  m.attr("MAX_IMAGE_PIXELS") = kMaxImagePixels;
  m.def(
      "read_image",
      [](const std::string& path) {
        Image image;
        {
          py::gil_scoped_release nogil;
          image = read_image(path);
        }
        return image_array(std::move(image));
      },
      py::arg("path"), "A JPEG, PNG or PPM/PGM file as H x W x C uint8 (C = 1, 2, 3 or 4, as stored).");
  m.def(
      "write_png",
      [](const std::string& path, const Array<std::uint8_t>& pixels) {
        const Image im = image_from(pixels);
        py::gil_scoped_release nogil;
        write_png(path, im.pixels.data(), im.width, im.height, im.channels);
      },
      py::arg("path"), py::arg("pixels"), "Writes H x W (x C) uint8 pixels as a PNG, atomically.");

  py::class_<TextureBakeOptions>(m, "TextureBakeOptions")
      .def(py::init<>())
      .def_readwrite("size", &TextureBakeOptions::size, "texels along each side")
      .def_readwrite("grazing_cos", &TextureBakeOptions::grazing_cos, "view-angle cosine below which texels are dropped")
      .def_readwrite("full_cos", &TextureBakeOptions::full_cos, "cosine from which texels count fully")
      .def_readwrite("depth_tolerance", &TextureBakeOptions::depth_tolerance, "visibility slack / bounding-box diagonal")
      .def_readwrite("feather", &TextureBakeOptions::feather, "texels the weight fades in from an occlusion edge")
      .def_readwrite("mirror_fill", &TextureBakeOptions::mirror_fill, "fill unseen texels from u -> 1 - u")
      .def_readwrite("dilate", &TextureBakeOptions::dilate, "texels the colours grow past the islands")
      .def_readwrite("threads", &TextureBakeOptions::threads, "0: all this process may use");

  py::class_<BakedTexture>(m, "BakedTexture", "bake_texture's result: texture-space arrays, row 0 at v = 1.")
      .def_readonly("size", &BakedTexture::size)
      .def_property_readonly("colour", [](py::object self) {
        const auto& t = self.cast<const BakedTexture&>();
        return view<float>(t.colour.data(), {t.size, t.size, 3}, self);
      }, "size x size x 3 float32 RGB in [0, 1]")
      .def_property_readonly("seen", [](py::object self) {
        const auto& t = self.cast<const BakedTexture&>();
        return view<float>(t.seen.data(), {t.size, t.size, 3}, self);
      }, "size x size x 3 float32: each texel's own photo colour (0 where unseen), before mirror and fill")
      .def(
          "compose",
          [](const BakedTexture& t, const Array<float>& own, const Array<double>& fill_colour, bool mirror_fill,
             int dilate) {
            if (own.ndim() != 3 || own.shape(0) != t.size || own.shape(1) != t.size || own.shape(2) != 3)
              throw InputError("compose: colours must be size x size x 3");
            if (fill_colour.size() != 3) throw InputError("compose: fill_colour must have 3 entries");
            std::vector<float> colours(own.data(), own.data() + own.size());
            const Eigen::Vector3d fill(fill_colour.data()[0], fill_colour.data()[1], fill_colour.data()[2]);
            std::vector<float> out;
            {
              py::gil_scoped_release nogil;
              out = compose_texture(t, colours, fill, mirror_fill, dilate);
            }
            return give<float>(std::move(out), {t.size, t.size, 3});
          },
          py::arg("colours"), py::arg("fill_colour"), py::arg("mirror_fill") = true, py::arg("dilate") = 4,
          "Per-texel colours (size x size x 3, e.g. the albedo of `seen`) composed as the bake composes its "
          "own: view weights, mirror, fill colour, dilation.")
      .def_property_readonly("confidence", [](py::object self) {
        const auto& t = self.cast<const BakedTexture&>();
        return view<float>(t.confidence.data(), {t.size, t.size}, self);
      }, "size x size float32 in [0, 1]: the photo's share of the colour (own view or mirror)")
      .def_property_readonly("observed", [](py::object self) {
        const auto& t = self.cast<const BakedTexture&>();
        return view<float>(t.observed.data(), {t.size, t.size}, self);
      }, "size x size float32: the texel's own view weight")
      .def_property_readonly("normal", [](py::object self) {
        const auto& t = self.cast<const BakedTexture&>();
        return view<float>(t.normal.data(), {t.size, t.size, 3}, self);
      }, "size x size x 3 float32 unit normals (model axes), 0 outside the layout")
      .def_property_readonly("triangle", [](py::object self) {
        const auto& t = self.cast<const BakedTexture&>();
        return view<std::int32_t>(t.triangle.data(), {t.size, t.size}, self);
      }, "size x size int32: the baked triangle under each texel, -1 outside the layout")
      .def_property_readonly("barycentric", [](py::object self) {
        const auto& t = self.cast<const BakedTexture&>();
        return view<float>(t.barycentric.data(), {t.size, t.size, 3}, self);
      })
      .def_readonly("fill_colour", &BakedTexture::fill_colour, "the median colour of the seen texels")
      .def_readonly("n_texels", &BakedTexture::n_texels)
      .def_readonly("n_observed", &BakedTexture::n_observed)
      .def_readonly("n_mirrored", &BakedTexture::n_mirrored)
      .def_readonly("n_filled", &BakedTexture::n_filled)
      .def(
          "texel_values",
          [](const BakedTexture& t, const Array<int>& triangles, const Array<float>& values) {
            const auto tri = triangle_view(triangles);
            const auto v = matrix_view(values, "vertex_values");
            RowMatrixXf out;
            {
              py::gil_scoped_release nogil;
              out = texel_values(t, tri, v);
            }
            return give_rows(std::move(out));
          },
          py::arg("triangles"), py::arg("vertex_values"),
          "Per-vertex values (n x k) at every texel (size*size x k), 0 outside the layout.");

  m.def(
      "bake_texture",
      [](const Array<double>& vertices, const Array<int>& triangles, const Array<double>& triangle_uvs,
         const Array<int>& occluders, const Camera& camera, const Array<std::uint8_t>& image,
         const TextureBakeOptions& options) {
        const auto v = vertex_view(vertices);
        const auto t = triangle_view(triangles);
        const auto uv = matrix_view(triangle_uvs, "triangle_uvs");
        const auto o = triangle_view(occluders);
        const Image im = image_from(image);
        py::gil_scoped_release nogil;
        return bake_texture(v, t, uv, o, camera, im, options);
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("triangle_uvs"), py::arg("occluders"), py::arg("camera"),
      py::arg("image"), py::arg("options") = TextureBakeOptions(),
      "Bakes the photo into the UV layout of `triangles` (UVs m x 6, per corner), z-buffered against `occluders`.");

  py::class_<ShLightingOptions>(m, "ShLightingOptions")
      .def(py::init<>())
      .def_readwrite("trim", &ShLightingOptions::trim, "robust sigmas beyond which samples are dropped")
      .def_readwrite("trim_rounds", &ShLightingOptions::trim_rounds)
      .def_readwrite("regularisation", &ShLightingOptions::regularisation);
  py::class_<ShLighting>(m, "ShLighting", "fit_sh_lighting's result.")
      .def_property_readonly("coefficients", [](const ShLighting& l) { return coefficients_array(l.coefficients); },
                             "9 x 3: shading per unit albedo")
      .def_readonly("albedo", &ShLighting::albedo, "the one skin colour the fit assumes")
      .def_readonly("r2", &ShLighting::r2)
      .def_readonly("r2_channel", &ShLighting::r2_channel)
      .def_readonly("r2_all", &ShLighting::r2_all, "R^2 on every sample, the trimmed ones included")
      .def_readonly("n_samples", &ShLighting::n_samples)
      .def_readonly("n_used", &ShLighting::n_used)
      .def_readonly("direction", &ShLighting::direction, "unit direction of the first-order part (model axes)")
      .def_readonly("directional_ratio", &ShLighting::directional_ratio);
  m.def(
      "fit_sh_lighting",
      [](const Array<float>& colours, const Array<float>& normals, const ShLightingOptions& options) {
        const auto c = rows3(colours, "colours");
        const auto n = rows3(normals, "normals");
        py::gil_scoped_release nogil;
        return fit_sh_lighting(c, n, options);
      },
      py::arg("colours"), py::arg("normals"), py::arg("options") = ShLightingOptions(),
      "9 SH lighting coefficients per channel from skin samples (k x 3 colours, k x 3 unit normals).");
  m.def(
      "sh_basis",
      [](const Array<double>& normal) {
        if (normal.size() != 3) throw InputError("sh_basis: normal must have 3 entries");
        const Eigen::Matrix<double, 9, 1> b = sh_basis(Eigen::Vector3d(normal.data()[0], normal.data()[1], normal.data()[2]));
        return py::array_t<double>(9, b.data());
      },
      py::arg("normal"));
  m.def(
      "sh_shading",
      [](const Array<double>& coefficients, const Array<float>& normals) {
        return give_rows(sh_shading(coefficients_from(coefficients), rows3(normals, "normals")));
      },
      py::arg("coefficients"), py::arg("normals"));
  m.def(
      "remove_shading",
      [](const Array<float>& colours, const Array<float>& normals, const Array<double>& coefficients, double floor) {
        const auto l = coefficients_from(coefficients);
        const auto c = rows3(colours, "colours");
        const auto n = rows3(normals, "normals");
        RowMatrixXf out;
        {
          py::gil_scoped_release nogil;
          out = remove_shading(c, n, l, floor);
        }
        return give_rows(std::move(out));
      },
      py::arg("colours"), py::arg("normals"), py::arg("coefficients"), py::arg("floor") = 0.2,
      "colour / shading: the albedo (k x 3).");
  m.def(
      "apply_lighting",
      [](const Array<float>& albedo, const Array<float>& normals, const Array<double>& coefficients) {
        const auto l = coefficients_from(coefficients);
        const auto a = rows3(albedo, "albedo");
        const auto n = rows3(normals, "normals");
        RowMatrixXf out;
        {
          py::gil_scoped_release nogil;
          out = apply_lighting(a, n, l);
        }
        return give_rows(std::move(out));
      },
      py::arg("albedo"), py::arg("normals"), py::arg("coefficients"), "albedo * shading (k x 3), clipped to [0, 1].");
  m.def("neutral_lighting", []() { return coefficients_array(neutral_lighting()); },
        "9 x 3 coefficients that shade every normal by 1.");
}

}  // namespace facetensor::python
