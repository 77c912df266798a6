// Point file reading and writing.
//
// Reading is done by hand for every format: PCL 1.13's readers crash (segfault on a non-PCD file named .pcd),
// hang or exhaust memory on absurd declared counts, and silently invent (0,0,0) points (missing or double-typed
// x/y/z, malformed ASCII lines, PLY obj_info grid larger than the vertex count). We only need x/y/z, and a
// header must be fully checked anyway, so reading the three columns ourselves is the simpler robust option.
// Writing goes to a temp file renamed over the target. PLY uses PCL's writer and then checks the result; binary
// PCD uses PCL's header and our own checked stdio writes (see writePcdBinary).
// Meshes (loadMesh) go through the same PLY and OFF readers: a Receiver takes the vertices and, when it wants
// them, the faces; OBJ, STL and legacy VTK have mesh-only readers next to them.

#include "bayesmesh/point_io.h"
#include "bayesmesh/unit_frame.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string_view>
#include <unordered_map>

#include <Eigen/Geometry>

#include <pcl/console/print.h>
#include <pcl/io/lzf.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

namespace bayesmesh {
namespace {

namespace fs = std::filesystem;

// Thrown by the helpers below without the path; the public functions prefix "cannot read/write '<path>': ".
struct Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] void fail(const std::string& why) { throw Failure(why); }

std::string lower(std::string s)
{
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string extensionOf(const std::string& path) { return fs::path(path).extension().string(); }

// Keeps error messages on one line: first line only, non-printable bytes (binary garbage) replaced.
std::string printable(std::string_view text, std::size_t max_len = 40)
{
  std::string out;
  for (char c : text.substr(0, std::min(text.size(), max_len))) {
    if (c == '\n' || c == '\r') break;
    out += (c >= 32 && c < 127) ? c : '?';
  }
  if (text.size() > max_len && out.size() == max_len) out += "...";
  return out;
}

// PCL prints its own errors to the console; the caller reports ours instead. Restores the level after.
class QuietPcl {
 public:
  QuietPcl() : saved_(pcl::console::getVerbosityLevel()) { pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS); }
  ~QuietPcl() { pcl::console::setVerbosityLevel(saved_); }
  QuietPcl(const QuietPcl&) = delete;
  QuietPcl& operator=(const QuietPcl&) = delete;

 private:
  pcl::console::VERBOSITY_LEVEL saved_;
};

std::string readWholeFile(const std::string& path)
{
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) fail(std::strerror(errno));
  std::string data;
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (!ec) data.reserve(static_cast<std::size_t>(size));
  char buf[1 << 16];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) data.append(buf, n);
  const bool bad = std::ferror(f) != 0;
  std::fclose(f);
  if (bad) fail("read error");
  return data;
}

// The whole of an input file that must be a non-empty regular file.
std::string readInputFile(const std::string& path)
{
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (st.type() == fs::file_type::none) fail(ec.message());
  if (!fs::exists(st)) fail("no such file");
  if (fs::is_directory(st)) fail("is a directory");
  if (!fs::is_regular_file(st)) fail("not a regular file");
  std::string data = readWholeFile(path);
  if (data.empty()) fail("file is empty");
  return data;
}

// ---------------------------------------------------------------------------------------------------------
// Text scanning

bool isBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Parses one number at `p` (leading blanks skipped) that must end at a blank or the end of the line.
// Out-of-range values become NaN: the point is then dropped instead of the file being rejected.
bool parseNumber(const char*& p, const char* end, double& value)
{
  while (p < end && isBlank(*p)) ++p;
  const char* s = p;
  if (s + 1 < end && *s == '+' && (std::isdigit(static_cast<unsigned char>(s[1])) || s[1] == '.')) ++s;  // from_chars rejects '+'
  const auto [q, ec] = std::from_chars(s, end, value);
  if (q == s || (q < end && !isBlank(*q))) return false;
  if (ec == std::errc::result_out_of_range) value = std::numeric_limits<double>::quiet_NaN();
  p = q;
  return true;
}

bool parseCount(std::string_view token, std::uint64_t& n)
{
  const auto [q, ec] = std::from_chars(token.data(), token.data() + token.size(), n);
  return ec == std::errc() && q == token.data() + token.size();
}

std::vector<std::string_view> splitBlanks(std::string_view line)
{
  std::vector<std::string_view> tokens;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && isBlank(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !isBlank(line[i])) ++i;
    if (i > start) tokens.push_back(line.substr(start, i - start));
  }
  return tokens;
}

// Walks a buffer line by line, counting lines (1-based) for error messages.
class LineReader {
 public:
  explicit LineReader(std::string_view text, std::size_t first_line = 1)
      : p_(text.data()), end_(text.data() + text.size()), line_no_(first_line - 1)
  {
  }

  // Next line that is not blank (and not a '#' comment if `skip_comments`), leading blanks removed.
  bool next(std::string_view& line, bool skip_comments = true)
  {
    while (p_ < end_) {
      const auto* nl = static_cast<const char*>(std::memchr(p_, '\n', static_cast<std::size_t>(end_ - p_)));
      const char* line_end = nl ? nl : end_;
      const char* b = p_;
      p_ = nl ? nl + 1 : end_;
      ++line_no_;
      while (b < line_end && isBlank(*b)) ++b;
      if (b == line_end || (skip_comments && *b == '#')) continue;
      line = std::string_view(b, static_cast<std::size_t>(line_end - b));
      return true;
    }
    return false;
  }

  std::size_t lineNumber() const { return line_no_; }
  const char* position() const { return p_; }  // start of the next unread line

 private:
  const char* p_;
  const char* end_;
  std::size_t line_no_;
};

std::string_view stripBom(std::string_view text)
{
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  return text;
}

// ---------------------------------------------------------------------------------------------------------
// Output

// What a reader found: the vertices, and for loadMesh also the faces (polygons of 0-based vertex indices).
class Receiver {
 public:
  virtual ~Receiver() = default;
  virtual void reserve(std::uint64_t n) = 0;
  virtual void add(double x, double y, double z) = 0;
  virtual bool wantsFaces() const { return false; }
  virtual void reserveFaces(std::uint64_t) {}
  virtual void face(const std::vector<std::int64_t>&) {}
};

// The finite points of a file, in double: they are moved (a .conf's alignment, the unit frame) before any
// rounding to float. `seen` counts every point read, finite or not.
struct Points {
  std::vector<double> xyz;  // x y z of each finite point
  std::uint64_t seen = 0;
  std::size_t size() const { return xyz.size() / 3; }
  Eigen::Vector3d point(std::size_t i) const { return {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]}; }
};

class Collector : public Receiver {
 public:
  void reserve(std::uint64_t n) override { points_.xyz.reserve(3 * static_cast<std::size_t>(n)); }

  void add(double x, double y, double z) override
  {
    ++points_.seen;
    if (std::isfinite(x) && std::isfinite(y) && std::isfinite(z)) points_.xyz.insert(points_.xyz.end(), {x, y, z});
  }

  Points finish()
  {
    if (points_.seen == 0) fail("contains no points");
    if (points_.xyz.empty())
      fail("contains no finite points (all " + std::to_string(points_.seen) + " are NaN or infinite)");
    return std::move(points_);
  }

 private:
  Points points_;
};

// Reserving the declared count is only safe when the file is big enough to hold it.
std::uint64_t plausibleCount(std::uint64_t declared, std::size_t bytes_left, std::size_t min_bytes_per_point)
{
  return std::min<std::uint64_t>(declared, bytes_left / std::max<std::size_t>(min_bytes_per_point, 1));
}

// loadMesh's receiver. Every vertex is kept (the faces index them), so a non-finite one is an error. Faces are
// fan-triangulated; faces of fewer than three vertices (points, lines) are skipped. Indices are checked at the
// end, as a PLY file may store its faces before its vertices. Vertices are kept in double until finish.
class MeshCollector : public Receiver {
 public:
  void reserve(std::uint64_t n) override { vertices_.reserve(static_cast<std::size_t>(n)); }
  void add(double x, double y, double z) override
  {
    const Eigen::Vector3d v(x, y, z);
    if (!v.allFinite()) notFinite(vertices_.size());
    vertices_.push_back(v);
  }
  bool wantsFaces() const override { return true; }
  void reserveFaces(std::uint64_t n) override { mesh_.triangles.reserve(static_cast<std::size_t>(n)); }
  void face(const std::vector<std::int64_t>& polygon) override
  {
    ++faces_;
    for (const std::int64_t v : polygon)
      if (v < 0 || v > std::numeric_limits<int>::max())
        fail("face " + std::to_string(faces_ - 1) + " names vertex " + std::to_string(v) + ", which is out of range");
    for (std::size_t k = 2; k < polygon.size(); ++k)
      mesh_.triangles.push_back({static_cast<int>(polygon[0]), static_cast<int>(polygon[k - 1]), static_cast<int>(polygon[k])});
  }
  std::size_t vertexCount() const { return vertices_.size(); }

  // The vertices in `frame` (null: as they are, which fails beyond float's range).
  TriangleMesh finish(UnitFrame* frame)
  {
    if (mesh_.triangles.empty())
      fail(faces_ == 0 ? "contains no triangle (no faces)" : "contains no triangle (every face has fewer than 3 vertices)");
    const auto n = static_cast<int>(std::min<std::size_t>(vertices_.size(), std::numeric_limits<int>::max()));
    for (const auto& t : mesh_.triangles)
      for (const int v : t)
        if (v >= n)
          fail("a face names vertex " + std::to_string(v) + ", but there are only " + std::to_string(n) + " vertices");
    UnitFrame identity;
    if (frame) {
      Bounds bounds;
      for (const auto& v : vertices_) bounds.add(v.x(), v.y(), v.z());
      *frame = bounds.unitFrame();
    }
    const UnitFrame& f = frame ? *frame : identity;
    mesh_.vertices.reserve(vertices_.size());
    for (const auto& v : vertices_) {
      mesh_.vertices.push_back(f.toUnitFloat(v));
      if (!mesh_.vertices.back().allFinite()) notFinite(mesh_.vertices.size() - 1);
    }
    return std::move(mesh_);
  }

 private:
  [[noreturn]] static void notFinite(std::size_t v)
  {
    fail("vertex " + std::to_string(v) + " is not finite (NaN, infinite or beyond float range)");
  }
  std::vector<Eigen::Vector3d> vertices_;
  TriangleMesh mesh_;
  std::uint64_t faces_ = 0;
};

// ---------------------------------------------------------------------------------------------------------
// .xyz / .txt

