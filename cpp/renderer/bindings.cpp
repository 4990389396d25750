// pybind11 bindings of the renderer: module thinkhead_native._render.
//
// The module links neither libGL nor libOSMesa: GL entry points come from a get-proc-address
// callable of whatever context is current (an OSMesaContext here, or glfw.get_proc_address),
// and libOSMesa is dlopen()ed only when an OSMesaContext is made.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <string>
#include <tuple>
#include <vector>

#include "face_mesh.h"
#include "face_renderer.h"
#include "head_renderer.h"
#include "offscreen.h"
#include "osmesa_context.h"

namespace py = pybind11;
using namespace pybind11::literals;
using thinkhead::osmesa::Context;
using thinkhead::render::Cap;
using thinkhead::render::FaceRenderer;
using thinkhead::render::HeadRenderer;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using IntArray = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;
using ByteArray = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

void need_shape(const py::array& a, const char* name, std::initializer_list<py::ssize_t> shape, const char* expected) {
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  py::ssize_t i = 0;
  for (py::ssize_t s : shape) {
    if (ok && s >= 0 && a.shape(i) != s) ok = false;
    ++i;
  }
  if (!ok) throw py::value_error(std::string(name) + " must have shape " + expected + ", got " + shape_of(a));
}

void* proc_from_python(const char* name, void* user) {
  py::object& f = *static_cast<py::object*>(user);
  py::object r = f(name);
  if (r.is_none()) return nullptr;
  return reinterpret_cast<void*>(r.cast<std::uintptr_t>());
}

void* proc_from_osmesa(const char* name, void* user) { return static_cast<Context*>(user)->proc_address(name); }

// A caller's (H, W, 3) uint8 C-contiguous buffer, or a new one.
py::array_t<std::uint8_t> output_image(const py::object& out, int w, int h) {
  if (out.is_none()) return py::array_t<std::uint8_t>({h, w, 3});
  if (!py::isinstance<py::array_t<std::uint8_t>>(out))
    throw py::value_error("out must be a numpy uint8 array of shape (height, width, 3)");
  auto a = py::reinterpret_borrow<py::array_t<std::uint8_t>>(out);
  if (!(a.flags() & py::array::c_style) || !a.writeable())
    throw py::value_error("out must be a writable C-contiguous uint8 array");
  need_shape(a, "out", {h, w, 3}, ("(" + std::to_string(h) + ", " + std::to_string(w) + ", 3)").c_str());
  return a;
}

std::unique_ptr<FaceRenderer> make_renderer(py::object get_proc_address, const IntArray& triangles, int n_points,
                                            const std::vector<std::tuple<IntArray, int, float>>& caps, int width,
                                            int height, int samples, std::array<float, 3> background,
                                            std::array<float, 3> skin, bool edge_aa) {
  need_shape(triangles, "triangles", {-1, 3}, "(n, 3)");
  if (n_points < 1) throw py::value_error("n_points must be positive");
  std::vector<Cap> cs;
  for (const auto& [loop, material, depth] : caps) {
    if (loop.ndim() != 1) throw py::value_error("a cap loop must be 1-D");
    if (material != 1 && material != 2) throw py::value_error("cap material must be 1 (mouth) or 2 (eye)");
    cs.push_back(Cap{std::vector<std::int32_t>(loop.data(), loop.data() + loop.shape(0)), material, depth});
  }
  thinkhead::render::Options opt;
  opt.width = width;
  opt.height = height;
  opt.samples = samples;
  opt.background = background;
  opt.skin = skin;
  opt.edge_aa = edge_aa;
  const auto n_tris = static_cast<std::size_t>(triangles.shape(0));
  if (py::isinstance<Context>(get_proc_address)) {
    Context* ctx = get_proc_address.cast<Context*>();
    ctx->make_current();
    return std::make_unique<FaceRenderer>(proc_from_osmesa, ctx, triangles.data(), n_tris,
                                          static_cast<std::size_t>(n_points), std::move(cs), opt);
  }
  return std::make_unique<FaceRenderer>(proc_from_python, &get_proc_address, triangles.data(), n_tris,
                                        static_cast<std::size_t>(n_points), std::move(cs), opt);
}

py::array_t<float> mat(const glm::mat4& m) {
  py::array_t<float> a({4, 4});
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.mutable_at(r, c) = m[c][r];  // GLM is column-major
  return a;
}

