// pybind11 bindings of the C++ kernels: module thinkhead_native._core.
//
// This file only converts arrays, checks their shapes, releases the GIL around the
// kernels and maps C++ exceptions (std::invalid_argument -> ValueError). The kernels
// themselves live in plain C++ files beside it and know nothing of Python.
#include <pybind11/numpy.h>
#include <pybind11/operators.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <climits>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "generator.h"
#include "generator_options.h"
#include "retarget.h"
#include "segment_index.h"
#include "selection.h"
#include "sliding_window.h"
#include "spline_resample.h"
#include "stream.h"
#include "warp_blend.h"

namespace py = pybind11;
using namespace pybind11::literals;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using U8Array = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;
using I32Array = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;
using I64Array = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

template <typename T>
py::array_t<T> to_numpy(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

void need_1d(const py::array& a, const char* name, py::ssize_t n = -1) {
  if (a.ndim() != 1) throw py::value_error(std::string(name) + " must be 1-D");
  if (n >= 0 && a.shape(0) != n) {
    throw py::value_error(std::string(name) + " must have " + std::to_string(n) + " values, got " +
                          std::to_string(a.shape(0)));
  }
}

// The generator's graded context table: (40, 40) float32.
thinkhead::Span<const float> distance_span(const FloatArray& d) {
  if (d.ndim() != 2 || d.shape(0) != thinkhead::kNumPhones || d.shape(1) != thinkhead::kNumPhones) {
    throw py::value_error("distance must be a (40, 40) table");
  }
  return {d.data(), static_cast<std::size_t>(d.size())};
}

// (frames, channels) view of a 1-D or 2-D trajectory.
struct Traj {
  const float* data;
  std::size_t n, ch;
  bool one_d;
};

Traj as_traj(const FloatArray& a, const char* name) {
  if (a.ndim() == 1) return {a.data(), static_cast<std::size_t>(a.shape(0)), 1, true};
  if (a.ndim() == 2) {
    return {a.data(), static_cast<std::size_t>(a.shape(0)), static_cast<std::size_t>(a.shape(1)), false};
  }
  throw py::value_error(std::string(name) + " must be 1-D (frames) or 2-D (frames, channels), got " +
                        std::to_string(a.ndim()) + "-D");
}

FloatArray new_like(const Traj& t, std::size_t m) {
  if (t.one_d) return FloatArray({static_cast<py::ssize_t>(m)});
  return FloatArray({static_cast<py::ssize_t>(m), static_cast<py::ssize_t>(t.ch)});
}

FloatArray spline_resample(const FloatArray& traj, double rate_in, double rate_out) {
  const Traj t = as_traj(traj, "traj");
  const std::size_t m = thinkhead::resampled_length(t.n, rate_in, rate_out);
  FloatArray out = new_like(t, m);
  float* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    thinkhead::quadratic_spline_resample(t.data, t.n, t.ch, rate_in, rate_out, o);
  }
  return out;
}

FloatArray spline_at_times(const FloatArray& traj, double rate_in, const DoubleArray& times) {
  const Traj t = as_traj(traj, "traj");
  if (times.ndim() != 1) throw py::value_error("times must be 1-D");
  const auto m = static_cast<std::size_t>(times.shape(0));
  FloatArray out = new_like(t, m);
  float* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    thinkhead::quadratic_spline_at_times(t.data, t.n, t.ch, rate_in, times.data(), m, o);
  }
  return out;
}

// Upsamples every trajectory of a database in one call, into the caller's `out`.
void spline_resample_batch(const FloatArray& y, const I64Array& src_offsets, double rate_in, double rate_out,
                           py::array_t<float, py::array::c_style> out, const I64Array& out_offsets) {
  if (y.ndim() != 2 || out.ndim() != 2 || out.shape(1) != y.shape(1)) {
    throw py::value_error("y and out must be 2-D (frames, channels) with the same channels");
  }
  if (src_offsets.ndim() != 1 || out_offsets.ndim() != 1 || src_offsets.shape(0) != out_offsets.shape(0) ||
      src_offsets.shape(0) < 1) {
    throw py::value_error("src_offsets and out_offsets must be 1-D of the same length S + 1");
  }
  const auto S = static_cast<std::size_t>(src_offsets.shape(0) - 1);
  const std::int64_t* so = src_offsets.data();
  const std::int64_t* oo = out_offsets.data();
  for (std::size_t s = 0; s < S; ++s) {
    if (so[s] < 0 || so[s + 1] < so[s] || so[s + 1] > y.shape(0) || oo[s] < 0 || oo[s + 1] < oo[s] ||
        oo[s + 1] > out.shape(0)) {
      throw py::value_error("offsets out of range at trajectory " + std::to_string(s));
    }
  }
  const auto ch = static_cast<std::size_t>(y.shape(1));
  float* o = out.mutable_data();
  py::gil_scoped_release release;
  thinkhead::quadratic_spline_resample_batch(y.data(), so, S, ch, rate_in, rate_out, o, oo);
}

// -- GeneratorOptions: every field through GeneratorOptions::VisitFields ------------------------

using thinkhead::ContextCost;
using thinkhead::GeneratorOptions;
using thinkhead::Selection;
using thinkhead::Warp;

template <class T>
using FieldType = std::decay_t<decltype(std::declval<GeneratorOptions&>().*std::declval<T>())>;

[[noreturn]] void bad_field(const char* name, const std::string& expected, py::handle v) {
  throw py::value_error(std::string("GeneratorOptions.") + name + " must be " + expected + ", got " +
                        py::repr(v).cast<std::string>());
}

