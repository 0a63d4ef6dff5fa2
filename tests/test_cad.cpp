// CAD input (cad/, OpenCASCADE): B-reps made here with OCCT's primitives and
// written as BREP files, and OpenCASCADE's own sample parts
// (scripts/fetch-occt-data; skipped without them). Built only with OpenCASCADE.
#include <gtest/gtest.h>

#include <BRepBuilderAPI_MakeEdge.hxx>
#include <BRepPrimAPI_MakeBox.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <BRepTools.hxx>
#include <BRep_Builder.hxx>
#include <IGESControl_Controller.hxx>
#include <IGESControl_Writer.hxx>
#include <STEPControl_Writer.hxx>
#include <TopoDS_Compound.hxx>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>

#include "octomesh/cad.h"
#include "octomesh/check.h"
#include "octomesh/io.h"
#include "octomesh/mesher.h"
#include "octomesh/verify.h"
#include "test_support.h"

using namespace octomesh;

namespace {

std::array<double, 3> vertex(const TriangleMesh& m, std::size_t t, int k) { return m.vertex(m.tri[3 * t + k]); }

std::array<double, 3> centroid(const TriangleMesh& m, std::size_t t) {
  std::array<double, 3> c{0, 0, 0};
  for (int k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) c[a] += vertex(m, t, k)[a] / 3;
  return c;
}

void expect_clean_solid(const TriangleMesh& m, long euler) {
  const MeshCheck c = check_mesh(m);  // welded by position, exact predicates
  EXPECT_TRUE(c.closed) << c.boundary_edges << " boundary edges";
  EXPECT_TRUE(c.manifold) << c.nonmanifold_edges << " non-manifold edges, " << c.nonmanifold_vertices << " vertices";
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  EXPECT_EQ(c.euler, euler);
}

/// The output's triangles per face add up to the mesh, and each face's count is
/// in the stats.
void expect_counts_add_up(const MeshResult& r, std::size_t faces) {
  ASSERT_EQ(r.source_face.size(), r.mesh.triangle_count());
  ASSERT_EQ(r.source_body.size(), r.mesh.triangle_count());
  const Json& s = r.stats["sources"];
  ASSERT_EQ(s["faces"].size(), faces);
  std::size_t sum = 0;
  std::vector<std::size_t> counted(faces, 0);
  for (std::uint32_t f : r.source_face)
    if (f != MeshResult::no_source) ++counted.at(f);
  for (std::size_t f = 0; f < faces; ++f) {
    EXPECT_EQ(s["faces"][f]["output_triangles"].get<std::size_t>(), counted[f]) << "face " << f;
    sum += counted[f];
  }
  EXPECT_EQ(sum + s["untagged"].get<std::size_t>(), r.mesh.triangle_count());
}

/// A cylinder of radius R and height H on the xy plane, made with OCCT and read back.
CadModel cylinder(const test::TempDir& dir, double R, double H) {
  const auto path = dir / "cylinder.brep";
  EXPECT_TRUE(BRepTools::Write(BRepPrimAPI_MakeCylinder(R, H).Shape(), path.c_str()));
  return CadModel::read(path);
}

}  // namespace

