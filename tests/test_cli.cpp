// The command line end to end: exit codes, messages, and no output on failure.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <cstdio>
#include <sstream>
#include <nlohmann/json.hpp>

#include "mesh_checks.h"
#include "octomesh/io.h"
#include "octomesh/vdb.h"
#include "shapes.h"
#include "test_support.h"

using octomesh::test::TempDir;

namespace {

struct CliRun {
  int code;
  std::string output;  // stdout and stderr
};

/// The CLI with `env` ("NAME=value ", or empty) before it in the shell.
CliRun octomesh_cli_env(const std::string& env, const std::string& args) {
  const std::string cmd = env + std::string(OCTOMESH_BINARY) + " " + args + " 2>&1";
  CliRun r{-1, ""};
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) r.output.append(buf, n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

CliRun octomesh_cli(const std::string& args) { return octomesh_cli_env("", args); }

std::string q(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

const std::string cube = std::string(OCTOMESH_MODELS_DIR) + "/cube.stl";

}  // namespace

TEST(Cli, MeshesAModelAndWritesStats) {
  TempDir d;
  const CliRun r = octomesh_cli("mesh " + cube + " -o " + q(d / "out.ply") + " --resolution 20 --stats " +
                             q(d / "stats.json"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("12 input triangles"), std::string::npos) << r.output;
  const auto m = octomesh::read_mesh(d / "out.ply").mesh;
  EXPECT_TRUE(octomesh::test::topology(m).closed_manifold());
  std::ifstream f(d / "stats.json");
  const auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["output"]["triangles"].get<std::size_t>(), m.triangle_count());
  EXPECT_EQ(j["sampling"]["inconsistent_lines"].get<int>(), 0);
  // 20 cells and one of padding each side; the top-down build's grid is 16 times finer.
  EXPECT_EQ(j["grid"]["target_cells"][0].get<int>(), 22);
  EXPECT_EQ(j["grid"]["cells"][0].get<int>(), 22 * 16);
  EXPECT_GT(j["peak_memory_mb"].get<double>(), 0);
  for (const char* stage : {"read", "bvh", "octree", "contour", "write", "total"})
    EXPECT_TRUE(j["seconds"].contains(stage)) << stage;
  // Adaptive by default: the octree's leaves per level, root first, sum to its leaves.
  ASSERT_TRUE(j.contains("octree"));
  EXPECT_EQ(j["octree"]["depth"].get<int>(), 9);  // 22 x 16 cells need 2^9 per axis
  EXPECT_EQ(j["octree"]["leaves_per_level"].size(), 10u);
  EXPECT_TRUE(j["output"]["adaptive"].get<bool>());
}

TEST(Cli, MaxErrorRefinesAdaptiveDualContouring) {
  TempDir d;
  const std::string bracket = std::string(OCTOMESH_MODELS_DIR) + "/bracket.stl";
  auto run = [&](const std::string& extra, const char* name) {
    const CliRun r = octomesh_cli("mesh " + bracket + " -o " + q(d / (std::string(name) + ".obj")) +
                                  " --resolution 256 --stats " + q(d / (std::string(name) + ".json")) + extra);
    EXPECT_EQ(r.code, 0) << r.output;
    std::ifstream f(d / (std::string(name) + ".json"));
    return nlohmann::json::parse(f);
  };
  const auto on = run("", "on");  // default: half a cell
  const auto& refine = on["octree"]["refinement"];
  EXPECT_EQ(refine["max_error_cells"].get<double>(), 0.5);
  EXPECT_GE(refine["rounds"].get<int>(), 1);
  EXPECT_GT(refine["split_leaves"].get<std::size_t>(), 0u);
  EXPECT_EQ(refine["far_triangles"].get<std::size_t>(), 0u);
  EXPECT_TRUE(refine["intersections_checked"].get<bool>());
  EXPECT_EQ(refine["intersecting_pairs"].get<std::size_t>(), 0u);
  EXPECT_GT(refine["first_intersecting_pairs"].get<std::size_t>(), 0u);
  // The written mesh has none either, by `octomesh check`.
  const CliRun c = octomesh_cli("check " + q(d / "on.obj") + " --require no-self-intersections");
  EXPECT_EQ(c.code, 0) << c.output;
  const auto off = run(" --max-error 0 --fix-intersections false", "off");
  EXPECT_EQ(off["octree"]["refinement"]["rounds"].get<int>(), 0);
  EXPECT_FALSE(off["octree"]["refinement"]["intersections_checked"].get<bool>());
  EXPECT_EQ(octomesh_cli("check " + q(d / "off.obj") + " --require no-self-intersections").code, 4);
  EXPECT_GT(on["output"]["triangles"].get<std::size_t>(), off["output"]["triangles"].get<std::size_t>());
  EXPECT_EQ(octomesh_cli("mesh " + bracket + " -o " + q(d / "x.obj") + " --max-error -1").code, 1);
}

TEST(Cli, UniformAndMaxDepth) {
  TempDir d;
  const CliRun u = octomesh_cli("mesh " + cube + " -o " + q(d / "u.obj") + " --max-depth 5 --uniform --stats " +
                                q(d / "u.json"));
  ASSERT_EQ(u.code, 0) << u.output;
  std::ifstream f(d / "u.json");
  const auto j = nlohmann::json::parse(f);
  EXPECT_FALSE(j["output"]["adaptive"].get<bool>());
  EXPECT_FALSE(j.contains("octree"));
  EXPECT_EQ(j["grid"]["cells"][0].get<int>(), 32);  // 2^5: 30 cells on the cube and the padding
  const auto uniform = octomesh::read_mesh(d / "u.obj").mesh;
  const CliRun a = octomesh_cli("mesh " + cube + " -o " + q(d / "a.obj") + " --max-depth 5");
  ASSERT_EQ(a.code, 0) << a.output;
  const auto adaptive = octomesh::read_mesh(d / "a.obj").mesh;
  EXPECT_LT(adaptive.triangle_count(), uniform.triangle_count());
  EXPECT_NEAR(octomesh::test::volume(adaptive), 1.0, 1e-9);
  EXPECT_NEAR(octomesh::test::volume(uniform), 1.0, 1e-9);
  EXPECT_EQ(octomesh_cli("mesh " + cube + " -o " + q(d / "x.obj") + " --max-depth 5 --resolution 30").code, 1);
  EXPECT_EQ(octomesh_cli("mesh " + cube + " -o " + q(d / "x.obj") + " --max-depth 25").code, 1);
}

TEST(Cli, UsageErrorsExitWithOne) {
  TempDir d;
  EXPECT_EQ(octomesh_cli("").code, 1);
  EXPECT_EQ(octomesh_cli("mesh " + cube).code, 1);  // no -o
  EXPECT_EQ(octomesh_cli("mesh " + cube + " -o " + q(d / "o.obj") + " --method xx").code, 1);
  EXPECT_EQ(octomesh_cli("mesh " + cube + " -o " + q(d / "o.obj") + " --resolution 10 --voxel-size 0.1").code, 1);
  EXPECT_EQ(octomesh_cli("mesh " + cube + " -o " + q(d / "o.obj") + " --resolution 0").code, 1);
  const CliRun ext = octomesh_cli("mesh " + cube + " -o " + q(d / "o.xyz"));
  EXPECT_EQ(ext.code, 1);
  EXPECT_NE(ext.output.find("unknown output format"), std::string::npos);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d.path()), {}), 0);
}