void readXyz(std::string_view text, Receiver& out)
{
  LineReader lines(stripBom(text));
  std::string_view line;
  while (lines.next(line)) {
    const char* p = line.data();
    const char* end = p + line.size();
    double v[3];
    for (double& c : v)
      if (!parseNumber(p, end, c))
        fail("line " + std::to_string(lines.lineNumber()) + ": expected 3 numbers (x y z), got '" + printable(line) + "'");
    out.add(v[0], v[1], v[2]);
  }
}

// ---------------------------------------------------------------------------------------------------------
// .off (ASCII; vertices only)

// "[ST][C][N]OFF": texture, colour and normal variants all start their vertex lines with x y z.
bool isOffKeyword(std::string_view kw)
{
  if (kw.substr(0, 2) == "ST") kw.remove_prefix(2);
  if (!kw.empty() && kw.front() == 'C') kw.remove_prefix(1);
  if (!kw.empty() && kw.front() == 'N') kw.remove_prefix(1);
  return kw == "OFF";
}

std::vector<std::string_view> withoutComment(std::vector<std::string_view> tokens)
{
  const auto hash = std::find_if(tokens.begin(), tokens.end(), [](std::string_view t) { return t.front() == '#'; });
  tokens.erase(hash, tokens.end());
  return tokens;
}

// Reads the keyword line and returns the count tokens (vertices, faces, edges), which usually have their own line
// but may follow the keyword; `line` is left at the line that held them.
std::vector<std::string_view> readOffCounts(LineReader& lines, std::string_view& line)
{
  if (!lines.next(line)) fail("not an OFF file");
  const auto header = withoutComment(splitBlanks(line));
  if (header.empty() || !isOffKeyword(header[0])) fail("not an OFF file (first line is '" + printable(line) + "')");
  if (header.size() > 1 && header[1] == "BINARY") fail("binary OFF is not supported");

  // The counts usually have their own line, but may follow the keyword.
  std::vector<std::string_view> counts(header.begin() + 1, header.end());
  if (counts.empty()) {
    if (!lines.next(line)) fail("OFF file has no vertex count");
    counts = withoutComment(splitBlanks(line));
  }
  return counts;
}

void readOff(std::string_view text, Receiver& out)
{
  LineReader lines(stripBom(text));
  std::string_view line;
  const std::vector<std::string_view> counts = readOffCounts(lines, line);
  std::uint64_t num_vertices = 0;
  if (counts.empty() || !parseCount(counts[0], num_vertices))
    fail("line " + std::to_string(lines.lineNumber()) + ": expected the vertex and face counts, got '" + printable(line) + "'");

  out.reserve(plausibleCount(num_vertices, text.size(), 6));
  for (std::uint64_t i = 0; i < num_vertices; ++i) {
    if (!lines.next(line))
      fail("file is truncated (expected " + std::to_string(num_vertices) + " vertices, found " + std::to_string(i) + ")");
    const char* p = line.data();
    const char* end = p + line.size();
    double v[3];
    for (double& c : v)
      if (!parseNumber(p, end, c))
        fail("line " + std::to_string(lines.lineNumber()) + ": expected a vertex (x y z), got '" + printable(line) + "'");
    out.add(v[0], v[1], v[2]);
  }
  // Faces: "n i_1 ... i_n", 0-based, optionally followed by a colour. Read for a cloud too, so that loadPoints
  // and loadMesh take the same files (a truncated or malformed face is an error to both).
  std::uint64_t num_faces = 0;
  if (counts.size() < 2) {
    if (out.wantsFaces()) fail("OFF file has no face count");
  } else if (!parseCount(counts[1], num_faces)) {
    fail("line " + std::to_string(lines.lineNumber()) + ": expected the vertex and face counts, got '" + printable(line) + "'");
  }
  out.reserveFaces(plausibleCount(num_faces, static_cast<std::size_t>(text.data() + text.size() - lines.position()), 6));
  std::vector<std::int64_t> polygon;
  for (std::uint64_t i = 0; i < num_faces; ++i) {
    if (!lines.next(line))
      fail("file is truncated (expected " + std::to_string(num_faces) + " faces, found " + std::to_string(i) + ")");
    const auto tokens = withoutComment(splitBlanks(line));
    std::uint64_t n = 0;
    bool ok = !tokens.empty() && parseCount(tokens[0], n) && n < tokens.size();
    polygon.clear();
    for (std::uint64_t k = 1; ok && k <= n; ++k) {
      std::int64_t index = 0;
      const auto [q, ec] = std::from_chars(tokens[k].data(), tokens[k].data() + tokens[k].size(), index);
      ok = ec == std::errc() && q == tokens[k].data() + tokens[k].size();
      polygon.push_back(index);
    }
    if (!ok)
      fail("line " + std::to_string(lines.lineNumber()) + ": expected a face (n i_1 ... i_n), got '" + printable(line) + "'");
    out.face(polygon);
  }
}

// ---------------------------------------------------------------------------------------------------------
// Binary scalars shared by PLY and PCD

enum class Scalar { I8, U8, I16, U16, I32, U32, I64, U64, F32, F64 };

std::size_t sizeOf(Scalar t)
{
  switch (t) {
    case Scalar::I8: case Scalar::U8: return 1;
    case Scalar::I16: case Scalar::U16: return 2;
    case Scalar::I32: case Scalar::U32: case Scalar::F32: return 4;
    default: return 8;
  }
}

