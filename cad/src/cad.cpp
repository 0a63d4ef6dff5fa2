// CadModel with OpenCASCADE: STEP and IGES through the XCAF readers (assembly
// structure, names, units), BREP through BRepTools; tessellation by BRepMesh.
#include "octomesh/cad.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <BRepAdaptor_Curve.hxx>
#include <BRepAlgoAPI_Fuse.hxx>
#include <BRepAdaptor_Surface.hxx>
#include <BRepBndLib.hxx>
#include <BRepBuilderAPI_Sewing.hxx>
#include <BRepGProp.hxx>
#include <BRepLProp_SLProps.hxx>
#include <BRepMesh_IncrementalMesh.hxx>
#include <BRepTools.hxx>
#include <BRepTopAdaptor_FClass2d.hxx>
#include <BRep_Builder.hxx>
#include <BRep_Tool.hxx>
#include <Bnd_Box.hxx>
#include <GCPnts_AbscissaPoint.hxx>
#include <GProp_GProps.hxx>
#include <Geom2d_Curve.hxx>
#include <IFSelect_ReturnStatus.hxx>
#include <IGESCAFControl_Reader.hxx>
#include <IGESData_GlobalSection.hxx>
#include <IGESData_IGESModel.hxx>
#include <IMeshTools_Parameters.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_PrinterOStream.hxx>
#include <Poly_PolygonOnTriangulation.hxx>
#include <Poly_Triangulation.hxx>
#include <STEPCAFControl_Reader.hxx>
#include <STEPControl_Reader.hxx>
#include <ShapeAnalysis_Curve.hxx>
#include <ShapeAnalysis_Surface.hxx>
#include <Standard_Failure.hxx>
#include <TColStd_SequenceOfAsciiString.hxx>
#include <TDF_Label.hxx>
#include <TDF_LabelSequence.hxx>
#include <TDataStd_Name.hxx>
#include <TDocStd_Document.hxx>
#include <TopExp.hxx>
#include <TopExp_Explorer.hxx>
#include <TopTools_DataMapOfShapeInteger.hxx>
#include <TopTools_IndexedDataMapOfShapeListOfShape.hxx>
#include <TopTools_IndexedMapOfShape.hxx>
#include <TopTools_ListOfShape.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Compound.hxx>
#include <TopoDS_Edge.hxx>
#include <TopoDS_Face.hxx>
#include <XCAFApp_Application.hxx>
#include <XCAFDoc_DocumentTool.hxx>
#include <XCAFDoc_ShapeTool.hxx>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>
#include <unordered_map>

#include "cad_backend.h"
#include "octomesh/io.h"