TEST(Cli, RefusesToOverwriteItsInput) {
  TempDir d;
  std::filesystem::copy_file(cube, d / "in.stl");
  std::filesystem::create_symlink(d / "in.stl", d / "link.stl");
  std::filesystem::create_hard_link(d / "in.stl", d / "hard.stl");  // the same inode under another name
  const auto before = std::filesystem::file_size(d / "in.stl");
  for (const char* out : {"in.stl", "link.stl", "hard.stl"}) {
    const CliRun r = octomesh_cli("mesh " + q(d / "in.stl") + " -o " + q(d / out));
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("is the input"), std::string::npos) << r.output;
  }
  EXPECT_EQ(std::filesystem::file_size(d / "in.stl"), before);
  EXPECT_EQ(octomesh::read_mesh(d / "in.stl").mesh.triangle_count(), 12u);
}

TEST(Cli, BadInputExitsWithTwoAndWritesNothing) {
  TempDir d;
  // Each file: its name, content and a part of the message that names the place.
  const std::vector<std::tuple<std::string, std::string, std::string>> cases = {
      {"empty.stl", "", "empty.stl: file is empty"},
      {"only.stl", "solid x\nendsolid x\n", "holds no triangles"},
      {"trunc.stl", std::string(84, '\0') + std::string("\x05\0\0\0", 4).substr(0, 0) + std::string(10, 'x'),
       "truncated"},
      {"word.obj", "v 0 0 0\nv 1 zz 0\n", "word.obj:2: expected a coordinate, found 'zz'"},
      {"nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", "nan.off:4: coordinate 'nan' is not finite"},
      {"range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", "range.off:6: vertex index 5 is out of range"},
      {"neg.off", "OFF\n-3 1 0\n", "neg.off:2: negative"},
      {"ply.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty quad x\nend_header\n", "ply.ply:4: unknown property type"},
      {"flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "degenerate"},
      {"unknown.abc", "abc", "unknown mesh format"},
  };
  for (const auto& [name, content, message] : cases) {
    const auto in = d.file(name, content);
    const CliRun r = octomesh_cli("mesh " + q(in) + " -o " + q(d / "out.obj"));
    EXPECT_EQ(r.code, 2) << name << ": " << r.output;
    EXPECT_NE(r.output.find(message), std::string::npos) << name << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(d / "out.obj")) << name;
  }
  const CliRun missing = octomesh_cli("mesh " + q(d / "missing.stl") + " -o " + q(d / "out.obj"));
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.output.find("missing.stl: no such file"), std::string::npos) << missing.output;
  // Nothing but the inputs is left: no output, no temporary file.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d.path()), {}), static_cast<long>(cases.size()));
}

TEST(Cli, FailedRunLeavesAnOldOutputAsItWas) {
  TempDir d;
  const auto old = d.file("out.obj", "old content\n");
  const auto bad = d.file("bad.stl", "solid x\n facet normal 0 0 1\n");
  EXPECT_EQ(octomesh_cli("mesh " + q(bad) + " -o " + q(old)).code, 2);
  std::ifstream f(old);
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line, "old content");
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d.path()), {}), 2);
}

TEST(Cli, UnwritableOutputExitsWithThree) {
  TempDir d;
  const CliRun r = octomesh_cli("mesh " + cube + " -o " + q(d / "no-such-dir" / "o.obj") + " --resolution 8");
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("o.obj"), std::string::npos) << r.output;
}

TEST(Cli, MeshLinesFile) {
  TempDir d;
  std::string planes = "[-0.25";
  for (int i = 0; i <= 12; ++i) planes += ", " + std::to_string(i / 10.0 - (i > 10 ? 0.0 : 0.0));
  planes += ", 1.5]";
  const auto lines = d.file("lines.json", "{\"x\": " + planes + ", \"y\": " + planes + ", \"z\": " + planes + "}");
  const CliRun r = octomesh_cli("mesh " + cube + " -o " + q(d / "o.obj") + " --mesh-lines " + q(lines));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NEAR(octomesh::test::volume(octomesh::read_mesh(d / "o.obj").mesh), 1.0, 1e-9);

  const auto broken = d.file("broken.json", "{\"x\": [1, 2");
  const CliRun b = octomesh_cli("mesh " + cube + " -o " + q(d / "p.obj") + " --mesh-lines " + q(broken));
  EXPECT_EQ(b.code, 2);
  EXPECT_NE(b.output.find("broken.json"), std::string::npos) << b.output;
  const auto small = d.file("small.json", "{\"x\": [0, 0.5, 1], \"y\": [0, 1], \"z\": [0, 1]}");
  const CliRun s = octomesh_cli("mesh " + cube + " -o " + q(d / "p.obj") + " --mesh-lines " + q(small));
  EXPECT_EQ(s.code, 2);
  EXPECT_NE(s.output.find("enclose"), std::string::npos) << s.output;
  EXPECT_FALSE(std::filesystem::exists(d / "p.obj"));
}

TEST(Cli, DualMarchingCubes) {
  TempDir d;
  const CliRun r = octomesh_cli("mesh " + cube + " -o " + q(d / "c.obj") + " --method dmc --resolution 30 --stats " +
                                q(d / "c.json"));
  ASSERT_EQ(r.code, 0) << r.output;
  const auto m = octomesh::read_mesh(d / "c.obj").mesh;
  const auto t = octomesh::test::topology(m);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), 2);
  EXPECT_NEAR(octomesh::test::volume(m), 1.0, 1e-9);  // the cube's corners and edges are exact
  std::ifstream f(d / "c.json");
  const auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["output"]["method"].get<std::string>(), "dmc");
  EXPECT_TRUE(j["output"]["adaptive"].get<bool>());
  ASSERT_TRUE(j.contains("dmc"));
  EXPECT_GT(j["dmc"]["dual_cells"].get<std::size_t>(), 0u);
  EXPECT_TRUE(j.contains("octree"));
  // Hollow ball, every leaf at the grid level: two surfaces.
  const std::string ball = std::string(OCTOMESH_MODELS_DIR) + "/nested_spheres.stl";
  const CliRun u = octomesh_cli("mesh " + ball + " -o " + q(d / "b.obj") + " --method dmc --uniform --resolution 40");
  ASSERT_EQ(u.code, 0) << u.output;
  EXPECT_EQ(octomesh::test::topology(octomesh::read_mesh(d / "b.obj").mesh).euler(), 4);
  EXPECT_EQ(octomesh_cli("mesh " + cube + " -o " + q(d / "x.obj") + " --method dmc --near 2").code, 1);
}

