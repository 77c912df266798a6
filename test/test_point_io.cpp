#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include "bayesmesh/point_io.h"

namespace bayesmesh {
namespace {

namespace fs = std::filesystem;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Each test gets a fresh directory under the system temp dir, removed afterwards.
class PointIo : public ::testing::Test {
 protected:
  void SetUp() override
  {
    static std::atomic<unsigned> counter{0};
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("bayesmesh_test_" + std::string(info->name()) + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  std::string write(const std::string& name, const std::string& content) const
  {
    std::ofstream(path(name), std::ios::binary) << content;
    return path(name);
  }

  std::vector<std::string> listing() const
  {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

  fs::path dir_;
};

// The error must be one line naming the file, and contain `reason` if given.
void expectLoadError(const std::string& file, const std::string& reason = "")
{
  try {
    loadPoints(file);
    ADD_FAILURE() << "no IoError for " << file;
  } catch (const IoError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'" + file + "'"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_NE(m.find(reason), std::string::npos) << "expected '" << reason << "' in: " << m;
  }
}

void expectSaveError(const std::string& file, const pcl::PointCloud<pcl::PointXYZ>& cloud, const std::string& reason)
{
  try {
    savePoints(file, cloud);
    ADD_FAILURE() << "no IoError for " << file;
  } catch (const IoError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'" + file + "'"), std::string::npos) << m;
    EXPECT_NE(m.find(reason), std::string::npos) << "expected '" << reason << "' in: " << m;
  }
}

pcl::PointCloud<pcl::PointXYZ> smallCloud()
{
  pcl::PointCloud<pcl::PointXYZ> c;
  c.push_back({0.1f, 0.2f, 0.3f});
  c.push_back({-1.5f, 2e-7f, 1e6f + 0.125f});
  c.push_back({3.0f, -4.0f, 5.0f});
  c.push_back({1e-30f, -1e30f, 0.0f});
  return c;
}

std::vector<Eigen::Vector3f> xyzOf(const pcl::PointCloud<pcl::PointXYZ>& c)
{
  std::vector<Eigen::Vector3f> v;
  for (const auto& p : c) v.push_back(p.getVector3fMap());
  return v;
}

// Big-endian bytes of a value, for hand-made binary PLY files.
template <typename T>
std::string bigEndian(T value)
{
  std::string b(sizeof value, '\0');
  std::memcpy(b.data(), &value, sizeof value);
  std::reverse(b.begin(), b.end());  // the test machines are little-endian
  return b;
}

template <typename T>
std::string littleEndian(T value)
{
  std::string b(sizeof value, '\0');
  std::memcpy(b.data(), &value, sizeof value);
  return b;
}

const char* kPcdXyzHeader =
    "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n"
    "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n";

// ------------------------------------------------------------------------------------------------ round trips

TEST_F(PointIo, RoundTripPcdAndPlyKeepsValuesExactly)
{
  const auto cloud = smallCloud();
  for (const std::string name : {"a.pcd", "a.ply", "UPPER.PCD", "Upper.Ply"}) {
    savePoints(path(name), cloud);
    const auto back = loadPoints(path(name));
    EXPECT_EQ(xyzOf(*back), xyzOf(cloud)) << name;
    EXPECT_EQ(back->height, 1u);
    EXPECT_TRUE(back->is_dense);
  }
}

TEST_F(PointIo, SavedFilesKeepAllFieldsAndPoints)
{
  pcl::PointCloud<pcl::PointNormal> cloud;
  for (int i = 0; i < 5; ++i) {
    pcl::PointNormal p;
    p.x = static_cast<float>(i);
    p.y = 0.5f * static_cast<float>(i);
    p.z = -static_cast<float>(i);
    p.normal_x = 0.0f;
    p.normal_y = 0.6f;
    p.normal_z = 0.8f;
    p.curvature = 0.01f * static_cast<float>(i);
    cloud.push_back(p);
  }
  cloud[2].x = cloud[2].y = cloud[2].z = kNaN;  // kept by savePoints, dropped by loadPoints

  savePoints(path("n.pcd"), cloud);
  savePoints(path("n.ply"), cloud);
  for (const std::string name : {"n.pcd", "n.ply"}) {
    pcl::PointCloud<pcl::PointNormal> back;
    const auto level = pcl::console::getVerbosityLevel();
    pcl::console::setVerbosityLevel(pcl::console::L_ERROR);  // PCL's reader warns about PCL's own camera element
    const int rc = name == "n.pcd" ? pcl::io::loadPCDFile(path(name), back) : pcl::io::loadPLYFile(path(name), back);
    pcl::console::setVerbosityLevel(level);
    ASSERT_EQ(rc, 0) << name;
    ASSERT_EQ(back.size(), 5u) << name;
    for (std::size_t i = 0; i < 5; ++i) {
      if (i == 2) {
        EXPECT_TRUE(std::isnan(back[i].x));
        continue;
      }
      EXPECT_EQ(back[i].getVector3fMap(), cloud[i].getVector3fMap()) << name;
      EXPECT_EQ(back[i].getNormalVector3fMap(), cloud[i].getNormalVector3fMap()) << name;
      EXPECT_EQ(back[i].curvature, cloud[i].curvature) << name;
    }
    EXPECT_EQ(loadPoints(path(name))->size(), 4u) << name;
  }
}

TEST_F(PointIo, OrganizedCloudLoadsItsFinitePointsInOrder)
{
  pcl::PointCloud<pcl::PointXYZ> grid(3, 2);
  for (std::size_t i = 0; i < grid.size(); ++i) grid[i] = {float(i), float(i) + 0.5f, 1.0f};
  grid[1].x = kNaN;
  grid[4].z = std::numeric_limits<float>::infinity();
  grid.is_dense = false;
  savePoints(path("grid.pcd"), grid);
  const auto back = loadPoints(path("grid.pcd"));
  ASSERT_EQ(back->size(), 4u);
  EXPECT_EQ(back->width, 4u);
  EXPECT_EQ(back->height, 1u);
  EXPECT_EQ((*back)[0].x, 0.0f);
  EXPECT_EQ((*back)[1].x, 2.0f);
  EXPECT_EQ((*back)[2].x, 3.0f);
  EXPECT_EQ((*back)[3].x, 5.0f);
}

TEST_F(PointIo, CompressedAndAsciiPcdWrittenByPcl)
{
  pcl::PointCloud<pcl::PointXYZRGB> cloud;
  for (int i = 0; i < 100; ++i) {
    pcl::PointXYZRGB p(0.01f * i, -0.02f * i, 1.0f + 0.001f * i);
    p.r = 10;
    p.g = 20;
    p.b = 30;
    cloud.push_back(p);
  }
  ASSERT_EQ(pcl::io::savePCDFileBinaryCompressed(path("c.pcd"), cloud), 0);
  ASSERT_EQ(pcl::io::savePCDFileASCII(path("t.pcd"), cloud), 0);
  for (const std::string name : {"c.pcd", "t.pcd"}) {
    const auto back = loadPoints(path(name));
    ASSERT_EQ(back->size(), 100u) << name;
    for (std::size_t i = 0; i < 100; ++i) {  // PCL writes ASCII with 8 digits: not always the exact float
      EXPECT_FLOAT_EQ((*back)[i].x, cloud[i].x) << name;
      EXPECT_FLOAT_EQ((*back)[i].z, cloud[i].z) << name;
    }
  }
}

// ------------------------------------------------------------------------------------------------ text formats

TEST_F(PointIo, XyzWithCommentsBlankLinesAndExtraColumns)
{
  const std::string text =
      "# x y z r g b\n"
      "0.1 0.2 0.3 255 0 0\n"
      "\n"
      "   4.5\t-5e-1  6e+2\r\n"
      "+7 .8 -9. some text\n"
      "# trailing comment\n"
      "1 1 nan\n"  // non-finite: dropped
      "10 11 12";  // no final newline
  for (const std::string name : {"p.xyz", "p.txt", "p.XYZ"}) {
    const auto c = loadPoints(write(name, text));
    ASSERT_EQ(c->size(), 4u) << name;
    EXPECT_EQ((*c)[0].getVector3fMap(), Eigen::Vector3f(0.1f, 0.2f, 0.3f));
    EXPECT_EQ((*c)[1].getVector3fMap(), Eigen::Vector3f(4.5f, -0.5f, 600.0f));
    EXPECT_EQ((*c)[2].getVector3fMap(), Eigen::Vector3f(7.0f, 0.8f, -9.0f));
    EXPECT_EQ((*c)[3].getVector3fMap(), Eigen::Vector3f(10.0f, 11.0f, 12.0f));
  }
}

TEST_F(PointIo, XyzLineWithoutThreeNumbersNamesTheLine)
{
  expectLoadError(write("abc.xyz", "1 2 3\n# ok\n1 2 abc\n"), "line 3");
  expectLoadError(write("two.xyz", "1 2\n"), "line 1");
  expectLoadError(write("csv.txt", "1,2,3\n"), "line 1");
  expectLoadError(write("glued.xyz", "1 2 3x\n"), "line 1");
  expectLoadError(write("comments.xyz", "# nothing\n\n"), "no points");
}

TEST_F(PointIo, OffVertices)
{
  const auto c = loadPoints(write("m.off",
                                  "OFF\n# a comment\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0.5 0.5 2\n3 0 1 2\n3 1 2 3\n"));
  ASSERT_EQ(c->size(), 4u);
  EXPECT_EQ((*c)[3].getVector3fMap(), Eigen::Vector3f(0.5f, 0.5f, 2.0f));

  EXPECT_EQ(loadPoints(write("c.off", "COFF\n2 0 0\n1 2 3 255 0 0 255\n4 5 6 0 255 0 255\n"))->size(), 2u);
  EXPECT_EQ(loadPoints(write("n.off", "NOFF\n2 0 0\n1 2 3 0 0 1\n4 5 6 0 0 1\n"))->size(), 2u);
  EXPECT_EQ(loadPoints(write("same_line.off", "OFF 1 0 0\n1 2 3\n"))->size(), 1u);

  expectLoadError(write("short.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n"), "truncated");
  expectLoadError(write("notoff.off", "PLY\n3 1 0\n"), "not an OFF file");
  expectLoadError(write("badvertex.off", "OFF\n2 0 0\n1 2 3\n4 five 6\n"), "line 4");
}

// ------------------------------------------------------------------------------------------------ PLY variants

TEST_F(PointIo, PlyMeshVerticesOnly)
{
  const auto c = loadPoints(write("mesh.ply",
                                  "ply\nformat ascii 1.0\ncomment a mesh\nelement vertex 3\nproperty float x\n"
                                  "property float y\nproperty float z\nproperty uchar red\nelement face 1\n"
                                  "property list uchar int vertex_indices\nend_header\n"
                                  "1 2 3 255\n4 5 6 0\n7 8 9 10\n3 0 1 2\n"));
  ASSERT_EQ(c->size(), 3u);
  EXPECT_EQ((*c)[2].getVector3fMap(), Eigen::Vector3f(7, 8, 9));
}

// Stanford range scans: the grid (and obj_info num_cols/num_rows) must not reshape or pad the vertices.
TEST_F(PointIo, PlyRangeGridGivesExactlyTheVertices)
{
  const std::string header_start =
      "ply\nformat ascii 1.0\nobj_info is_cyberware_data 1\nobj_info num_cols 3\nobj_info num_rows 3\n"
      "element vertex 4\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string vertices = "1 1 1\n2 2 2\n3 3 3\n4 4 4\n";
  const std::string grid = "element range_grid 9\nproperty list uchar int vertex_indices\nend_header\n";
  const std::string cells = "1 0\n0\n1 1\n0\n1 2\n0\n0\n1 3\n0\n";
  for (const std::string name : {"scan.ply", "scan_no_grid.ply"}) {
    const std::string text = name == "scan.ply" ? header_start + grid + vertices + cells
                                                : header_start + "end_header\n" + vertices;
    const auto c = loadPoints(write(name, text));
    ASSERT_EQ(c->size(), 4u) << name;
    for (int i = 0; i < 4; ++i) EXPECT_EQ((*c)[i].x, float(i + 1)) << name;
  }
}

TEST_F(PointIo, PlyBinaryBigEndianDoublesAfterAnotherElement)
{
  std::string text =
      "ply\nformat binary_big_endian 1.0\nelement info 2\nproperty list uchar short tags\nproperty int id\n"
      "element vertex 2\nproperty uchar flag\nproperty double z\nproperty double y\nproperty double x\n"
      "property list uint float extra\nend_header\n";
  text += bigEndian<std::uint8_t>(2) + bigEndian<std::int16_t>(7) + bigEndian<std::int16_t>(8) + bigEndian<std::int32_t>(1);
  text += bigEndian<std::uint8_t>(0) + bigEndian<std::int32_t>(2);
  text += bigEndian<std::uint8_t>(1) + bigEndian(3.0) + bigEndian(2.0) + bigEndian(1.0) + bigEndian<std::uint32_t>(1) +
          bigEndian(9.5f);
  text += bigEndian<std::uint8_t>(1) + bigEndian(-6.25) + bigEndian(-5.0) + bigEndian(-4.0) + bigEndian<std::uint32_t>(0);
  const auto c = loadPoints(write("be.ply", text));
  ASSERT_EQ(c->size(), 2u);
  EXPECT_EQ((*c)[0].getVector3fMap(), Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ((*c)[1].getVector3fMap(), Eigen::Vector3f(-4, -5, -6.25f));

  expectLoadError(write("be_short.ply", text.substr(0, text.size() - 5)), "truncated");
}

TEST_F(PointIo, PcdWithDoubleCoordinatesAndExtraFields)
{
  // PCL's own conversion would give zeros for double x/y/z; we read them.
  const auto c = loadPoints(write("d.pcd",
                                  "VERSION 0.7\nFIELDS intensity x y z normal\nSIZE 4 8 8 8 4\nTYPE U F F F F\n"
                                  "COUNT 1 1 1 1 3\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n"
                                  "7 1.5 2.5 3.5 0 0 1\n8 -1 -2 -3 0 1 0\n"));
  ASSERT_EQ(c->size(), 2u);
  EXPECT_EQ((*c)[0].getVector3fMap(), Eigen::Vector3f(1.5f, 2.5f, 3.5f));
  EXPECT_EQ((*c)[1].getVector3fMap(), Eigen::Vector3f(-1, -2, -3));

  std::string bin = "VERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n";
  bin += littleEndian(0.25) + littleEndian(-0.5) + littleEndian(8.0);
  const auto b = loadPoints(write("d_bin.pcd", bin));
  ASSERT_EQ(b->size(), 1u);
  EXPECT_EQ((*b)[0].getVector3fMap(), Eigen::Vector3f(0.25f, -0.5f, 8.0f));
}

// ------------------------------------------------------------------------------------------------ bad input

TEST_F(PointIo, EveryBadInputThrowsIoErrorNamingTheFile)
{
  expectLoadError(path("missing.pcd"), "no such file");
  fs::create_directory(path("dir.ply"));
  expectLoadError(path("dir.ply"), "directory");
  for (const std::string ext : {".pcd", ".ply", ".xyz", ".txt", ".off"}) expectLoadError(write("empty" + ext, ""), "empty");

  std::mt19937 gen(123);
  std::string garbage(4096, '\0');
  for (char& ch : garbage) ch = static_cast<char>(gen());
  expectLoadError(write("garbage.pcd", garbage), "not a PCD file");
  expectLoadError(write("garbage.ply", garbage), "not a PLY file");
  expectLoadError(write("garbage.xyz", garbage), "line 1");
  expectLoadError(write("garbage.off", garbage), "not an OFF file");
  expectLoadError(write("text.ply", "hello, this is\njust text\n"), "not a PLY file");
  expectLoadError(write("text.pcd", "hello, this is\njust text\n"), "not a PCD file");

  expectLoadError(write("nan.pcd", std::string(kPcdXyzHeader) + "DATA ascii\nnan nan nan\nnan 1 2\n"), "no finite points");
  expectLoadError(write("noxyz.pcd",
                        "VERSION 0.7\nFIELDS a b\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\n"
                        "DATA ascii\n1 2\n"),
                  "no x, y, z");
  expectLoadError(write("short_line.pcd", std::string(kPcdXyzHeader) + "DATA ascii\n1 2 3\n4 5\n"), "line 13");
  expectLoadError(write("short_bin.pcd", std::string(kPcdXyzHeader) + "DATA binary\n0123456789"), "truncated");
  expectLoadError(write("short_lzf.pcd", std::string(kPcdXyzHeader) + "DATA binary_compressed\n\x05"), "truncated");
  expectLoadError(write("huge.pcd",
                        "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 999999999999\nDATA binary\n0123"),
                  "truncated");
  expectLoadError(write("noz.ply",
                        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n"),
                  "no x, y, z");
  expectLoadError(write("huge.ply",
                        "ply\nformat binary_little_endian 1.0\nelement vertex 999999999999\nproperty float x\n"
                        "property float y\nproperty float z\nend_header\n0123456789ab"),
                  "truncated");
  expectLoadError(write("badtok.ply",
                        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                        "property float z\nend_header\n1 abc 3\n"),
                  "line 8");
  expectLoadError(write("cloud.las", "1 2 3\n"), "unknown extension '.las'");
  expectLoadError(write("noext", "1 2 3\n"), "no file extension");
}

// ------------------------------------------------------------------------------------------------ saving

TEST_F(PointIo, SaveToMissingDirectoryThrowsAndCreatesNothing)
{
  const std::string target = path("nope/out.pcd");
  expectSaveError(target, smallCloud(), "does not exist");
  EXPECT_FALSE(fs::exists(path("nope")));
  EXPECT_TRUE(listing().empty());
}

TEST_F(PointIo, SaveRejectsBadTargetsAndEmptyClouds)
{
  expectSaveError(path("out.xyz"), smallCloud(), "unsupported extension '.xyz'");
  expectSaveError(path("out"), smallCloud(), "no file extension");
  fs::create_directory(path("dir.pcd"));
  expectSaveError(path("dir.pcd"), smallCloud(), "is a directory");
  expectSaveError(path("empty.ply"), pcl::PointCloud<pcl::PointXYZ>(), "empty");
  EXPECT_EQ(listing(), std::vector<std::string>{"dir.pcd"});
}

TEST_F(PointIo, SaveReplacesAtomicallyAndLeavesNoTempFile)
{
  auto cloud = smallCloud();
  savePoints(path("out.ply"), cloud);
  cloud.resize(2);
  savePoints(path("out.ply"), cloud);
  EXPECT_EQ(loadPoints(path("out.ply"))->size(), 2u);
  savePoints(path("out.pcd"), cloud);
  EXPECT_EQ(listing(), (std::vector<std::string>{"out.pcd", "out.ply"}));

  // A failed save leaves the existing file untouched.
  const auto before = fs::file_size(path("out.ply"));
  expectSaveError(path("out.ply"), pcl::PointCloud<pcl::PointXYZ>(), "empty");
  EXPECT_EQ(fs::file_size(path("out.ply")), before);
  EXPECT_EQ(loadPoints(path("out.ply"))->size(), 2u);
  EXPECT_EQ(listing(), (std::vector<std::string>{"out.pcd", "out.ply"}));
}

TEST_F(PointIo, PcdPaddingIsWrittenAsZeros)
{
  // PointNormal has padding after xyz and after the normal; whatever memory the points were built in, two clouds
  // with the same values give the same file.
  pcl::PointCloud<pcl::PointNormal> cloud;
  for (int i = 0; i < 5; ++i) {
    pcl::PointNormal p;
    p.x = p.y = p.z = static_cast<float>(i);
    p.normal_x = 1.0f;
    p.normal_y = p.normal_z = 0.0f;
    p.curvature = 0.5f;
    cloud.push_back(p);
  }
  pcl::PCLPointCloud2 zeroed, garbage;
  pcl::toPCLPointCloud2(cloud, zeroed);
  garbage = zeroed;
  // The padding is what no field covers (x y z at 0-11, the normal at 16-27, curvature at 32).
  std::vector<char> covered(zeroed.point_step, 0);
  for (const auto& field : zeroed.fields) std::fill_n(covered.begin() + field.offset, 4 * field.count, 1);
  std::size_t padding_bytes = 0;
  for (std::size_t at = 0; at < covered.size(); ++at)
    if (!covered[at]) {
      for (std::size_t row = 0; row < cloud.size(); ++row) {
        zeroed.data[row * zeroed.point_step + at] = 0;
        garbage.data[row * zeroed.point_step + at] = 0xAB;
      }
      ++padding_bytes;
    }
  ASSERT_GE(padding_bytes, 8u);
  savePoints(path("zeroed.pcd"), zeroed);
  savePoints(path("garbage.pcd"), garbage);
  auto bytes = [](const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  EXPECT_EQ(bytes(path("zeroed.pcd")), bytes(path("garbage.pcd")));
}

TEST_F(PointIo, SaveRejectsInconsistentBlob)
{
  pcl::PCLPointCloud2 blob;
  pcl::toPCLPointCloud2(smallCloud(), blob);
  blob.data.resize(blob.data.size() / 2);
  EXPECT_THROW(savePoints(path("bad.pcd"), blob), IoError);
  EXPECT_TRUE(listing().empty());
}

TEST_F(PointIo, CheckWritable)
{
  EXPECT_NO_THROW(checkWritable(path("a.ply"), {"pcd", "ply"}));
  EXPECT_NO_THROW(checkWritable(path("a.PLY"), {".pcd", ".ply"}));
  EXPECT_TRUE(listing().empty());  // nothing created

  EXPECT_THROW(checkWritable(path("a.xyz"), {"pcd", "ply"}), IoError);
  EXPECT_THROW(checkWritable(path("missing/a.ply"), {"ply"}), IoError);
  fs::create_directory(path("d.ply"));
  EXPECT_THROW(checkWritable(path("d.ply"), {"ply"}), IoError);
  EXPECT_THROW(checkWritable(path("d.ply/x/y.ply"), {"ply"}), IoError);
  write("file", "x");
  EXPECT_THROW(checkWritable(path("file/a.ply"), {"ply"}), IoError);  // parent is not a directory
  try {
    checkWritable(path("a.las"), {"pcd", "ply"});
    ADD_FAILURE();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find(".pcd or .ply"), std::string::npos) << e.what();
  }
}

// ------------------------------------------------------------------------------------------------ meshes

void expectMeshError(const std::string& file, const std::string& reason = "")
{
  try {
    loadMesh(file);
    ADD_FAILURE() << "no IoError for " << file;
  } catch (const IoError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'" + file + "'"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_NE(m.find(reason), std::string::npos) << "expected '" << reason << "' in: " << m;
  }
}

// An octahedron with awkward coordinates, and one vertex no triangle uses.
TriangleMesh octahedron()
{
  TriangleMesh m;
  m.vertices = {{1.5f, 0, 0}, {-1.25f, 0, 0}, {0, 2e-7f, 0}, {0, -3.1f, 0}, {0, 0, 1e6f + 0.125f}, {0.1f, 0.2f, -0.3f}, {7, 7, 7}};
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  return m;
}

std::vector<std::array<Eigen::Vector3f, 3>> corners(const TriangleMesh& m)
{
  std::vector<std::array<Eigen::Vector3f, 3>> c;
  for (const auto& t : m.triangles) c.push_back({m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]});
  return c;
}

TEST_F(PointIo, MeshRoundTripThroughSaveMeshInAllFormats)
{
  const TriangleMesh m = octahedron();
  const std::vector<Eigen::Vector3f> normals(m.vertices.size(), Eigen::Vector3f(0, 0, 1));
  for (const std::string ext : {".ply", ".obj", ".vtk", ".stl"}) {
    const std::string file = path("mesh" + ext);
    saveMesh(file, m.vertices, normals, m.triangles);
    EXPECT_TRUE(hasFaces(file)) << ext;
    const TriangleMesh back = loadMesh(file);
    if (ext == ".stl") {  // one record per triangle: the unused vertex is gone, shared corners merged
      EXPECT_EQ(back.vertices.size(), 6u);
      EXPECT_EQ(corners(back), corners(m));
    } else {
      EXPECT_EQ(back.vertices, m.vertices) << ext;
      EXPECT_EQ(back.triangles, m.triangles) << ext;
    }
  }
}

TEST_F(PointIo, ObjWithQuadsSlashesNegativeIndicesAndOtherStatements)
{
  const TriangleMesh m = loadMesh(write("quad.obj",
                                        "# a quad and two triangles\nmtllib x.mtl\no thing\n"
                                        "v 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0 0.5 0.5 0.5\nvt 0 0\nvn 0 0 1\n"
                                        "g group\nusemtl m\ns off\n"
                                        "f 1/1/1 2/1/1 3/1/1 4/1/1\n"
                                        "v 0 0 1\n"
                                        "f -1 -5/1 -4  # relative\n"
                                        "f 1//1 2//1 5//1\n"
                                        "l 1 2\n"));
  ASSERT_EQ(m.vertices.size(), 5u);
  EXPECT_EQ(m.vertices[4], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(m.triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 2, 3}, {4, 0, 1}, {0, 1, 4}}));
}

TEST_F(PointIo, AsciiPlyWithExtraPropertiesQuadsAndMoreElements)
{
  const TriangleMesh m = loadMesh(write("mesh.ply",
                                        "ply\nformat ascii 1.0\ncomment hand made\nelement vertex 4\n"
                                        "property float x\nproperty float y\nproperty float z\nproperty uchar red\n"
                                        "property list uchar float extra\n"
                                        "element face 2\nproperty uchar flags\nproperty list uchar int vertex_index\n"
                                        "property float quality\nelement edge 1\nproperty int vertex1\n"
                                        "property int vertex2\nend_header\n"
                                        "0 0 0 255 2 0.5 0.5\n1 0 0 0 0\n1 1 0 7 1 3\n0 1 0 1 0\n"
                                        "9 4 0 1 2 3 0.5\n0 3 2 1 0 1.0\n0 1\n"));
  ASSERT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.vertices[2], Eigen::Vector3f(1, 1, 0));
  EXPECT_EQ(m.triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 2, 3}, {2, 1, 0}}));