TEST(Cad, ABoxMadeWithOcctIsMeshedExactlyAndEveryTriangleIsTaggedWithTheFaceItLiesOn) {
  test::TempDir dir;
  const auto path = dir / "box.brep";
  ASSERT_TRUE(BRepTools::Write(BRepPrimAPI_MakeBox(gp_Pnt(1, 2, 3), 10, 20, 30).Shape(), path.c_str()));
  const CadModel model = CadModel::read(path);
  ASSERT_EQ(model.bodies().size(), 1u);
  EXPECT_EQ(model.bodies()[0].kind, CadBody::Kind::solid);
  ASSERT_EQ(model.face_count(), 6u);
  std::multiset<long> areas;
  for (std::size_t f = 0; f < 6; ++f) areas.insert(std::lround(model.face_area(f)));
  EXPECT_EQ(areas, (std::multiset<long>{200, 200, 300, 300, 600, 600}));
  const Bounds b = model.bounds();
  EXPECT_NEAR(b.lo[0], 1, 1e-6);
  EXPECT_NEAR(b.hi[2], 33, 1e-6);

  MeshOptions o;
  o.frame.resolution = 32;
  const MeshResult r = mesh_cad(model, o);
  expect_clean_solid(r.mesh, 2);
  expect_counts_add_up(r, 6);
  // Every triangle lies in one of the box's six planes, and that plane's face
  // is its tag: one plane per face, all six faces used.
  const double eps = 1e-9 * 30;
  std::map<std::uint32_t, std::pair<int, double>> plane_of_face;  // face -> (axis, coordinate)
  for (std::size_t t = 0; t < r.mesh.triangle_count(); ++t) {
    const std::uint32_t f = r.source_face[t];
    ASSERT_NE(f, MeshResult::no_source) << "triangle " << t;
    int axis = -1;
    for (int a = 0; a < 3; ++a)
      if (std::abs(vertex(r.mesh, t, 0)[a] - vertex(r.mesh, t, 1)[a]) <= eps &&
          std::abs(vertex(r.mesh, t, 0)[a] - vertex(r.mesh, t, 2)[a]) <= eps)
        axis = a;
    ASSERT_GE(axis, 0) << "triangle " << t << " lies in no axis plane";
    const double c = vertex(r.mesh, t, 0)[axis];
    const auto [it, added] = plane_of_face.try_emplace(f, axis, c);
    EXPECT_EQ(it->second.first, axis) << "face " << f;
    EXPECT_NEAR(it->second.second, c, eps) << "face " << f;
  }
  EXPECT_EQ(plane_of_face.size(), 6u);
  std::set<std::pair<int, long>> planes;
  for (const auto& [f, p] : plane_of_face) planes.insert({p.first, std::lround(p.second)});
  EXPECT_EQ(planes, (std::set<std::pair<int, long>>{{0, 1}, {0, 11}, {1, 2}, {1, 22}, {2, 3}, {2, 33}}));
  EXPECT_EQ(r.stats["input"]["cad"]["format"], "brep");
  EXPECT_EQ(r.stats["input"]["cad"]["faces"], 6);
}

// An assembly: two boxes that overlap (10^3 and 10 x 10 x 10 moved by 5 along x) and one
// apart. The two are fused into their union (their faces inside it go), the third is kept
// as it is: the output is two closed, 2-manifold solids of the right volume, and every
// triangle's body is the box whose face it lies on.
TEST(Cad, TouchingSolidsOfAnAssemblyAreFusedIntoTheirUnion) {
  test::TempDir dir;
  const auto path = dir / "assembly.brep";
  TopoDS_Compound c;
  BRep_Builder builder;
  builder.MakeCompound(c);
  builder.Add(c, BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 10, 10, 10).Shape());
  builder.Add(c, BRepPrimAPI_MakeBox(gp_Pnt(5, 3, 2), 10, 10, 10).Shape());
  builder.Add(c, BRepPrimAPI_MakeBox(gp_Pnt(30, 0, 0), 4, 4, 4).Shape());
  ASSERT_TRUE(BRepTools::Write(c, path.c_str()));
  const CadModel model = CadModel::read(path);
  ASSERT_EQ(model.bodies().size(), 3u);
  EXPECT_EQ(model.fusion().solids, 2u);
  EXPECT_FALSE(model.fusion().failed);
  EXPECT_EQ(model.fusion().faces_before, 12u);
  // Of the union's faces, those of each box: the outside of the overlap.
  double area[3] = {0, 0, 0};
  for (std::size_t f = 0; f < model.face_count(); ++f) area[model.body_of_face(f)] += model.face_area(f);
  // The overlap is [5, 10] x [3, 10] x [2, 10]: box 0 loses the parts of its faces x = 10,
  // y = 10 and z = 10 inside box 1 (7 x 8, 5 x 8 and 5 x 7), box 1 those of x = 5, y = 3
  // and z = 2 inside box 0 (the same).
  const double overlap_faces = 7 * 8 + 5 * 8 + 5 * 7;
  EXPECT_NEAR(area[0], 600 - overlap_faces, 1e-6);
  EXPECT_NEAR(area[1], 600 - overlap_faces, 1e-6);
  EXPECT_NEAR(area[2], 96, 1e-6);
  EXPECT_EQ(model.bodies()[2].faces, 6u);

  MeshOptions o;
  o.frame.resolution = 64;
  const MeshResult r = mesh_cad(model, o);
  const MeshCheck check = check_mesh(r.mesh);
  EXPECT_TRUE(check.closed);
  EXPECT_TRUE(check.manifold);
  EXPECT_EQ(check.self_intersecting_pairs, 0u);
  EXPECT_EQ(check.components, 2u);
  // The union's volume, 1000 + 1000 - 5 x 7 x 8, and the third box's 64.
  double volume = 0;
  for (std::size_t t = 0; t < r.mesh.triangle_count(); ++t) {
    const auto a = vertex(r.mesh, t, 0), b = vertex(r.mesh, t, 1), d = vertex(r.mesh, t, 2);
    volume += (a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0]) + a[2] * (b[0] * d[1] - b[1] * d[0])) / 6;
  }
  EXPECT_NEAR(volume, 2000 - 280 + 64, 1e-6);
  expect_counts_add_up(r, model.face_count());
  for (std::size_t t = 0; t < r.mesh.triangle_count(); ++t) {
    ASSERT_NE(r.source_body[t], MeshResult::no_source) << t;
    const auto p = centroid(r.mesh, t);
    const bool in0 = p[0] <= 10 + 1e-9 && p[1] <= 10 + 1e-9 && p[2] <= 10 + 1e-9 && p[0] < 20;
    const bool in1 = p[0] >= 5 - 1e-9 && p[1] >= 3 - 1e-9 && p[2] >= 2 - 1e-9 && p[0] < 20;
    const std::uint32_t body = r.source_body[t];
    if (p[0] > 20) EXPECT_EQ(body, 2u) << t;
    else if (in0 && !in1) EXPECT_EQ(body, 0u) << t;
    else if (in1 && !in0) EXPECT_EQ(body, 1u) << t;
  }
  EXPECT_EQ(r.stats["input"]["cad"]["fusion"]["solids"], 2);
}

