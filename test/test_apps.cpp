// Runs the apps as a user would: help, bad input, unwritable output, tiny and degenerate clouds. Exit code 0
// only with an output file written, 1 with a one-line error and no output file otherwise; never a crash.
#include <gtest/gtest.h>

#include <bayesmesh/point_io.h>

#include <synthetic_shapes.h>

#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

const std::string kBin = BAYESMESH_BIN_DIR;
struct App
{
  const char *name;
  const char *output;  // a valid output file name
};
const App kApps[] = {{"bayesmesh_density_filter", "out.pcd"}, {"bayesmesh_weights", "out.pcd"},
                     {"bayesmesh_shrink", "out.pcd"},         {"bayesmesh_mesh", "out.ply"},
                     {"bayesmesh_reconstruct", "out.ply"},    {"bayesmesh_render", "out.png"}};

struct Result
{
  int code;
  std::string output;
};

Result run (const std::string &app, const std::string &args)
{
  const std::string command = kBin + "/" + app + " " + args + " 2>&1";
  FILE *pipe = popen (command.c_str (), "r");
  std::string out;
  char buffer[4096];
  while (pipe && fgets (buffer, sizeof buffer, pipe))
    out += buffer;
  const int status = pipe ? pclose (pipe) : -1;
  // A crash (signal) is never a valid outcome: report it as code -1.
  return {WIFEXITED (status) ? WEXITSTATUS (status) : -1, out};
}

class Apps : public ::testing::Test
{
protected:
  void SetUp () override
  {
    dir_ = fs::temp_directory_path () / ("bayesmesh_apps_" + std::to_string (::getpid ()) + "_" +
                                         ::testing::UnitTest::GetInstance ()->current_test_info ()->name ());
    fs::create_directories (dir_);
  }
  void TearDown () override { fs::remove_all (dir_); }

  std::string write (const std::string &name, const std::string &content)
  {
    const fs::path path = dir_ / name;
    std::ofstream (path) << content;
    return path.string ();
  }
  // A noisy 60 x 60 grid: enough points for every stage.
  std::string grid (const std::string &name)
  {
    std::string text;
    for (int i = 0; i < 60; ++i)
      for (int j = 0; j < 60; ++j)
        text += std::to_string (i * 0.01) + " " + std::to_string (j * 0.01) + " " +
                std::to_string (0.0005 * ((i * 7 + j * 13) % 5)) + "\n";
    return write (name, text);
  }
  std::string path (const std::string &name) const { return (dir_ / name).string (); }

  fs::path dir_;
};

}  // namespace

TEST_F (Apps, HelpAndUsage)
{
  for (const App &a : kApps)
  {
    const char *app = a.name;
    const Result help = run (app, "-h");
    EXPECT_EQ (help.code, 0) << app;
    EXPECT_NE (help.output.find ("Usage"), std::string::npos) << app;
    EXPECT_NE (help.output.find ("default"), std::string::npos) << app;
    EXPECT_EQ (run (app, "").code, 1) << app;
    EXPECT_EQ (run (app, grid ("in.xyz") + " " + path (a.output) + " -bogus 1").code, 1) << app;
    EXPECT_EQ (run (app, grid ("in.xyz") + " " + path (a.output) + " -threads abc").code, 1) << app;
    EXPECT_FALSE (fs::exists (path (a.output)));
  }
}

TEST_F (Apps, BadInputsGiveOneLineErrorsAndNoOutput)
{
  const std::string cases[] = {
      path ("missing.pcd"),
      write ("empty.xyz", ""),
      write ("garbage.pcd", std::string ("\x01\x02garbage\xff\xfe", 12)),
      write ("text.ply", "this is not a ply file\n"),
      write ("nan.xyz", "nan nan nan\nnan 1 2\n"),
      dir_.string (),
  };
  for (const App &a : kApps)
    for (const auto &in : cases)
    {
      const Result r = run (a.name, in + " " + path (a.output));
      EXPECT_EQ (r.code, 1) << a.name << " " << in << "\n" << r.output;
      EXPECT_NE (r.output.find ("error:"), std::string::npos) << a.name << " " << in;
      EXPECT_FALSE (fs::exists (path (a.output))) << a.name << " " << in;
    }
  // A negative noise deviation for the mesher is refused before any work.
  const Result noise = run ("bayesmesh_mesh", write ("four.xyz", "0 0 0\n1 0 0\n0 1 0\n0 0 1\n") + " " +
                                                  path ("out.ply") + " -noise -1");
  EXPECT_EQ (noise.code, 1) << noise.output;
  EXPECT_NE (noise.output.find ("error: -noise must be zero or positive"), std::string::npos) << noise.output;
  EXPECT_FALSE (fs::exists (path ("out.ply")));
}