namespace {

// The unit cube without its top face, as OFF.
const char* open_box_off =
    "OFF\n8 10 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n0 0 1\n1 0 1\n0 1 1\n1 1 1\n"
    "3 0 4 6\n3 0 6 2\n3 1 3 7\n3 1 7 5\n3 0 1 5\n3 0 5 4\n3 2 6 7\n3 2 7 3\n3 0 2 3\n3 0 3 1\n";

}  // namespace

TEST(Cli, CheckReportsAnOpenBoxAndGatesOnRequirements) {
  TempDir d;
  const auto box = d.file("open.off", open_box_off);
  CliRun r = octomesh_cli("check " + q(box) + " --json " + q(d / "report.json"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("closed no (4 boundary edges)"), std::string::npos) << r.output;
  {
    std::ifstream f(d / "report.json");
    const auto j = nlohmann::json::parse(f);
    EXPECT_EQ(j["mesh"]["boundary_edges"].get<int>(), 4);
    EXPECT_FALSE(j["mesh"]["closed"].get<bool>());
    EXPECT_TRUE(j["mesh"]["manifold"].get<bool>());
    EXPECT_EQ(j["mesh"]["euler"].get<int>(), 1);
    EXPECT_TRUE(j["mesh"]["genus"].is_null());
    EXPECT_EQ(j["mesh"]["self_intersecting_pairs"].get<int>(), 0);
    EXPECT_TRUE(j["passed"].get<bool>());
  }
  r = octomesh_cli("check " + q(box) + " --require manifold,closed --json " + q(d / "gate.json"));
  EXPECT_EQ(r.code, 4) << r.output;
  EXPECT_NE(r.output.find("require closed: FAILED"), std::string::npos) << r.output;
  std::ifstream f(d / "gate.json");
  const auto j = nlohmann::json::parse(f);
  EXPECT_FALSE(j["passed"].get<bool>());
  ASSERT_EQ(j["requirements"].size(), 2u);
  EXPECT_TRUE(j["requirements"][0]["passed"].get<bool>());
  EXPECT_FALSE(j["requirements"][1]["passed"].get<bool>());
  // Against the closed cube: the distance is zero up to the missing face's far side.
  r = octomesh_cli("check " + q(box) + " --ref " + cube + " --cell 0.1 --require 'mesh_to_ref<=1e-9,hausdorff_cells>=4'");
  EXPECT_EQ(r.code, 0) << r.output;  // the missing face's centre is 0.5 = 5 cells from the box
}

TEST(Cli, CheckRejectsBadRequirementsAndBadFiles) {
  TempDir d;
  const auto box = d.file("open.off", open_box_off);
  CliRun r = octomesh_cli("check " + q(box) + " --require watertightish");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("unknown requirement 'watertightish'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("no-self-intersections"), std::string::npos) << r.output;  // lists what it knows
  r = octomesh_cli("check " + q(box) + " --require 'hausdorff<=1'");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("needs a reference"), std::string::npos) << r.output;
  r = octomesh_cli("check " + q(box) + " --ref " + cube + " --require 'hausdorff_cells<=1'");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("--cell"), std::string::npos) << r.output;
  r = octomesh_cli("check " + q(box) + " --require 'triangles<=x'");
  EXPECT_EQ(r.code, 1) << r.output;
  r = octomesh_cli("check " + q(d / "missing.stl") + " --json " + q(d / "r.json"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("missing.stl"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "r.json"));
  const auto broken = d.file("broken.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n");
  r = octomesh_cli("check " + q(box) + " --ref " + q(broken) + " --json " + q(d / "r.json"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("broken.off"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "r.json"));
}

TEST(Cli, MeshCheckPutsTheVerdictsInTheStats) {
  TempDir d;
  CliRun r = octomesh_cli("mesh " + cube + " -o " + q(d / "out.obj") + " --resolution 20 --check --stats " +
                          q(d / "stats.json") + " --require closed,manifold,oriented,no-self-intersections,'hausdorff_cells<=0.5'");
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream f(d / "stats.json");
  const auto j = nlohmann::json::parse(f);
  ASSERT_TRUE(j.contains("check"));
  const auto& c = j["check"];
  EXPECT_TRUE(c["mesh"]["closed"].get<bool>());
  EXPECT_EQ(c["mesh"]["genus"].get<int>(), 0);
  EXPECT_EQ(c["mesh"]["triangles"].get<std::size_t>(), j["output"]["triangles"].get<std::size_t>());
  EXPECT_NEAR(c["distance"]["cell"].get<double>(), j["grid"]["cell"].get<double>(), 0);
  EXPECT_LE(c["distance"]["hausdorff"]["cells"].get<double>(), 0.5);
  EXPECT_TRUE(c["passed"].get<bool>());
  EXPECT_TRUE(j["seconds"].contains("check"));
  // A failed requirement exits 4; the mesh is still written for inspection.
  r = octomesh_cli("mesh " + cube + " -o " + q(d / "gated.obj") + " --resolution 20 --require 'triangles<=4'");
  EXPECT_EQ(r.code, 4) << r.output;
  EXPECT_TRUE(std::filesystem::exists(d / "gated.obj"));
  r = octomesh_cli("mesh " + cube + " -o " + q(d / "typo.obj") + " --resolution 20 --require closd");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "typo.obj"));
}