// The tessellation's size is predicted before BRepMesh runs (for the memory check): on a
// box and a cylinder, at deflections over two orders of magnitude, within 2x of the count
// (and the count grows as the deflection shrinks, as the prediction does).
TEST(Cad, TheTessellationsSizeIsPredictedFromTheFaces) {
  test::TempDir dir;
  const auto box = dir / "box.brep";
  ASSERT_TRUE(BRepTools::Write(BRepPrimAPI_MakeBox(10, 20, 30).Shape(), box.c_str()));
  const CadModel b = CadModel::read(box);
  const CadModel c = cylinder(dir, 5, 12);
  for (const CadModel* model : {&b, &c})
    for (const double d : {0.5, 0.05, 0.005}) {
      TessellationOptions o;
      o.deflection = d;
      const double predicted = static_cast<double>(model->predict_triangles(o));
      const double actual = static_cast<double>(model->tessellate(o).mesh.triangle_count());
      EXPECT_GE(predicted, 0.5 * actual) << d << ": " << actual;
      EXPECT_LE(predicted, 2.0 * actual) << d << ": " << actual;
    }
}

TEST(Cad, ACylinderMadeWithOcctIsTaggedByItsNearestFace) {
  test::TempDir dir;
  const double R = 5, H = 12;
  const CadModel model = cylinder(dir, R, H);
  ASSERT_EQ(model.face_count(), 3u);
  MeshOptions o;
  o.frame.resolution = 48;
  const MeshResult r = mesh_cad(model, o);
  expect_clean_solid(r.mesh, 2);
  expect_counts_add_up(r, 3);
  ASSERT_TRUE(r.tessellation);
  const double h = r.cell;
  const double deflection = r.stats["tessellation"]["deflection"].get<double>();
  EXPECT_NEAR(deflection, 0.05 * h, 1e-12);
  // Exact distances to the three faces: the lateral face (r = R, 0 <= z <= H)
  // and the caps.
  auto lateral = [&](const std::array<double, 3>& p) {
    const double rho = std::hypot(p[0], p[1]);
    const double dz = std::max({0.0, -p[2], p[2] - H});
    return std::hypot(rho - R, dz);
  };
  auto cap = [&](const std::array<double, 3>& p, double z) {
    const double rho = std::hypot(p[0], p[1]);
    return std::hypot(std::max(0.0, rho - R), p[2] - z);
  };
  // Which face index is which: the caps' areas are pi R^2, the lateral one 2 pi
  // R H.
  std::size_t lateral_face = 3;
  for (std::size_t f = 0; f < 3; ++f)
    if (std::abs(model.face_area(f) - 2 * M_PI * R * H) < 1e-6 * R * H) lateral_face = f;
  ASSERT_LT(lateral_face, 3u);
  std::size_t per_face[3] = {0, 0, 0};
  for (std::size_t t = 0; t < r.mesh.triangle_count(); ++t) {
    const std::array<double, 3> c = centroid(r.mesh, t);
    const std::uint32_t f = r.source_face[t];
    ASSERT_LT(f, 3u);
    ++per_face[f];
    double d_tag, d_other;
    if (f == lateral_face) {
      d_tag = lateral(c);
      d_other = std::min(cap(c, 0), cap(c, H));
    } else {
      const bool top = c[2] > H / 2;
      d_tag = cap(c, top ? H : 0);
      d_other = std::min(lateral(c), cap(c, top ? 0 : H));
      // The cap a triangle is tagged with is the one on its side.
      EXPECT_LE(cap(c, top ? H : 0), cap(c, top ? 0 : H));
    }
    // The tag is the nearest tessellation triangle: the exact nearest face, up
    // to the tessellation's deflection.
    EXPECT_LE(d_tag, d_other + deflection + 1e-9) << "triangle " << t;
    EXPECT_LE(d_tag, 0.5 * h) << "triangle " << t;
  }
  for (std::size_t f = 0; f < 3; ++f) EXPECT_GT(per_face[f], 0u) << "face " << f;
}