TEST_F (Apps, UnwritableOutputIsReportedBeforeWork)
{
  const std::string in = grid ("in.xyz");
  for (const App &a : kApps)
  {
    const char *app = a.name;
    EXPECT_EQ (run (app, in + " " + path (std::string ("no/such/dir/") + a.output)).code, 1) << app;
    EXPECT_EQ (run (app, in + " " + dir_.string ()).code, 1) << app;  // a directory as output
    EXPECT_EQ (run (app, in + " " + path ("out.unknown")).code, 1) << app;
    EXPECT_FALSE (fs::exists (path ("no")));
    EXPECT_FALSE (fs::exists (path ("out.unknown")));
  }
}

TEST_F (Apps, RunOnAGridAndOnDegenerateClouds)
{
  const std::string in = grid ("in.xyz");
  for (const App &a : kApps)
  {
    const char *app = a.name;
    const std::string out = path (std::string (app) + "_" + a.output);
    const Result r = run (app, in + " " + out);
    EXPECT_EQ (r.code, 0) << app << "\n" << r.output;
    EXPECT_TRUE (fs::exists (out)) << app;
    EXPECT_NE (r.output.find (" s"), std::string::npos) << "timings printed";
  }

  // Two points, a line, many identical points: a defined result or a clear error, never a crash or hang.
  std::string identical;
  for (int i = 0; i < 200000; ++i)
    identical += "1 2 3\n";
  std::string line;
  for (int i = 0; i < 1000; ++i)
    line += std::to_string (0.001 * i) + " 0 0\n";
  const std::string degenerate[] = {write ("two.xyz", "0 0 0\n1 1 1\n"), write ("line.xyz", line),
                                    write ("identical.xyz", identical)};
  for (const App &a : kApps)
    for (const auto &cloud : degenerate)
    {
      const std::string out = path (std::string ("degenerate_") + a.output);
      const Result r = run (a.name, cloud + " " + out);
      EXPECT_TRUE (r.code == 0 || r.code == 1) << a.name << " " << cloud << "\n" << r.output;
      EXPECT_EQ (fs::exists (out), r.code == 0) << a.name << " " << cloud << "\n" << r.output;
      fs::remove (out);
    }
}

// A tolerance finer than the shrunk points' own scatter cannot be met: the mesher uses the scatter and the apps say
// so; a coarse one is used as asked, silently.
TEST_F (Apps, ToleranceBelowTheScatterIsReported)
{
  const std::string in = grid ("in.xyz");
  for (const char *app : {"bayesmesh_reconstruct", "bayesmesh_mesh"})
  {
    const Result fine = run (app, in + " " + path ("fine.ply") + " -tolerance 0.000001");
    ASSERT_EQ (fine.code, 0) << app << "\n" << fine.output;
    const std::size_t at = fine.output.find ("tolerance: 1e-06 asked, ");
    ASSERT_NE (at, std::string::npos) << app << "\n" << fine.output;
    const double used = std::stod (fine.output.substr (at + std::string ("tolerance: 1e-06 asked, ").size ()));
    EXPECT_GT (used, 1e-6) << app;
    const Result coarse = run (app, in + " " + path ("coarse.ply") + " -tolerance 0.05");
    ASSERT_EQ (coarse.code, 0) << app << "\n" << coarse.output;
    EXPECT_EQ (coarse.output.find ("tolerance: "), std::string::npos) << app << "\n" << coarse.output;
  }
}