namespace {

std::size_t occurrences(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

}  // namespace

TEST(Cli, MeshReportWritesAPageAndItsJson) {
  TempDir d;
  const std::string rocket = std::string(OCTOMESH_MODELS_DIR) + "/rocket.stl";
  const CliRun r = octomesh_cli("mesh " + rocket + " -o " + q(d / "rocket.obj") + " --resolution 48 --report " +
                                q(d / "rocket.html") + " -q");
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string page = slurp(d / "rocket.html");
  // Three views of the input and three of the output, embedded.
  EXPECT_EQ(occurrences(page, "src=\"data:image/png;base64,"), 6u);
  EXPECT_EQ(page.find("src=\"http"), std::string::npos);
  std::ifstream f(d / "rocket.json");
  const auto j = nlohmann::json::parse(f);
  const auto triangles = j["check"]["mesh"]["triangles"].get<std::size_t>();
  EXPECT_EQ(triangles, octomesh::read_mesh(d / "rocket.obj").mesh.triangle_count());
  EXPECT_NE(page.find("<td class=\"v\">" + std::to_string(triangles) + "</td>"), std::string::npos);
  EXPECT_TRUE(j["stats"].contains("peak_memory_mb_after"));
  EXPECT_TRUE(j["stats"]["octree"].contains("leaves_per_level"));
  EXPECT_EQ(j["colour_scale"]["unit"].get<std::string>(), "finest cells");
  for (const char* chart : {"Time per stage", "Octree leaves per level", "Triangle angles", "Distance of output samples"})
    EXPECT_NE(page.find(chart), std::string::npos) << chart;
}

TEST(Cli, ReportOnAnyMeshAndNeverOverAnInput) {
  TempDir d;
  const auto box = d.file("open.off", open_box_off);
  CliRun r = octomesh_cli("report " + q(box) + " --ref " + cube + " -o " + q(d / "box.html") + " --image-size 96 --accuracy 0.01 -q");
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string page = slurp(d / "box.html");
  EXPECT_EQ(occurrences(page, "src=\"data:image/png;base64,"), 6u);
  EXPECT_NE(page.find("open: 4 boundary edges"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(d / "box.json"));
  // Without a reference: the mesh's views only.
  r = octomesh_cli("report " + q(box) + " -o " + q(d / "alone.html") + " --image-size 96 -q --require closed");
  EXPECT_EQ(r.code, 4) << r.output;
  EXPECT_EQ(occurrences(slurp(d / "alone.html"), "src=\"data:image/png;base64,"), 3u);
  // The page's JSON would land on the input: refused, the input untouched.
  const auto victim = d.file("victim.json", "{}");
  const auto html = d / "victim.html";
  r = octomesh_cli("report " + q(box) + " --ref " + q(victim) + " -o " + q(html));
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_EQ(slurp(victim), "{}");
  EXPECT_FALSE(std::filesystem::exists(html));
}

TEST(Cli, OutputsGetTheUsualFileMode) {
  TempDir d;
  const mode_t mask = ::umask(022);
  const CliRun r = octomesh_cli("mesh " + cube + " -o " + q(d / "out.stl") + " --resolution 8 -q");
  ::umask(mask);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(std::filesystem::status(d / "out.stl").permissions() & std::filesystem::perms::all,
            std::filesystem::perms::owner_read | std::filesystem::perms::owner_write |
                std::filesystem::perms::group_read | std::filesystem::perms::others_read);
}

TEST(Cli, VdbExportAndLevelSetInput) {
  TempDir d;
  const std::string sphere = std::string(OCTOMESH_MODELS_DIR) + "/sphere.stl";
  CliRun r = octomesh_cli("vdb " + sphere + " -o " + q(d / "sphere.vdb") + " --resolution 32 --stats " +
                          q(d / "vdb.json") + " -q");
  ASSERT_EQ(r.code, 0) << r.output;
  {
    std::ifstream f(d / "vdb.json");
    const auto j = nlohmann::json::parse(f);
    EXPECT_GT(j["level_set"]["active_voxels"].get<std::size_t>(), 1000u);
    EXPECT_EQ(j["level_set"]["uncertain_sign_voxels"].get<std::size_t>(), 0u);
  }
  // The same level set from a mesh run, and the level set meshed back: closed, near the sphere.
  r = octomesh_cli("mesh " + sphere + " -o " + q(d / "a.obj") + " --resolution 32 --vdb " + q(d / "again.vdb") +
                   " --stats " + q(d / "mesh.json") + " -q");
  ASSERT_EQ(r.code, 0) << r.output;
  {
    std::ifstream f(d / "mesh.json");
    const auto j = nlohmann::json::parse(f);
    EXPECT_EQ(j["vdb"]["active_voxels"].get<std::size_t>(),
              nlohmann::json::parse(std::ifstream(d / "vdb.json"))["level_set"]["active_voxels"].get<std::size_t>());
  }
  r = octomesh_cli("mesh " + q(d / "sphere.vdb") + " -o " + q(d / "back.obj") + " --check --require closed,manifold,oriented -q");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(octomesh::test::topology(octomesh::read_mesh(d / "back.obj").mesh).closed_manifold());
  // DMC on a level set (through its zero surface at voxel resolution): closed, but not
  // 2-manifold after welding vertices by position (DMC leaves coincident vertices under two
  // indices and zero-area faces; README "Known limits").
  EXPECT_EQ(octomesh_cli("mesh " + q(d / "sphere.vdb") + " -o " + q(d / "off.obj") + " --offset 1").code, 1);
  r = octomesh_cli("mesh " + q(d / "sphere.vdb") + " -o " + q(d / "dmc.obj") + " --method dmc --check --require closed -q");
  ASSERT_EQ(r.code, 0) << r.output;
  // What a level set cannot do, and bad files.
  r = octomesh_cli("mesh " + q(d / "sphere.vdb") + " -o " + q(d / "x.obj") + " --require 'hausdorff<=1'");
  EXPECT_EQ(r.code, 1) << r.output;  // no mesh to measure against
  r = octomesh_cli("vdb " + sphere + " -o " + q(d / "x.obj"));
  EXPECT_EQ(r.code, 1) << r.output;
  const auto junk = d.file("junk.vdb", "not a vdb file at all");
  r = octomesh_cli("mesh " + q(junk) + " -o " + q(d / "x.obj"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("junk.vdb"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "x.obj"));
  r = octomesh_cli("vdb " + q(d / "missing.stl") + " -o " + q(d / "x.vdb"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "x.vdb"));
  // OpenVDB lives in a module loaded on first use: where it cannot be loaded, a level set
  // is an internal error that says so, with no output; meshing without one still works.
  const std::string gone = "OCTOMESH_VDB_MODULE=" + q(d / "gone.so") + " ";
  r = octomesh_cli_env(gone, "vdb " + sphere + " -o " + q(d / "x.vdb") + " --resolution 32");
  EXPECT_EQ(r.code, 5) << r.output;
  EXPECT_NE(r.output.find("level sets (OpenVDB) are not available: cannot load"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "x.vdb"));
  r = octomesh_cli_env(gone, "mesh " + sphere + " -o " + q(d / "x.obj") + " --resolution 32 --vdb " + q(d / "x.vdb"));
  EXPECT_EQ(r.code, 5) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "x.obj"));
  EXPECT_FALSE(std::filesystem::exists(d / "x.vdb"));
  EXPECT_EQ(octomesh_cli_env(gone, "mesh " + sphere + " -o " + q(d / "x.obj") + " --resolution 32 -q").code, 0);
}

namespace {

std::string file_bytes(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

}  // namespace

TEST(Cli, DirtyFilesMeshAsTheSolidTheyMean) {
  TempDir d;
  // A box without its top, with one face's triangles reversed and one triangle twice.
  const std::string v = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n";
  const std::string faces = "f 1 4 3\nf 1 3 2\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";
  const auto clean = d.file("clean.obj", v + faces);
  const auto dirty = d.file("dirty.obj", v + "f 1 3 4\nf 1 2 3\n" + faces.substr(16) + "f 2 7 6\n");
  for (const auto& in : {clean, dirty}) {
    const CliRun r = octomesh_cli("mesh " + q(in) + " -o " + q(d / (in.stem().string() + ".ply")) +
                                  " --resolution 24 --stats " + q(d / (in.stem().string() + ".json")) +
                                  " --check --require closed,manifold,oriented,genus==0 -q");
    ASSERT_EQ(r.code, 0) << in << ": " << r.output;
  }
  EXPECT_EQ(file_bytes(d / "clean.ply"), file_bytes(d / "dirty.ply"));
  const auto j = nlohmann::json::parse(std::ifstream(d / "dirty.json"));
  EXPECT_EQ(j["input"]["orientation"]["faces_flipped"].get<int>(), 2);
  EXPECT_EQ(j["input"]["duplicates_dropped"].get<int>(), 1);
  // The missing top is closed by a patch: the box's 12 triangles.
  EXPECT_EQ(j["input"]["holes"]["filled"].get<int>(), 1);
  EXPECT_EQ(j["output"]["triangles"].get<int>(), 12);
  // Without it, the winding number closes the hole: --sign crossings leaves the hole to
  // the lines' votes; winding asks every line; parity refuses open input.
  const std::string unfilled = "mesh " + q(dirty) + " -o " + q(d / "s.obj") + " --resolution 24 --no-fill-holes";
  {
    const CliRun r = octomesh_cli(unfilled + " --stats " + q(d / "s.json") + " --check --require closed,manifold -q");
    EXPECT_EQ(r.code, 0) << r.output;
    const auto u = nlohmann::json::parse(std::ifstream(d / "s.json"));
    EXPECT_EQ(u["input"]["holes"]["filled"].get<int>(), 0);
    EXPECT_GT(u["sampling"]["vertex_signs"]["closure_crossings"].get<int>(), 0);
  }
  for (const char* sign : {"crossings", "winding"}) {
    const CliRun r = octomesh_cli(unfilled + " --sign " + sign + " --check --require closed,manifold -q");
    EXPECT_EQ(r.code, 0) << sign << ": " << r.output;
  }
  EXPECT_EQ(octomesh_cli(unfilled + " --sign parity").code, 1);
  // A single plane bounds nothing: a clear error, no output (mesh and vdb alike).
  const auto plane = d.file("plane.obj", "v 0 0 0\nv 1 0 0.2\nv 1 1 0.3\nv 0 1 0.1\nf 1 2 3\nf 1 3 4\n");
  for (const std::string cmd : {"mesh " + q(plane) + " -o " + q(d / "p.obj"), "vdb " + q(plane) + " -o " + q(d / "p.vdb")}) {
    const CliRun r = octomesh_cli(cmd);
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("plane.obj: the surface encloses no solid"), std::string::npos) << r.output;
  }
  EXPECT_FALSE(std::filesystem::exists(d / "p.obj"));
  EXPECT_FALSE(std::filesystem::exists(d / "p.vdb"));
  // A cube with an open sheet beside it: the cube is meshed, the sheet left out and said
  // so even with -q.
  const auto cube_and_sheet = d.file(
      "cube_sheet.obj",
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
      "f 1 4 3\nf 1 3 2\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n"
      "v 3 0 0\nv 4 0 0\nv 4 1 0\nv 3 1 0\nf 9 10 11\nf 9 11 12\n");
  const CliRun r = octomesh_cli("mesh " + q(cube_and_sheet) + " -o " + q(d / "cs.obj") + " --resolution 16 -q --stats " +
                                q(d / "cs.json"));
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("cube_sheet.obj: 1 open sheet (2 triangles, 14.3% of the input's area) bounds no solid and "
                          "was left out"),
            std::string::npos)
      << r.output;
  const auto st = nlohmann::json::parse(std::ifstream(d / "cs.json"));
  EXPECT_EQ(st["input"]["holes"]["sheets_left_out"]["parts"].get<int>(), 1);
  EXPECT_EQ(st["output"]["triangles"].get<int>(), 12);  // the cube, on its own
  // The plane's offset, in cells and absolute: a closed solid about it.
  for (const char* offset : {"2", "0.1abs"}) {
    const CliRun o = octomesh_cli("mesh " + q(plane) + " -o " + q(d / "po.ply") + " --resolution 16 --offset " + offset +
                                  " -q --check --require closed,manifold,no-self-intersections,components==1");
    EXPECT_EQ(o.code, 0) << offset << ": " << o.output;
  }
  EXPECT_EQ(octomesh_cli("mesh " + q(plane) + " -o " + q(d / "po.ply") + " --offset -1").code, 1);
  EXPECT_EQ(octomesh_cli("mesh " + q(plane) + " -o " + q(d / "po.ply") + " --offset 1 --method dmc").code, 1);
  // --inward: the cube's inner offset is the smaller cube (8 corners, 12 triangles); the
  // plane has none (exit 2, no output); without --offset it is an option error.
  const CliRun in = octomesh_cli("mesh " + q(cube_and_sheet) + " -o " + q(d / "ci.obj") +
                                 " --resolution 16 --offset 0.1abs --inward -q --check --require "
                                 "closed,manifold,no-self-intersections,components==1 --stats " + q(d / "ci.json"));
  EXPECT_EQ(in.code, 2) << in.output;  // the sheet beside the cube is open
  EXPECT_NE(in.output.find("--inward needs a closed solid"), std::string::npos) << in.output;
  const auto cube = d.file("cube.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                                       "f 1 4 3\nf 1 3 2\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\n"
                                       "f 3 8 7\nf 4 1 5\nf 4 5 8\n");
  const CliRun ci = octomesh_cli("mesh " + q(cube) + " -o " + q(d / "ci.obj") +
                                 " --resolution 16 --offset 0.1abs --inward -q --check --require "
                                 "closed,manifold,no-self-intersections,components==1 --stats " + q(d / "ci.json"));
  EXPECT_EQ(ci.code, 0) << ci.output;
  const auto cs = nlohmann::json::parse(std::ifstream(d / "ci.json"));
  EXPECT_TRUE(cs["offset"]["inward"].get<bool>());
  EXPECT_EQ(cs["output"]["triangles"].get<int>(), 12);
  EXPECT_EQ(cs["output"]["vertices"].get<int>(), 8);
  EXPECT_EQ(octomesh_cli("mesh " + q(plane) + " -o " + q(d / "pi.ply") + " --offset 1 --inward").code, 2);
  EXPECT_FALSE(std::filesystem::exists(d / "pi.ply"));
  EXPECT_EQ(octomesh_cli("mesh " + q(cube) + " -o " + q(d / "ci2.obj") + " --inward").code, 1);
}

