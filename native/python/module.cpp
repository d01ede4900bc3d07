// The Python face of the core: one submodule per stage (core, io, preprocess, register, model,
// synthesise), each bound in its bind_<stage>.cpp; numpy in, numpy out (python/arrays.h). C++
// errors arrive as facetensor.errors' classes with their .path. Long computations drop the GIL.
#include <string>

#include "arrays.h"

namespace py = pybind11;
using namespace facetensor;

namespace facetensor::python {
void bind_reconstruct_render(py::module_& m);  // the reconstruct submodule's depth render (dense landmarks)
}

namespace {

// The package the extension lives in: "facetensor" or "bl_ext.user_default.facetensor".
std::string& package_name() {
  static std::string name;
  return name;
}

// Raises facetensor.errors.<cls>(message, path), or the built-in `fallback` where the package's
// errors cannot be imported (the module loaded on its own).
void raise_error(const char* cls, PyObject* fallback, const char* message, const std::string& path) {
  try {
    py::object type = py::module_::import((package_name() + ".errors").c_str()).attr(cls);
    py::object error = type(message, path.empty() ? py::object(py::none()) : py::object(py::str(path)));
    PyErr_SetObject(type.ptr(), error.ptr());
  } catch (py::error_already_set&) {
    PyErr_SetString(fallback, message);
  }
}

}  // namespace

PYBIND11_MODULE(_native, m) {
  m.doc() = "facetensor's C++ core (Eigen, OpenMesh), one submodule per stage";
  const std::string name = py::str(m.attr("__name__"));
  package_name() = name.substr(0, name.rfind('.') == std::string::npos ? 0 : name.rfind('.'));

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const FileError& e) {
      if (e.missing)
        raise_error("MissingFileError", PyExc_FileNotFoundError, e.what(), e.path);
      else
        raise_error("FileError", PyExc_OSError, e.what(), e.path);
    } catch (const InputError& e) {
      raise_error("InputError", PyExc_ValueError, e.what(), e.path);
    }
  });

  auto core = m.def_submodule("core", "Poses, rotations and the thread policy");
  auto io = m.def_submodule("io", "Mesh files");
  auto preprocess = m.def_submodule("preprocess", "Cleaning of raw scans");
  auto register_ = m.def_submodule("register", "Nearest neighbours, closest points, rigid and non-rigid ICP");
  auto model = m.def_submodule("model", "PCA, mLDA, HOSVD and the tensor expression model");
  auto synthesise = m.def_submodule("synthesise", "Walks, thin-plate splines and deformation transfer");
  auto reconstruct = m.def_submodule("reconstruct", "From a photo's landmarks to a textured face: cameras, shape fit, texture, lighting");
  python::bind_core(core);
  python::bind_io(io);
  python::bind_preprocess(preprocess);
  python::bind_register(register_);
  python::bind_model(model);
  python::bind_synthesise(synthesise);
  python::bind_reconstruct(reconstruct);
  python::bind_reconstruct_texture(reconstruct);
  python::bind_reconstruct_render(reconstruct);
}