TEST(Cad, DistancesToTheExactBrepOfACylinderAreItsAnalyticDistances) {
  test::TempDir dir;
  const double R = 5, H = 12;
  const CadModel model = cylinder(dir, R, H);
  TessellationOptions to;
  to.deflection = 0.05;  // coarse on purpose: the exact distances must not depend on it
  const Tessellation t = model.tessellate(to);
  const CadSurface exact(model, t);
  auto analytic = [&](const std::array<double, 3>& p) {
    const double rho = std::hypot(p[0], p[1]);
    const double lateral = std::hypot(rho - R, std::max({0.0, -p[2], p[2] - H}));
    const double caps =
        std::min(std::hypot(std::max(0.0, rho - R), p[2]), std::hypot(std::max(0.0, rho - R), p[2] - H));
    return std::min(lateral, caps);
  };
  // Points around the cylinder, each asked with its nearest tessellation triangle (found
  // by brute force), at distances up to twice the deflection and beyond the rims.
  std::size_t asked = 0;
  for (double z : {-0.3, 0.0, 0.05, 3.0, 6.0, 11.97, 12.0, 12.4})
    for (double rho : {0.0, 2.0, 4.9, 4.97, 5.0, 5.04, 5.3})
      for (double phi : {0.0, 0.7, 2.0, 3.1, 4.4, 5.9}) {
        const std::array<double, 3> p{rho * std::cos(phi), rho * std::sin(phi), z};
        std::size_t near = 0;
        double best = std::numeric_limits<double>::infinity();
        for (std::size_t k = 0; k < t.mesh.triangle_count(); ++k) {
          const auto c = centroid(t.mesh, k);
          const double d = std::hypot(c[0] - p[0], c[1] - p[1], c[2] - p[2]);
          if (d < best) best = d, near = k;
        }
        const double d = exact.distance(p, near);
        EXPECT_GE(d, analytic(p) - 1e-7) << p[0] << " " << p[1] << " " << p[2];
        // Where the nearest triangle is on the nearest face, the distance is exact.
        if (std::abs(rho - R) > 0.2 && std::abs(z) > 0.2 && std::abs(z - H) > 0.2)
          EXPECT_NEAR(d, analytic(p), 1e-7) << p[0] << " " << p[1] << " " << p[2];
        ++asked;
      }
  EXPECT_EQ(asked, 8u * 7 * 6);
  // Samples lie on the exact surface (not on the chords), and cover it about as asked.
  double spacing = 0.2;
  const auto samples = exact.samples(spacing, 0);
  EXPECT_DOUBLE_EQ(spacing, 0.2);
  const double area = 2 * M_PI * R * H + 2 * M_PI * R * R;
  EXPECT_GE(static_cast<double>(samples.size()), area / (spacing * spacing));
  double worst = 0;
  for (const auto& p : samples) worst = std::max(worst, analytic(p));
  EXPECT_LT(worst, 1e-9);
  EXPECT_GT(t.deflection, 1e-2);  // the chords are that far from the surface
  double bounded = 0.01;
  EXPECT_LE(exact.samples(bounded, 100000).size(), 100000u);
  EXPECT_GT(bounded, 0.01);
  // The sharp edges are the two rims, sampled on the exact circles.
  std::size_t edges = 0;
  const auto rims = exact.sharp_edge_samples(0.1, 30, edges);
  EXPECT_EQ(edges, 2u);
  EXPECT_GE(rims.size(), static_cast<std::size_t>(2 * 2 * M_PI * R / 0.1));
  for (const auto& p : rims) {
    EXPECT_NEAR(std::hypot(p[0], p[1]), R, 1e-9);
    EXPECT_LT(std::min(std::abs(p[2]), std::abs(p[2] - H)), 1e-9);
  }
  // The pipeline's check measures against it.
  MeshOptions o;
  o.frame.resolution = 48;
  o.check = true;
  const MeshResult r = mesh_cad(model, o);
  const Json& d = r.stats["check"]["distance"];
  EXPECT_NE(d["against"].get<std::string>().find("exact B-rep"), std::string::npos);
  EXPECT_EQ(d["feature"]["sharp_edges"], 2);
  EXPECT_LE(d["hausdorff"]["cells"].get<double>(), 0.5);
}