std::unique_ptr<HeadRenderer> make_head_renderer(py::object get_proc_address, int width, int height, int samples,
                                                 std::array<float, 3> background) {
  if (py::isinstance<Context>(get_proc_address)) {
    Context* ctx = get_proc_address.cast<Context*>();
    ctx->make_current();
    return std::make_unique<HeadRenderer>(proc_from_osmesa, ctx, width, height, samples, background);
  }
  // The callable is used only while the constructor loads the entry points.
  return std::make_unique<HeadRenderer>(proc_from_python, &get_proc_address, width, height, samples, background);
}

glm::mat4 glm_of(const FloatArray& a, const char* name) {
  need_shape(a, name, {4, 4}, "(4, 4)");
  glm::mat4 m(1.0f);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m[c][r] = a.at(r, c);  // GLM is column-major
  return m;
}

// Each mesh's new vertices (None keeps the last), checked before any is used.
void set_all_vertices(HeadRenderer& r, const std::vector<py::object>& vertices) {
  if (vertices.size() != r.n_meshes())
    throw py::value_error("vertices: expected one array (or None) per mesh, " + std::to_string(r.n_meshes()) +
                          ", got " + std::to_string(vertices.size()));
  std::vector<FloatArray> arrays(vertices.size());
  for (std::size_t k = 0; k < vertices.size(); ++k) {
    if (vertices[k].is_none()) continue;
    arrays[k] = FloatArray::ensure(vertices[k]);
    if (!arrays[k]) throw py::value_error("vertices must be float arrays");
    const auto n = static_cast<py::ssize_t>(r.n_vertices(k));
    need_shape(arrays[k], ("vertices of mesh " + std::to_string(k)).c_str(), {n, 3},
               ("(" + std::to_string(n) + ", 3)").c_str());
  }
  py::gil_scoped_release release;
  for (std::size_t k = 0; k < arrays.size(); ++k)
    if (arrays[k]) r.set_vertices(k, arrays[k].data());
}

}  // namespace