  // Stanford scans have no face element: a cloud, not a mesh.
  EXPECT_FALSE(hasFaces(write("cloud.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                           "property float y\nproperty float z\nelement face 0\n"
                                           "property list uchar int vertex_indices\nend_header\n1 2 3\n")));
}

TEST_F(PointIo, BinaryBigEndianPlyWithFacesBeforeVertices)
{
  std::string ply = "ply\nformat binary_big_endian 1.0\nelement face 1\nproperty list uchar uint vertex_indices\n"
                    "property short id\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
                    "end_header\n";
  ply += bigEndian<std::uint8_t>(3) + bigEndian<std::uint32_t>(2) + bigEndian<std::uint32_t>(0) +
         bigEndian<std::uint32_t>(1) + bigEndian<std::int16_t>(-4);
  for (const double v : {0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.5, 0.0}) ply += bigEndian(v);
  const TriangleMesh m = loadMesh(write("be.ply", ply));
  EXPECT_EQ(m.vertices, (std::vector<Eigen::Vector3f>{{0, 0, 0}, {1, 0, 0}, {0, 2.5f, 0}}));
  EXPECT_EQ(m.triangles, (std::vector<std::array<int, 3>>{{2, 0, 1}}));
}

TEST_F(PointIo, OffStlAndVtkByHand)
{
  const std::string off = write("mesh.off", "OFF\n# comment\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
                                            "3 0 1 2\n4 0 1 2 3 255 0 0\n");
  EXPECT_TRUE(hasFaces(off));
  EXPECT_EQ(loadMesh(off).triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 1, 2}, {0, 2, 3}}));
  EXPECT_FALSE(hasFaces(write("points.off", "OFF\n1 0 0\n1 2 3\n")));

  const TriangleMesh stl = loadMesh(write("two.stl",
                                          "solid two\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n"
                                          "   vertex 1 0 0\n   vertex 1 1 0\n  endloop\n endfacet\n"
                                          " facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 1 0\n"
                                          "   vertex -0 1 0\n  endloop\n endfacet\nendsolid two\n"));
  EXPECT_EQ(stl.vertices.size(), 4u);
  EXPECT_EQ(stl.triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 2, 3}}));

  // VTK 5.x layout, a triangle strip, and attributes that are not read.
  const TriangleMesh vtk = loadMesh(write("new.vtk",
                                          "# vtk DataFile Version 5.1\nvtk output\nASCII\nDATASET POLYDATA\n"
                                          "POINTS 4 float\n0 0 0 1 0 0\n1 1 0 0 1 0\n"
                                          "POLYGONS 2 3\nOFFSETS vtktypeint64\n0 3\nCONNECTIVITY vtktypeint64\n0 1 2\n"
                                          "TRIANGLE_STRIPS 2 4\nOFFSETS vtktypeint64\n0 4\nCONNECTIVITY vtktypeint64\n"
                                          "0 1 3 2\nPOINT_DATA 4\nSCALARS s float\n"
                                          "LOOKUP_TABLE default\n1 2 3 4\n"));
  EXPECT_EQ(vtk.triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 1, 3}, {3, 1, 2}}));
}