// Output in more pieces than the input is said on stderr, also with -q: a box 1/40 of a
// cell thick at N = 16 (the finest cell is 1/16) comes apart.
TEST(Cli, PiecesTheInputDoesNotHaveAreSaid) {
  TempDir d;
  octomesh::TriangleMesh plate;
  const double t = 0.025 / 16;
  plate.xyz = {0, 0, 0, 1, 0, 0, 0, 0.6, 0, 1, 0.6, 0, 0, 0, t, 1, 0, t, 0, 0.6, t, 1, 0.6, t};
  // Tilted so that no face lies on a grid plane.
  for (std::size_t v = 0; v < 8; ++v) {
    const double x = plate.xyz[3 * v], y = plate.xyz[3 * v + 1], z = plate.xyz[3 * v + 2];
    plate.xyz[3 * v] = x * 0.95 - y * 0.2 + z * 0.24;
    plate.xyz[3 * v + 1] = x * 0.2 + y * 0.97 + z * 0.1;
    plate.xyz[3 * v + 2] = -x * 0.24 - y * 0.1 + z * 0.97;
  }
  plate.tri = {0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5};
  octomesh::write_mesh(d / "plate.off", plate);
  // By default the plate is meshed thickened (one closed solid), and that is said even
  // with -q: the output lies half a cell from the input there.
  const CliRun thick = octomesh_cli("mesh " + q(d / "plate.off") + " -o " + q(d / "thick.ply") + " --resolution 16 -q");
  EXPECT_EQ(thick.code, 0) << thick.output;
  EXPECT_NE(thick.output.find("parts thinner than the finest cell the fine budget allows (12 input triangles"),
            std::string::npos)
      << thick.output;
  EXPECT_NE(thick.output.find("joined with their offset at 0.5 cells"), std::string::npos) << thick.output;
  EXPECT_EQ(thick.output.find("components where the input has"), std::string::npos) << thick.output;
  // As it comes out without: in pieces, said.
  const CliRun r = octomesh_cli("mesh " + q(d / "plate.off") + " -o " + q(d / "out.ply") + " --resolution 16 -q --no-thicken");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(r.output.find("meshed thickened"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("components where the input has 1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("finest cells (1/16 of a cell) hold input their corners cannot see"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("a smaller --finest or --method dmc"), std::string::npos) << r.output;
  // A slot a tenth of a cell wide (N = 64) is meshed widened, said even with -q; the
  // thickening's message is not given (nothing was thickened).
  octomesh::write_mesh(d / "slot.off", octomesh::test::slotted_block(0.1 / 64));
  const CliRun slot = octomesh_cli("mesh " + q(d / "slot.off") + " -o " + q(d / "slot.ply") + " --resolution 64 -q");
  EXPECT_EQ(slot.code, 0) << slot.output;
  EXPECT_NE(slot.output.find("slot.off: gaps thinner than the finest cell the fine budget allows (slots, cracks; walls of "),
            std::string::npos)
      << slot.output;
  EXPECT_NE(slot.output.find("the solid within 0.5 cells of their walls taken out"), std::string::npos) << slot.output;
  EXPECT_EQ(slot.output.find("meshed thickened"), std::string::npos) << slot.output;
  EXPECT_EQ(slot.output.find("farther than 1 cell from the output"), std::string::npos) << slot.output;
  // A whole output says nothing.
  const CliRun whole = octomesh_cli("mesh " + q(cube) + " -o " + q(d / "cube.ply") + " --resolution 32 -q");
  EXPECT_EQ(whole.code, 0);
  EXPECT_EQ(whole.output, "");
}

TEST(Cli, SameBytesForAnyThreadCount) {
  TempDir d;
  const std::string bracket = std::string(OCTOMESH_MODELS_DIR) + "/bracket.stl";
  const auto open = d.file("open.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                                       "f 1 4 3\nf 1 3 2\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\n");
  for (const std::string& in : {bracket, open.string()})
    for (const char* method : {"dc", "dmc"}) {
      std::string first;
      for (int threads : {1, 2, 8}) {
        const auto out = d / ("t" + std::to_string(threads) + ".ply");
        const auto vdb = d / ("t" + std::to_string(threads) + ".vdb");
        const CliRun r = octomesh_cli("mesh " + q(in) + " -o " + q(out) + " --resolution 40 --method " + method +
                                      " --threads " + std::to_string(threads) + " --vdb " + q(vdb) + " -q");
        ASSERT_EQ(r.code, 0) << r.output;
        // The mesh's bytes, and the level set's voxels in order (a .vdb file carries a
        // random UUID, so its bytes differ from run to run).
        std::string bytes = file_bytes(out);
        octomesh::LevelSet::read(vdb).for_each_active([&](int i, int j, int k, float v) {
          bytes.append(reinterpret_cast<const char*>(&i), 4).append(reinterpret_cast<const char*>(&j), 4);
          bytes.append(reinterpret_cast<const char*>(&k), 4).append(reinterpret_cast<const char*>(&v), 4);
        });
        if (first.empty()) first = bytes;
        EXPECT_TRUE(bytes == first) << in << " " << method << " threads " << threads << ": output differs";
      }
    }
}

TEST(Cli, HostileFilesGiveTheirExitCodeAndMessageAndNoOutput) {
  // tests/data/hostile (made by its make.py; also the fuzzers' seeds): each file's exit
  // code and the start of its message (file, place, what is wrong).
  const std::filesystem::path dir = std::filesystem::path(OCTOMESH_SOURCE_DIR) / "tests/data/hostile";
  const auto expected = nlohmann::json::parse(std::ifstream(dir / "expected.json"));
  ASSERT_GE(expected.size(), 30u);
  TempDir d;
  for (const auto& [name, want] : expected.items()) {
    const auto out = d / "out.obj";
    const CliRun r = octomesh_cli("mesh " + q(dir / name) + " -o " + q(out) + " --resolution 8 -q");
    EXPECT_EQ(r.code, want["exit"].get<int>()) << name << ": " << r.output;
    const std::string message = want["message"];
    EXPECT_NE(r.output.find(message), std::string::npos) << name << ": " << r.output;
    EXPECT_EQ(std::filesystem::exists(out), r.code == 0) << name;
    std::filesystem::remove(out);
  }
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d.path()), {}), 0);
}

TEST(Cli, MemoryLimitStopsARunBeforeItAllocates) {
  TempDir d;
  const std::string bracket = std::string(OCTOMESH_MODELS_DIR) + "/bracket.stl";
  // The bracket at N = 2048 needs 28 MB, more than 0.015 GB (predicted from its tree); its
  // level set at N = 256 more than 0.02 GB (predicted from its surface area).
  for (const std::string& cmd : {"mesh " + bracket + " -o " + q(d / "b.obj") + " --resolution 2048 --memory-limit 0.015",
                                "vdb " + bracket + " -o " + q(d / "b.vdb") + " --resolution 256 --memory-limit 0.02",
                                // far beyond this machine for the grid of lines: refused by the default
                                // limit, not killed
                                "mesh " + bracket + " -o " + q(d / "b.obj") + " --resolution 200000 --build bottom-up"}) {
    const CliRun r = octomesh_cli(cmd);
    EXPECT_EQ(r.code, 5) << cmd << ": " << r.output;
    EXPECT_NE(r.output.find("bracket.stl: the run would need about"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("memory limit"), std::string::npos) << r.output;
  }
  // The top-down build checks each level before deciding it: the faceted sphere at
  // N = 100000 (2.4M triangles and 1.6 GB when run in full) stops in the octree stage.
  const std::string sphere = std::string(OCTOMESH_MODELS_DIR) + "/sphere.stl";
  const CliRun r = octomesh_cli("mesh " + sphere + " -o " + q(d / "s.obj") + " --resolution 100000 --memory-limit 0.1");
  EXPECT_EQ(r.code, 5) << r.output;
  EXPECT_NE(r.output.find("sphere.stl: the run would need about"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("the octree's next level"), std::string::npos) << r.output;
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d.path()), {}), 0);
  EXPECT_EQ(octomesh_cli("mesh " + bracket + " -o " + q(d / "b.obj") + " --resolution 64 --memory-limit 2 -q").code, 0);
}