// A Python value for a field: ints (no bools, no floats) for the integer fields, numbers for
// the real ones, the enum or its lowercase name for selection and warp.
template <class T>
T field_from(py::handle v, const char* name);

template <>
int field_from<int>(py::handle v, const char* name) {
  if (PyBool_Check(v.ptr()) || !PyIndex_Check(v.ptr())) bad_field(name, "an integer", v);
  const long long x = PyLong_AsLongLong(py::reinterpret_steal<py::object>(PyNumber_Index(v.ptr())).ptr());
  if (PyErr_Occurred() || x < INT_MIN || x > INT_MAX) {
    PyErr_Clear();
    bad_field(name, "an integer in the int range", v);
  }
  return static_cast<int>(x);
}

template <>
double field_from<double>(py::handle v, const char* name) {
  if (PyBool_Check(v.ptr()) || !PyNumber_Check(v.ptr())) bad_field(name, "a number", v);
  const double x = PyFloat_AsDouble(v.ptr());
  if (x == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    bad_field(name, "a number", v);
  }
  return x;
}

template <class E>
E enum_from(py::handle v, const char* name, const char* choices) {
  if (py::isinstance<E>(v)) return v.cast<E>();
  E e{};
  if (py::isinstance<py::str>(v) && thinkhead::Parse(v.cast<std::string>(), &e)) return e;
  bad_field(name, std::string("one of ") + choices, v);
}

template <>
Selection field_from<Selection>(py::handle v, const char* name) {
  return enum_from<Selection>(v, name, "original, dp, kbest");
}

template <>
Warp field_from<Warp>(py::handle v, const char* name) {
  return enum_from<Warp>(v, name, "c0, c1");
}

template <>
ContextCost field_from<ContextCost>(py::handle v, const char* name) {
  return enum_from<ContextCost>(v, name, "viseme, graded");
}

// The plain Python value of a field (enums by name; one out of range, made by a cast, by its
// value): for to_dict, labels and JSON.
template <class E>
py::object enum_plain(E v) {
  const std::string name = thinkhead::ToString(v);
  return name == "?" ? py::object(py::int_(static_cast<int>(v))) : py::object(py::str(name));
}
py::object plain(Selection v) { return enum_plain(v); }
py::object plain(Warp v) { return enum_plain(v); }
py::object plain(ContextCost v) { return enum_plain(v); }
py::object plain(int v) { return py::int_(v); }
py::object plain(double v) { return py::float_(v); }

// Sets the fields named in `kw`; an unknown name is a TypeError, a bad value a ValueError.
void set_fields(GeneratorOptions& o, const py::dict& kw) {
  std::size_t used = 0;
  std::string names;
  GeneratorOptions::VisitFields([&](const char* name, auto member, const char*) {
    names += (names.empty() ? "" : ", ") + std::string(name);
    if (!kw.contains(name)) return;
    o.*member = field_from<FieldType<decltype(member)>>(kw[name], name);
    ++used;
  });
  if (used == kw.size()) return;
  for (auto item : kw) {
    const std::string key = py::str(item.first).cast<std::string>();
    bool known = false;
    GeneratorOptions::VisitFields([&](const char* name, auto, const char*) { known = known || key == name; });
    if (!known) throw py::type_error("GeneratorOptions has no option '" + key + "' (options: " + names + ")");
  }
}

py::dict to_dict(const GeneratorOptions& o) {
  py::dict d;
  GeneratorOptions::VisitFields([&](const char* name, auto member, const char*) { d[name] = plain(o.*member); });
  return d;
}

void bind_options(py::module_& m) {
  py::enum_<Selection>(m, "Selection", "How a piece's candidate is chosen: original (greedy), dp (Viterbi), kbest.")
      .value("original", Selection::kOriginal)
      .value("dp", Selection::kDp)
      .value("kbest", Selection::kKBest);
  py::enum_<Warp>(m, "Warp", "Time warp onto the target boundaries: c0 piecewise linear, c1 monotone cubic.")
      .value("c0", Warp::kC0)
      .value("c1", Warp::kC1);
  py::enum_<ContextCost>(m, "ContextCost",
                         "What the context cost compares: viseme (class match) or graded (articulatory distance).")
      .value("viseme", ContextCost::kViseme)
      .value("graded", ContextCost::kGraded);

  std::string doc =
      "The generator's options (cpp/generator_options.h): one definition, one set of defaults.\n\n"
      "GeneratorOptions(**fields): every field is a keyword; selection, warp and context_cost take the enum or its "
      "name. validate(rate=None) raises ValueError naming a field out of range.\n\nFields (default):\n";
  const GeneratorOptions defaults;
  GeneratorOptions::VisitFields([&](const char* name, auto member, const char* what) {
    doc += std::string("  ") + name + " (" + py::str(plain(defaults.*member)).cast<std::string>() + "): " + what + "\n";
  });
  py::class_<GeneratorOptions> cls(m, "GeneratorOptions", doc.c_str());
  cls.def(py::init([](const py::kwargs& kw) {
            GeneratorOptions o;
            set_fields(o, kw);
            return o;
          }),
          "Options with the defaults, changed by the keywords given.");
  GeneratorOptions::VisitFields([&](const char* name, auto member, const char* what) {
    using T = FieldType<decltype(member)>;
    cls.def_property(
        name, [member](const GeneratorOptions& o) { return o.*member; },
        [member, name](GeneratorOptions& o, py::handle v) { o.*member = field_from<T>(v, name); }, what);
  });
  cls.def(
         "validate", [](const GeneratorOptions& o, std::optional<double> rate) { o.Validate(rate.value_or(0.0)); },
         "rate"_a = py::none(),
         "Raises ValueError naming the first field out of range; with `rate` (the database's frame rate, Hz) "
         "smooth_hz must also lie below rate / 2.")
      .def(
          "replace",
          [](const GeneratorOptions& o, const py::kwargs& kw) {
            GeneratorOptions c = o;
            set_fields(c, kw);
            return c;
          },
          "A copy with the keywords given changed.")
      .def("to_dict", &to_dict, "{field: value}, in field order, the enums by name (for JSON).")
      .def("__repr__", &GeneratorOptions::ToString)
      .def(py::self == py::self)  // NOLINT(misc-redundant-expression)
      .def(py::self != py::self)  // NOLINT(misc-redundant-expression)
      .def("__copy__", [](const GeneratorOptions& o) { return o; })
      .def(
          "__deepcopy__", [](const GeneratorOptions& o, const py::dict&) { return o; }, "memo"_a)
      .def(py::pickle(
          [](const GeneratorOptions& o) {  // the typed values (enums as enums, whatever their value)
            py::dict d;
            GeneratorOptions::VisitFields([&](const char* name, auto member, const char*) { d[name] = o.*member; });
            return d;
          },
          [](const py::dict& state) {
            GeneratorOptions o;
            set_fields(o, state);
            return o;
          }));
}

