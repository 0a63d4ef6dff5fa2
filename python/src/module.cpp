// octomesh._octomesh: the pipeline (mesher/) for Python. Arrays are converted and checked
// here; octomesh/__init__.py gives the functions their keyword arguments.
//
// A run goes on a worker thread while the calling thread waits with the GIL released; the
// calling thread takes the worker's progress events and calls the Python callback itself,
// and checks for Ctrl-C (PyErr_CheckSignals) a few times a second. A callback returning
// False, raising, or a KeyboardInterrupt cancels the run (RunHooks::cancelled).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <string_view>
#include <thread>

#include "octomesh/io.h"
#include "octomesh/mesher.h"

namespace py = pybind11;
using namespace pybind11::literals;
using octomesh::Error;
using octomesh::ErrorKind;

namespace {

py::object json_module() { return py::module_::import("json"); }
py::object to_python(const octomesh::Json& j) { return json_module().attr("loads")(j.dump()); }

/// An n x 3 float64 array of vertices: any array-like, finite.
octomesh::TriangleMesh to_mesh(const py::handle& vertices, const py::handle& faces, const char* vname,
                               const char* fname) {
  py::module_ np = py::module_::import("numpy");
  py::array v;
  try {
    v = np.attr("asarray")(vertices, "dtype"_a = "float64");
  } catch (py::error_already_set& e) {
    throw py::value_error(std::string(vname) + ": not an array of numbers (" + e.what() + ")");
  }
  if (v.ndim() != 2 || v.shape(1) != 3)
    throw py::value_error(std::string(vname) + ": expected an array of shape (n, 3), got shape " +
                          py::str(np.attr("shape")(v)).cast<std::string>());
  py::array f = np.attr("asarray")(faces);
  if (f.size() == 0) f = np.attr("zeros")(py::make_tuple(0, 3), "dtype"_a = "int64");
  const std::string kind = py::str(f.dtype().attr("kind")).cast<std::string>();
  if (kind != "i" && kind != "u")
    throw py::value_error(std::string(fname) + ": expected integer vertex indices, got dtype " +
                          py::str(f.dtype()).cast<std::string>());
  if (f.ndim() != 2 || f.shape(1) != 3)
    throw py::value_error(std::string(fname) + ": expected an array of shape (m, 3), got shape " +
                          py::str(np.attr("shape")(f)).cast<std::string>());
  auto vv = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(v);
  auto ff = py::array_t<long long, py::array::c_style | py::array::forcecast>::ensure(f);
  octomesh::TriangleMesh m;
  const std::size_t nv = static_cast<std::size_t>(vv.shape(0)), nf = static_cast<std::size_t>(ff.shape(0));
  m.xyz.assign(vv.data(), vv.data() + 3 * nv);
  for (std::size_t i = 0; i < m.xyz.size(); ++i)
    if (!std::isfinite(m.xyz[i]))
      throw py::value_error(std::string(vname) + ": vertex " + std::to_string(i / 3) + " has a non-finite coordinate");
  m.tri.resize(3 * nf);
  const long long* fd = ff.data();
  for (std::size_t i = 0; i < 3 * nf; ++i) {
    if (fd[i] < 0 || static_cast<std::size_t>(fd[i]) >= nv)
      throw py::value_error(std::string(fname) + ": face " + std::to_string(i / 3) + " uses vertex " +
                            std::to_string(fd[i]) + ", out of range for " + std::to_string(nv) + " vertices");
    m.tri[i] = static_cast<std::uint32_t>(fd[i]);
  }
  return m;
}

/// Read-only numpy arrays that own copies of the mesh's data.
py::tuple to_arrays(octomesh::TriangleMesh&& m) {
  auto* xyz = new std::vector<double>(std::move(m.xyz));
  auto* tri = new std::vector<std::int64_t>(m.tri.begin(), m.tri.end());
  py::capsule own_xyz(xyz, [](void* p) { delete static_cast<std::vector<double>*>(p); });
  py::capsule own_tri(tri, [](void* p) { delete static_cast<std::vector<std::int64_t>*>(p); });
  py::array_t<double> v({static_cast<py::ssize_t>(xyz->size() / 3), py::ssize_t(3)}, xyz->data(), own_xyz);
  py::array_t<std::int64_t> f({static_cast<py::ssize_t>(tri->size() / 3), py::ssize_t(3)}, tri->data(), own_tri);
  v.attr("flags").attr("writeable") = false;
  f.attr("flags").attr("writeable") = false;
  return py::make_tuple(v, f);
}

/// Runs `work(hooks)` on a worker thread; the calling thread relays progress to `progress`
/// (a Python callable or None) and watches for Ctrl-C. Returns work's result or rethrows
/// its error; a Python exception from the callback or the signal check wins.
template <class R, class F>
R run_released(F&& work, const py::object& progress) {
  struct Event {
    std::string stage;
    std::size_t done, total;
  };
  std::mutex mutex;
  std::condition_variable wake;
  std::deque<Event> events;
  bool finished = false;
  std::atomic<bool> cancel{false};
  std::optional<R> result;
  std::exception_ptr error;
  octomesh::RunHooks hooks;
  if (!progress.is_none())
    hooks.progress = [&](std::string_view stage, std::size_t done, std::size_t total) {
      std::lock_guard lock(mutex);
      // Keep the queue short: a newer event of the same stage replaces the last one.
      if (!events.empty() && events.back().stage == stage && events.back().done != 0 && done < total)
        events.back() = {std::string(stage), done, total};
      else
        events.push_back({std::string(stage), done, total});
      wake.notify_one();
    };
  hooks.cancelled = [&] { return cancel.load(); };
  std::thread worker([&] {
    try {
      result.emplace(work(hooks));
    } catch (...) {
      error = std::current_exception();
    }
    std::lock_guard lock(mutex);
    finished = true;
    wake.notify_one();
  });
  std::optional<py::error_already_set> python_error;
  for (bool done = false; !done;) {
    std::deque<Event> batch;
    {
      py::gil_scoped_release release;
      std::unique_lock lock(mutex);
      wake.wait_for(lock, std::chrono::milliseconds(100), [&] { return finished || !events.empty(); });
      batch.swap(events);
      done = finished && batch.empty();
    }
    for (const Event& e : batch) {
      if (python_error || cancel) break;
      try {
        const py::object answer = progress(e.stage, e.done, e.total);
        if (answer.is(py::bool_(false))) cancel = true;
      } catch (py::error_already_set& err) {
        python_error.emplace(std::move(err));
        cancel = true;
      }
    }
    if (!python_error && PyErr_CheckSignals() != 0) {
      python_error.emplace();  // KeyboardInterrupt (or whatever the handler raised)
      cancel = true;
    }
  }
  {
    py::gil_scoped_release release;
    worker.join();
  }
  if (python_error) throw std::move(*python_error);
  if (error) std::rethrow_exception(error);
  return std::move(*result);
}

octomesh::Method method_of(const std::string& m) {
  if (m == "dc") return octomesh::Method::dc;
  if (m == "dmc") return octomesh::Method::dmc;
  if (m == "mc") return octomesh::Method::mc;
  throw py::value_error("method: expected 'dc', 'dmc' or 'mc', got '" + m + "'");
}

octomesh::SignMethod sign_of(const std::string& s) {
  if (s == "auto") return octomesh::SignMethod::automatic;
  if (s == "crossings") return octomesh::SignMethod::crossings;
  if (s == "winding") return octomesh::SignMethod::winding;
  throw py::value_error("sign: expected 'auto', 'crossings' or 'winding', got '" + s + "'");
}

/// MeshOptions from the keyword arguments __init__.py passes (None: the default).
octomesh::MeshOptions options_of(const py::dict& kw) {
  octomesh::MeshOptions o;
  auto get = [&](const char* name, auto& target) {
    if (kw.contains(name) && !kw[name].is_none()) {
      try {
        target = kw[name].cast<std::remove_reference_t<decltype(target)>>();
      } catch (const py::cast_error&) {
        throw py::type_error(std::string(name) + ": wrong type (" + py::str(kw[name].get_type()).cast<std::string>() + ")");
      }
    }
  };
  std::string method = "dc", sign = "auto";
  get("method", method);
  o.method = method_of(method);
  get("sign", sign);
  o.sampling.sign = sign_of(sign);
  get("resolution", o.frame.resolution);
  get("voxel_size", o.frame.voxel_size);
  get("max_depth", o.max_depth);
  get("uniform", o.uniform);
  std::string build = "auto";
  get("build", build);
  if (build == "auto") o.build = octomesh::MeshOptions::Build::automatic;
  else if (build == "top-down") o.build = octomesh::MeshOptions::Build::top_down;
  else if (build == "bottom-up") o.build = octomesh::MeshOptions::Build::bottom_up;
  else throw py::value_error("build: 'auto', 'top-down' or 'bottom-up' (got '" + build + "')");
  get("finest", o.finest);
  get("tolerance", o.tolerance);
  get("tolerance_absolute", o.tolerance_absolute);
  get("min_depth", o.octree.min_depth);
  get("angle", o.octree.angle);
  get("error", o.octree.error);
  get("eigen_threshold", o.octree.qef.eigen_threshold);
  get("max_error", o.refine.max_error);
  get("fix_intersections", o.fix_intersections);
  std::string rounds = "global";
  get("rounds", rounds);
  if (rounds == "global") o.rounds = octomesh::MeshOptions::Rounds::global;
  else if (rounds == "regions") o.rounds = octomesh::MeshOptions::Rounds::regions;
  else throw py::value_error("rounds: 'global' or 'regions' (got '" + rounds + "')");
  get("fill_holes", o.fill_holes);
  get("thicken", o.thicken);
  get("keep_fragments", o.keep_fragments);
  get("near", o.dmc.near);
  get("snap", o.dmc.snap);
  get("max_leaf", o.dmc.max_leaf_cells);
  get("dmc_rounds", o.dmc.max_rounds);
  get("dmc_max_error", o.dmc.max_error);
  get("threads", o.threads);
  get("check", o.check);
  get("lost_distance", o.lost_distance);
  get("sources", o.sources);
  get("offset", o.offset);
  get("offset_absolute", o.offset_absolute);
  get("inward", o.offset_inward);
  get("deflection", o.cad.deflection);
  get("deflection_absolute", o.cad.deflection_absolute);
  get("cad_angle", o.cad.angle);
  double gb = 0;
  get("memory_limit", gb);
  o.memory_limit = gb * 1e9;
  if (kw.contains("mesh_lines") && !kw["mesh_lines"].is_none()) {
    const py::dict lines = kw["mesh_lines"].cast<py::dict>();
    const char* names[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a) {
      if (!lines.contains(names[a])) throw py::value_error(std::string("mesh_lines: no '") + names[a] + "' planes");
      o.mesh_lines[a] = lines[names[a]].cast<std::vector<double>>();
    }
  }
  return o;
}

struct Result {
  py::object vertices, faces, stats;
  py::object source_triangle = py::none(), source_face = py::none(), source_body = py::none();
};

/// A tag column as a read-only int64 array, -1 where there is no source (None when empty).
py::object tags(const std::vector<std::uint32_t>& v) {
  if (v.empty()) return py::none();
  py::array_t<long long> a(static_cast<py::ssize_t>(v.size()));
  long long* p = a.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i)
    p[i] = v[i] == octomesh::MeshResult::no_source ? -1 : static_cast<long long>(v[i]);
  a.attr("flags").attr("writeable") = false;
  return a;
}