TEST_F(PointIo, EveryBadMeshThrowsIoErrorNamingTheFile)
{
  expectMeshError(path("missing.obj"), "no such file");
  fs::create_directory(path("dir.stl"));
  expectMeshError(path("dir.stl"), "directory");
  expectMeshError(write("mesh.xyz", "1 2 3\n"), "unknown extension '.xyz'");
  std::mt19937 gen(7);
  std::string garbage(4096, '\0');
  for (char& ch : garbage) ch = static_cast<char>(gen());
  for (const std::string ext : {".ply", ".obj", ".off", ".stl", ".vtk"}) {
    expectMeshError(write("empty" + ext, ""), "empty");
    expectMeshError(write("garbage" + ext, garbage));
    expectMeshError(write("text" + ext, "hello, this is\njust text\n"));
  }

  // Truncated data.
  const std::string ply_header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                                 "property float y\nproperty float z\nelement face 2\n"
                                 "property list uchar int vertex_indices\nend_header\n";
  std::string ply = ply_header;
  for (int i = 0; i < 9; ++i) ply += littleEndian(static_cast<float>(i % 2));
  ply += littleEndian<std::uint8_t>(3) + littleEndian(0) + littleEndian(1) + littleEndian(2);
  expectMeshError(write("short.ply", ply + littleEndian<std::uint8_t>(3) + littleEndian(0)), "truncated");
  expectMeshError(write("short.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), "truncated");
  expectMeshError(write("short_face.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n"), "line 6");
  std::string stl(80, ' ');
  stl += littleEndian<std::uint32_t>(2) + std::string(50, '\0');
  expectMeshError(write("short.stl", stl), "truncated");
  expectMeshError(write("short_ascii.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"), "truncated");
  const std::string vtk_header = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\n";
  expectMeshError(write("short.vtk", vtk_header + "POINTS 3 float\n0 0 0 1 0 0 1\n"), "truncated");
  expectMeshError(write("short_poly.vtk", vtk_header + "POINTS 3 float\n0 0 0 1 0 0 1 1 0\nPOLYGONS 1 4\n3 0 1\n"),
                  "truncated");

  // Indices out of range.
  expectMeshError(write("range.ply", ply + littleEndian<std::uint8_t>(3) + littleEndian(0) + littleEndian(1) +
                                         littleEndian(3)),
                  "vertex 3");
  expectMeshError(write("negative.ply", ply + littleEndian<std::uint8_t>(3) + littleEndian(0) + littleEndian(1) +
                                            littleEndian(-1)),
                  "out of range");
  expectMeshError(write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"), "vertex 3");
  expectMeshError(write("negative.obj", "v 0 0 0\nv 1 0 0\nf 1 2 -3\n"), "line 3");
  expectMeshError(write("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), "line 4");
  expectMeshError(write("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n"), "vertex 5");
  expectMeshError(write("range.vtk", vtk_header + "POINTS 3 float\n0 0 0 1 0 0 1 1 0\nPOLYGONS 1 4\n3 0 1 9\n"),
                  "vertex 9");

  // Huge declared counts that the file cannot hold: an error, quickly and without a huge allocation.
  std::string huge_ply = ply_header;
  huge_ply.replace(huge_ply.find("face 2"), 6, "face 999999999999");
  expectMeshError(write("huge.ply", huge_ply + std::string(36, '\0') + littleEndian<std::uint8_t>(3)), "truncated");
  expectMeshError(write("huge.off", "OFF\n3 999999999999 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), "truncated");
  expectMeshError(write("huge_vertices.off", "OFF\n999999999999 1 0\n0 0 0\n"), "truncated");
  std::string huge_stl(80, ' ');
  huge_stl += littleEndian<std::uint32_t>(0xffffffffu) + std::string(100, '\0');
  expectMeshError(write("huge.stl", huge_stl), "truncated");
  expectMeshError(write("huge.vtk", vtk_header + "POINTS 999999999999 float\n0 0 0\n"), "truncated");
  expectMeshError(write("huge_poly.vtk", vtk_header + "POINTS 3 float\n0 0 0 1 0 0 1 1 0\nPOLYGONS 999999999999 "
                                                      "999999999999\n3 0 1 2\n"),
                  "truncated");
  expectMeshError(write("huge_cell.vtk", vtk_header + "POINTS 3 float\n0 0 0 1 0 0 1 1 0\nPOLYGONS 1 999999999999\n"
                                                      "999999999998 0 1 2\n"),
                  "truncated");

  // No triangle.
  savePoints(path("cloud.ply"), smallCloud());
  expectMeshError(path("cloud.ply"), "no triangle");
  expectMeshError(write("points.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n"), "no triangle");
  expectMeshError(write("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\n"), "no triangle");
  expectMeshError(write("line.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n"), "no triangle");
  expectMeshError(write("empty.stl.stl", std::string(80, ' ') + littleEndian<std::uint32_t>(0)), "no triangle");
  expectMeshError(write("points.vtk", vtk_header + "POINTS 3 float\n0 0 0 1 0 0 1 1 0\n"), "no triangle");

  // Other malformed content.
  expectMeshError(write("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), "not finite");
  expectMeshError(write("badv.obj", "v 0 0\n"), "line 1");
  expectMeshError(write("binary.vtk", "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET POLYDATA\n"), "binary");
  expectMeshError(write("grid.vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n"), "POLYDATA");
  expectMeshError(write("noidx.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                     "property float z\nelement face 1\nproperty list uchar int corners\nend_header\n"
                                     "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
                  "vertex_indices");
  expectMeshError(write("badface.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                       "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                       "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n"),
                  "line 13");
}

// ------------------------------------------------------------------------------------------------ issue 13

// Row 2: a .conf that lists itself, two that list each other (also through a link), and a runaway nest: a
// one-line error, not a stack overflow.
TEST_F(PointIo, ConfCyclesAndDeepNestsAreErrors)
{
  write("scan.xyz", "0 0 0\n1 0 0\n0 1 0\n");
  const std::string self = write("self.conf", "bmesh scan.xyz 0 0 0 0 0 0 1\nbmesh self.conf 0 0 0 0 0 0 1\n");
  expectLoadError(self, "cycle");
  const std::string a = write("a.conf", "bmesh b.conf 0 0 0 0 0 0 1\n");
  write("b.conf", "bmesh scan.xyz 0 0 0 0 0 0 1\nbmesh a.conf 1 0 0 0 0 0 1\n");
  expectLoadError(a, "cycle");
  fs::create_symlink(path("c.conf"), path("link.conf"));
  const std::string c = write("c.conf", "bmesh link.conf 0 0 0 0 0 0 1\n");
  expectLoadError(c, "cycle");

  for (int i = 0; i < 12; ++i)
    write("nest" + std::to_string(i) + ".conf", "bmesh nest" + std::to_string(i + 1) + ".conf 0 0 0 0 0 0 1\n");
  write("nest12.conf", "bmesh scan.xyz 0 0 0 0 0 0 1\n");
  expectLoadError(path("nest0.conf"), "deep");
  EXPECT_EQ(loadPoints(path("nest5.conf"))->size(), 3u);  // seven levels are fine

  // A .conf listed twice, side by side, is no cycle.
  write("twice.conf", "bmesh nest12.conf 0 0 0 0 0 0 1\nbmesh nest12.conf 5 0 0 0 0 0 1\n");
  EXPECT_EQ(loadPoints(path("twice.conf"))->size(), 6u);
  UnitFrame frame;
  EXPECT_THROW(loadPoints({self}, frame), IoError);
  EXPECT_THROW(checkNotAnInput(path("out.ply"), {a}), IoError);  // listing the inputs meets the cycle too
}

// Row 5: a scan moved beyond float's range by its .conf line gives no points, never non-finite ones.
TEST_F(PointIo, ConfMovesInDoubleAndDropsWhatLeavesTheRange)
{
  write("near.xyz", "0 0 0\n1 0 0\n0 1 0\n");
  write("far.xyz", "0 0 0\n2 0 0\n");
  const std::string conf = write("scans.conf", "bmesh near.xyz 0.5 0 0 0 0 0 1\nbmesh far.xyz 1e39 0 0 0 0 0 1\n");
  const auto c = loadPoints(conf);
  ASSERT_EQ(c->size(), 3u);
  for (const auto& p : *c) EXPECT_TRUE(p.getVector3fMap().allFinite());
  EXPECT_EQ((*c)[1].getVector3fMap(), Eigen::Vector3f(1.5f, 0, 0));
  expectLoadError(write("gone.conf", "bmesh far.xyz 1e39 0 0 0 0 0 1\n"), "no finite points");
  expectLoadError(write("zero.conf", "bmesh near.xyz 0 0 0 0 0 0 0\n"), "rotation");

  // In double the far scan is kept; the unit frame holds all five points, finite.
  UnitFrame frame;
  const auto unit = loadPoints({conf}, frame);
  ASSERT_EQ(unit->size(), 5u);
  for (const auto& p : *unit) EXPECT_TRUE(p.getVector3fMap().allFinite());
  EXPECT_NEAR(frame.fromUnit((*unit)[4].getVector3fMap()).x() / 1e39, 1.0, 1e-6);

  // The translation applies in double: a scan at 5e6 keeps its millimetres.
  write("mm.xyz", "0.001 0 0\n0.002 0 0\n0.003 0.001 0\n");
  const auto geo = loadPoints({write("geo.conf", "bmesh mm.xyz 5000000 0 0 0 0 0 1\n")}, frame);
  ASSERT_EQ(geo->size(), 3u);
  EXPECT_NEAR(frame.fromUnit((*geo)[0].getVector3fMap()).x() - 5e6, 0.001, 1e-9);
  EXPECT_NEAR(frame.fromUnit((*geo)[2].getVector3fMap()).x() - 5e6, 0.003, 1e-9);
}

// Row 6: an output the directory refuses (as root, access () passes on /proc, creating a file fails) is an error
// before any work; a valid target is proven by a temporary file that is gone afterwards.
TEST_F(PointIo, CheckWritableCreatesAndRemovesTheTemporaryFile)
{
  EXPECT_NO_THROW(checkWritable(path("a.ply"), {"ply"}));
  EXPECT_TRUE(listing().empty());
  EXPECT_THROW(checkWritable(path(std::string(300, 'n') + ".ply"), {"ply"}), IoError);
  const std::string long_name = path(std::string(250, 'n') + ".ply");  // fits, though its temporary's would not
  EXPECT_NO_THROW(checkWritable(long_name, {"ply"}));
  savePoints(long_name, smallCloud());
  EXPECT_EQ(loadPoints(long_name)->size(), 4u);
  if (::geteuid() != 0) GTEST_SKIP() << "the /proc case needs root (access () is exact for other users)";
  ASSERT_EQ(::access("/proc", W_OK), 0) << "root passes access () on /proc";
  EXPECT_THROW(checkWritable("/proc/out.ply", {"ply"}), IoError);
}

// Row 7: an output that is an input, also through links or as a scan a .conf lists.
TEST_F(PointIo, OutputThatIsAnInputIsRefused)
{
  const std::string in = write("in.xyz", "0 0 0\n1 0 0\n0 1 0\n");
  write("scans.conf", "bmesh in.xyz 0 0 0 0 0 0 1\n");
  fs::create_symlink(in, path("link.xyz"));
  fs::create_hard_link(in, path("hard.xyz"));
  EXPECT_NO_THROW(checkNotAnInput(path("out.xyz"), {in}));
  for (const std::string out : {in, path("link.xyz"), path("hard.xyz"), path("./in.xyz")})
    EXPECT_THROW(checkNotAnInput(out, {in}), IoError) << out;
  EXPECT_THROW(checkNotAnInput(in, {path("other.xyz"), path("scans.conf")}), IoError);
  try {
    checkNotAnInput(path("link.xyz"), {path("scans.conf")});
    ADD_FAILURE();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("scans.conf"), std::string::npos) << e.what();
  }
}

// Row 8: one truncation rule: a PLY or OFF whose faces end early is truncated for loadPoints as for loadMesh.
TEST_F(PointIo, TruncatedFacesAreAnErrorToBothReaders)
{
  const std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                             "property float y\nproperty float z\nelement face 2\n"
                             "property list uchar int vertex_indices\nend_header\n";
  std::string ply = header;
  for (int i = 0; i < 9; ++i) ply += littleEndian(static_cast<float>(i % 4));
  ply += littleEndian<std::uint8_t>(3) + littleEndian(0) + littleEndian(1) + littleEndian(2);
  const std::string complete = write("complete.ply", ply + ply.substr(ply.size() - 13));
  EXPECT_EQ(loadPoints(complete)->size(), 3u);
  EXPECT_EQ(loadMesh(complete).triangles.size(), 2u);
  const std::string cut = write("cut.ply", ply + littleEndian<std::uint8_t>(3) + littleEndian(0));
  expectLoadError(cut, "truncated");
  expectMeshError(cut, "truncated");
  const std::string ascii = write("cut_ascii.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                                   "property float y\nproperty float z\nelement face 2\n"
                                                   "property list uchar int vertex_indices\nend_header\n"
                                                   "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expectLoadError(ascii, "truncated");
  expectMeshError(ascii, "truncated");
  const std::string grid = write("cut_grid.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                                                 "property float y\nproperty float z\nelement range_grid 4\n"
                                                 "property list uchar int vertex_indices\nend_header\n"
                                                 "0 0 0\n1 0 0\n1 0\n0\n");
  expectLoadError(grid, "truncated");
  const std::string off = write("cut.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expectLoadError(off, "truncated");
  expectMeshError(off, "truncated");
  const std::string bad_face = write("bad_face.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 x 2\n");
  expectLoadError(bad_face, "line 6");
  expectMeshError(bad_face, "line 6");
}

// Rows 11 and 3: coordinates are read in double and moved to the unit frame before the cast, and written back
// in double where float would lose them (PLY double properties, 17 digits in OBJ and VTK).
// A coordinate at 1e300 beside a spread of 1e-300 on another axis: the frame's centre stays finite (the fuzzer
// found an infinite one, from rounding the centre to a grid of the spread's size).
TEST_F(PointIo, HugeOffsetBesideATinySpreadGivesAFiniteFrame)
{
  UnitFrame frame;
  const auto unit = loadPoints({write("tiny.xyz", "0 1e300 0\n1e-300 1e300 0\n0 1e300 1e-300\n")}, frame);
  ASSERT_EQ(unit->size(), 3u);
  EXPECT_TRUE(std::isfinite(frame.scale) && frame.scale > 0.0);
  EXPECT_TRUE(frame.centre.allFinite());
  for (const auto& p : *unit) EXPECT_LE(p.getVector3fMap().cwiseAbs().maxCoeff(), 2.0f);
}

TEST_F(PointIo, FarFromTheOriginCoordinatesKeepTheirDetail)
{
  const Eigen::Vector3d offset(500000.0, 5000000.0, 100.0);
  std::string text;
  const std::vector<Eigen::Vector3d> local = {{0.0, 0.0, 0.0}, {0.001, 0.0, 0.0}, {0.0, 0.002, 0.0}, {0.25, 0.5, 1.0}};
  for (const auto& p : local) {
    char line[128];
    std::snprintf(line, sizeof line, "%.17g %.17g %.17g\n", p.x() + offset.x(), p.y() + offset.y(), p.z() + offset.z());
    text += line;
  }
  UnitFrame frame;
  const auto unit = loadPoints({write("geo.xyz", text)}, frame);
  ASSERT_EQ(unit->size(), 4u);
  EXPECT_FALSE(frame.floatKeepsDetail());
  for (std::size_t i = 0; i < local.size(); ++i) {
    EXPECT_LE((*unit)[i].getVector3fMap().cwiseAbs().maxCoeff(), 1.5f);
    EXPECT_NEAR((frame.fromUnit((*unit)[i].getVector3fMap()) - offset - local[i]).norm(), 0.0, 1e-7) << i;
  }
  // In float (the plain loadPoints) the millimetres are gone: this is what the unit frame is for.
  const auto absolute = loadPoints(path("geo.xyz"));
  EXPECT_EQ((*absolute)[0].x, (*absolute)[1].x);

  // Clouds: PLY and PCD write double x, y, z; read back to the same unit frame.
  for (const std::string ext : {".ply", ".pcd"}) {
    const std::string file = path("geo_cloud" + ext);
    savePoints(file, *unit, frame);
    UnitFrame back_frame;
    const auto back = loadPoints({file}, back_frame);
    ASSERT_EQ(back->size(), 4u) << ext;
    for (std::size_t i = 0; i < local.size(); ++i)
      EXPECT_NEAR((back_frame.fromUnit((*back)[i].getVector3fMap()) - offset - local[i]).norm(), 0.0, 1e-7) << ext;
  }
  std::ifstream ply(path("geo_cloud.ply"));
  const std::string ply_text((std::istreambuf_iterator<char>(ply)), std::istreambuf_iterator<char>());
  EXPECT_NE(ply_text.find("property double x"), std::string::npos);

  // Meshes: in every format that can hold double; STL cannot and is refused before any work.
  const std::vector<std::array<int, 3>> triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 1}, {1, 3, 2}};
  std::vector<Eigen::Vector3f> vertices, normals(4, Eigen::Vector3f(0, 0, 1));
  for (const auto& p : *unit) vertices.push_back(p.getVector3fMap());
  for (const std::string ext : {".ply", ".obj", ".vtk"}) {
    const std::string file = path("geo_mesh" + ext);
    saveMesh(file, vertices, normals, triangles, frame);
    UnitFrame back_frame;
    const TriangleMesh back = loadMesh(file, back_frame);
    ASSERT_EQ(back.vertices.size(), 4u) << ext;
    EXPECT_EQ(back.triangles, triangles) << ext;
    for (std::size_t i = 0; i < local.size(); ++i)
      EXPECT_NEAR((back_frame.fromUnit(back.vertices[i]) - offset - local[i]).norm(), 0.0, 1e-7) << ext << " " << i;
  }
  EXPECT_THROW(checkCoordinates(path("geo.stl"), frame), IoError);
  EXPECT_THROW(saveMesh(path("geo.stl"), vertices, normals, triangles, frame), IoError);
  EXPECT_FALSE(fs::exists(path("geo.stl")));
  EXPECT_NO_THROW(checkCoordinates(path("geo.stl"), UnitFrame()));

  // Near the origin: float files, the values within float's rounding (through the unit frame and back).
  UnitFrame near;
  const auto small = loadPoints({write("small.xyz", "0.1 0.2 0.3\n-1.5 2 1\n3 -4 5\n")}, near);
  EXPECT_TRUE(near.floatKeepsDetail());
  savePoints(path("small.ply"), *small, near);
  std::ifstream small_ply(path("small.ply"));
  const std::string small_text((std::istreambuf_iterator<char>(small_ply)), std::istreambuf_iterator<char>());
  EXPECT_NE(small_text.find("property float x"), std::string::npos);
  const auto small_back = loadPoints(path("small.ply"));
  const Eigen::Vector3f expected[] = {{0.1f, 0.2f, 0.3f}, {-1.5f, 2, 1}, {3, -4, 5}};
  for (int i = 0; i < 3; ++i)
    EXPECT_LE(((*small_back)[i].getVector3fMap() - expected[i]).norm(), 1e-6f) << i;

  // A cloud whose extent overflows double cannot be normalised.
  try {
    loadPoints({write("huge.xyz", "-1.7e308 0 0\n1.7e308 0 0\n")}, frame);
    ADD_FAILURE();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("range of double"), std::string::npos) << e.what();
  }
}

// Several files merge in one unit frame, in order.
TEST_F(PointIo, FilesMergeInOneUnitFrame)
{
  const std::string a = write("a.xyz", "1000000 0 0\n1000000.5 0 0\n");
  const std::string b = write("b.xyz", "1000001 0 0\n");
  UnitFrame frame;
  const auto c = loadPoints({a, b}, frame);
  ASSERT_EQ(c->size(), 3u);
  EXPECT_DOUBLE_EQ(frame.fromUnit((*c)[1].getVector3fMap()).x(), 1000000.5);
  EXPECT_DOUBLE_EQ(frame.fromUnit((*c)[2].getVector3fMap()).x(), 1000001.0);
  EXPECT_THROW(loadPoints({a, path("missing.xyz")}, frame), IoError);
  EXPECT_THROW(loadPoints(std::vector<std::string>{}, frame), IoError);
}

}  // namespace
}  // namespace bayesmesh