PYBIND11_MODULE(_render, m) {
  m.doc() = "OpenGL face renderer (GL loaded at run time; OSMesa dlopen()ed on demand).";

  m.def("osmesa_load_error", &thinkhead::osmesa::load_error,
        "'' if libOSMesa can be opened, else why not (opens it on first call).");
  m.def("osmesa_library", &thinkhead::osmesa::library_name, "The libOSMesa file that was opened.");

  m.def(
      "osmesa_warm_up",
      [] {
        // Opening libOSMesa (and the LLVM it links) and making the first context sets up
        // llvmpipe's screen once per process; done here on any thread, the GIL released, so that
        // it can overlap the interpreter's imports. A failure is left for the real context.
        py::gil_scoped_release release;
        try {
          if (thinkhead::osmesa::load_error().empty()) Context warm(1, 1);
        } catch (const std::exception&) {
        }
      },
      "Open libOSMesa and make and free a 1x1 context (the GIL released): the one-time set-up of the "
      "software GL, ahead of the first renderer. Never raises.");

  py::class_<Context>(m, "OSMesaContext", "An offscreen OSMesa OpenGL 3.3 context (current once made).")
      .def(py::init<int, int>(), "width"_a = 1, "height"_a = 1)
      .def("make_current", &Context::make_current)
      .def("is_current", &Context::is_current)
      .def(
          "get_proc_address",
          [](const Context& c, const std::string& name) {
            return reinterpret_cast<std::uintptr_t>(c.proc_address(name.c_str()));
          },
          "name"_a)
      .def_property_readonly("profile", &Context::profile);

  m.def(
      "rgb_to_i420",
      [](const ByteArray& rgb, const py::object& out) {
        need_shape(rgb, "rgb", {-1, -1, 3}, "(height, width, 3)");
        const auto h = rgb.shape(0), w = rgb.shape(1);
        if (h < 2 || w < 2 || h % 2 || w % 2) throw py::value_error("rgb_to_i420 needs an even width and height");
        py::array_t<std::uint8_t> yuv;
        if (out.is_none()) {
          yuv = py::array_t<std::uint8_t>({h * 3 / 2, w});
        } else {
          if (!py::isinstance<py::array_t<std::uint8_t>>(out))
            throw py::value_error("out must be a numpy uint8 array of shape (height * 3 / 2, width)");
          yuv = py::reinterpret_borrow<py::array_t<std::uint8_t>>(out);
          if (!(yuv.flags() & py::array::c_style) || !yuv.writeable())
            throw py::value_error("out must be a writable C-contiguous uint8 array");
          need_shape(yuv, "out", {h * 3 / 2, w},
                     ("(" + std::to_string(h * 3 / 2) + ", " + std::to_string(w) + ")").c_str());
        }
        const std::uint8_t* src = rgb.data();
        std::uint8_t* dst = yuv.mutable_data();
        {
          py::gil_scoped_release release;
          thinkhead::render::rgb_to_i420(src, static_cast<int>(w), static_cast<int>(h), dst);
        }
        return yuv;
      },
      "rgb"_a, "out"_a = py::none(),
      "An (H, W, 3) uint8 RGB image as I420 (BT.601 limited range, ffmpeg's yuv420p): an (H * 3 / 2, W) "
      "uint8 array, the Y plane's H rows, then U and V (W/2 x H/2 each); W and H even. The GIL is released.");

  m.def(
      "vertex_normals",
      [](const FloatArray& points, const IntArray& triangles, float sign) {
        need_shape(points, "points", {-1, 3}, "(n, 3)");
        need_shape(triangles, "triangles", {-1, 3}, "(m, 3)");
        const auto n = static_cast<std::size_t>(points.shape(0));
        const std::int32_t* t = triangles.data();
        for (py::ssize_t i = 0; i < triangles.size(); ++i)
          if (t[i] < 0 || static_cast<std::size_t>(t[i]) >= n) throw py::value_error("triangle index out of range");
        py::array_t<float> out({static_cast<py::ssize_t>(n), py::ssize_t{3}});
        float* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          thinkhead::render::vertex_normals(points.data(), n, t, static_cast<std::size_t>(triangles.shape(0)), sign, o);
        }
        return out;
      },
      "points"_a, "triangles"_a, "sign"_a = 1.0f, "Area-weighted unit vertex normals (n, 3).");

  py::class_<FaceRenderer>(m, "FaceRenderer",
                           "Renders the face mesh into an offscreen framebuffer of the current context.")
      .def(py::init(&make_renderer), "get_proc_address"_a, "triangles"_a, "n_points"_a, "caps"_a, "width"_a, "height"_a,
           "samples"_a = 0, "background"_a = std::array<float, 3>{0.10f, 0.11f, 0.13f},
           "skin"_a = std::array<float, 3>{0.86f, 0.64f, 0.53f}, "edge_aa"_a = true)
      .def(
          "fit_camera",
          [](FaceRenderer& r, const FloatArray& points) {
            need_shape(points, "points", {static_cast<py::ssize_t>(r.n_points()), 3},
                       ("(" + std::to_string(r.n_points()) + ", 3)").c_str());
            r.fit_camera(points.data());
          },
          "points"_a)
      .def(
          "set_texture",
          [](FaceRenderer& r, const ByteArray& image, const FloatArray& uv) {
            need_shape(image, "texture", {-1, -1, 3}, "(height, width, 3)");
            need_shape(uv, "uv", {static_cast<py::ssize_t>(r.n_points()), 2},
                       ("(" + std::to_string(r.n_points()) + ", 2)").c_str());
            r.set_texture(image.data(), static_cast<int>(image.shape(1)), static_cast<int>(image.shape(0)), uv.data());
          },
          "image"_a, "uv"_a)
      .def("clear_texture", &FaceRenderer::clear_texture)
      .def(
          "render",
          [](FaceRenderer& r, const FloatArray& points, const py::object& out) {
            need_shape(points, "points", {static_cast<py::ssize_t>(r.n_points()), 3},
                       ("(" + std::to_string(r.n_points()) + ", 3)").c_str());
            auto img = output_image(out, r.width(), r.height());
            std::uint8_t* o = img.mutable_data();
            {
              py::gil_scoped_release release;
              r.render(points.data(), o);
            }
            return img;
          },
          "points"_a, "out"_a = py::none(), "Draw a frame; read it into out (H, W, 3) uint8, top row first.")
      .def(
          "render_only",
          [](FaceRenderer& r, const FloatArray& points) {
            need_shape(points, "points", {static_cast<py::ssize_t>(r.n_points()), 3},
                       ("(" + std::to_string(r.n_points()) + ", 3)").c_str());
            py::gil_scoped_release release;
            r.render(points.data(), nullptr);
          },
          "points"_a, "Draw a frame without reading it back (for a window).")
      .def(
          "draw_flat",
          [](FaceRenderer& r, const FloatArray& xy, std::array<float, 3> rgb, const py::object& out) {
            need_shape(xy, "xy", {-1, 3, 2}, "(n, 3, 2)");
            auto img = output_image(out, r.width(), r.height());
            r.draw_flat(xy.data(), static_cast<std::size_t>(xy.shape(0)), rgb, img.mutable_data());
            return img;
          },
          "xy"_a, "rgb"_a, "out"_a = py::none(),
          "Debug scene: flat triangles (n, 3, 2) in pixels (x right, y down) of one colour over the background.")
      .def("present", &FaceRenderer::present, "fb_width"_a, "fb_height"_a)
      .def("release", &FaceRenderer::release)
      .def_property_readonly("width", &FaceRenderer::width)
      .def_property_readonly("height", &FaceRenderer::height)
      .def_property_readonly("samples", &FaceRenderer::samples)
      .def_property_readonly("edge_aa", &FaceRenderer::edge_aa)
      .def_property_readonly("n_points", &FaceRenderer::n_points)
      .def_property_readonly("has_camera", &FaceRenderer::has_camera)
      .def_property_readonly("gl_version", &FaceRenderer::gl_version)
      .def_property_readonly("gl_renderer", &FaceRenderer::gl_renderer)
      .def_property_readonly("view", [](const FaceRenderer& r) { return mat(r.camera().view); })
      .def_property_readonly("projection", [](const FaceRenderer& r) { return mat(r.camera().proj); });

  py::enum_<thinkhead::render::MaterialKind>(m, "MaterialKind", "How a mesh is shaded.")
      .value("skin", thinkhead::render::MaterialKind::skin)
      .value("eye", thinkhead::render::MaterialKind::eye)
      .value("shaded", thinkhead::render::MaterialKind::shaded)
      .value("unlit", thinkhead::render::MaterialKind::unlit);

  py::class_<HeadRenderer>(m, "HeadRenderer",
                           "Renders several meshes with their own materials into an offscreen framebuffer.")
      .def(py::init(&make_head_renderer), "get_proc_address"_a, "width"_a, "height"_a, "samples"_a = 0,
           "background"_a = std::array<float, 3>{0.10f, 0.11f, 0.13f})
      .def(
          "add_mesh",
          [](HeadRenderer& r, const IntArray& triangles, int n_vertices, const py::object& uv,
             thinkhead::render::MaterialKind kind, std::array<float, 3> color, float specular, float alpha, bool cull) {
            need_shape(triangles, "triangles", {-1, 3}, "(n, 3)");
            if (n_vertices < 1) throw py::value_error("n_vertices must be positive");
            // A default-constructed array_t is an empty array, not a null handle: keep the
            // pointer apart so that "no uv" can never be read as n_vertices rows.
            FloatArray uvs;
            const float* uv_data = nullptr;
            if (!uv.is_none()) {
              uvs = FloatArray::ensure(uv);
              if (!uvs) throw py::value_error("uv must be a float array");
              need_shape(uvs, "uv", {n_vertices, 2}, ("(" + std::to_string(n_vertices) + ", 2)").c_str());
              uv_data = uvs.data();
            }
            thinkhead::render::Material mat{kind, color, specular, alpha, cull};
            return r.add_mesh(triangles.data(), static_cast<std::size_t>(triangles.shape(0)),
                              static_cast<std::size_t>(n_vertices), uv_data, mat);
          },
          "triangles"_a, "n_vertices"_a, "uv"_a, "kind"_a, "color"_a, "specular"_a = 0.1f, "alpha"_a = 1.0f,
          "cull"_a = false, "Add a mesh; returns its index (meshes are drawn in this order, translucent ones last).")
      .def(
          "set_normal_triangles",
          [](HeadRenderer& r, std::size_t mesh, const IntArray& triangles) {
            need_shape(triangles, "triangles", {-1, 3}, "(n, 3)");
            r.set_normal_triangles(mesh, triangles.data(), static_cast<std::size_t>(triangles.shape(0)));
          },
          "mesh"_a, "triangles"_a,
          "Compute the mesh's vertex normals from these triangles instead of the drawn ones (a level of detail).")
      .def(
          "set_texture",
          [](HeadRenderer& r, const ByteArray& image) {
            need_shape(image, "texture", {-1, -1, 3}, "(height, width, 3)");
            r.set_texture(image.data(), static_cast<int>(image.shape(1)), static_cast<int>(image.shape(0)));
          },
          "image"_a, "The skin's RGB texture (rows top first, v down).")
      .def("set_texture_level", &HeadRenderer::set_texture_level, "level"_a, "nearest"_a = false,
           "Sample one mipmap level bilinearly, or its nearest texel (cheaper); -1: trilinear over all levels.")
      .def(
          "set_eye",
          [](HeadRenderer& r, std::size_t mesh, std::array<float, 3> centre, std::array<float, 3> gaze,
             float iris_radius, float pupil_radius, std::array<float, 3> iris, std::array<float, 3> pupil) {
            if (mesh >= r.n_meshes()) throw py::value_error("no mesh " + std::to_string(mesh));
            r.set_eye(mesh, thinkhead::render::EyeShape{centre, gaze, iris_radius, pupil_radius, iris, pupil});
          },
          "mesh"_a, "centre"_a, "gaze"_a, "iris_radius"_a, "pupil_radius"_a, "iris"_a, "pupil"_a)
      .def(
          "set_visible",
          [](HeadRenderer& r, std::size_t mesh, bool visible) {
            if (mesh >= r.n_meshes()) throw py::value_error("no mesh " + std::to_string(mesh));
            r.set_visible(mesh, visible);
          },
          "mesh"_a, "visible"_a)
      .def(
          "set_draw_count",
          [](HeadRenderer& r, std::size_t mesh, std::size_t n) {
            if (mesh >= r.n_meshes()) throw py::value_error("no mesh " + std::to_string(mesh));
            r.set_draw_count(mesh, n);
          },
          "mesh"_a, "n"_a, "Draw only the mesh's first n triangles (more than it has: all).")
      .def(
          "set_camera",
          [](HeadRenderer& r, const FloatArray& view, const FloatArray& proj) {
            r.set_camera(glm_of(view, "view"), glm_of(proj, "projection"));
          },
          "view"_a, "projection"_a, "Row-major 4x4 view and projection matrices (GL conventions).")
      .def(
          "render",
          [](HeadRenderer& r, const std::vector<py::object>& vertices, const py::object& out) {
            set_all_vertices(r, vertices);
            auto img = output_image(out, r.width(), r.height());
            std::uint8_t* o = img.mutable_data();
            {
              py::gil_scoped_release release;
              r.render(o);
            }
            return img;
          },
          "vertices"_a, "out"_a = py::none(),
          "Draw a frame of every mesh's vertices (a list, None keeps a mesh's last); read it into out.")
      .def(
          "render_only",
          [](HeadRenderer& r, const std::vector<py::object>& vertices) {
            set_all_vertices(r, vertices);
            py::gil_scoped_release release;
            r.render(nullptr);
          },
          "vertices"_a, "Draw a frame without reading it back (for a window).")
      .def("set_ids", &HeadRenderer::set_ids, "on"_a,
           "On: render() draws the opaque meshes with their triangle numbers as colours (R the mesh's "
           "index + 1, G and B the triangle's index, low byte first; 0 where nothing is); exact without MSAA.")
      .def(
          "set_software",
          [](HeadRenderer& r, std::size_t mesh, bool on) {
            if (mesh >= r.n_meshes()) throw py::value_error("no mesh " + std::to_string(mesh));
            r.set_software(mesh, on);  // std::invalid_argument: ValueError
          },
          "mesh"_a, "on"_a,
          "On: a frame read back without MSAA or ids draws this opaque mesh (skin, shaded or unlit) on the CPU "
          "into what GL drew, the translucent meshes after it (faster for many tiny triangles).")
      .def(
          "software",
          [](const HeadRenderer& r, std::size_t mesh) {
            if (mesh >= r.n_meshes()) throw py::value_error("no mesh " + std::to_string(mesh));
            return r.software(mesh);
          },
          "mesh"_a, "Whether set_software put the mesh on the CPU.")
      .def("present", &HeadRenderer::present, "fb_width"_a, "fb_height"_a)
      .def("release", &HeadRenderer::release)
      .def_property_readonly("n_meshes", &HeadRenderer::n_meshes)
      .def_property_readonly("width", &HeadRenderer::width)
      .def_property_readonly("height", &HeadRenderer::height)
      .def_property_readonly("samples", &HeadRenderer::samples)
      .def_property_readonly("gl_version", &HeadRenderer::gl_version)
      .def_property_readonly("gl_renderer", &HeadRenderer::gl_renderer);
}