// The segment index over a database's arrays. It keeps the (already contiguous, correctly
// typed) numpy arrays alive as members instead of copying them: the C++ index points into them.
class PySegmentIndex {
 public:
  PySegmentIndex(U8Array phone_id, FloatArray phone_start, FloatArray phone_end, I64Array phone_offsets,
                 U8Array seg_level, I32Array seg_first, FloatArray seg_vector, FloatArray pcs, I64Array offsets,
                 FloatArray variance, double rate, py::object exclude)
      : phone_id_(phone_id),
        phone_start_(phone_start),
        phone_end_(phone_end),
        phone_offsets_(phone_offsets),
        seg_level_(seg_level),
        seg_first_(seg_first),
        seg_vector_(seg_vector),
        pcs_(pcs),
        offsets_(offsets),
        variance_(variance) {
    need_1d(phone_id_, "phone_id");
    const py::ssize_t Q = phone_id_.shape(0);
    need_1d(phone_start_, "phone_start", Q);
    need_1d(phone_end_, "phone_end", Q);
    need_1d(phone_offsets_, "phone_offsets");
    if (phone_offsets_.shape(0) < 2) throw py::value_error("phone_offsets needs at least 2 values");
    const py::ssize_t S = phone_offsets_.shape(0) - 1;
    need_1d(offsets_, "offsets", S + 1);
    need_1d(seg_level_, "seg_level");
    const py::ssize_t E = seg_level_.shape(0);
    need_1d(seg_first_, "seg_first", E);
    if (seg_vector_.ndim() != 2 || seg_vector_.shape(0) != E || seg_vector_.shape(1) != 3) {
      throw py::value_error("seg_vector must be (entries, 3)");
    }
    if (pcs_.ndim() != 2) throw py::value_error("pcs must be (frames, K)");
    const py::ssize_t K = pcs_.shape(1);
    need_1d(variance_, "variance", K);
    std::vector<std::uint8_t> ex;
    if (!exclude.is_none()) {
      U8Array e = U8Array::ensure(exclude);
      if (!e) throw py::value_error("exclude must be an array of sentence flags");
      need_1d(e, "exclude", S);
      ex.assign(e.data(), e.data() + S);
    }
    thinkhead::MotionDbView v;
    v.phone_id = phone_id_.data();
    v.phone_start = phone_start_.data();
    v.phone_end = phone_end_.data();
    v.n_phones = static_cast<std::size_t>(Q);
    v.phone_offsets = phone_offsets_.data();
    v.n_sentences = static_cast<std::size_t>(S);
    v.seg_level = seg_level_.data();
    v.seg_first = seg_first_.data();
    v.seg_vector = seg_vector_.data();
    v.n_entries = static_cast<std::size_t>(E);
    v.pcs = pcs_.data();
    v.n_frames = static_cast<std::size_t>(pcs_.shape(0));
    v.n_pcs = static_cast<std::size_t>(K);
    v.offsets = offsets_.data();
    v.variance = variance_.data();
    v.rate = rate;
    {
      py::gil_scoped_release release;
      index_ = std::make_unique<thinkhead::SegmentIndex>(v, ex.empty() ? nullptr : ex.data());
    }
  }

  const thinkhead::SegmentIndex& index() const { return *index_; }

  std::vector<std::uint8_t> key_ids(int level, const U8Array& ids) const {
    if (level < 1 || level > 3) throw py::value_error("level must be 1, 2 or 3");
    need_1d(ids, "ids", level);
    return std::vector<std::uint8_t>(ids.data(), ids.data() + level);
  }

  std::vector<double> target(int level, const DoubleArray& vec) const {
    need_1d(vec, "vector");
    if (vec.shape(0) < level) throw py::value_error("vector needs at least `level` components");
    return std::vector<double>(vec.data(), vec.data() + level);
  }

  py::array_t<std::int32_t> lookup(int level, const U8Array& ids) const {
    const auto k = key_ids(level, ids);
    const thinkhead::EntrySpan s = index_->lookup(level, k.data());
    return to_numpy(std::vector<std::int32_t>(s.data, s.data + s.size));
  }