TEST(Cli, NonFiniteOptionsAreUsageErrors) {
  TempDir d;
  for (const char* bad : {"--error nan", "--max-error nan", "--eigen-threshold nan", "--dmc-max-error inf"}) {
    const CliRun r = octomesh_cli("mesh " + cube + " -o " + q(d / "c.obj") + " " + bad);
    EXPECT_EQ(r.code, 1) << bad << ": " << r.output;
    EXPECT_FALSE(std::filesystem::exists(d / "c.obj")) << bad;
  }
  const CliRun r = octomesh_cli("mesh " + cube + " -o " + q(d / "c.obj") + " --error nan");
  EXPECT_NE(r.output.find("--error must be a finite number"), std::string::npos) << r.output;
}

TEST(Cli, ProgressAsJsonIsOneEventALine) {
  TempDir d;
  const std::string cmd = std::string(OCTOMESH_BINARY) + " mesh " + cube + " -o " + q(d / "c.obj") +
                          " --resolution 16 --progress json 2>&1 >/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_TRUE(p);
  char buf[4096];
  std::string all;
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) all.append(buf, n);
  ASSERT_EQ(WEXITSTATUS(pclose(p)), 0) << all;
  std::istringstream lines(all);
  std::vector<std::string> stages;
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("{", 0) != 0) continue;  // the summary follows the events
    const auto j = nlohmann::json::parse(line);
    EXPECT_LE(j["done"].get<std::size_t>(), j["total"].get<std::size_t>()) << line;
    if (stages.empty() || stages.back() != j["stage"]) stages.push_back(j["stage"]);
  }
  const std::vector<std::string> expected = {"read", "prepare", "bvh", "octree", "contour", "coverage", "write"};
  EXPECT_EQ(stages, expected) << all;
}