TEST_F (Apps, DensityFilterCountsAreTheSameInNegativeMode)
{
  // The grid with a few far points: -negative 1 writes the removed points, and its message counts the same kept
  // and removed points as the positive run (it once printed the two counts swapped).
  std::string text;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j)
      text += std::to_string (i * 0.01) + " " + std::to_string (j * 0.01) + " 0\n";
  for (int i = 0; i < 12; ++i)
    text += std::to_string (0.05 * i) + " 0.3 " + std::to_string (0.2 + 0.03 * i) + "\n";
  const std::string in = write ("in.xyz", text);
  const Result kept = run ("bayesmesh_density_filter", in + " " + path ("kept.pcd"));
  const Result removed = run ("bayesmesh_density_filter", in + " " + path ("removed.pcd") + " -negative 1");
  ASSERT_EQ (kept.code, 0) << kept.output;
  ASSERT_EQ (removed.code, 0) << removed.output;
  const std::size_t kept_points = bayesmesh::loadPoints (path ("kept.pcd"))->size (),
                    removed_points = bayesmesh::loadPoints (path ("removed.pcd"))->size ();
  EXPECT_EQ (kept_points + removed_points, 3612u);
  EXPECT_GE (removed_points, 12u);  // the far points at least
  const std::string counts =
      "kept " + std::to_string (kept_points) + ", removed " + std::to_string (removed_points) + " of 3612 points";
  EXPECT_NE (kept.output.find (counts), std::string::npos) << kept.output;
  EXPECT_NE (removed.output.find (counts), std::string::npos) << removed.output;
}

TEST_F (Apps, ReconstructSavesStagesAndReadsConf)
{
  // Two halves of the grid, the second stored shifted by +1 in x and brought back by its .conf line
  // (p' = R^T p + t with the identity rotation).
  std::string left, right;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j)
    {
      const std::string yz = " " + std::to_string (j * 0.01) + " " + std::to_string (0.0005 * ((i * 7 + j * 13) % 5));
      (i < 30 ? left : right) += std::to_string (i * 0.01 + (i < 30 ? 0.0 : 1.0)) + yz + "\n";
    }
  write ("left.xyz", left);
  write ("right.xyz", right);
  const std::string conf = write ("scans.conf", "camera 0 0 0 0 0 0 1\nbmesh left.xyz 0 0 0 0 0 0 1\n"
                                                "bmesh right.xyz -1 0 0 0 0 0 1\n");
  const std::string out = path ("mesh.obj"), stages = path ("stages");
  const Result r = run ("bayesmesh_reconstruct", "-conf " + conf + " " + out + " -save_stages " + stages);
  ASSERT_EQ (r.code, 0) << r.output;
  EXPECT_NE (r.output.find ("3600 points"), std::string::npos) << r.output;  // both scans merged
  EXPECT_NE (r.output.find ("100%"), std::string::npos) << "progress in percent";
  EXPECT_TRUE (fs::exists (out));
  for (const char *name : {"1_filter_kept.pcd", "2_weights.pcd", "3_shrunk.pcd"})
  {
    std::ifstream in (fs::path (stages) / name);
    std::string header;
    std::getline (in, header);
    EXPECT_EQ (header.rfind ("# .PCD", 0), 0u) << name;
  }

  // A stage directory that cannot be made, or a -conf that is not one: an error before the work, no mesh.
  fs::remove (out);
  const std::string blocker = write ("file", "x");
  EXPECT_EQ (run ("bayesmesh_reconstruct", grid ("in.xyz") + " " + out + " -save_stages " + blocker).code, 1);
  EXPECT_EQ (run ("bayesmesh_reconstruct", "-conf " + grid ("g.xyz") + " " + out).code, 1);
  EXPECT_FALSE (fs::exists (out));
}

namespace {

// A PNG's size from its IHDR chunk, and its pixels as VTK's reader decodes them (top row first).
struct Png
{
  int width = 0, height = 0;
  std::vector<std::array<int, 3>> pixels;
};

Png readPng (const std::string &file)
{
  std::ifstream in (file, std::ios::binary);
  const std::string bytes ((std::istreambuf_iterator<char> (in)), std::istreambuf_iterator<char> ());
  Png png;
  if (bytes.size () < 33 || bytes.compare (0, 8, "\x89PNG\r\n\x1a\n") != 0 || bytes.compare (12, 4, "IHDR") != 0)
    return png;
  const auto u32 = [&] (std::size_t at) {
    return int ((unsigned char) bytes[at] << 24 | (unsigned char) bytes[at + 1] << 16 |
                (unsigned char) bytes[at + 2] << 8 | (unsigned char) bytes[at + 3]);
  };
  png.width = u32 (16);
  png.height = u32 (20);
  vtkNew<vtkPNGReader> reader;
  reader->SetFileName (file.c_str ());
  reader->Update ();
  vtkImageData *image = reader->GetOutput ();
  int dims[3];
  image->GetDimensions (dims);
  if (dims[0] != png.width || dims[1] != png.height || image->GetNumberOfScalarComponents () < 3)
    return png;
  for (int y = png.height - 1; y >= 0; --y)
    for (int x = 0; x < png.width; ++x)
    {
      const auto *p = static_cast<const unsigned char *> (image->GetScalarPointer (x, y, 0));
      png.pixels.push_back ({p[0], p[1], p[2]});
    }
  return png;
}

// Share of the pixels that differ from the top-left one, the background.
double objectShare (const Png &png)
{
  if (png.pixels.empty ())
    return 0.0;
  std::size_t differ = 0;
  for (const auto &p : png.pixels)
    differ += p != png.pixels.front ();
  return double (differ) / png.pixels.size ();
}

}  // namespace