  py::array_t<std::int32_t> within(int level, const U8Array& ids, const DoubleArray& vec, double tol) const {
    const auto k = key_ids(level, ids);
    const auto tv = target(level, vec);
    std::vector<std::int32_t> out;
    index_->within(level, index_->lookup(level, k.data()), tv.data(), tol, out);
    return to_numpy(out);
  }

  py::tuple nearest(int level, const U8Array& ids, const DoubleArray& vec, double tau, int cap) const {
    const auto k = key_ids(level, ids);
    const auto tv = target(level, vec);
    if (cap < 1) throw py::value_error("cap must be at least 1");
    if (!(tau > 0.0)) throw py::value_error("tau must be > 0");
    std::vector<std::int32_t> out;
    std::vector<std::int64_t> costs;
    std::vector<std::pair<std::int64_t, std::int32_t>> scratch;
    index_->nearest(level, index_->lookup(level, k.data()), tv.data(), tau, static_cast<std::size_t>(cap), out, costs,
                    scratch);
    return py::make_tuple(to_numpy(out), to_numpy(costs));
  }

  py::array_t<bool> present() const {
    py::array_t<bool> a(thinkhead::kNumPhones);
    for (int i = 0; i < thinkhead::kNumPhones; ++i) a.mutable_data()[i] = index_->present(i);
    return a;
  }

  py::dict generate(const U8Array& phones, const DoubleArray& bounds, const U8Array& substitute,
                    const GeneratorOptions& options, int last_stage, const std::optional<U8Array>& viseme,
                    const std::optional<FloatArray>& distance, const std::optional<U8Array>& restriction) const {
    need_1d(phones, "phones");
    const py::ssize_t N = phones.shape(0);
    if (N == 0) throw py::value_error("the phone sequence is empty");
    need_1d(bounds, "bounds", N + 1);
    need_1d(substitute, "substitute");
    thinkhead::GeneratorJob job;
    job.index = index_.get();
    job.phones = {phones.data(), static_cast<std::size_t>(N)};
    job.bounds = {bounds.data(), static_cast<std::size_t>(N + 1)};
    job.substitute = {substitute.data(), static_cast<std::size_t>(substitute.shape(0))};
    job.options = options;
    if (viseme) {
      need_1d(*viseme, "viseme");
      job.viseme = {viseme->data(), static_cast<std::size_t>(viseme->shape(0))};
    }
    if (distance) job.distance = distance_span(*distance);
    if (restriction) {
      need_1d(*restriction, "restriction", N);
      job.restriction = {restriction->data(), static_cast<std::size_t>(N)};
    }
    job.last_stage = last_stage;
    const std::size_t F =
        last_stage == 3 ? thinkhead::output_frames(bounds.data(), job.phones.size(), index_->db().rate) : 0;
    FloatArray out({static_cast<py::ssize_t>(F), static_cast<py::ssize_t>(index_->db().n_pcs)});
    job.out = {F ? out.mutable_data() : nullptr, F * index_->db().n_pcs};
    thinkhead::GeneratorResult res;
    job.result = &res;
    {
      py::gil_scoped_release release;
      job.Run();
    }
    py::dict d;
    if (last_stage == 3) d["pcs"] = out;
    d["phone_level"] = to_numpy(res.phone_level);
    d["piece_first"] = to_numpy(res.piece_first);
    d["piece_len"] = to_numpy(res.piece_len);
    d["piece_unit"] = to_numpy(res.piece_unit);
    d["piece_level"] = to_numpy(res.piece_level);
    d["piece_candidates"] = to_numpy(res.piece_candidates);
    d["chosen"] = to_numpy(res.chosen);
    d["chosen_offsets"] = to_numpy(res.chosen_offsets);
    return d;
  }

  std::size_t n_keys() const { return index_->n_keys(); }
  std::size_t n_indexed() const { return index_->n_indexed(); }
  std::size_t n_skipped() const { return index_->n_skipped(); }

 private:
  U8Array phone_id_;
  FloatArray phone_start_, phone_end_;
  I64Array phone_offsets_;
  U8Array seg_level_;
  I32Array seg_first_;
  FloatArray seg_vector_, pcs_;
  I64Array offsets_;
  FloatArray variance_;
  std::unique_ptr<thinkhead::SegmentIndex> index_;
};

// The streaming generator (cpp/stream.h); keeps its segment index alive.
class PyGeneratorStream {
 public:
  PyGeneratorStream(py::object index, const U8Array& substitute, const GeneratorOptions& options,
                    const std::optional<U8Array>& viseme, const std::optional<FloatArray>& distance)
      : owner_(index) {
    need_1d(substitute, "substitute");
    const PySegmentIndex& ix = index.cast<const PySegmentIndex&>();
    thinkhead::Span<const std::uint8_t> vis;
    if (viseme) {
      need_1d(*viseme, "viseme");
      vis = {viseme->data(), static_cast<std::size_t>(viseme->shape(0))};
    }
    thinkhead::Span<const float> dist;
    if (distance) dist = distance_span(*distance);
    stream_ = std::make_unique<thinkhead::GeneratorStream>(
        &ix.index(),
        thinkhead::Span<const std::uint8_t>(substitute.data(), static_cast<std::size_t>(substitute.shape(0))), options,
        vis, dist);
  }