TEST(Cli, LostPartsAreReportedOnStderrEvenWhenQuiet) {
  TempDir d;
  const std::string rocket = std::string(OCTOMESH_MODELS_DIR) + "/rocket.stl";
  // The bottom-up build loses a fin tip of the rocket at N = 64 (the top-down one keeps it).
  const CliRun r = octomesh_cli("mesh " + rocket + " -o " + q(d / "r.obj") + " --resolution 64 --build bottom-up -q");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("warning: " + rocket + ": "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("farther than 1 cell from the output"), std::string::npos) << r.output;
  const CliRun fine = octomesh_cli("mesh " + rocket + " -o " + q(d / "r.obj") + " --resolution 128 -q");
  EXPECT_EQ(fine.code, 0);
  EXPECT_EQ(fine.output, "");
  // DMC's output used to hold vertices at one position (said on stderr); its repair now
  // moves them apart, and the stats count none.
  const CliRun dmc = octomesh_cli("mesh " + rocket + " -o " + q(d / "r.obj") + " --resolution 128 --method dmc -q --stats " +
                                  q(d / "s.json"));
  EXPECT_EQ(dmc.code, 0);
  EXPECT_EQ(dmc.output.find("output vertices lie at the position of another"), std::string::npos) << dmc.output;
  std::ifstream f(d / "s.json");
  EXPECT_EQ(nlohmann::json::parse(f)["output"]["coincident_vertices"], 0) << dmc.output;
}

// ---- Runs in bricks from the command line: plan, brick, stitch, and the Slurm script ----

namespace {

std::size_t plan_bricks_in(const std::filesystem::path& plan) {
  std::ifstream f(plan);
  return nlohmann::json::parse(f)["bricks"].size();
}

}  // namespace