TEST_F (Apps, RenderDrawsCloudsAndMeshesWithoutADisplay)
{
  ::unsetenv ("DISPLAY");
  const std::string milk = std::string (BAYESMESH_DATA_DIR) + "/milk.pcd";
  const std::string cloud_png = path ("milk.png");
  const Result r = run ("bayesmesh_render", milk + " " + cloud_png + " -size 320x240 -outliers 1 -view front");
  ASSERT_EQ (r.code, 0) << r.output;
  Png png = readPng (cloud_png);
  EXPECT_EQ (png.width, 320);
  EXPECT_EQ (png.height, 240);
  ASSERT_EQ (png.pixels.size (), 320u * 240u);
  EXPECT_GT (objectShare (png), 0.02);
  std::size_t red = 0;
  for (const auto &p : png.pixels)
    red += p[0] > 180 && p[1] < 90 && p[2] < 90;
  EXPECT_GT (red, 0u) << "the removed outliers are painted red\n" << r.output;

  // A sphere, in every mesh format saveMesh writes, shaded, with edges.
  std::vector<Eigen::Vector3f> v, n;
  std::vector<std::array<int, 3>> t;
  const int rings = 12, segments = 24;
  for (int i = 0; i <= rings; ++i)
    for (int j = 0; j < segments; ++j)
    {
      const double theta = M_PI * i / rings, phi = 2 * M_PI * j / segments;
      n.emplace_back (std::sin (theta) * std::cos (phi), std::cos (theta), std::sin (theta) * std::sin (phi));
      v.push_back (2.0f * n.back () + Eigen::Vector3f (1, 2, 3));
      if (i < rings)
      {
        const int a = i * segments + j, b = i * segments + (j + 1) % segments;
        t.push_back ({a, b, a + segments});
        t.push_back ({b, b + segments, a + segments});
      }
    }
  for (const std::string ext : {".ply", ".obj", ".stl", ".vtk"})
  {
    const std::string mesh = path ("sphere" + ext), picture = path ("sphere" + ext + ".png");
    bayesmesh::saveMesh (mesh, v, n, t);
    const Result m = run ("bayesmesh_render", mesh + " " + picture + " -width 200 -height 150 -edges 1");
    ASSERT_EQ (m.code, 0) << ext << "\n" << m.output;
    EXPECT_NE (m.output.find ("triangles"), std::string::npos) << m.output;
    png = readPng (picture);
    EXPECT_EQ (png.width, 200) << ext;
    EXPECT_EQ (png.height, 150) << ext;
    EXPECT_GT (objectShare (png), 0.02) << ext;
  }

  // A field the cloud does not have, or a picture that is not a PNG: an error and no picture.
  EXPECT_EQ (run ("bayesmesh_render", milk + " " + path ("bad.png") + " -color weight").code, 1);
  EXPECT_EQ (run ("bayesmesh_render", milk + " " + path ("bad.png") + " -size 12x9").code, 1);
  EXPECT_EQ (run ("bayesmesh_render", milk + " " + path ("bad.jpg")).code, 1);
  EXPECT_FALSE (fs::exists (path ("bad.png")));
  EXPECT_FALSE (fs::exists (path ("bad.jpg")));
}