  void push_first(int phone, double start, double end) { stream_->push(as_id(phone), start, end); }
  void push(int phone, double end) { stream_->push(as_id(phone), end); }
  void push_many(const U8Array& phones, const DoubleArray& ends) {
    need_1d(phones, "phones");
    need_1d(ends, "ends", phones.shape(0));
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < phones.shape(0); ++i) stream_->push(phones.data()[i], ends.data()[i]);
  }
  void finish() {
    py::gil_scoped_release release;
    stream_->finish();
  }
  FloatArray take() {
    std::vector<float> v;
    const std::size_t n = stream_->take(v);
    FloatArray out({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(stream_->n_pcs())});
    std::copy(v.begin(), v.end(), out.mutable_data());
    return out;
  }
  const thinkhead::GeneratorStream& s() const { return *stream_; }

 private:
  static std::uint8_t as_id(int phone) {
    if (phone < 0 || phone > 255) throw py::value_error("phone id out of range");
    return static_cast<std::uint8_t>(phone);
  }
  py::object owner_;
  std::unique_ptr<thinkhead::GeneratorStream> stream_;
};

py::array_t<double> warp(int kind, const DoubleArray& x, const DoubleArray& y, const DoubleArray& t) {
  need_1d(x, "x");
  need_1d(y, "y", x.shape(0));
  need_1d(t, "t");
  py::array_t<double> out(t.shape(0));
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    thinkhead::warp_many(static_cast<thinkhead::Warp>(kind), x.data(), y.data(), static_cast<std::size_t>(x.shape(0)),
                         t.data(), static_cast<std::size_t>(t.shape(0)), o);
  }
  return out;
}

py::array_t<double> fc_slopes(const DoubleArray& x, const DoubleArray& y) {
  need_1d(x, "x");
  need_1d(y, "y", x.shape(0));
  const auto n = static_cast<std::size_t>(x.shape(0));
  thinkhead::check_knots(x.data(), y.data(), n);
  py::array_t<double> out(x.shape(0));
  thinkhead::fc_slopes(x.data(), y.data(), static_cast<int>(n), out.mutable_data());
  return out;
}

std::size_t output_frames(const DoubleArray& bounds, double rate) {
  need_1d(bounds, "bounds");
  if (bounds.shape(0) < 2) throw py::value_error("bounds need at least 2 values");
  return thinkhead::output_frames(bounds.data(), static_cast<std::size_t>(bounds.shape(0) - 1), rate);
}

py::array_t<double> blend(const DoubleArray& bounds, double rate, const I32Array& first, const I32Array& len,
                          const U8Array& codes, const py::list& trajs) {
  need_1d(bounds, "bounds");
  if (bounds.shape(0) < 2) throw py::value_error("bounds need at least 2 values");
  need_1d(first, "first");
  const py::ssize_t P = first.shape(0);
  need_1d(len, "len", P);
  if (codes.ndim() != 2 || codes.shape(0) != P || codes.shape(1) != 3) throw py::value_error("codes must be (P, 3)");
  if (static_cast<py::ssize_t>(trajs.size()) != P) throw py::value_error("one trajectory per segment");
  if (P == 0) throw py::value_error("blend needs at least one segment");
  const auto N = static_cast<std::size_t>(bounds.shape(0) - 1);
  std::vector<DoubleArray> ts;
  for (auto& o : trajs) ts.push_back(DoubleArray::ensure(o));
  const py::ssize_t K = ts[0].ndim() == 2 ? ts[0].shape(1) : 0;
  thinkhead::Blender bl(bounds.data(), N, rate, static_cast<std::size_t>(K));
  for (py::ssize_t p = 0; p < P; ++p) {
    const int f = first.data()[p], l = len.data()[p];
    if (f < 0 || l < 1 || l > 3 || static_cast<std::size_t>(f + l) > N)
      throw py::value_error("segment phones out of range");
    const auto need =
        static_cast<py::ssize_t>(bl.lo(static_cast<std::size_t>(f + l)) - bl.lo(static_cast<std::size_t>(f)));
    if (!ts[p] || ts[p].ndim() != 2 || ts[p].shape(0) != need || ts[p].shape(1) != K) {
      throw py::value_error("trajectory " + std::to_string(p) + " must be (" + std::to_string(need) + ", " +
                            std::to_string(K) + ")");
    }
    bl.add(static_cast<std::size_t>(f), static_cast<std::size_t>(l), codes.data() + 3 * p, ts[p].data());
  }
  py::array_t<double> out({static_cast<py::ssize_t>(bl.frames()), K});
  bl.finish(out.mutable_data());
  return out;
}

py::array_t<double> min_jerk(const DoubleArray& x, double lam) {
  if (x.ndim() != 2) throw py::value_error("x must be (frames, channels)");
  py::array_t<double> out({x.shape(0), x.shape(1)});
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    thinkhead::min_jerk_smooth(x.data(), static_cast<std::size_t>(x.shape(0)), static_cast<std::size_t>(x.shape(1)),
                               lam, o);
  }
  return out;
}

py::array_t<std::int32_t> viterbi(const I64Array& unary, const I32Array& counts, const I64Array& pairwise) {
  need_1d(unary, "unary");
  need_1d(counts, "counts");
  need_1d(pairwise, "pairwise");
  const py::ssize_t n = counts.shape(0);
  py::ssize_t total = 0, pairs = 0;
  for (py::ssize_t j = 0; j < n; ++j) {
    if (counts.data()[j] < 1) throw py::value_error("every link needs at least one candidate");
    total += counts.data()[j];
    if (j) pairs += static_cast<py::ssize_t>(counts.data()[j - 1]) * counts.data()[j];
  }
  if (unary.shape(0) != total) throw py::value_error("unary must hold sum(counts) costs");
  if (pairwise.shape(0) != pairs) throw py::value_error("pairwise must hold sum(counts[j-1] * counts[j]) costs");
  // Quantised costs only (0..quantise_cost(kCostClamp)), and a chain short enough that no path
  // sum can overflow int64 (found by the fuzzer under UBSan: arbitrary int64 costs overflowed).
  const std::int64_t cmax = thinkhead::quantise_cost(thinkhead::kCostClamp);
  if (n > static_cast<py::ssize_t>(std::numeric_limits<std::int64_t>::max() / (2 * cmax) - 1)) {
    throw py::value_error("the chain is too long");
  }
  for (const I64Array* a : {&unary, &pairwise}) {
    for (py::ssize_t i = 0; i < a->shape(0); ++i) {
      const std::int64_t v = a->data()[i];
      if (v < 0 || v > cmax) throw py::value_error("costs must be quantised costs 0.." + std::to_string(cmax));
    }
  }
  py::array_t<std::int32_t> out(n);
  thinkhead::viterbi(unary.data(), counts.data(), static_cast<std::size_t>(n), pairwise.data(), out.mutable_data());
  return out;
}