namespace octomesh {

struct OcctImpl {
  std::filesystem::path path;
  std::string format, unit, coordinates_unit;
  std::vector<CadBody> bodies;
  std::vector<TopoDS_Shape> body_shapes;
  std::vector<TopoDS_Face> faces;  // oriented as in their body
  std::vector<std::uint32_t> face_body;
  std::vector<double> face_area;
  TopoDS_Compound shape;  // every body, located
  double resolution = 0;  // the file's own tolerance (IGES), 0: none
  CadSewing sewing;
  CadFusion fusion;
  Bounds bounds;
};

namespace {

/// OpenCASCADE's readers print to stdout through the default messenger; a
/// library does not print, so its printers go (once, for the process).
void silence_occt() {
  static std::once_flag once;
  std::call_once(once, [] {
    const Handle(Message_Messenger)& m = Message::DefaultMessenger();
    m->RemovePrinters(STANDARD_TYPE(Message_PrinterOStream));
  });
}

std::string lower_extension(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

std::string label_name(const TDF_Label& label) {
  Handle(TDataStd_Name) n;
  if (label.IsNull() || !label.FindAttribute(TDataStd_Name::GetID(), n)) return {};
  return TCollection_AsciiString(n->Get(), '?').ToCString();
}

/// Collects the bodies of a model: solids, then shells in no solid, then faces
/// in no shell, each with its faces (oriented as the body has them).
class BodyCollector {
 public:
  explicit BodyCollector(OcctImpl& m) : m_(m) { builder_.MakeCompound(m_.shape); }

  void add(const TopoDS_Shape& shape, const std::string& name) {
    if (shape.IsNull()) return;
    std::vector<std::pair<CadBody::Kind, TopoDS_Shape>> found;
    for (TopExp_Explorer e(shape, TopAbs_SOLID); e.More(); e.Next())
      found.emplace_back(CadBody::Kind::solid, e.Current());
    for (TopExp_Explorer e(shape, TopAbs_SHELL, TopAbs_SOLID); e.More(); e.Next())
      found.emplace_back(CadBody::Kind::shell, e.Current());
    for (TopExp_Explorer e(shape, TopAbs_FACE, TopAbs_SHELL); e.More(); e.Next())
      found.emplace_back(CadBody::Kind::face, e.Current());
    for (std::size_t i = 0; i < found.size(); ++i) {
      const auto& [kind, body] = found[i];
      CadBody b;
      b.kind = kind;
      if (name.empty())
        b.name = std::string(kind_name(kind)) + " " + std::to_string(m_.bodies.size() + 1);
      else
        b.name = found.size() > 1 ? name + " #" + std::to_string(i + 1) : name;
      b.faces = 0;
      for (TopExp_Explorer e(body, TopAbs_FACE); e.More(); e.Next()) {
        const Standard_Integer before = seen_.Extent();
        if (seen_.Add(e.Current()) <= before) continue;  // already in an earlier body
        m_.faces.push_back(TopoDS::Face(e.Current()));
        m_.face_body.push_back(static_cast<std::uint32_t>(m_.bodies.size()));
        ++b.faces;
      }
      builder_.Add(m_.shape, body);
      m_.bodies.push_back(std::move(b));
      m_.body_shapes.push_back(body);
    }
  }

 private:
  OcctImpl& m_;
  BRep_Builder builder_;
  TopTools_IndexedMapOfShape seen_;  // faces by TShape and location (not orientation)
};

/// Walks an XCAF document's assembly tree: each simple shape, moved to where
/// its instance puts it, named by its instance (or else its product).
void collect_document(const Handle(TDocStd_Document) & doc, BodyCollector& out) {
  const Handle(XCAFDoc_ShapeTool) tool = XCAFDoc_DocumentTool::ShapeTool(doc->Main());
  TDF_LabelSequence roots;
  tool->GetFreeShapes(roots);
  auto visit = [&](auto&& self, const TDF_Label& label, const TopLoc_Location& location,
                   const std::string& outer) -> void {
    TDF_Label prototype = label;
    TopLoc_Location here = location;
    if (XCAFDoc_ShapeTool::IsReference(label)) {
      XCAFDoc_ShapeTool::GetReferredShape(label, prototype);
      here = location * XCAFDoc_ShapeTool::GetLocation(label);
    }
    std::string name = label_name(label);
    if (name.empty()) name = label_name(prototype);
    if (name.empty()) name = outer;
    if (XCAFDoc_ShapeTool::IsAssembly(prototype)) {
      TDF_LabelSequence components;
      XCAFDoc_ShapeTool::GetComponents(prototype, components);
      for (Standard_Integer i = 1; i <= components.Length(); ++i) self(self, components.Value(i), here, name);
      return;
    }
    TopoDS_Shape shape = XCAFDoc_ShapeTool::GetShape(prototype);
    if (!here.IsIdentity()) shape = shape.Moved(here);
    out.add(shape, name);
  };
  for (Standard_Integer i = 1; i <= roots.Length(); ++i) visit(visit, roots.Value(i), TopLoc_Location(), std::string());
}

/// A STEP or IGES file through its XCAF reader: the file's units (`units(reader)`), then
/// its shapes with their assembly structure and names. The document is closed however the
/// reading ends.
template <class Reader, class Units>
void read_xcaf(OcctImpl& m, const char* format, Units&& units) {
  Handle(TDocStd_Document) doc;
  const Handle(XCAFApp_Application) app = XCAFApp_Application::GetApplication();
  app->NewDocument("MDTV-XCAF", doc);
  struct Closer {
    const Handle(XCAFApp_Application) & app;
    Handle(TDocStd_Document) & doc;
    ~Closer() { app->Close(doc); }
  } closer{app, doc};
  Reader reader;
  reader.SetNameMode(true);
  reader.SetColorMode(false);
  reader.SetLayerMode(false);
  if (reader.ReadFile(m.path.c_str()) != IFSelect_RetDone)
    throw InputError(m.path, 0,
                     std::string("not a readable ") + format + " file (OpenCASCADE's " + format + " reader failed)");
  units(reader);
  if (reader.NbRootsForTransfer() == 0)
    throw InputError(m.path, 0, std::string("the ") + format + " file holds no shape (no solid, shell or surface to mesh)");
  if (!reader.Transfer(doc))
    throw InputError(m.path, 0, std::string("the ") + format + " file's shapes could not be translated");
  BodyCollector bodies(m);
  collect_document(doc, bodies);
}

void read_step(OcctImpl& m) {
  read_xcaf<STEPCAFControl_Reader>(m, "STEP", [&](STEPCAFControl_Reader& reader) {
    TColStd_SequenceOfAsciiString length, angle, solid_angle;
    reader.ChangeReader().FileUnits(length, angle, solid_angle);
    if (length.Length() > 0) m.unit = length.Value(1).ToCString();
  });
}

void read_iges(OcctImpl& m) {
  read_xcaf<IGESCAFControl_Reader>(m, "IGES", [&](IGESCAFControl_Reader& reader) {
    if (const Handle(IGESData_IGESModel) model = reader.IGESModel(); !model.IsNull()) {
      const Handle(TCollection_HAsciiString) u = model->GlobalSection().UnitName();
      if (!u.IsNull()) m.unit = u->ToCString();
      m.resolution = model->GlobalSection().Resolution();
    }
  });
}

void read_brep(OcctImpl& m) {
  // OCCT's BREP reader prints to stdout on a file that is not one: look at its
  // header first.
  {
    std::ifstream in(m.path, std::ios::binary);
    std::string head(256, '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(in.gcount()));
    if (head.find("CASCADE Topology") == std::string::npos)
      throw InputError(m.path, 1, "not a BREP file (no 'CASCADE Topology' header)");
  }
  TopoDS_Shape shape;
  BRep_Builder builder;
  if (!BRepTools::Read(shape, m.path.c_str(), builder) || shape.IsNull())
    throw InputError(m.path, 0, "not a readable BREP file (OpenCASCADE's BRep reader failed)");
  BodyCollector bodies(m);
  bodies.add(shape, std::string());
}

/// Faces that are in no solid (IGES models are mostly loose faces; STEP and BREP files
/// hold open shells) are sewn into shells where their edges meet within the file's
/// tolerance (IGES: its resolution, at most 1e-4 of the diagonal) or 1e-5 of the diagonal,
/// so their tessellation is one surface instead of patches with gaps between them. Solids
/// are kept as they are. Sewn bodies keep the name their faces had when they all had one.
void sew_open_bodies(OcctImpl& m, double diagonal) {
  std::vector<std::size_t> open;
  for (std::size_t b = 0; b < m.bodies.size(); ++b)
    if (m.bodies[b].kind != CadBody::Kind::solid) open.push_back(b);
  if (open.empty()) return;
  m.sewing.tolerance = std::max(std::min(m.resolution, 1e-4 * diagonal), 1e-5 * diagonal);
  BRepBuilderAPI_Sewing sewing(m.sewing.tolerance);
  for (std::size_t b : open) sewing.Add(m.body_shapes[b]);
  sewing.Perform();
  const TopoDS_Shape sewn = sewing.SewedShape();
  if (sewn.IsNull()) return;
  m.sewing.free_edges = static_cast<std::size_t>(sewing.NbFreeEdges());
  // Which name each sewn face comes from.
  TopTools_DataMapOfShapeInteger from;
  std::size_t open_faces = 0;
  for (std::size_t b : open)
    for (TopExp_Explorer e(m.body_shapes[b], TopAbs_FACE); e.More(); e.Next(), ++open_faces) {
      const TopoDS_Shape& f = e.Current();
      from.Bind(sewing.IsModified(f) ? sewing.Modified(f) : f, static_cast<Standard_Integer>(b));
    }
  OcctImpl old;
  std::swap(old.bodies, m.bodies);
  std::swap(old.body_shapes, m.body_shapes);
  m.faces.clear();
  m.face_body.clear();
  m.shape = TopoDS_Compound();
  BodyCollector again(m);
  for (std::size_t b = 0; b < old.bodies.size(); ++b)
    if (old.bodies[b].kind == CadBody::Kind::solid) again.add(old.body_shapes[b], old.bodies[b].name);
  const std::size_t first_sewn = m.bodies.size();
  again.add(sewn, std::string());
  for (std::size_t b = first_sewn; b < m.bodies.size(); ++b) {
    std::string name;
    bool one = true;
    for (TopExp_Explorer e(m.body_shapes[b], TopAbs_FACE); e.More() && one; e.Next()) {
      const Standard_Integer* src = from.Seek(e.Current());
      if (!src) continue;
      const std::string& n = old.bodies[static_cast<std::size_t>(*src)].name;
      if (name.empty()) name = n;
      one = name == n;
    }
    if (one && !name.empty()) m.bodies[b].name = name;
  }
  m.sewing.faces = open_faces;
  m.sewing.bodies = m.bodies.size() - first_sewn;
}

/// Solids whose boxes touch or overlap (an assembly's parts: where they meet, their
/// tessellations would share faces or cross, which no one solid has) are fused into their
/// union (BRepAlgoAPI_Fuse, in parallel), which is then meshed: the faces where they meet
/// lie inside it and go, what is left of a face keeps its body. Solids apart from all
/// others are kept as they are, as are shells and faces. A failed union leaves the solids
/// as they were (CadFusion::failed, and why).
void fuse_touching_solids(OcctImpl& m, double diagonal) {
  std::vector<std::size_t> solids;
  std::vector<Bnd_Box> boxes;
  for (std::size_t b = 0; b < m.bodies.size(); ++b)
    if (m.bodies[b].kind == CadBody::Kind::solid) {
      solids.push_back(b);
      Bnd_Box box;
      BRepBndLib::Add(m.body_shapes[b], box);
      box.Enlarge(1e-6 * diagonal);
      boxes.push_back(box);
    }
  std::vector<std::size_t> touching;
  for (std::size_t i = 0; i < solids.size(); ++i)
    for (std::size_t j = 0; j < solids.size(); ++j)
      if (i != j && !boxes[i].IsOut(boxes[j])) {
        touching.push_back(solids[i]);
        break;
      }
  if (touching.size() < 2) return;
  std::vector<char> fused(m.bodies.size(), 0);
  for (std::size_t b : touching) fused[b] = 1;
  TopTools_ListOfShape arguments, tools;
  for (std::size_t k = 0; k < touching.size(); ++k) (k == 0 ? arguments : tools).Append(m.body_shapes[touching[k]]);
  BRepAlgoAPI_Fuse fuse;
  fuse.SetArguments(arguments);
  fuse.SetTools(tools);
  fuse.SetRunParallel(true);
  fuse.SetNonDestructive(true);
  fuse.Build();
  m.fusion.solids = touching.size();
  if (!fuse.IsDone() || fuse.HasErrors() || fuse.Shape().IsNull()) {
    m.fusion.failed = true;
    m.fusion.message = "BRepAlgoAPI_Fuse reported errors";
    return;
  }
  const TopoDS_Shape result = fuse.Shape();
  // Each of the union's faces, and the body of the face it comes from.
  TopTools_DataMapOfShapeInteger body_of;
  std::size_t changed = 0;
  for (std::size_t f = 0; f < m.faces.size(); ++f) {
    if (!fused[m.face_body[f]]) continue;
    ++m.fusion.faces_before;
    const TopoDS_Face& face = m.faces[f];
    if (fuse.IsDeleted(face)) {
      ++changed;
      continue;
    }
    const TopTools_ListOfShape& images = fuse.Modified(face);
    if (images.IsEmpty()) body_of.Bind(face, static_cast<Standard_Integer>(m.face_body[f]));
    changed += !images.IsEmpty();
    for (const TopoDS_Shape& image : images) body_of.Bind(image, static_cast<Standard_Integer>(m.face_body[f]));
  }
  if (changed == 0) {  // the boxes met, the solids did not: kept as they are
    m.fusion = CadFusion{};
    return;
  }
  // The faces again: the bodies not fused as they were, then the union's, in its order.
  std::vector<TopoDS_Face> faces;
  std::vector<std::uint32_t> face_body;
  for (std::size_t f = 0; f < m.faces.size(); ++f)
    if (!fused[m.face_body[f]]) faces.push_back(m.faces[f]), face_body.push_back(m.face_body[f]);
  for (std::size_t b : touching) m.bodies[b].faces = 0;
  TopTools_IndexedMapOfShape seen;
  for (TopExp_Explorer e(result, TopAbs_FACE); e.More(); e.Next()) {
    if (seen.Contains(e.Current())) continue;
    seen.Add(e.Current());
    const Standard_Integer* body = body_of.Seek(e.Current());
    const std::uint32_t b = body ? static_cast<std::uint32_t>(*body) : static_cast<std::uint32_t>(touching.front());
    faces.push_back(TopoDS::Face(e.Current()));
    face_body.push_back(b);
    ++m.bodies[b].faces;
    ++m.fusion.faces_after;
  }
  m.faces = std::move(faces);
  m.face_body = std::move(face_body);
  TopoDS_Compound shape;
  BRep_Builder builder;
  builder.MakeCompound(shape);
  for (std::size_t b = 0; b < m.bodies.size(); ++b)
    if (!fused[b]) builder.Add(shape, m.body_shapes[b]);
  builder.Add(shape, result);
  m.shape = shape;
}

}  // namespace

/// The B-rep and what works on it, behind the front's CadModel (cad_front.cpp).
class OcctBackend final : public detail::CadBackend {
 public:
  OcctImpl m;
  Tessellation tessellate(const TessellationOptions& o) const override;
  std::size_t predict_triangles(const TessellationOptions& o) const override;
  std::unique_ptr<ExactSurface> surface(const Tessellation& t) const override;
};

std::unique_ptr<OcctBackend> read_model(const std::filesystem::path& path) {
  silence_occt();
  auto backend = std::make_unique<OcctBackend>();
  OcctImpl* m = &backend->m;
  m->path = path;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path, 0, "no such file");
  const std::string ext = lower_extension(path);
  try {
    if (ext == ".step" || ext == ".stp") {
      m->format = "step";
      m->coordinates_unit = "mm";
      read_step(*m);
    } else if (ext == ".iges" || ext == ".igs") {
      m->format = "iges";
      m->coordinates_unit = "mm";
      read_iges(*m);
    } else if (ext == ".brep" || ext == ".brp") {
      m->format = "brep";
      read_brep(*m);
    } else {
      throw InputError(path, 0, "not a CAD file (use .step, .stp, .iges, .igs or .brep)");
    }
  } catch (const Standard_Failure& e) {
    throw InputError(path, 0, std::string("OpenCASCADE failed reading it: ") + e.GetMessageString());
  }
  if (m->faces.empty()) throw InputError(path, 0, "the file holds no face (no solid, shell or surface to mesh)");
  // The model's size, from its control points, for the sewing's and the fusion's tolerances.
  double diagonal = 0;
  try {
    Bnd_Box rough;
    BRepBndLib::Add(m->shape, rough);
    diagonal = rough.IsVoid() ? 0.0 : std::sqrt(rough.SquareExtent());
    sew_open_bodies(*m, diagonal);
  } catch (const Standard_Failure& e) {
    throw InputError(path, 0, std::string("OpenCASCADE failed sewing its faces: ") + e.GetMessageString());
  }
  try {
    fuse_touching_solids(*m, diagonal);
  } catch (const Standard_Failure& e) {
    m->fusion.failed = true;
    m->fusion.message = std::string("OpenCASCADE failed: ") + e.GetMessageString();
  }
  // Face areas and the faces' boxes, in parallel: each face is its own geometry.
  const std::size_t nf = m->faces.size();
  m->face_area.assign(nf, 0.0);
  std::vector<Bnd_Box> rough(nf);
  tbb::parallel_for(std::size_t(0), nf, [&](std::size_t f) {
    try {
      GProp_GProps props;
      BRepGProp::SurfaceProperties(m->faces[f], props);
      m->face_area[f] = std::abs(props.Mass());
    } catch (const Standard_Failure&) {
      m->face_area[f] = std::numeric_limits<double>::quiet_NaN();
    }
    BRepBndLib::Add(m->faces[f], rough[f]);  // from the control points: holds the face
  });
  // The model's box is the union of the faces' tight boxes (an optimisation over each
  // face's surface: 0.33 s for all 37 of step/linkrods.step's faces at 2 threads; the
  // boxes from the control points alone are 1.5% too large there, and unbounded in error
  // on a small trim of a large surface). A face whose control-point box lies inside the
  // union of the tight boxes found so far cannot widen it (but for the optimiser's own
  // precision: linkrods' box moved by 2e-8 of its size): first the faces whose boxes reach
  // the sides of the union of all control-point boxes, then, until none is left, those
  // still reaching out of the tight union (linkrods: 10, then 2 of 37 faces).
  Bnd_Box all_rough;
  for (const Bnd_Box& b : rough) all_rough.Add(b);
  std::vector<Bnd_Box> face_box(nf);
  std::vector<std::uint8_t> done(nf, 0);
  auto tight = [&](std::size_t f) {
    try {
      BRepBndLib::AddOptimal(m->faces[f], face_box[f], false, false);
    } catch (const Standard_Failure&) {
      face_box[f] = rough[f];
    }
    done[f] = 1;
  };
  // (Compared without the boxes' gaps, which differ from face to face.)
  auto within = [](Bnd_Box inner, Bnd_Box outer, bool strictly) {
    if (inner.IsVoid()) return true;
    if (outer.IsVoid()) return false;
    inner.SetGap(0);
    outer.SetGap(0);
    double a[6], b[6];
    inner.Get(a[0], a[1], a[2], a[3], a[4], a[5]);
    outer.Get(b[0], b[1], b[2], b[3], b[4], b[5]);
    for (int k = 0; k < 3; ++k)
      if (strictly ? (a[k] <= b[k] || a[k + 3] >= b[k + 3]) : (a[k] < b[k] || a[k + 3] > b[k + 3])) return false;
    return true;
  };
  std::vector<std::size_t> batch;
  for (std::size_t f = 0; f < nf; ++f)
    if (!within(rough[f], all_rough, true)) batch.push_back(f);  // touches the rough union's side
  Bnd_Box box;
  while (!batch.empty()) {
    tbb::parallel_for(std::size_t(0), batch.size(), [&](std::size_t i) { tight(batch[i]); });
    for (std::size_t f : batch) box.Add(face_box[f]);
    batch.clear();
    for (std::size_t f = 0; f < nf; ++f)
      if (!done[f] && !within(rough[f], box, false)) batch.push_back(f);
  }
  if (box.IsVoid()) throw InputError(path, 0, "the file's faces have no extent");
  double x0, y0, z0, x1, y1, z1;
  box.Get(x0, y0, z0, x1, y1, z1);
  for (double v : {x0, y0, z0, x1, y1, z1})
    if (!std::isfinite(v) || std::abs(v) > ReadOptions{}.max_abs_coordinate)
      throw InputError(path, 0,
                       "the model is unbounded or has huge coordinates (an "
                       "infinite surface?)");
  m->bounds = Bounds{{x0, y0, z0}, {x1, y1, z1}};
  return backend;
}

std::size_t OcctBackend::predict_triangles(const TessellationOptions& o) const {
  // The length of a triangle's side where the deflection and the angle allow it on a
  // curvature k: a chord of sagitta d has length sqrt(8 d / k); a side turning by the angle,
  // angle / k.
  auto side = [&](double k) {
    return k > 0 ? std::min(std::sqrt(8 * o.deflection / k), o.angle / k) : std::numeric_limits<double>::infinity();
  };
  std::vector<double> count(m.faces.size(), 0.0);
  tbb::parallel_for(std::size_t(0), m.faces.size(), [&](std::size_t f) {
    const TopoDS_Face& face = m.faces[f];
    try {
      // The face's curvature on a 5 x 5 grid of its parameter box: each sample stands for
      // a 25th of its area, tessellated at the side its largest principal curvature allows.
      // Cylinders and cones are strips along their straight lines: the side across them is
      // their extent.
      BRepAdaptor_Surface surface(face);
      Standard_Real u0, u1, v0, v1;
      BRepTools::UVBounds(face, u0, u1, v0, v1);
      double inside = 0, k_face = 0;
      const GeomAbs_SurfaceType type = surface.GetType();
      const bool ruled = type == GeomAbs_Cylinder || type == GeomAbs_Cone;
      double extent = 0;
      if (ruled) {
        Bnd_Box box;
        BRepBndLib::Add(face, box);
        extent = box.IsVoid() ? 0 : std::sqrt(box.SquareExtent());
      }
      if (type != GeomAbs_Plane) {
        BRepLProp_SLProps props(surface, 2, 1e-9);
        for (int i = 0; i < 5; ++i)
          for (int j = 0; j < 5; ++j) {
            props.SetParameters(u0 + (u1 - u0) * (i + 0.5) / 5, v0 + (v1 - v0) * (j + 0.5) / 5);
            if (!props.IsCurvatureDefined()) continue;
            const double k = std::max(std::abs(props.MaxCurvature()), std::abs(props.MinCurvature()));
            k_face = std::max(k_face, k);
            const double l = side(k);
            if (!std::isfinite(l)) continue;
            // sqrt(3)/4 l^2 each, or l by the extent for two along a strip
            inside += ruled ? 2 * m.face_area[f] / 25 / (l * std::max(extent, l)) : m.face_area[f] / 25 / (0.433 * l * l);
          }
      }
      const double L = side(k_face);
      // Its edges' segments, each at its curve's curvature (at its middle) or the face's.
      double boundary = 0;
      for (TopExp_Explorer e(face, TopAbs_EDGE); e.More(); e.Next()) {
        const TopoDS_Edge& edge = TopoDS::Edge(e.Current());
        if (BRep_Tool::Degenerated(edge)) continue;
        BRepAdaptor_Curve curve(edge);
        const double length = GCPnts_AbscissaPoint::Length(curve);
        double ke = 0;
        if (curve.GetType() != GeomAbs_Line) {
          gp_Pnt p;
          gp_Vec d1, d2;
          curve.D2(0.5 * (curve.FirstParameter() + curve.LastParameter()), p, d1, d2);
          const double speed = d1.Magnitude();
          if (speed > 0) ke = d1.Crossed(d2).Magnitude() / (speed * speed * speed);
        }
        boundary += std::max(1.0, std::ceil(length / std::min(L, side(ke))));
      }
      // A flat face is a fan of its boundary.
      count[f] = inside + boundary;
    } catch (const Standard_Failure&) {
      count[f] = 0;
    }
  });
  double total = 0;
  for (const double c : count) total += std::isfinite(c) ? c : 0;
  return static_cast<std::size_t>(total);
}

Tessellation OcctBackend::tessellate(const TessellationOptions& o) const {
  const OcctImpl* impl_ = &m;
  if (!(o.deflection > 0) || !std::isfinite(o.deflection) || !(o.angle > 0) || !(o.angle < 3.2))
    throw Error(ErrorKind::invalid_options, "the tessellation needs a deflection > 0 and an angle in (0, pi]");
  Tessellation t;
  t.deflection = o.deflection;
  t.angle = o.angle;
  try {
    // The file's own triangulations (BREP files may hold coarse ones) are
    // replaced.
    BRepTools::Clean(impl_->shape);
    IMeshTools_Parameters p;
    p.Deflection = o.deflection;
    p.Angle = o.angle;
    p.Relative = false;
    p.InParallel = o.parallel;
    p.MinSize = o.deflection * 1e-3;
    BRepMesh_IncrementalMesh mesher(impl_->shape, p);
  } catch (const Standard_Failure& e) {
    throw InputError(impl_->path, 0, std::string("OpenCASCADE failed tessellating it: ") + e.GetMessageString());
  }
  // Every face's nodes, then nodes joined where faces share an edge (its
  // discretisation is one list of nodes on each face's triangulation, in the
  // edge's order), then by equal position (vertices where edges meet; seams of
  // periodic faces).
  struct FaceMesh {
    Handle(Poly_Triangulation) tri;
    TopLoc_Location loc;
    std::uint32_t first = 0;
  };
  std::vector<FaceMesh> fm(impl_->faces.size());
  std::vector<gp_Pnt> nodes;
  for (std::size_t f = 0; f < impl_->faces.size(); ++f) {
    fm[f].tri = BRep_Tool::Triangulation(impl_->faces[f], fm[f].loc);
    fm[f].first = static_cast<std::uint32_t>(nodes.size());
    if (fm[f].tri.IsNull() || fm[f].tri->NbTriangles() == 0) {
      ++t.faces_without_triangles;
      fm[f].tri.Nullify();
      continue;
    }
    const gp_Trsf& trsf = fm[f].loc.Transformation();
    for (Standard_Integer n = 1; n <= fm[f].tri->NbNodes(); ++n) nodes.push_back(fm[f].tri->Node(n).Transformed(trsf));
  }
  std::vector<std::uint32_t> parent(nodes.size());
  for (std::uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  auto root = [&](std::uint32_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  auto join = [&](std::uint32_t a, std::uint32_t b) {
    a = root(a), b = root(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  };
  {
    TopTools_IndexedMapOfShape edges;
    std::vector<std::vector<std::vector<std::uint32_t>>> on_edge;  // per edge: each face's node list
    for (std::size_t f = 0; f < impl_->faces.size(); ++f) {
      if (fm[f].tri.IsNull()) continue;
      for (TopExp_Explorer e(impl_->faces[f], TopAbs_EDGE); e.More(); e.Next()) {
        const TopoDS_Edge& edge = TopoDS::Edge(e.Current());
        const Handle(Poly_PolygonOnTriangulation)& p = BRep_Tool::PolygonOnTriangulation(edge, fm[f].tri, fm[f].loc);
        if (p.IsNull()) continue;
        const Standard_Integer k = edges.Add(edge);
        if (static_cast<std::size_t>(k) > on_edge.size()) on_edge.resize(static_cast<std::size_t>(k));
        std::vector<std::uint32_t> list;
        for (Standard_Integer n = 1; n <= p->NbNodes(); ++n)
          list.push_back(fm[f].first + static_cast<std::uint32_t>(p->Node(n) - 1));
        on_edge[static_cast<std::size_t>(k - 1)].push_back(std::move(list));
      }
    }
    for (auto& lists : on_edge)
      for (std::size_t i = 1; i < lists.size(); ++i) {
        std::vector<std::uint32_t>& a = lists[0];
        std::vector<std::uint32_t>& b = lists[i];
        if (a.size() != b.size() || a.empty()) continue;  // not one discretisation: left to the position weld
        const bool reverse =
            nodes[a.front()].SquareDistance(nodes[b.front()]) > nodes[a.front()].SquareDistance(nodes[b.back()]);
        for (std::size_t n = 0; n < a.size(); ++n) join(a[n], reverse ? b[b.size() - 1 - n] : b[n]);
      }
  }
  struct Key {
    double x, y, z;
    bool operator==(const Key& k) const { return x == k.x && y == k.y && z == k.z; }
  };
  struct KeyHash {
    std::size_t operator()(const Key& k) const {
      auto bits = [](double d) {
        std::uint64_t u;
        d = d == 0 ? 0.0 : d;  // -0 and +0 weld
        std::memcpy(&u, &d, sizeof u);
        return u;
      };
      std::uint64_t h = bits(k.x) * 0x9E3779B97F4A7C15ull;
      h = (h ^ bits(k.y)) * 0x9E3779B97F4A7C15ull;
      h = (h ^ bits(k.z)) * 0x9E3779B97F4A7C15ull;
      return static_cast<std::size_t>(h ^ (h >> 31));
    }
  };
  std::unordered_map<Key, std::uint32_t, KeyHash> by_position;
  std::vector<std::uint32_t> vertex(nodes.size(), std::numeric_limits<std::uint32_t>::max());
  for (std::uint32_t i = 0; i < nodes.size(); ++i) {
    const std::uint32_t r = root(i);
    if (vertex[r] == std::numeric_limits<std::uint32_t>::max()) {
      const Key k{nodes[r].X(), nodes[r].Y(), nodes[r].Z()};
      auto [it, added] = by_position.try_emplace(k, static_cast<std::uint32_t>(t.mesh.vertex_count()));
      if (added) t.mesh.xyz.insert(t.mesh.xyz.end(), {k.x, k.y, k.z});
      vertex[r] = it->second;
    }
    vertex[i] = vertex[r];
  }
  for (std::size_t f = 0; f < impl_->faces.size(); ++f) {
    const Handle(Poly_Triangulation)& tri = fm[f].tri;
    if (tri.IsNull()) continue;
    const bool reversed = impl_->faces[f].Orientation() == TopAbs_REVERSED;
    const bool has_uv = tri->HasUVNodes();
    for (Standard_Integer i = 1; i <= tri->NbTriangles(); ++i) {
      Standard_Integer a, b, c;
      tri->Triangle(i).Get(a, b, c);
      if (reversed) std::swap(b, c);
      for (Standard_Integer n : {a, b, c}) {
        t.mesh.tri.push_back(vertex[fm[f].first + static_cast<std::uint32_t>(n - 1)]);
        const gp_Pnt2d q = has_uv ? tri->UVNode(n) : gp_Pnt2d(NAN, NAN);
        t.uv.insert(t.uv.end(), {q.X(), q.Y()});
      }
      t.face_of_triangle.push_back(static_cast<std::uint32_t>(f));
    }
  }
  return t;
}

}  // namespace octomesh

// ---- CadSurface: distances to the exact B-rep ----

namespace octomesh {
namespace {

/// The closest point of triangle abc to p, as barycentric weights of a, b, c (Ericson,
/// Real-Time Collision Detection, 5.1.5).
std::array<double, 3> closest_weights(const gp_XYZ& p, const gp_XYZ& a, const gp_XYZ& b, const gp_XYZ& c) {
  const gp_XYZ ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab * ap, d2 = ac * ap;
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const gp_XYZ bp = p - b;
  const double d3 = ab * bp, d4 = ac * bp;
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const gp_XYZ cp = p - c;
  const double d5 = ab * cp, d6 = ac * cp;
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double denom = 1 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return {1 - v - w, v, w};
}

/// What one thread needs to measure against one face (OCCT's adaptors and analysers
/// cache as they go, so each thread has its own).
struct FaceTools {
  explicit FaceTools(const TopoDS_Face& face)
      : surface(face),
        analysis(new ShapeAnalysis_Surface(BRep_Tool::Surface(face))),
        classifier(face, BRep_Tool::Tolerance(face)) {
    for (TopExp_Explorer e(face, TopAbs_EDGE); e.More(); e.Next()) {
      const TopoDS_Edge& edge = TopoDS::Edge(e.Current());
      if (!BRep_Tool::Degenerated(edge)) edges.emplace_back(edge);
    }
  }
  BRepAdaptor_Surface surface;
  Handle(ShapeAnalysis_Surface) analysis;
  BRepTopAdaptor_FClass2d classifier;
  std::vector<BRepAdaptor_Curve> edges;
};

}  // namespace

struct SurfaceData {
  const OcctImpl& model;
  const Tessellation& tessellation;
  double precision;
  mutable tbb::enumerable_thread_specific<std::unordered_map<std::size_t, std::unique_ptr<FaceTools>>> tools;

  FaceTools& face(std::size_t f) const {
    auto& mine = tools.local();
    auto& slot = mine[f];
    if (!slot) slot = std::make_unique<FaceTools>(model.faces[f]);
    return *slot;
  }
  gp_XYZ corner(std::size_t t, int k) const {
    const std::uint32_t v = tessellation.mesh.tri[3 * t + k];
    return gp_XYZ(tessellation.mesh.xyz[3 * v], tessellation.mesh.xyz[3 * v + 1], tessellation.mesh.xyz[3 * v + 2]);
  }
  bool has_uv(std::size_t t) const { return std::isfinite(tessellation.uv[6 * t]); }
  gp_Pnt2d uv(std::size_t t, const std::array<double, 3>& w) const {
    const double* q = &tessellation.uv[6 * t];
    return gp_Pnt2d(w[0] * q[0] + w[1] * q[2] + w[2] * q[4], w[0] * q[1] + w[1] * q[3] + w[2] * q[5]);
  }
};

/// CadSurface's work, in this module.
class OcctSurface final : public ExactSurface {
 public:
  OcctSurface(const OcctImpl& model, const Tessellation& tessellation)
      : impl_(new SurfaceData{model, tessellation, 1e-9 * std::max(model.bounds.diagonal(), 1e-300), {}}) {}
  double distance(const std::array<double, 3>& p, std::size_t near) const override;
  std::vector<std::array<double, 3>> samples(double& spacing, std::size_t max_samples) const override;
  std::vector<std::array<double, 3>> sharp_edge_samples(double spacing, double angle,
                                                        std::size_t& edges) const override;

 private:
  using Impl = SurfaceData;
  std::unique_ptr<SurfaceData> impl_;
};

std::unique_ptr<ExactSurface> OcctBackend::surface(const Tessellation& t) const {
  return std::make_unique<OcctSurface>(m, t);
}

double OcctSurface::distance(const std::array<double, 3>& point, std::size_t near) const {
  const Impl& m = *impl_;
  const gp_XYZ p(point[0], point[1], point[2]);
  const std::size_t f = m.tessellation.face_of_triangle.at(near);
  FaceTools& tools = m.face(f);
  // The nearest point of the tessellation triangle: its parameters seed the search.
  const std::array<double, 3> w = closest_weights(p, m.corner(near, 0), m.corner(near, 1), m.corner(near, 2));
  try {
    // The foot of p on the face's surface; inside the trims it is the nearest point of the face.
    const gp_Pnt target(p);
    const gp_Pnt2d foot = m.has_uv(near) ? tools.analysis->NextValueOfUV(m.uv(near, w), target, m.precision, -1.0)
                                         : tools.analysis->ValueOfUV(target, m.precision);
    const TopAbs_State state = tools.classifier.Perform(foot);
    if (state == TopAbs_IN || state == TopAbs_ON) return tools.surface.Value(foot.X(), foot.Y()).Distance(target);
    // Outside the trims: the nearest point of the face is on its boundary.
    double best = std::numeric_limits<double>::infinity();
    ShapeAnalysis_Curve project;
    for (const BRepAdaptor_Curve& edge : tools.edges) {
      gp_Pnt q;
      double param;
      best = std::min(best, project.Project(edge, target, m.precision, q, param));
    }
    if (std::isfinite(best)) return best;
  } catch (const Standard_Failure&) {
  }
  // No answer from the face: the tessellation's triangle, within the deflection of it.
  const gp_XYZ q = w[0] * m.corner(near, 0) + w[1] * m.corner(near, 1) + w[2] * m.corner(near, 2);
  return (p - q).Modulus() + m.tessellation.deflection;
}

std::vector<std::array<double, 3>> OcctSurface::samples(double& spacing, std::size_t max_samples) const {
  const Impl& m = *impl_;
  const std::size_t nt = m.tessellation.mesh.triangle_count();
  // Each tessellation triangle's barycentric grid (as fine as its longest side needs),
  // mapped through its face's parameters; coarser until the count is within the bound.
  std::vector<std::size_t> first(nt + 1, 0);
  std::vector<int> steps(nt);
  std::vector<double> longest(nt);
  for (std::size_t t = 0; t < nt; ++t) {
    const gp_XYZ a = m.corner(t, 0), b = m.corner(t, 1), c = m.corner(t, 2);
    longest[t] = std::max({(b - a).Modulus(), (c - b).Modulus(), (a - c).Modulus()});
  }
  for (int round = 0; round < 16; ++round) {
    for (std::size_t t = 0; t < nt; ++t) {
      steps[t] = std::max(1, static_cast<int>(std::ceil(longest[t] / spacing)));
      first[t + 1] = first[t] + static_cast<std::size_t>((steps[t] + 1) * (steps[t] + 2) / 2);
    }
    if (max_samples == 0 || first[nt] <= max_samples) break;
    spacing *= 1.05 * std::sqrt(static_cast<double>(first[nt]) / static_cast<double>(max_samples));
  }
  std::vector<std::array<double, 3>> out(first[nt]);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nt, 256), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t) {
      FaceTools& tools = m.face(m.tessellation.face_of_triangle[t]);
      const int n = steps[t];
      std::size_t k = first[t];
      for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n - i; ++j, ++k) {
          const std::array<double, 3> w{double(n - i - j) / n, double(i) / n, double(j) / n};
          gp_Pnt x;
          try {
            if (m.has_uv(t)) {
              const gp_Pnt2d q = m.uv(t, w);
              x = tools.surface.Value(q.X(), q.Y());
            } else {
              const gp_Pnt p(w[0] * m.corner(t, 0) + w[1] * m.corner(t, 1) + w[2] * m.corner(t, 2));
              x = tools.analysis->Value(tools.analysis->ValueOfUV(p, m.precision));
            }
          } catch (const Standard_Failure&) {
            x = gp_Pnt(w[0] * m.corner(t, 0) + w[1] * m.corner(t, 1) + w[2] * m.corner(t, 2));
          }
          out[k] = {x.X(), x.Y(), x.Z()};
        }
    }
  });
  return out;
}