TEST_F (Apps, CompareRunsEveryMethodOnASyntheticShape)
{
  EXPECT_EQ (run ("bayesmesh_compare", "-h").code, 0);
  EXPECT_EQ (run ("bayesmesh_compare", "").code, 1);
  EXPECT_EQ (run ("bayesmesh_compare", path ("missing.ply")).code, 1);
  EXPECT_EQ (run ("bayesmesh_compare", "-shape box -methods bogus").code, 1);
  const std::string blocker = write ("file", "x");  // a file where the output directory should be
  EXPECT_EQ (run ("bayesmesh_compare", "-shape sphere -n 3000 -out " + blocker).code, 1);

  const std::string out = path ("cmp");
  const Result r = run ("bayesmesh_compare", "-shape sphere -n 20000 -depth 6 -out " + out);
  ASSERT_EQ (r.code, 0) << r.output;
  for (const char *row : {"| bayesmesh |", "| PCL SOR + MLS + greedy |", "| PCL SOR + MLS + Poisson 6 |"})
    EXPECT_NE (r.output.find (row), std::string::npos) << row << "\n" << r.output;
  EXPECT_NE (r.output.find ("F-score"), std::string::npos) << "the ground truth's columns";
  std::ifstream csv (fs::path (out) / "compare.csv");
  int lines = 0;
  for (std::string line; std::getline (csv, line);)
    ++lines;
  EXPECT_EQ (lines, 4);  // the header and three methods
  for (const char *mesh : {"bayesmesh.ply", "pcl_sor___mls___greedy.ply", "pcl_sor___mls___poisson_6.ply"})
    EXPECT_TRUE (fs::exists (fs::path (out) / mesh)) << mesh;

  // A ground-truth mesh from a file: ours meshed from a cloud sampled on it scores highly against it.
  const std::string gt = (fs::path (out) / "bayesmesh.ply").string ();
  const Result g = run ("bayesmesh_compare", path ("cmp/pcl_sor___mls___greedy.ply") + " -gt " + gt +
                                                 " -methods bayesmesh");
  EXPECT_EQ (g.code, 0) << g.output;
  EXPECT_NE (g.output.find ("completeness"), std::string::npos) << g.output;
}

// ------------------------------------------------------------------------------------------------ issue 13

namespace {

std::string readFile (const std::string &path)
{
  std::ifstream in (path, std::ios::binary);
  return std::string ((std::istreambuf_iterator<char> (in)), std::istreambuf_iterator<char> ());
}

}  // namespace

// Row 6: as root, access () passes on /proc but no file can be made there: the error comes before the input is
// even read (the app would otherwise run the whole chain first).
TEST_F (Apps, OutputThatCannotBeCreatedIsAnErrorBeforeAnyWork)
{
  if (::geteuid () != 0)
    GTEST_SKIP () << "needs root: for other users access () already refuses /proc";
  const std::string in = grid ("in.xyz");
  for (const App &a : kApps)
  {
    const Result r = run (a.name, in + " /proc/" + a.output);
    EXPECT_EQ (r.code, 1) << a.name << "\n" << r.output;
    EXPECT_NE (r.output.find ("error: cannot write '/proc/"), std::string::npos) << a.name << "\n" << r.output;
    EXPECT_EQ (r.output.find ("loaded"), std::string::npos) << a.name << " did the work first\n" << r.output;
  }
}

// Row 7: OUT equal to an input (the same name, a link to it, a scan a .conf lists) is refused, the input kept.
TEST_F (Apps, OutputThatIsAnInputIsRefused)
{
  pcl::PointCloud<pcl::PointXYZ> cloud;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j)
      cloud.push_back ({0.01f * i, 0.01f * j, 0.0005f * ((i * 7 + j * 13) % 5)});
  for (const App &a : kApps)
  {
    const std::string ext = fs::path (a.output).extension ().string ();
    const std::string in = path (std::string ("in_") + a.name + (ext == ".png" ? ".ply" : ext));
    bayesmesh::savePoints (in, cloud);
    const std::string before = readFile (in);
    const std::string link = path (std::string ("link_") + a.name + ext), hard = path (std::string ("hard_") + a.name + ext);
    fs::create_symlink (in, link);
    fs::create_hard_link (in, hard);
    std::vector<std::string> outs = {link, hard};
    if (ext != ".png")  // a picture cannot be an input by name, only through a link
      outs.push_back (in);
    for (const std::string &out : outs)
    {
      const Result r = run (a.name, in + " " + out);
      EXPECT_EQ (r.code, 1) << a.name << " " << out << "\n" << r.output;
      EXPECT_NE (r.output.find ("is the input"), std::string::npos) << a.name << "\n" << r.output;
      EXPECT_EQ (readFile (in), before) << a.name;
      EXPECT_TRUE (fs::is_symlink (link)) << a.name;
    }
  }
  // A scan listed by a .conf, written through reconstruct's -conf.
  const std::string scan = path ("scan.ply");
  bayesmesh::savePoints (scan, cloud);
  const std::string before = readFile (scan);
  const std::string conf = write ("scans.conf", "bmesh scan.ply 0 0 0 0 0 0 1\n");
  const Result r = run ("bayesmesh_reconstruct", "-conf " + conf + " " + scan);
  EXPECT_EQ (r.code, 1) << r.output;
  EXPECT_NE (r.output.find ("listed by"), std::string::npos) << r.output;
  EXPECT_EQ (readFile (scan), before);
}