py::array_t<std::int64_t> join_costs(const DoubleArray& a, const DoubleArray& b, double scale) {
  if (a.ndim() != 2 || b.ndim() != 2 || a.shape(1) != b.shape(1)) throw py::value_error("a (ca, d) and b (cb, d)");
  const auto ca = static_cast<std::size_t>(a.shape(0)), cb = static_cast<std::size_t>(b.shape(0));
  const auto d = static_cast<std::size_t>(a.shape(1));
  std::vector<double> bt(d * cb), acc(cb);
  for (std::size_t i = 0; i < cb; ++i) {
    for (std::size_t j = 0; j < d; ++j) bt[j * cb + i] = b.data()[i * d + j];
  }
  py::array_t<std::int64_t> out({a.shape(0), b.shape(0)});
  thinkhead::join_costs(a.data(), ca, bt.data(), cb, d, scale, out.mutable_data(), acc.data());
  return out;
}

py::array_t<std::int64_t> quantise_costs(const DoubleArray& c) {
  py::array_t<std::int64_t> out(c.size());
  for (py::ssize_t i = 0; i < c.size(); ++i) out.mutable_data()[i] = thinkhead::quantise_cost(c.data()[i]);
  return out;
}

py::array_t<double> bounded_weights(const DoubleArray& gram, const DoubleArray& rhs, const DoubleArray& upper,
                                    const I32Array& pairs) {
  if (gram.ndim() != 2 || gram.shape(0) != gram.shape(1)) throw py::value_error("gram must be (n, n)");
  const py::ssize_t n = gram.shape(0);
  if (rhs.ndim() != 2 || rhs.shape(1) != n) throw py::value_error("rhs must be (frames, n) with n = gram's size");
  need_1d(upper, "upper", n);
  if (!(pairs.ndim() == 2 && pairs.shape(1) == 2) && !(pairs.ndim() == 1 && pairs.shape(0) == 0))
    throw py::value_error("pairs must be (n_pairs, 2)");
  const auto n_pairs = static_cast<std::size_t>(pairs.ndim() == 2 ? pairs.shape(0) : 0);
  py::array_t<double> out({rhs.shape(0), n});
  {
    py::gil_scoped_release release;
    thinkhead::bounded_weights(gram.data(), static_cast<std::size_t>(n), rhs.data(),
                               static_cast<std::size_t>(rhs.shape(0)), upper.data(), pairs.data(), n_pairs,
                               out.mutable_data());
  }
  return out;
}

// The sliding-window model (cpp/sliding_window.h): built from the arrays of a model file.
class PySlidingWindowModel {
 public:
  PySlidingWindowModel(int n_offsets, double input_step, int output_half, double frame_rate, const FloatArray& table,
                       const FloatArray& x_mean, const FloatArray& x_scale, const FloatArray& w1, const FloatArray& b1,
                       const FloatArray& w2, const FloatArray& b2, const FloatArray& y_mean, float y_scale) {
    if (table.ndim() != 2) throw py::value_error("phone_table must be (40, features per phone)");
    if (w1.ndim() != 2 || w2.ndim() != 2) throw py::value_error("w1 and w2 must be 2-D");
    thinkhead::SlidingWindowShape shape;
    shape.n_offsets = n_offsets;
    shape.input_step = input_step;
    shape.output_half = output_half;
    shape.frame_rate = frame_rate;
    shape.per_phone = static_cast<int>(table.shape(1));
    shape.hidden = static_cast<int>(w1.shape(1));
    const py::ssize_t J = 2 * static_cast<py::ssize_t>(output_half) + 1;
    if (J <= 0 || w2.shape(1) % J != 0) throw py::value_error("w2's columns must be output frames x PCs");
    shape.n_pcs = static_cast<int>(w2.shape(1) / J);
    auto span = [](const FloatArray& a) { return thinkhead::Span<const float>(a.data(), a.size()); };
    py::gil_scoped_release release;
    model_ = std::make_unique<thinkhead::SlidingWindowModel>(shape, span(table), span(x_mean), span(x_scale), span(w1),
                                                             span(b1), span(w2), span(b2), span(y_mean), y_scale);
  }