std::vector<std::array<double, 3>> OcctSurface::sharp_edge_samples(double spacing, double angle,
                                                                  std::size_t& edges) const {
  const Impl& m = *impl_;
  edges = 0;
  TopTools_IndexedDataMapOfShapeListOfShape edge_faces;
  TopExp::MapShapesAndAncestors(m.model.shape, TopAbs_EDGE, TopAbs_FACE, edge_faces);
  const double cos_limit = std::cos(angle * M_PI / 180);
  std::vector<std::array<double, 3>> out;
  for (Standard_Integer i = 1; i <= edge_faces.Extent(); ++i) {
    const TopoDS_Edge& edge = TopoDS::Edge(edge_faces.FindKey(i));
    const TopTools_ListOfShape& faces = edge_faces.FindFromIndex(i);
    if (faces.Extent() != 2 || BRep_Tool::Degenerated(edge)) continue;
    const TopoDS_Face& f0 = TopoDS::Face(faces.First());
    const TopoDS_Face& f1 = TopoDS::Face(faces.Last());
    if (f0.IsSame(f1)) continue;  // a seam
    try {
      const BRepAdaptor_Curve curve(edge);
      const double t0 = curve.FirstParameter(), t1 = curve.LastParameter();
      // The faces' outward normals where they meet, at the edge's middle.
      const double tm = 0.5 * (t0 + t1);
      gp_Vec n[2];
      int k = 0;
      for (const TopoDS_Face* f : {&f0, &f1}) {
        double a, b;
        const Handle(Geom2d_Curve) pc = BRep_Tool::CurveOnSurface(edge, *f, a, b);
        if (pc.IsNull()) throw Standard_Failure("no pcurve");
        const gp_Pnt2d q = pc->Value(tm);
        const BRepAdaptor_Surface s(*f);
        gp_Pnt x;
        gp_Vec du, dv;
        s.D1(q.X(), q.Y(), x, du, dv);
        n[k] = du.Crossed(dv);
        if (f->Orientation() == TopAbs_REVERSED) n[k].Reverse();
        ++k;
      }
      if (n[0].Magnitude() == 0 || n[1].Magnitude() == 0) continue;
      if (n[0].Normalized().Dot(n[1].Normalized()) >= cos_limit) continue;
      ++edges;
      const double length = GCPnts_AbscissaPoint::Length(curve);
      const int steps = std::max(1, static_cast<int>(std::ceil(length / spacing)));
      for (int s = 0; s <= steps; ++s) {
        const gp_Pnt x = curve.Value(t0 + (t1 - t0) * s / steps);
        out.push_back({x.X(), x.Y(), x.Z()});
      }
    } catch (const Standard_Failure&) {
    }
  }
  return out;
}

}  // namespace octomesh

// The module's one entry point (cad_backend.h): reads the file into the front's model.
extern "C" void octomesh_cad_read(const std::filesystem::path& path, octomesh::CadModel::Impl& out) {
  using namespace octomesh;
  std::unique_ptr<OcctBackend> b = read_model(path);
  const OcctImpl& m = b->m;
  out.path = m.path;
  out.format = m.format;
  out.unit = m.unit;
  out.coordinates_unit = m.coordinates_unit;
  out.bodies = m.bodies;
  out.face_body = m.face_body;
  out.face_area = m.face_area;
  out.bounds = m.bounds;
  out.sewing = m.sewing;
  out.fusion = m.fusion;
  out.backend = std::move(b);
}