bool hostIsLittleEndian()
{
  const std::uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

template <typename T>
double load(const unsigned char* bytes)
{
  T v;
  std::memcpy(&v, bytes, sizeof v);
  return static_cast<double>(v);
}

// Reads one scalar; `swap` when the file's byte order is not the host's.
double readScalar(const unsigned char* p, Scalar t, bool swap)
{
  unsigned char b[8];
  const std::size_t n = sizeOf(t);
  std::memcpy(b, p, n);
  if (swap) std::reverse(b, b + n);
  switch (t) {
    case Scalar::I8: return load<std::int8_t>(b);
    case Scalar::U8: return load<std::uint8_t>(b);
    case Scalar::I16: return load<std::int16_t>(b);
    case Scalar::U16: return load<std::uint16_t>(b);
    case Scalar::I32: return load<std::int32_t>(b);
    case Scalar::U32: return load<std::uint32_t>(b);
    case Scalar::I64: return load<std::int64_t>(b);
    case Scalar::U64: return load<std::uint64_t>(b);
    case Scalar::F32: return load<float>(b);
    default: return load<double>(b);
  }
}

// ---------------------------------------------------------------------------------------------------------
// .ply

bool plyScalar(std::string_view name, Scalar& t)
{
  static const std::pair<std::string_view, Scalar> names[] = {
      {"char", Scalar::I8},    {"int8", Scalar::I8},     {"uchar", Scalar::U8},   {"uint8", Scalar::U8},
      {"short", Scalar::I16},  {"int16", Scalar::I16},   {"ushort", Scalar::U16}, {"uint16", Scalar::U16},
      {"int", Scalar::I32},    {"int32", Scalar::I32},   {"uint", Scalar::U32},   {"uint32", Scalar::U32},
      {"float", Scalar::F32},  {"float32", Scalar::F32}, {"double", Scalar::F64}, {"float64", Scalar::F64}};
  for (const auto& [n, type] : names)
    if (n == name) {
      t = type;
      return true;
    }
  return false;
}

struct PlyProperty {
  std::string name;
  Scalar type = Scalar::F32;        // of the value, or of the list items
  bool is_list = false;
  Scalar count_type = Scalar::U8;   // lists only
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { Ascii, BinaryLittle, BinaryBig };

struct PlyHeader {
  PlyFormat format = PlyFormat::Ascii;
  std::vector<PlyElement> elements;
  std::size_t data_offset = 0;  // first byte after "end_header\n"
  std::size_t lines = 0;        // header lines, to number the data lines
};

PlyHeader parsePlyHeader(std::string_view text)
{
  if (text.substr(0, 3) != "ply" || (text.size() > 3 && text[3] != '\n' && text[3] != '\r')) fail("not a PLY file");
  PlyHeader h;
  LineReader lines(text);
  std::string_view line;
  lines.next(line, false);  // the magic line
  bool has_format = false;
  while (lines.next(line, false)) {
    const auto t = splitBlanks(line);
    const auto bad_line = [&](const std::string& why) {
      fail("bad PLY header, line " + std::to_string(lines.lineNumber()) + ": " + why + " ('" + printable(line) + "')");
    };
    if (t[0] == "comment" || t[0] == "obj_info") continue;
    if (t[0] == "format") {
      if (t.size() < 2) bad_line("missing format");
      if (t[1] == "ascii") h.format = PlyFormat::Ascii;
      else if (t[1] == "binary_little_endian") h.format = PlyFormat::BinaryLittle;
      else if (t[1] == "binary_big_endian") h.format = PlyFormat::BinaryBig;
      else bad_line("unknown format");
      has_format = true;
    } else if (t[0] == "element") {
      PlyElement e;
      if (t.size() != 3 || !parseCount(t[2], e.count)) bad_line("expected 'element NAME COUNT'");
      e.name = std::string(t[1]);
      h.elements.push_back(std::move(e));
    } else if (t[0] == "property") {
      if (h.elements.empty()) bad_line("property before any element");
      PlyProperty p;
      if (t.size() == 5 && t[1] == "list") {
        p.is_list = true;
        if (!plyScalar(t[2], p.count_type) || !plyScalar(t[3], p.type)) bad_line("unknown type");
        p.name = std::string(t[4]);
      } else if (t.size() == 3) {
        if (!plyScalar(t[1], p.type)) bad_line("unknown type");
        p.name = std::string(t[2]);
      } else {
        bad_line("expected 'property TYPE NAME' or 'property list TYPE TYPE NAME'");
      }
      h.elements.back().properties.push_back(std::move(p));
    } else if (t[0] == "end_header") {
      if (!has_format) fail("bad PLY header: no format line");
      h.data_offset = static_cast<std::size_t>(lines.position() - text.data());
      h.lines = lines.lineNumber();
      return h;
    } else {
      bad_line("unknown keyword");
    }
  }
  fail("bad PLY header: no end_header");
}

// For each property of the vertex element: 0/1/2 if it is x/y/z, -1 otherwise.
std::vector<int> plyXyzSlots(const PlyElement& vertex)
{
  std::vector<int> slots(vertex.properties.size(), -1);
  bool found[3] = {false, false, false};
  for (std::size_t k = 0; k < vertex.properties.size(); ++k) {
    const PlyProperty& p = vertex.properties[k];
    const int axis = p.name == "x" ? 0 : p.name == "y" ? 1 : p.name == "z" ? 2 : -1;
    if (axis < 0 || found[axis] || p.is_list) continue;
    slots[k] = axis;
    found[axis] = true;
  }
  if (!found[0] || !found[1] || !found[2]) fail("PLY vertex element has no x, y, z properties");
  return slots;
}

// Where the wanted values sit: x/y/z of the vertex element and, for meshes, the index list of the face element.
struct PlyLayout {
  static constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
  std::size_t vertex = kNone;
  std::vector<int> slots;          // per vertex property: 0/1/2 if it is x/y/z, -1 otherwise
  std::size_t face = kNone;
  std::size_t face_list = kNone;   // the face element's vertex_indices (or vertex_index) property
};

PlyLayout plyLayout(const PlyHeader& h, bool faces)
{
  PlyLayout l;
  const auto find = [&](std::string_view name) {
    for (std::size_t e = 0; e < h.elements.size(); ++e)
      if (h.elements[e].name == name) return e;
    return PlyLayout::kNone;
  };
  l.vertex = find("vertex");
  if (l.vertex == PlyLayout::kNone) fail("PLY file has no vertex element");
  l.slots = plyXyzSlots(h.elements[l.vertex]);
  // The faces are parsed for a cloud too (one rule for both readers); only a mesh requires them.
  l.face = find("face");
  if (l.face != PlyLayout::kNone) {
    const auto& props = h.elements[l.face].properties;
    for (std::size_t k = 0; k < props.size() && l.face_list == PlyLayout::kNone; ++k)
      if (props[k].is_list && (props[k].name == "vertex_indices" || props[k].name == "vertex_index")) l.face_list = k;
  }
  if (faces) {
    if (l.face == PlyLayout::kNone) fail("contains no triangle (PLY file has no face element)");
    if (h.elements[l.face].count == 0) fail("contains no triangle (the face element is empty)");
    if (l.face_list == PlyLayout::kNone) fail("PLY face element has no 'vertex_indices' list");
  }
  if (l.face_list == PlyLayout::kNone) l.face = PlyLayout::kNone;  // walked like any other element
  return l;
}

// A face index read as a number: it must be a whole number (the range is checked by the receiver).
bool plyIndex(double v, std::vector<std::int64_t>& polygon)
{
  if (!(std::abs(v) < 9e18) || v != std::floor(v)) return false;
  polygon.push_back(static_cast<std::int64_t>(v));
  return true;
}

void readPlyAscii(std::string_view text, const PlyHeader& h, const PlyLayout& layout, Receiver& out)
{
  LineReader lines(text.substr(h.data_offset), h.lines + 1);
  std::string_view line;
  std::vector<std::int64_t> polygon;
  for (std::size_t e = 0; e < h.elements.size(); ++e) {
    const PlyElement& el = h.elements[e];
    if (el.properties.empty()) continue;
    const bool is_vertex = e == layout.vertex, is_face = e == layout.face;
    if (is_vertex) out.reserve(plausibleCount(el.count, text.size() - h.data_offset, 6));
    if (is_face) out.reserveFaces(plausibleCount(el.count, text.size() - h.data_offset, 8));
    for (std::uint64_t i = 0; i < el.count; ++i) {
      if (!lines.next(line, false)) {
        if (is_vertex)
          fail("file is truncated (expected " + std::to_string(el.count) + " vertices, found " + std::to_string(i) + ")");
        fail("file is truncated (in element '" + el.name + "')");
      }
      if (!is_vertex && !is_face) continue;  // one item per line: skip it unparsed
      const char* p = line.data();
      const char* end = p + line.size();
      double xyz[3] = {0, 0, 0};
      double v;
      polygon.clear();
      for (std::size_t k = 0; k < el.properties.size(); ++k) {
        const PlyProperty& prop = el.properties[k];
        bool ok = parseNumber(p, end, v);
        if (ok && prop.is_list) {
          const double n = v;
          const bool indices = is_face && k == layout.face_list;
          ok = n >= 0 && n == std::floor(n);
          double item;
          for (double j = 0; ok && j < n; ++j) ok = parseNumber(p, end, item) && (!indices || plyIndex(item, polygon));
        } else if (ok && is_vertex && layout.slots[k] >= 0) {
          xyz[layout.slots[k]] = v;
        }
        if (!ok && is_face)
          fail("line " + std::to_string(lines.lineNumber()) + ": malformed face '" + printable(line) + "'");
        if (!ok)
          fail("line " + std::to_string(lines.lineNumber()) + ": expected " + std::to_string(el.properties.size()) +
               " vertex values, got '" + printable(line) + "'");
      }
      if (is_vertex) out.add(xyz[0], xyz[1], xyz[2]);
      else out.face(polygon);
    }
  }
}

// Walks the binary elements 0..last, giving the vertices (and with a face layout the faces) to `out` when given.
// Returns the offset just past element `last`; fails if the file ends early.
std::size_t walkPlyBinary(std::string_view text, const PlyHeader& h, std::size_t last, const PlyLayout& layout,
                          Receiver* out)
{
  const bool swap = (h.format == PlyFormat::BinaryLittle) != hostIsLittleEndian();
  const auto* begin = reinterpret_cast<const unsigned char*>(text.data());
  const auto* p = begin + h.data_offset;
  const auto* end = begin + text.size();
  std::vector<std::int64_t> polygon;
  for (std::size_t e = 0; e <= last && e < h.elements.size(); ++e) {
    const PlyElement& el = h.elements[e];
    if (el.properties.empty()) continue;  // nothing stored per item (and a huge count must not loop)
    const bool vertices = out && e == layout.vertex, faces = out && e == layout.face;
    std::size_t min_item = 0;
    for (const PlyProperty& prop : el.properties) min_item += sizeOf(prop.is_list ? prop.count_type : prop.type);
    if (vertices) out->reserve(plausibleCount(el.count, static_cast<std::size_t>(end - p), min_item));
    if (faces) out->reserveFaces(plausibleCount(el.count, static_cast<std::size_t>(end - p), min_item));

    for (std::uint64_t i = 0; i < el.count; ++i) {
      const auto truncated = [&] {
        if (e == layout.vertex)
          fail("file is truncated (expected " + std::to_string(el.count) + " vertices, found " + std::to_string(i) + ")");
        fail("file is truncated (in element '" + el.name + "')");
      };
      double xyz[3] = {0, 0, 0};
      polygon.clear();
      for (std::size_t k = 0; k < el.properties.size(); ++k) {
        const PlyProperty& prop = el.properties[k];
        if (prop.is_list) {
          if (static_cast<std::size_t>(end - p) < sizeOf(prop.count_type)) truncated();
          const double n = readScalar(p, prop.count_type, swap);
          p += sizeOf(prop.count_type);
          if (n < 0) fail("negative list length in element '" + el.name + "'");
          if (n > static_cast<double>(end - p) / static_cast<double>(sizeOf(prop.type))) truncated();
          const auto items = static_cast<std::size_t>(n);
          if (faces && k == layout.face_list)
            for (std::size_t j = 0; j < items; ++j)
              if (!plyIndex(readScalar(p + j * sizeOf(prop.type), prop.type, swap), polygon))
                fail("face " + std::to_string(i) + " has an index that is not a whole number");
          p += items * sizeOf(prop.type);
        } else {
          if (static_cast<std::size_t>(end - p) < sizeOf(prop.type)) truncated();
          if (vertices && layout.slots[k] >= 0) xyz[layout.slots[k]] = readScalar(p, prop.type, swap);
          p += sizeOf(prop.type);
        }
      }
      if (vertices) out->add(xyz[0], xyz[1], xyz[2]);
      if (faces) out->face(polygon);
    }
  }
  return static_cast<std::size_t>(p - begin);
}

// The vertex element and the face element go to the receiver; range_grid, camera and other elements are walked
// over. Every element the header declares must be there: a file that ends early is truncated, for loadPoints as
// for loadMesh. Bytes after the last element are ignored.
void readPly(std::string_view text, Receiver& out)
{
  const PlyHeader h = parsePlyHeader(text);
  const PlyLayout layout = plyLayout(h, out.wantsFaces());
  if (h.format == PlyFormat::Ascii)
    readPlyAscii(text, h, layout, out);
  else
    walkPlyBinary(text, h, h.elements.size() - 1, layout, &out);
}

// ---------------------------------------------------------------------------------------------------------
// .pcd

struct PcdField {
  std::string name;
  Scalar type = Scalar::F32;
  std::size_t count = 1;
  std::size_t offset = 0;  // bytes within a point
  std::size_t column = 0;  // first token within an ASCII line
};

enum class PcdData { Ascii, Binary, Compressed };

struct PcdHeader {
  std::vector<PcdField> fields;
  std::uint64_t points = 0;
  std::size_t point_step = 0;
  std::size_t values = 0;  // tokens per ASCII line
  PcdData data = PcdData::Ascii;
  std::size_t data_offset = 0;
  std::size_t lines = 0;
};

bool pcdScalar(char type, std::uint64_t size, Scalar& t)
{
  switch (type) {
    case 'F': t = size == 4 ? Scalar::F32 : Scalar::F64; return size == 4 || size == 8;
    case 'I': case 'U': {
      const bool u = type == 'U';
      switch (size) {
        case 1: t = u ? Scalar::U8 : Scalar::I8; return true;
        case 2: t = u ? Scalar::U16 : Scalar::I16; return true;
        case 4: t = u ? Scalar::U32 : Scalar::I32; return true;
        case 8: t = u ? Scalar::U64 : Scalar::I64; return true;
        default: return false;
      }
    }
    default: return false;
  }
}

PcdHeader parsePcdHeader(std::string_view text)
{
  PcdHeader h;
  std::vector<std::string_view> names, sizes, types, counts;
  bool has_points = false, has_data = false, seen_key = false;
  std::uint64_t width = 0, height = 0;
  bool has_width = false, has_height = false;
  LineReader lines(text);
  std::string_view line;
  while (!has_data && lines.next(line)) {
    const auto t = splitBlanks(line);
    const std::vector<std::string_view> args(t.begin() + 1, t.end());
    const auto bad_line = [&](const std::string& why) {
      if (!seen_key) fail("not a PCD file");
      fail("bad PCD header, line " + std::to_string(lines.lineNumber()) + ": " + why + " ('" + printable(line) + "')");
    };
    const auto number = [&](std::uint64_t& n) {
      if (args.size() != 1 || !parseCount(args[0], n)) bad_line("expected one non-negative integer");
    };
    const std::string_view key = t[0];
    if (key == "VERSION" || key == "VIEWPOINT") { /* not needed */ }
    else if (key == "FIELDS" || key == "COLUMNS") names = args;
    else if (key == "SIZE") sizes = args;
    else if (key == "TYPE") types = args;
    else if (key == "COUNT") counts = args;
    else if (key == "WIDTH") { number(width); has_width = true; }
    else if (key == "HEIGHT") { number(height); has_height = true; }
    else if (key == "POINTS") { number(h.points); has_points = true; }
    else if (key == "DATA") {
      if (args.size() != 1) bad_line("expected 'DATA ascii|binary|binary_compressed'");
      if (args[0] == "ascii") h.data = PcdData::Ascii;
      else if (args[0] == "binary") h.data = PcdData::Binary;
      else if (args[0] == "binary_compressed") h.data = PcdData::Compressed;
      else bad_line("unknown data format");
      has_data = true;
    } else {
      bad_line("unknown keyword");
    }
    seen_key = true;
  }
  if (!seen_key) fail("not a PCD file");
  if (!has_data) fail("bad PCD header: no DATA line");
  if (names.empty() || sizes.size() != names.size() || types.size() != names.size())
    fail("bad PCD header: FIELDS, SIZE and TYPE must be given with the same number of entries");
  if (!counts.empty() && counts.size() != names.size()) fail("bad PCD header: COUNT does not match FIELDS");
  if (!has_points) {
    if (!has_width) fail("bad PCD header: no POINTS");
    h.points = width * (has_height ? height : 1);  // very old files
  } else if (has_width && has_height && width * height != h.points) {
    fail("bad PCD header: WIDTH x HEIGHT is not POINTS");
  }

  for (std::size_t i = 0; i < names.size(); ++i) {
    PcdField f;
    f.name = std::string(names[i]);
    std::uint64_t size = 0, count = 1;
    if (!parseCount(sizes[i], size) || types[i].size() != 1 || !pcdScalar(types[i][0], size, f.type))
      fail("bad PCD header: field '" + f.name + "' has an unsupported SIZE/TYPE");
    if (!counts.empty() && (!parseCount(counts[i], count) || count > (1u << 20)))
      fail("bad PCD header: field '" + f.name + "' has a bad COUNT");
    f.count = static_cast<std::size_t>(count);
    f.offset = h.point_step;
    f.column = h.values;
    h.point_step += static_cast<std::size_t>(size) * f.count;
    h.values += f.count;
    h.fields.push_back(std::move(f));
  }
  h.data_offset = static_cast<std::size_t>(lines.position() - text.data());
  h.lines = lines.lineNumber();
  return h;
}

// x, y, z fields of a PCD header, in that order.
std::vector<const PcdField*> pcdXyz(const PcdHeader& h)
{
  std::vector<const PcdField*> xyz;
  for (const char* name : {"x", "y", "z"}) {
    const auto it = std::find_if(h.fields.begin(), h.fields.end(),
                                 [&](const PcdField& f) { return f.name == name && f.count > 0; });
    if (it == h.fields.end()) {
      std::string list;
      for (const PcdField& f : h.fields) list += (list.empty() ? "" : " ") + f.name;
      fail("PCD file has no x, y, z fields (it has: " + printable(list, 80) + ")");
    }
    xyz.push_back(&*it);
  }
  return xyz;
}

void readPcdAscii(std::string_view body, const PcdHeader& h, const std::vector<const PcdField*>& xyz, Receiver& out)
{
  out.reserve(plausibleCount(h.points, body.size(), 2 * h.values));
  LineReader lines(body, h.lines + 1);
  std::string_view line;
  for (std::uint64_t i = 0; i < h.points; ++i) {
    if (!lines.next(line, false))
      fail("file is truncated (expected " + std::to_string(h.points) + " points, found " + std::to_string(i) + ")");
    const auto tokens = splitBlanks(line);
    double v[3];
    bool ok = tokens.size() == h.values;
    for (int a = 0; ok && a < 3; ++a) {
      const std::string_view tok = tokens[xyz[a]->column];
      const char* p = tok.data();
      ok = parseNumber(p, tok.data() + tok.size(), v[a]);
    }
    if (!ok)
      fail("line " + std::to_string(lines.lineNumber()) + ": expected " + std::to_string(h.values) + " values, got '" +
           printable(line) + "'");
    out.add(v[0], v[1], v[2]);
  }
}

// Points are rows of point_step bytes in native (little-endian in practice) byte order.
void readPcdBinary(std::string_view body, const PcdHeader& h, const std::vector<const PcdField*>& xyz, Receiver& out)
{
  if (h.points > body.size() / h.point_step)
    fail("file is truncated (" + std::to_string(h.points) + " points need " + std::to_string(h.points * h.point_step) +
         " bytes of data, found " + std::to_string(body.size()) + ")");
  const auto* data = reinterpret_cast<const unsigned char*>(body.data());
  out.reserve(h.points);
  for (std::uint64_t i = 0; i < h.points; ++i) {
    const unsigned char* row = data + i * h.point_step;
    out.add(readScalar(row + xyz[0]->offset, xyz[0]->type, false), readScalar(row + xyz[1]->offset, xyz[1]->type, false),
            readScalar(row + xyz[2]->offset, xyz[2]->type, false));
  }
}

// LZF block (u32 compressed size, u32 uncompressed size, data) holding the fields one after the other
// (all x, then all y, ...).
void readPcdCompressed(std::string_view body, const PcdHeader& h, const std::vector<const PcdField*>& xyz,
                       Receiver& out)
{
  if (body.size() < 8) fail("file is truncated (no compressed data)");
  std::uint32_t packed = 0, unpacked = 0;
  std::memcpy(&packed, body.data(), 4);
  std::memcpy(&unpacked, body.data() + 4, 4);
  if (packed > body.size() - 8) fail("file is truncated (compressed data)");
  // LZF expands at most ~88x, so a larger claim is corrupt; this also bounds the allocation.
  if (h.points > std::numeric_limits<std::uint32_t>::max() / h.point_step || unpacked != h.points * h.point_step ||
      unpacked > 100.0 * packed + 1024)
    fail("corrupt compressed data (sizes do not match the header)");
  std::vector<unsigned char> buf(unpacked);
  if (unpacked > 0 && pcl::lzfDecompress(body.data() + 8, packed, buf.data(), unpacked) != unpacked)
    fail("corrupt compressed data");
  out.reserve(h.points);
  for (std::uint64_t i = 0; i < h.points; ++i) {
    double v[3];
    for (int a = 0; a < 3; ++a) {
      const PcdField& f = *xyz[a];
      const std::size_t field_bytes = sizeOf(f.type) * f.count;
      v[a] = readScalar(buf.data() + h.points * f.offset + i * field_bytes, f.type, false);
    }
    out.add(v[0], v[1], v[2]);
  }
}

void readPcd(std::string_view text, Receiver& out)
{
  const PcdHeader h = parsePcdHeader(text);
  const auto xyz = pcdXyz(h);
  const std::string_view body = text.substr(h.data_offset);
  switch (h.data) {
    case PcdData::Ascii: readPcdAscii(body, h, xyz, out); break;
    case PcdData::Binary: readPcdBinary(body, h, xyz, out); break;
    case PcdData::Compressed: readPcdCompressed(body, h, xyz, out); break;
  }
}

// ---------------------------------------------------------------------------------------------------------
// Mesh-only formats (loadMesh)

// A statement keyword of OBJ (v, vt, f, g, usemtl, ...): letters, digits and '_', starting with a letter.
bool isObjKeyword(std::string_view k)
{
  if (k.empty() || !std::isalpha(static_cast<unsigned char>(k[0]))) return false;
  return std::all_of(k.begin(), k.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

// .obj: "v x y z [w | r g b]" and "f a b c ..." with a, a/t, a//n or a/t/n vertex references, 1-based or negative
// (relative to the vertices read so far). Other statements (vt, vn, g, o, s, usemtl, l, ...) are ignored; a line
// that does not start with a statement keyword means the file is not OBJ.
void readObj(std::string_view text, MeshCollector& out)
{
  LineReader lines(stripBom(text));
  std::string_view line;
  std::vector<std::int64_t> polygon;
  while (lines.next(line)) {
    std::size_t k = 0;
    while (k < line.size() && !isBlank(line[k])) ++k;
    const std::string_view keyword = line.substr(0, k);
    const auto bad = [&](const std::string& what) {
      fail("line " + std::to_string(lines.lineNumber()) + ": " + what + ", got '" + printable(line) + "'");
    };
    if (keyword == "v") {
      const char* p = line.data() + k;
      const char* end = line.data() + line.size();
      double v[3];
      for (double& c : v)
        if (!parseNumber(p, end, c)) bad("expected a vertex (v x y z)");
      out.add(v[0], v[1], v[2]);
    } else if (keyword == "f") {
      polygon.clear();
      for (const std::string_view token : withoutComment(splitBlanks(line.substr(k)))) {
        const std::string_view ref = token.substr(0, token.find('/'));
        std::int64_t index = 0;
        const auto [q, ec] = std::from_chars(ref.data(), ref.data() + ref.size(), index);
        if (ec != std::errc() || q != ref.data() + ref.size() || index == 0) bad("expected a face (f v1 v2 v3 ...)");
        const auto count = static_cast<std::int64_t>(out.vertexCount());
        if (index < 0 && -index > count)
          fail("line " + std::to_string(lines.lineNumber()) + ": vertex index " + std::to_string(index) +
               " is out of range (" + std::to_string(count) + " vertices so far)");
        polygon.push_back(index < 0 ? count + index : index - 1);
      }
      out.face(polygon);
    } else if (!isObjKeyword(keyword)) {
      fail("not an OBJ file (line " + std::to_string(lines.lineNumber()) + " is '" + printable(line) + "')");
    }
  }
}

// STL stores every triangle with its own corners; corners at exactly the same position become one vertex.
class StlVertices {
 public:
  explicit StlVertices(MeshCollector& out) : out_(out) {}
  std::int64_t index(float x, float y, float z)
  {
    std::array<std::uint32_t, 3> key{};
    const float v[3] = {x + 0.0f, y + 0.0f, z + 0.0f};  // -0 and +0 are the same position
    std::memcpy(key.data(), v, sizeof v);
    const auto [it, added] = index_.emplace(key, static_cast<std::int64_t>(index_.size()));
    if (added) out_.add(x, y, z);
    return it->second;
  }

 private:
  struct Hash {
    std::size_t operator()(const std::array<std::uint32_t, 3>& k) const
    {
      std::uint64_t h = 1469598103934665603ull;
      for (const std::uint32_t c : k) h = (h ^ c) * 1099511628211ull;
      return static_cast<std::size_t>(h);
    }
  };
  MeshCollector& out_;
  std::unordered_map<std::array<std::uint32_t, 3>, std::int64_t, Hash> index_;
};

void readStlAscii(std::string_view text, MeshCollector& out)
{
  StlVertices vertices(out);
  LineReader lines(stripBom(text));
  std::string_view line;
  std::vector<std::int64_t> polygon;
  bool in_solid = false, in_facet = false;
  while (lines.next(line, false)) {
    const auto t = splitBlanks(line);
    const std::string_view kw = t[0];
    const auto bad = [&](const std::string& what) {
      fail("line " + std::to_string(lines.lineNumber()) + ": " + what + " ('" + printable(line) + "')");
    };
    if (kw == "solid") {
      if (in_solid) bad("'solid' inside a solid");
      in_solid = true;
    } else if (!in_solid) {
      bad("expected 'solid'");
    } else if (kw == "facet") {
      if (in_facet) bad("'facet' inside a facet");
      in_facet = true;
      polygon.clear();
    } else if (kw == "vertex") {
      double v[3];
      bool ok = in_facet && t.size() == 4;
      for (int a = 0; ok && a < 3; ++a) {
        const char* p = t[a + 1].data();
        ok = parseNumber(p, t[a + 1].data() + t[a + 1].size(), v[a]);
      }
      if (!ok) bad("expected 'vertex x y z' inside a facet");
      const float f[3] = {toFloat(v[0]), toFloat(v[1]), toFloat(v[2])};
      if (!(std::isfinite(f[0]) && std::isfinite(f[1]) && std::isfinite(f[2]))) bad("vertex is not finite");
      polygon.push_back(vertices.index(f[0], f[1], f[2]));
    } else if (kw == "outer" || kw == "endloop") {
      if (!in_facet) bad("'" + std::string(kw) + "' outside a facet");
    } else if (kw == "endfacet") {
      if (!in_facet || polygon.size() < 3) bad("a facet needs 3 vertices");
      out.face(polygon);
      in_facet = false;
    } else if (kw == "endsolid") {
      if (in_facet) bad("'endsolid' inside a facet");
      in_solid = false;
    } else {
      bad("unknown STL keyword");
    }
  }
  if (in_facet) fail("file is truncated (inside a facet)");
}

// Binary when the size is exactly 84 + 50 x the triangle count (binary files may start with "solid" too),
// otherwise ASCII if it starts with "solid".
void readStl(std::string_view text, MeshCollector& out)
{
  const auto* bytes = reinterpret_cast<const unsigned char*>(text.data());
  const std::uint64_t count = text.size() >= 84 ? static_cast<std::uint64_t>(readScalar(bytes + 80, Scalar::U32, !hostIsLittleEndian())) : 0;
  const bool binary = text.size() >= 84 && 84 + 50 * count == text.size();
  if (!binary) {
    std::string_view start = stripBom(text);
    while (!start.empty() && (isBlank(start.front()) || start.front() == '\n')) start.remove_prefix(1);
    if (start.substr(0, 5) == "solid") return readStlAscii(text, out);
    if (text.size() < 84) fail("not an STL file (too short for binary STL, and not ASCII STL)");
    if (84 + 50 * count > text.size())
      fail("file is truncated (" + std::to_string(count) + " triangles need " + std::to_string(84 + 50 * count) +
           " bytes, found " + std::to_string(text.size()) + ")");
    fail("not an STL file (the size does not match the triangle count)");
  }
  StlVertices vertices(out);
  out.reserve(count / 2 + 3);
  out.reserveFaces(count);
  std::vector<std::int64_t> triangle(3);
  const bool swap = !hostIsLittleEndian();
  for (std::uint64_t i = 0; i < count; ++i) {
    const unsigned char* record = bytes + 84 + 50 * i + 12;  // after the facet normal
    for (int c = 0; c < 3; ++c) {
      float f[3];
      for (int a = 0; a < 3; ++a) f[a] = static_cast<float>(readScalar(record + 12 * c + 4 * a, Scalar::F32, swap));
      if (!(std::isfinite(f[0]) && std::isfinite(f[1]) && std::isfinite(f[2])))
        fail("triangle " + std::to_string(i) + " has a vertex that is not finite");
      triangle[c] = vertices.index(f[0], f[1], f[2]);
    }
    out.face(triangle);
  }
}

// Whitespace-separated tokens, counting lines for error messages.
class Tokens {
 public:
  Tokens(std::string_view text, std::size_t first_line) : p_(text.data()), end_(text.data() + text.size()), line_(first_line) {}

  bool next(std::string_view& token)
  {
    while (p_ < end_ && (isBlank(*p_) || *p_ == '\n')) {
      if (*p_ == '\n') ++line_;
      ++p_;
    }
    if (p_ == end_) return false;
    const char* s = p_;
    while (p_ < end_ && !isBlank(*p_) && *p_ != '\n') ++p_;
    token = std::string_view(s, static_cast<std::size_t>(p_ - s));
    return true;
  }
  bool peek(std::string_view& token)
  {
    const char* p = p_;
    const std::size_t line = line_;
    const bool found = next(token);
    p_ = p;
    line_ = line;
    return found;
  }
  // Skips the rest of this line and the following lines up to and including the next blank one.
  void skipPastBlankLine()
  {
    bool blank = false;
    while (p_ < end_ && !(blank && *p_ == '\n')) {
      if (*p_ == '\n') {
        ++line_;
        blank = true;
      } else if (!isBlank(*p_)) {
        blank = false;
      }
      ++p_;
    }
  }
  std::size_t line() const { return line_; }
  std::size_t bytesLeft() const { return static_cast<std::size_t>(end_ - p_); }

 private:
  const char* p_;
  const char* end_;
  std::size_t line_;
};

// .vtk: legacy ASCII POLYDATA. POINTS, then POLYGONS (and TRIANGLE_STRIPS; VERTICES and LINES are skipped) in the
// classic layout ("k i_1 ... i_k" per cell) or the 5.x one (OFFSETS and CONNECTIVITY arrays). Reading stops at
// POINT_DATA or CELL_DATA: the attributes are not needed.
void readVtk(std::string_view text, MeshCollector& out)
{
  std::size_t pos = 0;
  const auto rawLine = [&] {
    const std::size_t nl = std::min(text.find('\n', pos), text.size());
    std::string_view l = text.substr(pos, nl - pos);
    pos = std::min(nl + 1, text.size());
    while (!l.empty() && isBlank(l.back())) l.remove_suffix(1);
    while (!l.empty() && isBlank(l.front())) l.remove_prefix(1);
    return l;
  };
  const std::string_view magic = rawLine();
  if (lower(std::string(magic.substr(0, 22))) != "# vtk datafile version") fail("not a legacy VTK file");
  rawLine();  // title
  const std::string format = lower(std::string(rawLine()));
  if (format == "binary") fail("binary VTK files are not supported");
  if (format != "ascii") fail("bad VTK header, line 3: expected ASCII or BINARY");

  Tokens tokens(text.substr(pos), 4);
  std::string_view t;
  const auto keyword = [&] { return tokens.next(t) ? lower(std::string(t)) : std::string(); };
  const auto bad = [&](const std::string& what) {
    fail("line " + std::to_string(tokens.line()) + ": " + what + " ('" + printable(t) + "')");
  };
  const auto count = [&](const char* what) {
    std::uint64_t n = 0;
    if (!tokens.next(t)) fail(std::string("file is truncated (") + what + ")");
    if (!parseCount(t, n)) bad(std::string("expected a count for ") + what);
    return n;
  };
  const auto integer = [&](const char* what) {
    std::int64_t v = 0;
    if (!tokens.next(t)) fail(std::string("file is truncated (in ") + what + ")");
    const auto [q, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec != std::errc() || q != t.data() + t.size()) bad(std::string("expected an integer in ") + what);
    return v;
  };

  if (keyword() != "dataset" || !tokens.next(t)) fail("bad VTK header, line 4: expected 'DATASET POLYDATA'");
  if (lower(std::string(t)) != "polydata")
    fail("only POLYDATA legacy VTK files are supported (this one is " + printable(t) + ")");

  std::vector<std::int64_t> cell, offsets;
  for (std::string kw = keyword(); !kw.empty(); kw = keyword()) {
    if (kw == "points") {
      const std::uint64_t n = count("POINTS");
      if (!tokens.next(t)) fail("file is truncated (POINTS)");  // the type: float, double, ...
      out.reserve(plausibleCount(n, tokens.bytesLeft(), 6));
      for (std::uint64_t i = 0; i < n; ++i) {
        double v[3];
        for (double& c : v) {
          if (!tokens.next(t))
            fail("file is truncated (expected " + std::to_string(n) + " points, found " + std::to_string(i) + ")");
          const char* p = t.data();
          if (!parseNumber(p, t.data() + t.size(), c)) bad("expected a coordinate");
        }
        out.add(v[0], v[1], v[2]);
      }
    } else if (kw == "polygons" || kw == "triangle_strips" || kw == "vertices" || kw == "lines") {
      const std::string section = kw;
      const std::uint64_t cells = count(section.c_str()), size = count(section.c_str());
      const auto emit = [&] {
        if (section == "polygons") {
          out.face(cell);
        } else if (section == "triangle_strips") {
          for (std::size_t j = 2; j < cell.size(); ++j)
            out.face(j % 2 == 0 ? std::vector<std::int64_t>{cell[j - 2], cell[j - 1], cell[j]}
                                : std::vector<std::int64_t>{cell[j - 1], cell[j - 2], cell[j]});
        }
      };
      std::string_view next;
      if (tokens.peek(next) && lower(std::string(next)) == "offsets") {  // 5.x: "OFFSETS type" n+1 values, then CONNECTIVITY
        tokens.next(t);
        tokens.next(t);
        offsets.clear();
        for (std::uint64_t i = 0; i < cells; ++i) {
          offsets.push_back(integer("OFFSETS"));
          if (offsets.back() < (i ? offsets[i - 1] : 0) || static_cast<std::uint64_t>(offsets.back()) > size)
            bad("OFFSETS must grow from 0 to the CONNECTIVITY size");
        }
        if (offsets.empty() || offsets.front() != 0 || static_cast<std::uint64_t>(offsets.back()) != size)
          bad("OFFSETS must grow from 0 to the CONNECTIVITY size");
        if (keyword() != "connectivity" || !tokens.next(t)) bad("expected 'CONNECTIVITY type'");
        std::size_t cell_index = 1;
        cell.clear();
        for (std::uint64_t i = 0; i < size; ++i) {
          cell.push_back(integer("CONNECTIVITY"));
          while (cell_index < offsets.size() && static_cast<std::uint64_t>(offsets[cell_index]) == i + 1) {
            emit();
            cell.clear();
            ++cell_index;
          }
        }
      } else {
        std::uint64_t used = 0;
        for (std::uint64_t i = 0; i < cells; ++i) {
          const std::int64_t k = integer(section.c_str());
          if (k < 0 || static_cast<std::uint64_t>(k) >= size - std::min(used, size)) bad("cell size exceeds the declared " + section + " size");
          used += static_cast<std::uint64_t>(k) + 1;
          cell.clear();
          for (std::int64_t j = 0; j < k; ++j) cell.push_back(integer(section.c_str()));
          emit();
        }
        if (used != size) fail(section + ": the cells hold " + std::to_string(used) + " numbers, not the declared " + std::to_string(size));
      }
    } else if (kw == "metadata") {
      tokens.skipPastBlankLine();
    } else if (kw == "point_data" || kw == "cell_data") {
      break;
    } else {
      bad("unknown VTK keyword");
    }
  }
}

// ---------------------------------------------------------------------------------------------------------
// Writing

std::string normalizedExtension(const std::string& e)
{
  std::string n = lower(e);
  if (!n.empty() && n.front() != '.') n.insert(0, ".");
  return n;
}

std::string extensionList(const std::vector<std::string>& allowed)
{
  std::string list;
  for (std::size_t i = 0; i < allowed.size(); ++i)
    list += (i == 0 ? "" : i + 1 == allowed.size() ? " or " : ", ") + normalizedExtension(allowed[i]);
  return list;
}

void checkTarget(const std::string& path, const std::vector<std::string>& allowed)
{
  if (path.empty()) fail("empty path");
  const std::string ext = extensionOf(path);
  const bool known = std::any_of(allowed.begin(), allowed.end(),
                                 [&](const std::string& a) { return !ext.empty() && normalizedExtension(a) == lower(ext); });
  if (!known)
    fail((ext.empty() ? std::string("no file extension") : "unsupported extension '" + ext + "'") + " (expected " +
         extensionList(allowed) + ")");

  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (fs::is_directory(st)) fail("is a directory");
  if (fs::exists(st) && !fs::is_regular_file(st)) fail("not a regular file");  // never rename over a device

  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  const fs::file_status dst = fs::status(dir, ec);
  if (!fs::exists(dst)) fail("directory '" + dir.string() + "' does not exist");
  if (!fs::is_directory(dst)) fail("'" + dir.string() + "' is not a directory");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    fail("directory '" + dir.string() + "' is not writable (" + std::strerror(errno) + ")");
}

// A uniquely named empty file next to the target, removed on destruction unless released.
class TempFile {
 public:
  explicit TempFile(const std::string& target)
  {
    static std::atomic<unsigned> counter{0};
    const fs::path t(target);
    const fs::path dir = t.parent_path().empty() ? fs::path(".") : t.parent_path();
    for (int attempt = 0; attempt < 100; ++attempt) {
      // The target's name shortened: the temporary's must fit where the target's does.
      const fs::path candidate = dir / ("." + t.filename().string().substr(0, 200) + ".tmp" +
                                        std::to_string(::getpid()) + "_" + std::to_string(counter++));
      // O_EXCL reserves the name; mode 0666 & ~umask gives the permissions a normal new file gets.
      const int fd = ::open(candidate.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
      if (fd >= 0) {
        ::close(fd);
        path_ = candidate.string();
        return;
      }
      if (errno != EEXIST) fail("cannot create a temporary file in '" + dir.string() + "': " + std::strerror(errno));
    }
    fail("cannot create a temporary file in '" + dir.string() + "'");
  }
  ~TempFile()
  {
    if (!path_.empty()) {
      std::error_code ec;
      fs::remove(path_, ec);
    }
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;

  const std::string& path() const { return path_; }
  // Renames the finished file over the target; only then is it the target's.
  void moveTo(const std::string& target)
  {
    std::error_code ec;
    fs::rename(path_, target, ec);
    if (ec) fail("cannot rename the temporary file: " + ec.message());
    path_.clear();
  }

 private:
  std::string path_;
};

// PCL's PCDWriter::writeBinary writes through mmap, so a full disk kills the process with SIGBUS (it also pads
// the file with up to a page of zeros). PCL's header plus the raw rows through stdio reports the error instead.
void writePcdBinary(const std::string& file, const pcl::PCLPointCloud2& cloud)
{
  const std::string header =
      pcl::PCDWriter().generateHeaderBinary(cloud, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity()) +
      "DATA binary\n";
  // The bytes of a row no field covers (the point type's padding, written as "_" fields) hold whatever memory the
  // points were built in: zeroed, so that one input gives one file byte for byte.
  std::vector<char> covered(cloud.point_step, 0);
  for (const pcl::PCLPointField& field : cloud.fields)
    if (field.name != "_")
      std::fill_n(covered.begin() + field.offset, static_cast<std::size_t>(pcl::getFieldSize(field.datatype)) * field.count, 1);
  std::vector<std::pair<std::size_t, std::size_t>> padding;  // offset, size in a row
  for (std::size_t at = 0; at < covered.size(); ++at)
    if (!covered[at]) {
      if (padding.empty() || padding.back().first + padding.back().second != at) padding.emplace_back(at, 0);
      ++padding.back().second;
    }
  std::FILE* f = std::fopen(file.c_str(), "wb");
  if (!f) fail(std::string("cannot open the temporary file (") + std::strerror(errno) + ")");
  bool written = std::fwrite(header.data(), 1, header.size(), f) == header.size();
  const std::size_t step = cloud.point_step, rows_per_chunk = 4096;
  std::vector<std::uint8_t> chunk;
  for (std::size_t begin = 0; written && begin < cloud.data.size(); begin += rows_per_chunk * step) {
    const std::size_t size = std::min(rows_per_chunk * step, cloud.data.size() - begin);
    chunk.assign(cloud.data.begin() + static_cast<std::ptrdiff_t>(begin),
                 cloud.data.begin() + static_cast<std::ptrdiff_t>(begin + size));
    for (std::size_t row = 0; row < size; row += step)
      for (const auto& pad : padding) std::memset(&chunk[row + pad.first], 0, pad.second);
    written = std::fwrite(chunk.data(), 1, size, f) == size;
  }
  written = written && std::fflush(f) == 0;
  const int write_errno = errno;
  const bool closed = std::fclose(f) == 0;
  if (!written || !closed) fail(std::string("write failed (") + std::strerror(written ? errno : write_errno) + ")");
}

// PCL's PLYWriter does not check its stream, so a full disk gives a short file and success. Walking every
// element of the written file must end exactly at its end.
void verifyPlyComplete(const std::string& file)
{
  const std::string text = readWholeFile(file);
  try {
    const PlyHeader h = parsePlyHeader(text);
    if (h.format == PlyFormat::Ascii || h.elements.empty() ||
        walkPlyBinary(text, h, h.elements.size() - 1, PlyLayout{}, nullptr) != text.size())
      fail("");
  } catch (const Failure&) {
    fail("write failed: the written file is incomplete (disk full?)");
  }
}

std::string firstLine(const char* what)
{
  const std::string s(what);
  return s.substr(0, s.find('\n'));
}

}  // namespace

namespace {

// A Stanford .conf: "bmesh FILE tx ty tz qx qy qz qw" lines, FILE relative to the .conf's folder. Other lines
// (camera, mesh) are ignored.
struct ConfScan {
  std::size_t line;
  std::string file;  // as written
  std::string path;  // relative to the .conf's folder
  Eigen::Vector3d translation;
  Eigen::Quaterniond rotation;
};

std::vector<ConfScan> parseConf(const std::string& path, const std::string& text)
{
  std::vector<ConfScan> scans;
  std::size_t line_number = 0;
  std::size_t begin = 0;
  while (begin < text.size()) {
    std::size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(begin, end - begin);
    begin = end + 1;
    ++line_number;
    std::istringstream in(line);
    std::string keyword, file;
    if (!(in >> keyword) || keyword != "bmesh") continue;
    double t[3], q[4];
    if (!(in >> file >> t[0] >> t[1] >> t[2] >> q[0] >> q[1] >> q[2] >> q[3]))
      fail("line " + std::to_string(line_number) + ": expected 'bmesh FILE tx ty tz qx qy qz qw'");
    const Eigen::Quaterniond rotation(q[3], q[0], q[1], q[2]);
    if (!(rotation.norm() > 0.0) || !std::isfinite(rotation.norm()))
      fail("line " + std::to_string(line_number) + ": the rotation (qx qy qz qw) is zero or not finite");
    scans.push_back({line_number, file, (fs::path(path).parent_path() / file).string(), {t[0], t[1], t[2]},
                     rotation.normalized()});
  }
  if (scans.empty()) fail("no 'bmesh' line");
  return scans;
}

bool isConf(const std::string& path) { return lower(extensionOf(path)) == ".conf"; }

// The .conf files being read, outermost first: one that lists itself, directly or through others, would recurse
// until the stack overflows.
class ConfChain {
 public:
  static constexpr std::size_t kMaxDepth = 8;  // Stanford's files nest one level

  // Enters `path` (an existing .conf) for the lifetime of the returned guard; fails on a cycle or too deep a nest.
  struct Guard {
    ConfChain& chain;
    ~Guard() { chain.open_.pop_back(); }
  };
  Guard enter(const std::string& path, const std::string& listed_as, std::size_t line)
  {
    std::error_code ec;
    fs::path id = fs::canonical(path, ec);  // through links: a link to the .conf is the .conf
    if (ec) id = fs::absolute(path);
    const std::string where = open_.empty() ? "" : "line " + std::to_string(line) + ": ";
    if (std::find(open_.begin(), open_.end(), id) != open_.end())
      fail(where + "'" + listed_as + "' is a .conf already being read (the .conf files list each other in a cycle)");
    if (open_.size() >= kMaxDepth)
      fail(where + "'" + listed_as + "' nests .conf files more than " + std::to_string(kMaxDepth) + " deep");
    open_.push_back(id);
    return Guard{*this};
  }

 private:
  std::vector<fs::path> open_;
};

Points readPoints(const std::string& path, ConfChain& chain);

// A scan's failure names the .conf's line and the scan.
Points readScan(const ConfScan& scan, ConfChain& chain)
{
  try {
    return readPoints(scan.path, chain);
  } catch (const Failure& f) {
    fail("line " + std::to_string(scan.line) + ": cannot read '" + scan.path + "': " + f.what());
  }
}

// Each scan is brought into the common frame as p' = R(q)^T p + t, in double (checked on the dragon scans: the
// plain R p + t leaves neighbouring scans 20 mm apart, R^T p + t within 0.5 mm). Points the move takes beyond
// double's range are dropped.
Points readConf(const std::string& path, const std::string& text, ConfChain& chain)
{
  Points merged;
  for (const ConfScan& scan : parseConf(path, text)) {
    Points points;
    if (isConf(scan.path) && fs::is_regular_file(scan.path)) {
      const auto guard = chain.enter(scan.path, scan.file, scan.line);  // a cycle is this .conf's error
      points = readScan(scan, chain);
    } else {
      points = readScan(scan, chain);
    }
    const Eigen::Matrix3d rt = scan.rotation.toRotationMatrix().transpose();
    merged.seen += points.seen;
    merged.xyz.reserve(merged.xyz.size() + points.xyz.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d moved = rt * points.point(i) + scan.translation;
      if (moved.allFinite()) merged.xyz.insert(merged.xyz.end(), {moved.x(), moved.y(), moved.z()});
    }
  }
  if (merged.xyz.empty())
    fail("contains no finite points (all " + std::to_string(merged.seen) + " are moved beyond double's range)");
  return merged;
}

// The finite points of one file in double; a .conf gives its scans, aligned.
Points readPoints(const std::string& path, ConfChain& chain)
{
  const std::string ext = extensionOf(path);
  const std::string e = lower(ext);
  if (e == ".conf") {
    if (!fs::is_regular_file(path)) fail(fs::exists(path) ? "not a regular file" : "no such file");
    const std::string text = readWholeFile(path);
    return readConf(path, text, chain);
  }
  void (*reader)(std::string_view, Receiver&) = e == ".pcd"                   ? readPcd
                                                : e == ".ply"                 ? readPly
                                                : e == ".xyz" || e == ".txt" ? readXyz
                                                : e == ".off"                 ? readOff
                                                                              : nullptr;
  if (!reader)
    fail((ext.empty() ? std::string("no file extension") : "unknown extension '" + ext + "'") +
         " (expected .pcd, .ply, .xyz, .txt, .off or .conf)");
  const std::string data = readInputFile(path);
  Collector out;
  reader(data, out);
  return out.finish();
}

// The points of a top-level file: a .conf enters the chain itself.
Points readTopLevel(const std::string& path)
{
  ConfChain chain;
  if (isConf(path) && fs::is_regular_file(path)) {
    const auto guard = chain.enter(path, path, 0);
    return readPoints(path, chain);
  }
  return readPoints(path, chain);
}

template <typename Body>
auto reading(const std::string& path, Body&& body)
{
  try {
    return body();
  } catch (const Failure& f) {
    throw IoError("cannot read '" + path + "': " + f.what());
  } catch (const std::bad_alloc&) {
    throw IoError("cannot read '" + path + "': out of memory");
  }
}

pcl::PointCloud<pcl::PointXYZ>::Ptr finishCloud(pcl::PointCloud<pcl::PointXYZ>::Ptr cloud)
{
  cloud->width = static_cast<std::uint32_t>(cloud->points.size());
  cloud->height = 1;
  cloud->is_dense = true;
  return cloud;
}

// Every file a load of `path` reads: the file, and for a .conf the files it lists.
void listInputs(const std::string& path, ConfChain& chain, std::vector<std::string>& files)
{
  files.push_back(path);
  if (!isConf(path) || !fs::is_regular_file(path)) return;
  for (const ConfScan& scan : parseConf(path, readWholeFile(path))) {
    if (isConf(scan.path) && fs::is_regular_file(scan.path)) {
      const auto guard = chain.enter(scan.path, scan.file, scan.line);
      listInputs(scan.path, chain, files);
    } else {
      files.push_back(scan.path);
    }
  }
}

}  // namespace

pcl::PointCloud<pcl::PointXYZ>::Ptr loadPoints(const std::string& path)
{
  return reading(path, [&] {
    const Points points = readTopLevel(path);
    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    cloud->points.reserve(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      const pcl::PointXYZ p(toFloat(points.xyz[3 * i]), toFloat(points.xyz[3 * i + 1]), toFloat(points.xyz[3 * i + 2]));
      if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) cloud->points.push_back(p);
    }
    if (cloud->points.empty())
      fail("contains no finite points (all " + std::to_string(points.seen) + " are NaN, infinite or beyond float range)");
    return finishCloud(cloud);
  });
}

pcl::PointCloud<pcl::PointXYZ>::Ptr loadPoints(const std::vector<std::string>& paths, UnitFrame& frame)
{
  if (paths.empty()) throw IoError("no input file");
  Points all;
  for (const std::string& path : paths) {
    Points points = reading(path, [&] { return readTopLevel(path); });
    if (all.xyz.empty())
      all = std::move(points);
    else
      all.xyz.insert(all.xyz.end(), points.xyz.begin(), points.xyz.end());
  }
  Bounds bounds;
  for (std::size_t i = 0; i < all.size(); ++i) bounds.add(all.xyz[3 * i], all.xyz[3 * i + 1], all.xyz[3 * i + 2]);
  try {
    frame = bounds.unitFrame();
  } catch (const std::range_error& e) {
    throw IoError((paths.size() == 1 ? "cannot read '" + paths.front() + "': " : std::string("cannot merge the inputs: ")) +
                  e.what());
  }
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->points.reserve(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) {
    pcl::PointXYZ p;
    p.getVector3fMap() = frame.toUnitFloat(all.point(i));
    cloud->points.push_back(p);
  }
  return finishCloud(cloud);
}

namespace {

TriangleMesh readMesh(const std::string& path, UnitFrame* frame)
{
  return reading(path, [&] {
    const std::string ext = extensionOf(path);
    const std::string e = lower(ext);
    if (e != ".ply" && e != ".obj" && e != ".off" && e != ".stl" && e != ".vtk")
      fail((ext.empty() ? std::string("no file extension") : "unknown extension '" + ext + "'") +
           " (expected .ply, .obj, .off, .stl or .vtk)");
    const std::string data = readInputFile(path);
    MeshCollector out;
    if (e == ".ply") readPly(data, out);
    else if (e == ".off") readOff(data, out);
    else if (e == ".obj") readObj(data, out);
    else if (e == ".stl") readStl(data, out);
    else readVtk(data, out);
    try {
      return out.finish(frame);
    } catch (const std::range_error& r) {
      fail(r.what());
    }
  });
}

}  // namespace

TriangleMesh loadMesh(const std::string& path) { return readMesh(path, nullptr); }

TriangleMesh loadMesh(const std::string& path, UnitFrame& frame) { return readMesh(path, &frame); }

bool hasFaces(const std::string& path)
{
  const std::string e = lower(extensionOf(path));
  if (e == ".obj" || e == ".stl" || e == ".vtk") return true;
  if (e != ".ply" && e != ".off") return false;
  try {
    const std::string data = readInputFile(path);
    if (e == ".ply") {
      const PlyHeader h = parsePlyHeader(data);
      return std::any_of(h.elements.begin(), h.elements.end(),
                         [](const PlyElement& el) { return el.name == "face" && el.count > 0 && !el.properties.empty(); });
    }
    LineReader lines(stripBom(data));
    std::string_view line;
    const auto counts = readOffCounts(lines, line);
    std::uint64_t faces = 0;
    return counts.size() >= 2 && parseCount(counts[1], faces) && faces > 0;
  } catch (const Failure& f) {
    throw IoError("cannot read '" + path + "': " + f.what());
  }
}

void checkNotAnInput(const std::string& output, const std::vector<std::string>& inputs)
{
  for (const std::string& input : inputs) {
    std::vector<std::string> files;
    reading(input, [&] {
      ConfChain chain;
      if (isConf(input) && fs::is_regular_file(input)) {
        const auto guard = chain.enter(input, input, 0);
        listInputs(input, chain, files);
      } else {
        listInputs(input, chain, files);
      }
      return 0;
    });
    for (const std::string& file : files) {
      std::error_code ec;
      if (fs::equivalent(output, file, ec))
        throw IoError("cannot write '" + output + "': it is the input '" + file + "'" +
                      (file == input ? std::string() : " (listed by '" + input + "')"));
    }
  }
}

void checkWritable(const std::string& path, const std::vector<std::string>& allowed_extensions)
{
  try {
    checkTarget(path, allowed_extensions);
    // The directory may still refuse a file (as root, access() passes even on /proc; a read-only mount, a full
    // inode table): the temporary file the write will use is created and removed now, before any work.
    { TempFile probe(path); }
    fs::path dir = fs::path(path).parent_path();
    if (dir.empty()) dir = ".";
    const long name_max = ::pathconf(dir.c_str(), _PC_NAME_MAX);
    if (name_max > 0 && fs::path(path).filename().string().size() > static_cast<std::size_t>(name_max))
      fail("file name longer than " + std::to_string(name_max) + " bytes");
  } catch (const Failure& f) {
    throw IoError("cannot write '" + path + "': " + f.what());
  }
}

void checkCoordinates(const std::string& path, const UnitFrame& frame)
{
  if (lower(extensionOf(path)) == ".stl" && !frame.floatKeepsDetail())
    throw IoError("cannot write '" + path + "': STL holds float coordinates, which lose this mesh's detail so far from "
                  "the origin or at this scale (write .ply, .obj or .vtk)");
}

namespace {

// The blob's indexing must hold before its rows are read or written.
void checkBlob(const pcl::PCLPointCloud2& cloud)
{
  const std::size_t n = static_cast<std::size_t>(cloud.width) * cloud.height;
  if (n == 0) fail("the cloud is empty");
  if (cloud.point_step == 0 || cloud.data.size() != n * cloud.point_step)
    fail("inconsistent cloud (data size is not width x height x point_step)");
  for (const pcl::PCLPointField& f : cloud.fields)
    if (f.offset + static_cast<std::size_t>(pcl::getFieldSize(f.datatype)) * f.count > cloud.point_step)
      fail("inconsistent cloud (field '" + f.name + "' exceeds point_step)");
}

// The blob with x, y, z moved out of `frame`: float where float keeps the detail, else double; the other fields
// as they are, packed after them.
pcl::PCLPointCloud2 outOfFrame(const pcl::PCLPointCloud2& cloud, const UnitFrame& frame)
{
  const pcl::PCLPointField* axes[3] = {nullptr, nullptr, nullptr};
  for (const pcl::PCLPointField& f : cloud.fields)
    for (int a = 0; a < 3; ++a)
      if (f.name == std::string(1, "xyz"[a]) && f.datatype == pcl::PCLPointField::FLOAT32 && f.count == 1) axes[a] = &f;
  if (!axes[0] || !axes[1] || !axes[2]) fail("the cloud has no float x, y, z fields");
  const bool in_double = !frame.floatKeepsDetail();
  const std::uint32_t axis_size = in_double ? 8 : 4;
  pcl::PCLPointCloud2 out;
  out.header = cloud.header;
  out.width = cloud.width;
  out.height = cloud.height;
  out.is_bigendian = cloud.is_bigendian;
  out.is_dense = cloud.is_dense;
  std::vector<const pcl::PCLPointField*> others;
  for (int a = 0; a < 3; ++a) {
    pcl::PCLPointField f = *axes[a];
    f.offset = a * axis_size;
    f.datatype = in_double ? pcl::PCLPointField::FLOAT64 : pcl::PCLPointField::FLOAT32;
    out.fields.push_back(f);
  }
  std::uint32_t step = 3 * axis_size;
  for (const pcl::PCLPointField& f : cloud.fields)
    if (&f != axes[0] && &f != axes[1] && &f != axes[2] && f.name != "_") {
      others.push_back(&f);
      pcl::PCLPointField g = f;
      g.offset = step;
      out.fields.push_back(g);
      step += static_cast<std::uint32_t>(pcl::getFieldSize(f.datatype)) * f.count;
    }
  out.point_step = step;
  out.row_step = step * out.width;
  const std::size_t n = static_cast<std::size_t>(cloud.width) * cloud.height;
  out.data.resize(n * step);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* row = cloud.data.data() + i * cloud.point_step;
    std::uint8_t* to = out.data.data() + i * step;
    Eigen::Vector3f u;
    for (int a = 0; a < 3; ++a) std::memcpy(&u[a], row + axes[a]->offset, sizeof(float));
    const Eigen::Vector3d p = frame.fromUnit(u);
    for (int a = 0; a < 3; ++a) {
      if (in_double) {
        std::memcpy(to + 8 * a, &p[a], sizeof(double));
      } else {
        const float v = toFloat(p[a]);
        std::memcpy(to + 4 * a, &v, sizeof(float));
      }
    }
    for (std::size_t k = 0; k < others.size(); ++k)
      std::memcpy(to + out.fields[3 + k].offset, row + others[k]->offset,
                  static_cast<std::size_t>(pcl::getFieldSize(others[k]->datatype)) * others[k]->count);
  }
  return out;
}

}  // namespace

void savePoints(const std::string& path, const pcl::PCLPointCloud2& cloud, const UnitFrame& frame)
{
  if (frame.isIdentity()) return savePoints(path, cloud);
  pcl::PCLPointCloud2 moved;
  try {
    checkTarget(path, {".pcd", ".ply"});
    checkBlob(cloud);
    moved = outOfFrame(cloud, frame);
  } catch (const Failure& f) {
    throw IoError("cannot write '" + path + "': " + f.what());
  } catch (const std::bad_alloc&) {
    throw IoError("cannot write '" + path + "': out of memory");
  }
  savePoints(path, moved);
}

void savePoints(const std::string& path, const pcl::PCLPointCloud2& cloud)
{
  try {
    checkTarget(path, {".pcd", ".ply"});
    checkBlob(cloud);  // PCL's writers index the data by its numbers: an inconsistent blob would write garbage

    TempFile tmp(path);
    if (lower(extensionOf(path)) == ".pcd") {
      writePcdBinary(tmp.path(), cloud);
    } else {
      int rc;
      {
        QuietPcl quiet;
        rc = pcl::PLYWriter().writeBinary(tmp.path(), cloud);  // camera element kept: all points, NaN ones too
      }
      if (rc != 0) fail("write failed");
      verifyPlyComplete(tmp.path());
    }
    tmp.moveTo(path);
  } catch (const Failure& f) {
    throw IoError("cannot write '" + path + "': " + f.what());
  } catch (const std::exception& e) {  // pcl::IOException, bad_alloc, filesystem errors
    throw IoError("cannot write '" + path + "': " + firstLine(e.what()));
  }
}

namespace {

// Plain stdio writers: each checks every write, so a full disk is an error and not a short file.
class Output {
 public:
  explicit Output(const std::string& file) : f_(std::fopen(file.c_str(), "wb"))
  {
    if (!f_) fail(std::string("cannot open the temporary file: ") + std::strerror(errno));
  }
  ~Output()
  {
    if (f_) std::fclose(f_);
  }
  void text(const std::string& s) { bytes(s.data(), s.size()); }
  void bytes(const void* data, std::size_t size)
  {
    if (size && std::fwrite(data, 1, size, f_) != size) fail("write failed (disk full?)");
  }
  template <typename T> void value(T v) { bytes(&v, sizeof v); }
  void close()
  {
    const bool ok = std::fflush(f_) == 0 && std::fclose(f_) == 0;
    f_ = nullptr;
    if (!ok) fail("write failed (disk full?)");
  }

 private:
  std::FILE* f_;
};

std::string number(float v)
{
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.9g", static_cast<double>(v));
  return buffer;
}

std::string number(double v)
{
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

}  // namespace

void saveMesh(const std::string& path, const std::vector<Eigen::Vector3f>& vertices,
              const std::vector<Eigen::Vector3f>& normals, const std::vector<std::array<int, 3>>& triangles)
{
  saveMesh(path, vertices, normals, triangles, UnitFrame());
}

void saveMesh(const std::string& path, const std::vector<Eigen::Vector3f>& vertices,
              const std::vector<Eigen::Vector3f>& normals, const std::vector<std::array<int, 3>>& triangles,
              const UnitFrame& frame)
{
  checkCoordinates(path, frame);
  try {
    checkTarget(path, {".ply", ".obj", ".stl", ".vtk"});
    if (triangles.empty()) fail("the mesh has no triangle");
    if (normals.size() != vertices.size()) fail("one normal per vertex expected");
    for (const auto& t : triangles)
      for (const int v : t)
        if (v < 0 || static_cast<std::size_t>(v) >= vertices.size()) fail("a triangle names a vertex that is not there");
    // Far from the origin the vertices are written in double, so that the offset costs no detail.
    const bool in_double = !frame.floatKeepsDetail();
    std::vector<Eigen::Vector3f> single;  // the vertices in float, out of the frame
    if (!in_double) {
      single.reserve(vertices.size());
      for (const auto& v : vertices) single.push_back(frame.isIdentity() ? v : frame.fromUnitFloat(v));
    }
    const auto text = [&](std::size_t v) {
      if (!in_double) return number(single[v].x()) + " " + number(single[v].y()) + " " + number(single[v].z());
      const Eigen::Vector3d p = frame.fromUnit(vertices[v]);
      return number(p.x()) + " " + number(p.y()) + " " + number(p.z());
    };
    const std::string ext = lower(extensionOf(path));
    TempFile tmp(path);
    Output out(tmp.path());
    if (ext == ".ply") {
      const std::string type = in_double ? "double" : "float";
      out.text("ply\nformat binary_little_endian 1.0\ncomment written by bayesmesh\nelement vertex " +
               std::to_string(vertices.size()) + "\nproperty " + type + " x\nproperty " + type + " y\nproperty " +
               type + " z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face " +
               std::to_string(triangles.size()) + "\nproperty list uchar int vertex_indices\nend_header\n");
      if (!hostIsLittleEndian()) fail("big-endian hosts are not supported");
      for (std::size_t v = 0; v < vertices.size(); ++v) {
        if (in_double) {
          const Eigen::Vector3d p = frame.fromUnit(vertices[v]);
          out.bytes(p.data(), 3 * sizeof(double));
        } else {
          out.bytes(single[v].data(), 3 * sizeof(float));
        }
        out.bytes(normals[v].data(), 3 * sizeof(float));
      }
      for (const auto& t : triangles) {
        out.value<std::uint8_t>(3);
        out.bytes(t.data(), 3 * sizeof(int));
      }
    } else if (ext == ".obj") {
      out.text("# written by bayesmesh\n");
      for (std::size_t v = 0; v < vertices.size(); ++v)
        out.text("v " + text(v) + "\nvn " + number(normals[v].x()) + " " + number(normals[v].y()) + " " +
                 number(normals[v].z()) + "\n");
      for (const auto& t : triangles) {
        std::string line = "f";
        for (const int v : t) line += " " + std::to_string(v + 1) + "//" + std::to_string(v + 1);
        out.text(line + "\n");
      }
    } else if (ext == ".stl") {  // float only: checkCoordinates refused a frame float cannot hold
      if (!hostIsLittleEndian()) fail("big-endian hosts are not supported");
      char header[80] = "binary STL written by bayesmesh";
      out.bytes(header, sizeof header);
      out.value<std::uint32_t>(static_cast<std::uint32_t>(triangles.size()));
      for (const auto& t : triangles) {
        const Eigen::Vector3f n = (single[t[1]] - single[t[0]]).cross(single[t[2]] - single[t[0]]).normalized();
        out.bytes(n.data(), 3 * sizeof(float));
        for (const int v : t) out.bytes(single[v].data(), 3 * sizeof(float));
        out.value<std::uint16_t>(0);
      }
    } else {  // .vtk, legacy ASCII polydata
      out.text("# vtk DataFile Version 3.0\nwritten by bayesmesh\nASCII\nDATASET POLYDATA\nPOINTS " +
               std::to_string(vertices.size()) + (in_double ? " double\n" : " float\n"));
      for (std::size_t v = 0; v < vertices.size(); ++v) out.text(text(v) + "\n");
      out.text("POLYGONS " + std::to_string(triangles.size()) + " " + std::to_string(4 * triangles.size()) + "\n");
      for (const auto& t : triangles)
        out.text("3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) + "\n");
      out.text("POINT_DATA " + std::to_string(vertices.size()) + "\nNORMALS normals float\n");
      for (const auto& n : normals) out.text(number(n.x()) + " " + number(n.y()) + " " + number(n.z()) + "\n");
    }
    out.close();
    tmp.moveTo(path);
  } catch (const Failure& f) {
    throw IoError("cannot write '" + path + "': " + f.what());
  } catch (const std::exception& e) {
    throw IoError("cannot write '" + path + "': " + firstLine(e.what()));
  }
}

void writeThroughTempFile(const std::string& path, const std::vector<std::string>& allowed_extensions,
                          const std::function<void(const std::string& temporary_path)>& write)
{
  try {
    checkTarget(path, allowed_extensions);
    TempFile tmp(path);
    write(tmp.path());
    tmp.moveTo(path);
  } catch (const Failure& f) {
    throw IoError("cannot write '" + path + "': " + f.what());
  } catch (const std::exception& e) {
    throw IoError("cannot write '" + path + "': " + firstLine(e.what()));
  }
}

}  // namespace bayesmesh