// Row 4: -save_stages writes the same bytes on every run (the kept and removed clouds held uninitialised
// weights).
TEST_F (Apps, SavedStagesAreTheSameOnEveryRun)
{
  const std::string in = grid ("in.xyz");
  std::string first[4];
  const char *names[] = {"1_filter_kept.pcd", "1_filter_removed.pcd", "2_weights.pcd", "3_shrunk.pcd"};
  for (int run_number = 0; run_number < 2; ++run_number)
  {
    const std::string stages = path ("stages" + std::to_string (run_number));
    const Result r = run ("bayesmesh_reconstruct", in + " " + path ("mesh.ply") + " -save_stages " + stages);
    ASSERT_EQ (r.code, 0) << r.output;
    for (int s = 0; s < 4; ++s)
    {
      const fs::path file = fs::path (stages) / names[s];
      if (!fs::exists (file))
        continue;  // a grid without outliers has no removed points
      if (run_number == 0)
        first[s] = readFile (file.string ());
      else
        EXPECT_EQ (readFile (file.string ()), first[s]) << names[s];
    }
  }
  EXPECT_FALSE (first[0].empty ());
}

// Rows 11 and 1, must-show 2: the tests' box (0.5 % noise, 5 % outliers) moved to georeferenced coordinates
// (5e5, 5e6, 100), and scaled by 1e-6 and by 1e6, written as text in double: the mesh is the one at the origin
// moved the same way (at (5e5, 5e6, 100) float alone keeps ~0.5 m and no triangle could be made).
TEST_F (Apps, GeoreferencedAndScaledScansGiveTheMeshOfTheOrigin)
{
  using bayesmesh::test::Shape;
  const auto box = bayesmesh::test::sampleNoisy (Shape::Box, 50000, 3);
  struct Case
  {
    const char *name;
    double scale;
    Eigen::Vector3d offset;
  };
  const Case cases[] = {{"origin", 1.0, Eigen::Vector3d::Zero ()},
                        {"utm", 1.0, Eigen::Vector3d (5e5, 5e6, 100.0)},
                        {"micro", 1e-6, Eigen::Vector3d::Zero ()},
                        {"mega", 1e6, Eigen::Vector3d::Zero ()}};
  std::vector<std::vector<Eigen::Vector3d>> vertices;
  std::vector<std::vector<std::array<int, 3>>> triangles;
  for (const Case &c : cases)
  {
    std::string text;
    char line[96];
    for (const auto &p : *box.cloud)
    {
      const Eigen::Vector3d q = c.scale * p.getVector3fMap ().cast<double> () + c.offset;
      std::snprintf (line, sizeof line, "%.17g %.17g %.17g\n", q.x (), q.y (), q.z ());
      text += line;
    }
    const std::string out = path (std::string (c.name) + ".ply");
    const Result r = run ("bayesmesh_reconstruct", write (std::string (c.name) + ".xyz", text) + " " + out);
    ASSERT_EQ (r.code, 0) << c.name << "\n" << r.output;
    EXPECT_NE (r.output.find (" 0 boundary edges"), std::string::npos) << c.name << ": closed\n" << r.output;
    const bool far = c.offset.norm () > 0.0;
    EXPECT_EQ (readFile (out).find ("property double x") != std::string::npos, far) << c.name;
    bayesmesh::UnitFrame frame;
    const bayesmesh::TriangleMesh mesh = bayesmesh::loadMesh (out, frame);
    vertices.emplace_back ();
    for (const auto &v : mesh.vertices)
      vertices.back ().push_back (frame.fromUnit (v));
    triangles.push_back (mesh.triangles);
  }
  const double diagonal = bayesmesh::test::diagonal (Shape::Box);
  for (std::size_t k = 1; k < std::size (cases); ++k)
  {
    ASSERT_EQ (triangles[k].size (), triangles[0].size ()) << cases[k].name;
    ASSERT_EQ (vertices[k].size (), vertices[0].size ()) << cases[k].name;
    EXPECT_EQ (triangles[k], triangles[0]) << cases[k].name;
    double worst = 0.0;
    for (std::size_t v = 0; v < vertices[0].size (); ++v)
      worst = std::max (worst, (vertices[k][v] - (cases[k].scale * vertices[0][v] + cases[k].offset)).norm ());
    EXPECT_LE (worst, 1e-4 * cases[k].scale * diagonal) << cases[k].name;
    std::printf ("%s: %zu triangles, worst vertex %.3g of the diagonal from the origin's moved\n", cases[k].name,
                 triangles[k].size (), worst / (cases[k].scale * diagonal));
  }
}