Result result_of(octomesh::MeshResult&& r) {
  Result out;
  out.source_triangle = tags(r.source_triangle);
  out.source_face = tags(r.source_face);
  out.source_body = tags(r.source_body);
  const py::tuple arrays = to_arrays(std::move(r.mesh));
  out.vertices = arrays[0];
  out.faces = arrays[1];
  out.stats = to_python(r.stats);
  return out;
}

}  // namespace

PYBIND11_MODULE(_octomesh, m) {
  m.doc() = "octomesh: watertight, sharp surface meshes by adaptive dual contouring (see octomesh.mesh)";
  static py::exception<Error> error(m, "Error", PyExc_RuntimeError);
  static py::object input_error = py::reinterpret_steal<py::object>(
      PyErr_NewExceptionWithDoc("octomesh.InputError", "The input is unreadable or not a valid model.", error.ptr(), nullptr));
  static py::object cancelled = py::reinterpret_steal<py::object>(PyErr_NewExceptionWithDoc(
      "octomesh.Cancelled", "The run was cancelled (the progress callback returned False).", error.ptr(), nullptr));
  static py::object options_error = py::reinterpret_steal<py::object>(PyErr_NewExceptionWithDoc(
      "octomesh.OptionsError", "An option is out of range or contradicts another.",
      py::make_tuple(error, py::handle(PyExc_ValueError)).ptr(), nullptr));
  static py::object resource_error = py::reinterpret_steal<py::object>(PyErr_NewExceptionWithDoc(
      "octomesh.ResourceError", "The run would need more memory than its limit.",
      py::make_tuple(error, py::handle(PyExc_MemoryError)).ptr(), nullptr));
  m.attr("InputError") = input_error;
  m.attr("Cancelled") = cancelled;
  m.attr("OptionsError") = options_error;
  m.attr("ResourceError") = resource_error;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Error& e) {
      PyObject* type = error.ptr();
      switch (e.kind()) {
        case ErrorKind::invalid_input: type = input_error.ptr(); break;
        case ErrorKind::cancelled: type = cancelled.ptr(); break;
        case ErrorKind::invalid_options: type = options_error.ptr(); break;
        case ErrorKind::resource_limit: type = resource_error.ptr(); break;
        default: break;
      }
      PyErr_SetString(type, e.what());
    }
  });

  py::class_<Result>(m, "Result", "The output mesh (read-only arrays) and the run's statistics (the --stats JSON).")
      .def_readonly("vertices", &Result::vertices, "n x 3 float64")
      .def_readonly("faces", &Result::faces, "m x 3 int64, counter-clockwise seen from outside")
      .def_readonly("stats", &Result::stats, "dict")
      .def_readonly("source_triangle", &Result::source_triangle,
                    "m int64: the input triangle each output triangle lies on (-1: a patch over a hole); None "
                    "unless sources=True or CAD input")
      .def_readonly("source_face", &Result::source_face,
                    "CAD input: m int64, the B-rep face of each output triangle (the stats' sources.faces index)")
      .def_readonly("source_body", &Result::source_body,
                    "CAD input: m int64, the body (solid, shell or free face) of each output triangle")
      .def("__repr__", [](const Result& r) {
        return "<octomesh.Result: " + std::to_string(py::len(r.vertices)) + " vertices, " +
               std::to_string(py::len(r.faces)) + " faces>";
      });

  m.def(
      "_mesh",
      [](const py::handle& vertices, const py::handle& faces, const py::dict& kw, const py::object& progress) {
        const octomesh::MeshOptions options = options_of(kw);
        octomesh::TriangleMesh input = to_mesh(vertices, faces, "vertices", "faces");
        octomesh::MeshResult r = run_released<octomesh::MeshResult>(
            [&](const octomesh::RunHooks& hooks) { return octomesh::mesh(std::move(input), options, hooks); }, progress);
        return result_of(std::move(r));
      },
      py::arg("vertices"), py::arg("faces"), py::arg("options"), py::arg("progress"));

  // Runs in bricks (octomesh.distributed): the library's plan_bricks, mesh_brick and
  // stitch_bricks, the parts as bytes.
  m.def(
      "_plan_bricks",
      [](const py::handle& vertices, const py::handle& faces, const py::dict& kw, int level) {
        const octomesh::MeshOptions options = options_of(kw);
        const octomesh::TriangleMesh input = to_mesh(vertices, faces, "vertices", "faces");
        octomesh::BrickInput prepared;
        std::vector<std::uint64_t> codes = run_released<std::vector<std::uint64_t>>(
            [&](const octomesh::RunHooks& hooks) { return octomesh::plan_bricks(input, options, level, hooks, &prepared); },
            py::none());
        return py::make_tuple(codes, py::bytes(octomesh::brick_input_bytes(prepared)));
      },
      py::arg("vertices"), py::arg("faces"), py::arg("options"), py::arg("level"));
  m.def(
      "_mesh_brick",
      [](const py::bytes& prepared, const py::dict& kw, int level, std::uint64_t code) {
        const octomesh::MeshOptions options = options_of(kw);
        // Only the brick's share of the prepared input is kept as it is read (as the command
        // line's brick does), from the bytes where they are: no copy of the whole.
        const std::string_view bytes(prepared);
        std::string part = run_released<std::string>(
            [&](const octomesh::RunHooks& hooks) {
              return octomesh::mesh_brick(octomesh::read_brick_share(bytes, options, level, code), options, level, code,
                                          hooks);
            },
            py::none());
        return py::bytes(part);
      },
      py::arg("prepared"), py::arg("options"), py::arg("level"), py::arg("code"));
  m.def(
      "_stitch_bricks",
      [](const py::handle& vertices, const py::handle& faces, const py::dict& kw, int level, const py::list& parts,
         const py::object& progress) {
        const octomesh::MeshOptions options = options_of(kw);
        const octomesh::TriangleMesh input = to_mesh(vertices, faces, "vertices", "faces");
        std::vector<std::string> bytes;
        for (const py::handle& p : parts) bytes.push_back(p.cast<std::string>());
        octomesh::MeshResult r = run_released<octomesh::MeshResult>(
            [&](const octomesh::RunHooks& hooks) {
              return octomesh::stitch_bricks(input, options, level, std::move(bytes), hooks);
            },
            progress);
        return result_of(std::move(r));
      },
      py::arg("vertices"), py::arg("faces"), py::arg("options"), py::arg("level"), py::arg("parts"), py::arg("progress"));
  m.def(
      "_stitch_bricks_prepared",
      // The same from the prepared input where it stands for the input (BrickInput::is_input,
      // no sources asked for); None where it does not (the caller passes the input then).
      [](const py::bytes& prepared, const py::dict& kw, int level, const py::list& parts,
         const py::object& progress) -> py::object {
        const octomesh::MeshOptions options = options_of(kw);
        octomesh::BrickInput input = octomesh::read_brick_input(std::string_view(prepared));
        if (!input.is_input || options.sources) return py::none();
        std::vector<std::string> bytes;
        for (const py::handle& p : parts) bytes.push_back(p.cast<std::string>());
        octomesh::MeshResult r = run_released<octomesh::MeshResult>(
            [&](const octomesh::RunHooks& hooks) {
              return octomesh::stitch_bricks(std::move(input), options, level, std::move(bytes), hooks);
            },
            progress);
        return py::cast(result_of(std::move(r)));
      },
      py::arg("prepared"), py::arg("options"), py::arg("level"), py::arg("parts"), py::arg("progress"));

  m.def(
      "_mesh_cad",
      [](const std::string& path, const py::dict& kw, const py::object& progress) {
        const octomesh::MeshOptions options = options_of(kw);
        octomesh::MeshResult r = run_released<octomesh::MeshResult>(
            [&](const octomesh::RunHooks& hooks) {
              const octomesh::CadModel model = octomesh::CadModel::read(path);
              octomesh::MeshResult r = octomesh::mesh_cad(model, options, hooks);
              r.stats["input"]["file"] = path;
              return r;
            },
            progress);
        return result_of(std::move(r));
      },
      py::arg("path"), py::arg("options"), py::arg("progress"));
  m.attr("cad_available") = octomesh::cad_available();

  m.def(
      "_check",
      [](const py::handle& vertices, const py::handle& faces, const py::object& ref_vertices,
         const py::object& ref_faces, double cell, double accuracy, double feature_angle, bool self_intersections) {
        const octomesh::TriangleMesh mesh = to_mesh(vertices, faces, "vertices", "faces");
        std::optional<octomesh::TriangleMesh> ref;
        if (!ref_vertices.is_none()) ref = to_mesh(ref_vertices, ref_faces, "ref vertices", "ref faces");
        octomesh::CheckSettings s;
        s.cell = cell;
        s.accuracy = accuracy;
        s.feature_angle = feature_angle;
        s.self_intersections = self_intersections;
        const octomesh::Json report = run_released<octomesh::Json>(
            [&](const octomesh::RunHooks&) { return octomesh::check_report(mesh, ref ? &*ref : nullptr, s); },
            py::none());
        return to_python(report);
      },
      py::arg("vertices"), py::arg("faces"), py::arg("ref_vertices"), py::arg("ref_faces"), py::arg("cell"),
      py::arg("accuracy"), py::arg("feature_angle"), py::arg("self_intersections"));

  m.def(
      "_level_set",
      [](const py::handle& vertices, const py::handle& faces, const std::string& path, const py::dict& kw,
         double band, const py::object& progress) {
        const octomesh::MeshOptions options = options_of(kw);
        octomesh::LevelSetOptions lo;
        lo.band = band;
        const octomesh::TriangleMesh input = to_mesh(vertices, faces, "vertices", "faces");
        octomesh::LevelSetResult r = run_released<octomesh::LevelSetResult>(
            [&](const octomesh::RunHooks& hooks) { return octomesh::level_set(input, options, lo, hooks); }, progress);
        {
          py::gil_scoped_release release;
          r.level_set.write(path);
        }
        r.stats["level_set"]["file"] = path;
        return to_python(r.stats);
      },
      py::arg("vertices"), py::arg("faces"), py::arg("path"), py::arg("options"), py::arg("band"),
      py::arg("progress"));

  m.def(
      "read",
      [](const std::string& path) {
        octomesh::ReadResult r;
        {
          py::gil_scoped_release release;
          r = octomesh::read_mesh(path);
        }
        return to_arrays(std::move(r.mesh));
      },
      py::arg("path"),
      "Reads a mesh file (STL, OBJ, PLY, OFF) as (vertices n x 3 float64, faces m x 3 int64); degenerate and "
      "duplicate triangles are dropped. Raises InputError naming the file (and line) when it is not a valid mesh.");

  m.def(
      "write",
      [](const std::string& path, const py::handle& vertices, const py::handle& faces) {
        const octomesh::TriangleMesh mesh = to_mesh(vertices, faces, "vertices", "faces");
        py::gil_scoped_release release;
        octomesh::write_mesh(path, mesh);
      },
      py::arg("path"), py::arg("vertices"), py::arg("faces"),
      "Writes a mesh (format by extension: .obj, .off, .ply in doubles; .stl in floats) through a temporary file "
      "renamed into place.");
}
