#pragma once
// numpy <-> Eigen at the boundary, shared by the bind_<stage>.cpp files.
//
// In: an Array<T> is a C-contiguous, aligned numpy array of T. An argument of the right dtype,
// order and alignment is read in place; anything else is converted or copied first (numpy's
// require(a, dtype, ['C', 'A'])), so the views below never read misaligned memory.
// Out: results are classes whose Eigen members cross as numpy views of the result object
// (read-only, no copy), or buffers moved onto the heap and handed to numpy (give).
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "facetensor/core/errors.h"
#include "facetensor/core/types.h"
#include "facetensor/core/triangle_mesh.h"

namespace facetensor::python {

namespace py = pybind11;

template <typename T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

template <typename T>
struct Array {
  CArray<T> a;
  const T* data() const { return a.data(); }
  py::ssize_t ndim() const { return a.ndim(); }
  py::ssize_t shape(py::ssize_t k) const { return a.shape(k); }
  py::ssize_t size() const { return a.size(); }
};

// A copy of a when its data is not aligned for T (a view into a byte buffer at an odd offset).
template <typename T>
CArray<T> aligned(CArray<T> a) {
  if (reinterpret_cast<std::uintptr_t>(a.data()) % alignof(T) == 0) return a;
  CArray<T> copy(std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim()));
  std::memcpy(copy.mutable_data(), a.data(), size_t(a.size()) * sizeof(T));
  return copy;
}

template <typename T>
Eigen::Map<const RowMatrix<T>> matrix_view(const Array<T>& a, const char* what) {
  if (a.ndim() != 2)
    throw InputError(std::string(what) + " must be 2-D (samples x coordinates), got " + std::to_string(a.ndim()) + "-D");
  return {a.data(), a.shape(0), a.shape(1)};
}

template <typename T>
Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>> vector_view(const Array<T>& a, const char* what) {
  if (a.ndim() != 1) throw InputError(std::string(what) + " must be 1-D, got " + std::to_string(a.ndim()) + "-D");
  return {a.data(), a.shape(0)};
}

inline Eigen::Map<const RowMatrixXd> vertex_view(const Array<double>& vertices, const char* what = "vertices") {
  if (vertices.ndim() != 2 || vertices.shape(1) != 3) throw InputError(std::string(what) + " must be n x 3");
  return {vertices.data(), vertices.shape(0), 3};
}

inline Eigen::Map<const TriangleIndices> triangle_view(const Array<int>& triangles) {
  if (triangles.ndim() != 2 || triangles.shape(1) != 3) throw InputError("triangles must be m x 3");
  return {triangles.data(), triangles.shape(0), 3};
}

inline std::vector<int> to_labels(const Array<int>& a) {
  if (a.ndim() != 1) throw InputError("labels must be 1-D");
  return {a.data(), a.data() + a.shape(0)};
}

// C-order strides of a shape, in bytes.
inline std::vector<py::ssize_t> c_strides(const std::vector<py::ssize_t>& shape, py::ssize_t item) {
  std::vector<py::ssize_t> strides(shape.size());
  for (size_t i = shape.size(); i-- > 0;) {
    strides[i] = item;
    item *= shape[i];
  }
  return strides;
}

// Moves a container onto the heap and lets numpy own it.
template <typename Scalar, typename Container>
py::array_t<Scalar> give(Container&& c, std::vector<py::ssize_t> shape) {
  auto* heap = new Container(std::move(c));
  py::capsule owner(heap, [](void* p) { delete static_cast<Container*>(p); });
  return py::array_t<Scalar>(shape, c_strides(shape, sizeof(Scalar)), heap->data(), owner);
}

inline py::array_t<double> give(RowMatrixXd&& m) {
  const py::ssize_t r = m.rows(), c = m.cols();
  return give<double>(std::move(m), {r, c});
}

// A read-only numpy view of memory that `owner` (a Python object) keeps alive.
template <typename T>
py::array_t<T> view(const T* data, std::vector<py::ssize_t> shape, py::handle owner) {
  py::array_t<T> out(shape, c_strides(shape, sizeof(T)), data, owner);
  py::detail::array_proxy(out.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return out;
}

template <typename T>
py::array_t<T> view(const std::vector<T>& v, py::handle owner) {
  return view<T>(v.data(), {py::ssize_t(v.size())}, owner);
}

inline py::array_t<bool> bool_array(const std::vector<bool>& flags) {
  py::array_t<bool> out(py::ssize_t(flags.size()));
  bool* p = out.mutable_data();
  for (size_t i = 0; i < flags.size(); ++i) p[i] = flags[i];
  return out;
}

// A read-only property of class C: a view of the std::vector member `member`.
template <typename C, typename T>
auto vector_property(std::vector<T> C::*member) {
  return [member](py::object self) { return view<T>(self.cast<const C&>().*member, self); };
}

// Optional landmarks: template vertex indices (L) and their points (L x 3), both or neither.
std::pair<std::vector<int64_t>, RowMatrixXd> landmarks_from(const py::object& vertices, const py::object& points,
                                                            const std::string& where);

// The stages.
void bind_core(py::module_& m);
void bind_io(py::module_& m);
void bind_preprocess(py::module_& m);
void bind_register(py::module_& m);
void bind_model(py::module_& m);
void bind_synthesise(py::module_& m);
void bind_reconstruct(py::module_& m);
void bind_reconstruct_texture(py::module_& m);  // the reconstruct submodule's texture half

}  // namespace facetensor::python

namespace pybind11::detail {

template <typename T>
struct type_caster<facetensor::python::Array<T>> {
  using Inner = facetensor::python::CArray<T>;
  PYBIND11_TYPE_CASTER(facetensor::python::Array<T>, make_caster<Inner>::name);
  bool load(handle src, bool convert) {
    make_caster<Inner> inner;
    if (!inner.load(src, convert)) return false;
    value.a = facetensor::python::aligned<T>(cast_op<Inner&&>(std::move(inner)));
    return true;
  }
  static handle cast(const facetensor::python::Array<T>& src, return_value_policy, handle) {
    return src.a.inc_ref();
  }
};

}  // namespace pybind11::detail