TEST(Cli, BricksStitchIntoTheBytesOfOneRunAndABrickIsRunAgainAlone) {
  TempDir d;
  const std::string model = std::string(OCTOMESH_MODELS_DIR) + "/rocket.stl";
  const std::string options = " --resolution 48";
  ASSERT_EQ(octomesh_cli("mesh " + model + " -o " + q(d / "one.ply") + options + " -q").code, 0);
  CliRun r = octomesh_cli("plan " + model + " -o " + q(d / "plan.json") + " --bricks 2" + options);
  ASSERT_EQ(r.code, 0) << r.output;
  const std::size_t n = plan_bricks_in(d / "plan.json");
  ASSERT_GE(n, 2u);
  EXPECT_NE(r.output.find(std::to_string(n) + " bricks at octree level 2"), std::string::npos) << r.output;
  // Before any brick: the stitch names what is missing and writes nothing.
  r = octomesh_cli("stitch " + q(d / "plan.json") + " -o " + q(d / "st.ply"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find(std::to_string(n) + " brick parts are missing"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "st.ply"));
  for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(octomesh_cli("brick " + q(d / "plan.json") + " --id " + std::to_string(i) + " -q").code, 0);
  r = octomesh_cli("stitch " + q(d / "plan.json") + " -o " + q(d / "st.ply") + " --threads 1 -q");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(slurp(d / "st.ply"), slurp(d / "one.ply"));
  // A brick killed before its rename leaves no part (or a stray temporary file); a damaged
  // part is refused by name; the brick run again alone mends both.
  const std::filesystem::path part = d / "plan.parts" / "brick-1.part";
  std::filesystem::remove(part);
  std::ofstream(d / "plan.parts" / "brick-1.part.tmp") << "half";
  std::filesystem::resize_file(d / "plan.parts" / "brick-0.part", std::filesystem::file_size(d / "plan.parts" / "brick-0.part") - 8);
  r = octomesh_cli("stitch " + q(d / "plan.json") + " -o " + q(d / "st2.ply"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("brick-1.part"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("not of this plan"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("brick-0.part"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "st2.ply"));
  for (const char* id : {"1", "0"}) ASSERT_EQ(octomesh_cli("brick " + q(d / "plan.json") + " --id " + id + " -q").code, 0);
  ASSERT_EQ(octomesh_cli("stitch " + q(d / "plan.json") + " -o " + q(d / "st2.ply") + " -q").code, 0);
  EXPECT_EQ(slurp(d / "st2.ply"), slurp(d / "one.ply"));
  // Parts of another plan (other options) are stale.
  std::filesystem::copy_file(d / "plan.parts" / "brick-0.part", d / "keep.part");
  ASSERT_EQ(octomesh_cli("plan " + model + " -o " + q(d / "plan.json") + " --bricks 2 --resolution 40 -q").code, 0);
  r = octomesh_cli("stitch " + q(d / "plan.json") + " -o " + q(d / "st3.ply"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("not of this plan"), std::string::npos) << r.output;
  // A brick that is not in the plan.
  r = octomesh_cli("brick " + q(d / "plan.json") + " --id 999");
  EXPECT_EQ(r.code, 1) << r.output;
  // The bricks read the input as the plan prepared it, not the input: they run with the
  // input gone. A plan whose input changed is refused by the stitch, which writes nothing.
  std::filesystem::copy_file(model, d / "in.stl");
  ASSERT_EQ(octomesh_cli("plan " + q(d / "in.stl") + " -o " + q(d / "p2.json") + " --bricks 1 -q" + options).code, 0);
  const std::size_t n2 = plan_bricks_in(d / "p2.json");
  std::filesystem::rename(d / "in.stl", d / "away.stl");
  for (std::size_t i = 0; i < n2; ++i)
    ASSERT_EQ(octomesh_cli("brick " + q(d / "p2.json") + " --id " + std::to_string(i) + " -q").code, 0);
  std::filesystem::rename(d / "away.stl", d / "in.stl");
  {
    std::ofstream(d / "in.stl", std::ios::app) << " ";
  }
  r = octomesh_cli("stitch " + q(d / "p2.json") + " -o " + q(d / "st4.ply"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("changed since the plan"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "st4.ply"));
  // A prepared input missing, or of another plan, is refused by name.
  std::filesystem::copy_file(d / "p2.parts" / "input.prepared", d / "keep.prepared");
  std::filesystem::remove(d / "p2.parts" / "input.prepared");
  r = octomesh_cli("brick " + q(d / "p2.json") + " --id 0");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("input.prepared"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("is missing"), std::string::npos) << r.output;
  std::filesystem::copy_file(d / "plan.parts" / "input.prepared", d / "p2.parts" / "input.prepared");
  r = octomesh_cli("brick " + q(d / "p2.json") + " --id 0");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("not of this plan"), std::string::npos) << r.output;
  // An input in the plan's parts directory (which the steps write) is refused, untouched.
  std::filesystem::copy_file(model, d / "p2.parts" / "in.stl");
  r = octomesh_cli("plan " + q(d / "p2.parts" / "in.stl") + " -o " + q(d / "p2.json") + " --bricks 1" + options);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("would overwrite the input"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(d / "p2.parts" / "in.stl"), slurp(model));
  // Runs that do not build top-down are refused by the plan.
  r = octomesh_cli("plan " + model + " -o " + q(d / "p3.json") + " --method dmc" + options);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "p3.json"));
}

TEST(Cli, TheSlurmScriptSubmitsAnArrayOfBricksAndAStitchThatWaitsForThem) {
  TempDir d;
  const std::string model = std::string(OCTOMESH_MODELS_DIR) + "/bracket.stl";
  const std::string options = " --resolution 40";
  ASSERT_EQ(octomesh_cli("mesh " + model + " -o " + q(d / "one.ply") + options + " -q").code, 0);
  ASSERT_EQ(octomesh_cli("plan " + model + " -o " + q(d / "plan.json") + " --bricks 2 --emit-slurm " +
                         q(d / "submit.sh") + options + " -q")
                .code,
            0);
  const std::size_t n = plan_bricks_in(d / "plan.json");
  const std::string script = slurp(d / "submit.sh");
  EXPECT_NE(script.find("--array=0-" + std::to_string(n - 1) + " "), std::string::npos) << script;
  EXPECT_NE(script.find("--dependency=afterok:$bricks"), std::string::npos) << script;
  EXPECT_NE(script.find(" brick '"), std::string::npos) << script;
  EXPECT_NE(script.find("--id \\$SLURM_ARRAY_TASK_ID"), std::string::npos) << script;
  EXPECT_NE(script.find(" stitch '"), std::string::npos) << script;
  // Submitted to a stand-in for sbatch that logs its arguments and runs each job at once
  // (every task of an array, then the dependent job): the stitched mesh is the one run's.
  const std::string fake = R"(#!/bin/sh
echo "$@" >> "$FAKE_SLURM_LOG"
array=; wrap=
while [ $# -gt 0 ]; do
  case $1 in
    --array=*) array=${1#--array=} ;;
    --wrap) shift; wrap=$1 ;;
  esac
  shift
done
if [ -n "$array" ]; then
  i=${array%-*}
  while [ "$i" -le "${array#*-}" ]; do SLURM_ARRAY_TASK_ID=$i sh -c "$wrap" > /dev/null 2>&1 || exit 1; i=$((i + 1)); done
  echo "4242;cluster"
else
  sh -c "$wrap" > /dev/null 2>&1 || exit 1
  echo 4243
fi
)";
  std::filesystem::create_directories(d / "bin");
  d.file("bin/sbatch", fake);
  std::filesystem::permissions(d / "bin" / "sbatch", std::filesystem::perms::owner_all);
  const std::string env = "PATH=" + q(d / "bin") + ":\"$PATH\" FAKE_SLURM_LOG=" + q(d / "sbatch.log") + " ";
  const std::string cmd = env + "sh " + q(d / "submit.sh") + " " + q(d / "st.ply") + " 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_EQ(slurp(d / "st.ply"), slurp(d / "one.ply"));
  const std::string log = slurp(d / "sbatch.log");
  EXPECT_NE(log.find("--array=0-" + std::to_string(n - 1)), std::string::npos) << log;
  EXPECT_NE(log.find("--dependency=afterok:4242 "), std::string::npos) << log;
  EXPECT_EQ(script.find("--mem"), std::string::npos) << "no limit given: the cluster's default";
  // With a memory limit, which every step checks its predictions against, each job asks
  // Slurm for it (MiB).
  ASSERT_EQ(octomesh_cli("plan " + model + " -o " + q(d / "plan2.json") + " --bricks 2 --emit-slurm " +
                         q(d / "submit2.sh") + options + " --memory-limit 2 -q")
                .code,
            0);
  // 2 GB is 1908 MiB, and the process's own memory (tens of MiB) on top.
  const std::string limited = slurp(d / "submit2.sh");
  const std::size_t first = limited.find(" --mem=");
  ASSERT_NE(first, std::string::npos) << limited;
  const long mib = std::stol(limited.substr(first + 7));
  EXPECT_GT(mib, 1908) << limited;
  EXPECT_LT(mib, 1908 + 200) << limited;
  EXPECT_EQ(limited.substr(first + 7 + std::to_string(mib).size(), 2), "M ") << limited;
  EXPECT_NE(limited.find(" --mem=" + std::to_string(mib) + "M ", first + 1), std::string::npos) << "the stitch too: " << limited;
}