  // (F, K) on the grid bounds[0] + f / rate (`out` given: blended into it with `weight`).
  py::array_t<float, py::array::c_style> blend(const U8Array& ids, const DoubleArray& bounds, double rate,
                                               double weight, std::optional<py::array_t<float, py::array::c_style>> out,
                                               std::int64_t f0, std::int64_t f1, double silence_ramp,
                                               const std::optional<DoubleArray>& phone_weights,
                                               double crossfade) const {
    need_1d(ids, "ids");
    need_1d(bounds, "bounds", ids.shape(0) + 1);
    thinkhead::Span<const double> pw_span;
    if (phone_weights) {
      need_1d(*phone_weights, "phone_weights", ids.shape(0));
      pw_span = {phone_weights->data(), static_cast<std::size_t>(phone_weights->shape(0))};
    }
    if (ids.shape(0) < 1) throw py::value_error("the phone sequence is empty");
    const auto K = static_cast<py::ssize_t>(model_->shape().n_pcs);
    const std::int64_t F = thinkhead::SlidingWindowModel::GridFrames(bounds.at(0), bounds.at(ids.shape(0)), rate);
    if (f1 < 0) f1 = F;
    if (f0 < 0 || f0 > f1 || f1 > F) throw py::value_error("frames f0..f1 must lie within the output grid");
    using Out = py::array_t<float, py::array::c_style>;
    Out dst = out ? *out : Out({static_cast<py::ssize_t>(f1 - f0), K});
    if (dst.ndim() != 2 || dst.shape(0) != f1 - f0 || dst.shape(1) != K) {
      throw py::value_error("out must be (" + std::to_string(f1 - f0) + ", " + std::to_string(K) + ") float32");
    }
    if (!out) weight = 1.0;
    const thinkhead::Span<const std::uint8_t> id_span(ids.data(), ids.size());
    const thinkhead::Span<const double> b_span(bounds.data(), bounds.size());
    const thinkhead::Span<float> o_span(dst.mutable_data(), dst.size());
    {
      py::gil_scoped_release release;
      model_->BlendRange(id_span, b_span, rate, weight, silence_ramp, f0, f1, o_span, pw_span, crossfade);
    }
    return dst;
  }

  py::array_t<float> frames(const U8Array& ids, const DoubleArray& bounds) const {
    need_1d(ids, "ids");
    need_1d(bounds, "bounds", ids.shape(0) + 1);
    if (ids.shape(0) < 1) throw py::value_error("the phone sequence is empty");
    const std::int64_t n = model_->ModelFrames(bounds.at(0), bounds.at(ids.shape(0)));
    py::array_t<float> dst({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(model_->shape().n_pcs)});
    const thinkhead::Span<const std::uint8_t> id_span(ids.data(), ids.size());
    const thinkhead::Span<const double> b_span(bounds.data(), bounds.size());
    const thinkhead::Span<float> o_span(dst.mutable_data(), dst.size());
    {
      py::gil_scoped_release release;
      model_->PredictFrames(id_span, b_span, bounds.at(0), n, 0, n, o_span);
    }
    return dst;
  }

  const thinkhead::SlidingWindowModel& model() const { return *model_; }