// Rows 1, 3 and 9 through the apps: a sphere at 1e30, near FLT_MAX, and 3,000 points at 1e-30.
TEST_F (Apps, ExtremeScalesAreHandled)
{
  using bayesmesh::test::Shape;
  const auto sphere = bayesmesh::test::sampleNoisy (Shape::Sphere, 20000, 2);
  const auto writeScaled = [&] (const std::string &name, double scale, std::size_t count) {
    std::string text;
    char line[96];
    for (std::size_t i = 0; i < std::min (count, sphere.cloud->size ()); ++i)
    {
      const Eigen::Vector3d q = scale * (*sphere.cloud)[i].getVector3fMap ().cast<double> ();
      std::snprintf (line, sizeof line, "%.17g %.17g %.17g\n", q.x (), q.y (), q.z ());
      text += line;
    }
    return write (name, text);
  };
  for (const double scale : {1e30, 2.5e38})
  {
    const Result r = run ("bayesmesh_reconstruct", writeScaled ("big.xyz", scale, 20000) + " " + path ("big.ply"));
    EXPECT_EQ (r.code, 0) << scale << "\n" << r.output;
    EXPECT_NE (r.output.find (" 0 boundary edges"), std::string::npos) << scale << "\n" << r.output;
  }
  const Result w = run ("bayesmesh_weights", writeScaled ("tiny.xyz", 1e-30, 3000) + " " + path ("tiny.pcd"));
  EXPECT_EQ (w.code, 0) << w.output;
  const Result m = run ("bayesmesh_mesh", path ("tiny.pcd") + " " + path ("tiny.obj"));
  EXPECT_EQ (m.code, 0) << m.output;
}

TEST_F (Apps, MatrixTakesClosedMeshFilesAsShapes)
{
  // An octahedron (Euler 2) as a mesh file: one run, in a row named by the file; an open mesh is refused.
  const std::string octahedron = write ("octa.off", "OFF\n6 8 0\n0.5 0 0\n-0.5 0 0\n0 0.5 0\n0 -0.5 0\n0 0 0.5\n"
                                                    "0 0 -0.5\n3 0 2 4\n3 2 1 4\n3 1 3 4\n3 3 0 4\n3 2 0 5\n3 1 2 5\n"
                                                    "3 3 1 5\n3 0 3 5\n");
  const Result r = run ("bayesmesh_matrix", "-shapes none -meshes " + octahedron +
                                                " -n 10000 -cases 0.005:0 -tolerances 0.002 -seeds 1 -greedy 0");
  EXPECT_EQ (r.code, 0) << r.output;
  EXPECT_NE (r.output.find ("| octa | 0.005 | 0 | 1 | 0.002 |"), std::string::npos) << r.output;
  EXPECT_NE (r.output.find ("| octa 0.005:0 0.002 | 1 |"), std::string::npos) << r.output;

  const std::string open = write ("open.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  const Result refused = run ("bayesmesh_matrix", "-shapes none -meshes " + open + " -greedy 0");
  EXPECT_EQ (refused.code, 1) << refused.output;
  EXPECT_NE (refused.output.find ("not a closed manifold mesh"), std::string::npos) << refused.output;
}