TEST(Cad, UnreadableFilesAreInputErrorsNamingTheFile) {
  test::TempDir dir;
  for (const char* name : {"garbage.step", "garbage.iges", "garbage.brep"}) {
    const auto p = dir.file(name, "this is not a CAD file\n");
    try {
      (void)CadModel::read(p);
      ADD_FAILURE() << name << " was read";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      EXPECT_EQ(e.kind(), ErrorKind::invalid_input);
    }
  }
  EXPECT_THROW((void)CadModel::read(dir / "missing.step"), InputError);
  // A STEP file with a valid header and no shape.
  const auto empty = dir.file("empty.step",
                              "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;"
                              "1');\nFILE_NAME('e','',(''),(''),'','','');\n"
                              "FILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;"
                              "\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n");
  EXPECT_THROW((void)CadModel::read(empty), InputError);
}

TEST(Cad, BrokenFilesExitWithTwoNamingTheFileAndWriteNothing) {
  // The broken CAD files, made with OCCT's writers: a STEP file cut off in its
  // middle, a STEP file with no shape, an IGES file with only a curve in it.
  test::TempDir dir;
  const auto whole = dir / "whole.step";
  {
    STEPControl_Writer w;
    ASSERT_EQ(w.Transfer(BRepPrimAPI_MakeBox(10, 10, 10).Shape(), STEPControl_AsIs), IFSelect_RetDone);
    ASSERT_EQ(w.Write(whole.c_str()), IFSelect_RetDone);
  }
  std::ifstream in(whole, std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(text.size(), 1000u);
  const auto cut = dir.file("cut.step", text.substr(0, text.size() / 2));
  const auto empty = dir.file("empty.step",
                              "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;"
                              "1');\nFILE_NAME('e','',(''),(''),'','','');\n"
                              "FILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;"
                              "\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n");
  const auto curves = dir / "curves.iges";
  {
    IGESControl_Controller::Init();
    IGESControl_Writer w;
    ASSERT_TRUE(w.AddShape(BRepBuilderAPI_MakeEdge(gp_Pnt(0, 0, 0), gp_Pnt(10, 0, 0)).Edge()));
    w.ComputeModel();
    ASSERT_TRUE(w.Write(curves.c_str()));
  }
  const std::string bin = OCTOMESH_BINARY;
  for (const auto& [file, what] : {std::pair{cut, std::string("not a readable STEP file")},
                                   {empty, std::string("holds no shape")}, {curves, std::string("holds no face")}}) {
    SCOPED_TRACE(file.filename().string());
    const auto out = dir / "out.ply", log = dir / "log.txt";
    const int status = std::system((bin + " mesh " + file.string() + " -o " + out.string() + " 2>" + log.string()).c_str());
    EXPECT_EQ(WEXITSTATUS(status), 2);
    std::ifstream l(log);
    const std::string message((std::istreambuf_iterator<char>(l)), std::istreambuf_iterator<char>());
    EXPECT_NE(message.find(file.string()), std::string::npos) << message;
    EXPECT_NE(message.find(what), std::string::npos) << message;
    EXPECT_FALSE(std::filesystem::exists(out));
  }
}

TEST(Cad, TheCommandLineMeshesABrepFileAndWritesFaceTags) {
  test::TempDir dir;
  const auto in = dir / "box.brep";
  ASSERT_TRUE(BRepTools::Write(BRepPrimAPI_MakeBox(10, 10, 10).Shape(), in.c_str()));
  const auto ply = dir / "box.ply", obj = dir / "box.obj";
  const std::string bin = OCTOMESH_BINARY;
  ASSERT_EQ(std::system((bin + " mesh " + in.string() + " -o " + ply.string() + " --resolution 16 -q").c_str()), 0);
  ASSERT_EQ(std::system((bin + " mesh " + in.string() + " -o " + obj.string() + " --resolution 16 -q").c_str()), 0);
  // PLY: the two face properties after the vertex list; the mesh reads back
  // closed.
  std::ifstream f(ply, std::ios::binary);
  std::string header, line;
  while (std::getline(f, line) && line != "end_header") header += line + "\n";
  EXPECT_NE(header.find("property int cad_face\nproperty int cad_body\n"), std::string::npos) << header;
  const TriangleMesh back = read_mesh(ply).mesh;
  expect_clean_solid(back, 2);
  // OBJ: six groups, one per face, named by body and face.
  std::ifstream o(obj);
  std::set<std::string> groups;
  while (std::getline(o, line))
    if (line.rfind("g ", 0) == 0) groups.insert(line.substr(2));
  EXPECT_EQ(groups.size(), 6u);
  EXPECT_EQ(groups.count("solid_1:face_0"), 1u);
  // --tessellation writes what was meshed: the box's 12 triangles, closed, on its faces;
  // on a mesh input it is a usage error.
  const auto tess = dir / "tess.stl";
  ASSERT_EQ(std::system((bin + " mesh " + in.string() + " -o " + ply.string() + " --resolution 16 -q --tessellation " +
                         tess.string())
                            .c_str()),
            0);
  const TriangleMesh t = read_mesh(tess).mesh;
  EXPECT_EQ(t.triangle_count(), 12u);
  expect_clean_solid(t, 2);
  const auto none = dir / "none.stl";
  EXPECT_NE(std::system((bin + " mesh " + tess.string() + " -o " + obj.string() + " -q --tessellation " + none.string() +
                         " 2>/dev/null")
                            .c_str()),
            0);
  EXPECT_FALSE(std::filesystem::exists(none));
  // The report shows the output coloured by B-rep face.
  const auto html = dir / "box.html";
  ASSERT_EQ(std::system(
                (bin + " mesh " + in.string() + " -o " + ply.string() + " --resolution 16 -q --report " + html.string())
                    .c_str()),
            0);
  std::ifstream page(html);
  const std::string text((std::istreambuf_iterator<char>(page)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("coloured by the B-rep face"), std::string::npos);
  EXPECT_NE(text.find("exact B-rep"), std::string::npos);  // the check measured against it
  // --offset on CAD input: the tessellation's offset, a rounded box about the part, closed,
  // 2-manifold, without intersecting pairs; every vertex 2 cells from the box, give or take
  // one (the box [0, 10]^3, cell 10/16), and no face tags (its triangles lie on no face).
  const auto off = dir / "off.ply";
  ASSERT_EQ(std::system((bin + " mesh " + in.string() + " -o " + off.string() +
                         " --resolution 16 --offset 2 -q --check --require closed,manifold,no-self-intersections,"
                         "components==1")
                            .c_str()),
            0);
  const ReadResult rounded = read_mesh(off);
  const double h = 10.0 / 16;
  for (std::size_t v = 0; v < rounded.mesh.vertex_count(); ++v) {
    const Vec3 p(rounded.mesh.xyz[3 * v], rounded.mesh.xyz[3 * v + 1], rounded.mesh.xyz[3 * v + 2]);
    EXPECT_NEAR((p - p.cwiseMax(Vec3::Zero()).cwiseMin(Vec3::Constant(10))).norm(), 2 * h, h) << v;
  }
  std::ifstream off_ply(off, std::ios::binary);
  const std::string off_text((std::istreambuf_iterator<char>(off_ply)), std::istreambuf_iterator<char>());
  EXPECT_EQ(off_text.find("cad_face"), std::string::npos);
  // A file that is not a B-rep: exit 2, no output.
  const auto bad = dir.file("bad.step", "not step\n");
  const auto out = dir / "bad.ply";
  EXPECT_EQ(
      WEXITSTATUS(std::system((bin + " mesh " + bad.string() + " -o " + out.string() + " -q 2>/dev/null").c_str())), 2);
  EXPECT_FALSE(std::filesystem::exists(out));
}

// ---- OpenCASCADE's sample parts (occt-misc), default DC at N = 256 ----

namespace {

std::filesystem::path occt_part(const std::string& name) {
  return std::filesystem::path(OCTOMESH_SOURCE_DIR) / ".cache" / "occt-data" / name;
}

struct Part {
  const char* file;
  long euler;
};

class OcctParts : public testing::TestWithParam<Part> {};

}  // namespace

TEST_P(OcctParts, At256AreCleanSolidsWithinHalfACellOfTheExactBrepAndSharp) {
  const auto path = occt_part(GetParam().file);
  if (!std::filesystem::exists(path))
    GTEST_SKIP() << path
                 << " is missing: run scripts/fetch-occt-data (it downloads "
                    "Debian's occt-misc)";
  const CadModel model = CadModel::read(path);
  MeshOptions o;
  o.frame.resolution = 256;
  const MeshResult r = mesh_cad(model, o);
  ASSERT_TRUE(r.tessellation);
  // The tessellation is a closed solid of the part's genus; the output has the
  // same.
  CheckOptions fast;
  fast.self_intersections = false;
  const MeshCheck input = check_mesh(*r.tessellation, fast);
  ASSERT_TRUE(input.closed && input.manifold);
  EXPECT_EQ(input.euler, GetParam().euler);
  expect_clean_solid(r.mesh, input.euler);
  expect_counts_add_up(r, model.face_count());
  const double h = r.cell;
  // Against the exact B-rep: a tessellation of the run's deflection guides the queries.
  TessellationOptions to;
  to.deflection = r.stats["tessellation"]["deflection"].get<double>();
  to.angle = o.cad.angle * M_PI / 180;
  const Tessellation guide = model.tessellate(to);
  const CadSurface exact(model, guide);
  DistanceOptions d;
  d.sample_spacing = h / 2;
  d.exact = &exact;
  const DistanceReport dr = measure_distance(r.mesh, guide.mesh, d);
  std::printf(
      "%s: %zu faces, %zu tessellation -> %zu output triangles; against the B-rep: Hausdorff %.3f cells (output "
      "-> B-rep %.3f, B-rep -> output %.3f, +%.3f sampling), %zu sharp edges: mean error %.4f cells\n",
      GetParam().file, model.face_count(), r.tessellation->triangle_count(), r.mesh.triangle_count(), dr.hausdorff / h,
      dr.mesh_to_ref / h, dr.ref_to_mesh / h, dr.spacing / h, dr.sharp_edges, dr.feature_mean / h);
  ASSERT_TRUE(dr.exact);
  // Sampled (the spacing grows to keep the samples within DistanceOptions::max_samples):
  // within the default tolerance of half a cell of the exact B-rep, and sharp.
  EXPECT_LE(dr.hausdorff, 0.5 * h);
  EXPECT_GT(dr.sharp_edges, 0u);
  EXPECT_LE(dr.feature_mean, 0.05 * h);
}

INSTANTIATE_TEST_SUITE_P(Data, OcctParts,
                         testing::Values(Part{"step/screw.step", 2}, Part{"step/linkrods.step", -2},
                                         Part{"iges/hammer.iges", 2},
                                         Part{"occ/Pump_Nut.brep", 0}, Part{"occ/solid.brep", -2}),
                         [](const testing::TestParamInfo<Part>& i) {
                           std::string n = std::filesystem::path(i.param.file).stem().string();
                           for (char& c : n)
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           return n;
                         });