 private:
  std::unique_ptr<thinkhead::SlidingWindowModel> model_;
};
}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "thinkhead-native C++ kernels (private; use the thinkhead_native package)";
  m.def("spline_resample", &spline_resample, "traj"_a, "rate_in"_a, "rate_out"_a,
        "Quadratic B-spline resampling of a (frames[, channels]) float32 trajectory.");
  m.def("spline_at_times", &spline_at_times, "traj"_a, "rate_in"_a, "times"_a,
        "Evaluate the quadratic B-spline through `traj` at the given times (s).");
  m.def("resampled_length", &thinkhead::resampled_length, "n"_a, "rate_in"_a, "rate_out"_a);
  m.def("spline_resample_batch", &spline_resample_batch, "y"_a, "src_offsets"_a, "rate_in"_a, "rate_out"_a, "out"_a,
        "out_offsets"_a, "Resample trajectories stored back to back into `out` (one call).");

  // The generator: its options, segment index, warps, blend, smoothing, selection.
  bind_options(m);
  py::class_<PySegmentIndex>(m, "SegmentIndex", "Segment index of a motion database; keeps references to its arrays.")
      .def(py::init<U8Array, FloatArray, FloatArray, I64Array, U8Array, I32Array, FloatArray, FloatArray, I64Array,
                    FloatArray, double, py::object>(),
           "phone_id"_a, "phone_start"_a, "phone_end"_a, "phone_offsets"_a, "seg_level"_a, "seg_first"_a,
           "seg_vector"_a, "pcs"_a, "offsets"_a, "variance"_a, "rate"_a, "exclude"_a = py::none())
      .def("lookup", &PySegmentIndex::lookup, "level"_a, "ids"_a)
      .def("within", &PySegmentIndex::within, "level"_a, "ids"_a, "vector"_a, "tol"_a)
      .def("nearest", &PySegmentIndex::nearest, "level"_a, "ids"_a, "vector"_a, "tau"_a, "cap"_a)
      .def("present", &PySegmentIndex::present)
      .def("generate", &PySegmentIndex::generate, "phones"_a, "bounds"_a, "substitute"_a, "options"_a,
           "last_stage"_a = 3, "viseme"_a = py::none(), "distance"_a = py::none(), "restriction"_a = py::none(),
           "The whole generator in one call (GIL released) with GeneratorOptions `options`; last_stage 1 or 2 "
           "stops after the query or the selection. The context cost (w_context or w_context2 > 0) needs the "
           "table options.context_cost names: `viseme`, the (40,) viseme class table, or `distance`, the "
           "(40, 40) graded distances in 0..1. `restriction`, (N,) uint8 per-phone flags (1 no triphone "
           "centred on it, 2 no piece across the boundary after it, 4 / 8 keep only entries whose source "
           "left / right neighbour has another viseme class, which needs `viseme`; generator.h "
           "RestrictFlag), is for the coverage-matched evaluation.")
      .def_property_readonly("n_keys", &PySegmentIndex::n_keys)
      .def_property_readonly("n_indexed", &PySegmentIndex::n_indexed)
      .def_property_readonly("n_skipped", &PySegmentIndex::n_skipped);
  py::class_<PyGeneratorStream>(m, "GeneratorStream",
                                "The generator fed phone by phone; 300 Hz frames as soon as they are final.")
      .def(py::init<py::object, U8Array, const GeneratorOptions&, std::optional<U8Array>, std::optional<FloatArray>>(),
           "index"_a, "substitute"_a, "options"_a, "viseme"_a = py::none(), "distance"_a = py::none())
      .def("push_first", &PyGeneratorStream::push_first, "phone"_a, "start"_a, "end"_a)
      .def("push", &PyGeneratorStream::push, "phone"_a, "end"_a)
      .def("push_many", &PyGeneratorStream::push_many, "phones"_a, "ends"_a)
      .def("finish", &PyGeneratorStream::finish)
      .def("take", &PyGeneratorStream::take, "Newly final 300 Hz frames (n, K) float32.")
      .def_property_readonly("n_phones", [](const PyGeneratorStream& p) { return p.s().n_phones(); })
      .def_property_readonly(
          "phone_levels",
          [](const PyGeneratorStream& p) {
            const std::vector<std::int8_t>& v = p.s().phone_levels();
            py::array_t<std::int8_t> out(static_cast<py::ssize_t>(v.size()));
            std::copy(v.begin(), v.end(), out.mutable_data());
            return out;
          },
          "(n,) int8 per phone pushed: the level code of its own unit (as the generator's phone_level), "
          "-1 until known (once the next phone is pushed and three are; the last at finish).")
      .def_property_readonly("frames_final", [](const PyGeneratorStream& p) { return p.s().frames_final(); })
      .def_property_readonly("frames_taken", [](const PyGeneratorStream& p) { return p.s().frames_taken(); })
      .def_property_readonly("finished", [](const PyGeneratorStream& p) { return p.s().finished(); })
      .def_property_readonly("forced", [](const PyGeneratorStream& p) { return p.s().forced(); })
      .def_property_readonly("pieces", [](const PyGeneratorStream& p) { return p.s().pieces(); })
      .def_property_readonly("held", [](const PyGeneratorStream& p) {
        return py::make_tuple(p.s().held_pieces(), p.s().held_candidates(), p.s().held_frames());
      });
  py::class_<PySlidingWindowModel>(m, "SlidingWindowModel",
                                   "The sliding-window MLP's inference (cpp/sliding_window.h); copies its weights.")
      .def(
          py::init<int, double, int, double, const FloatArray&, const FloatArray&, const FloatArray&, const FloatArray&,
                   const FloatArray&, const FloatArray&, const FloatArray&, const FloatArray&, float>(),
          "n_offsets"_a, "input_step"_a, "output_half"_a, "frame_rate"_a, "phone_table"_a, "x_mean"_a, "x_scale"_a,
          "w1"_a, "b1"_a, "w2"_a, "b2"_a, "y_mean"_a, "y_scale"_a)
      .def("blend", &PySlidingWindowModel::blend, "ids"_a, "bounds"_a, "rate"_a, "weight"_a = 1.0,
           py::arg("out").noconvert() = py::none(), "f0"_a = 0, "f1"_a = -1, "silence_ramp"_a = 0.0,
           "phone_weights"_a = py::none(), "crossfade"_a = 0.0,
           "Frames f0..f1-1 (f1 -1: to the end) of the grid bounds[0] + f / rate: the model's PCs, or, with "
           "`out`, (1 - w) out + w model written into `out`, w = weight x the silence weight "
           "(silence_ramp > 0: 1 in speech, falling to 0 inside a silence over silence_ramp s; "
           "sliding_window.silence_weight_curve) x, with phone_weights (N,), their crossfade "
           "(sliding_window.phone_gate_curve).")
      .def("frames", &PySlidingWindowModel::frames, "ids"_a, "bounds"_a,
           "(n, K) the averaged model frames bounds[0] + k / frame_rate.")
      .def_property_readonly("lookahead", [](const PySlidingWindowModel& p) { return p.model().Lookahead(); })
      .def_property_readonly("n_pcs", [](const PySlidingWindowModel& p) { return p.model().shape().n_pcs; });
  m.def("warp", &warp, "kind"_a, "x"_a, "y"_a, "t"_a, "Time warp (0 C0, 1 C1) through knots x -> y at t.");
  m.def("fc_slopes", &fc_slopes, "x"_a, "y"_a);
  m.def("output_frames", &output_frames, "bounds"_a, "rate"_a);
  m.def("blend", &blend, "bounds"_a, "rate"_a, "first"_a, "len"_a, "codes"_a, "trajs"_a);
  m.def("min_jerk", &min_jerk, "x"_a, "lam"_a);
  m.def("min_jerk_lambda", &thinkhead::min_jerk_lambda, "cutoff_hz"_a, "rate"_a);
  m.def("viterbi", &viterbi, "unary"_a, "counts"_a, "pairwise"_a);
  m.def("join_costs", &join_costs, "a"_a, "b"_a, "scale"_a);
  m.def("quantise_costs", &quantise_costs, "costs"_a);
  m.def("bounded_weights", &bounded_weights, "gram"_a, "rhs"_a, "upper"_a, "pairs"_a,
        "Per frame: argmin w^T G w - 2 w^T r over 0 <= w <= upper, opposed pairs never both active.");
  m.def("phone_names", []() {
    std::vector<std::string> v;
    for (int i = 0; i < thinkhead::kNumPhones; ++i) v.emplace_back(thinkhead::phone_name(i));
    return v;
  });
}
