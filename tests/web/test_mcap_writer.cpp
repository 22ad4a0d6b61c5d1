// The MCAP writer: file structure (magic, records, Data End CRC, summary and its offsets, chunk
// indexes pointing at their chunks and message indexes) and its errors. The node tests read
// overstepd's recordings with @mcap/core as well (web/tests/mcap.mjs).
#include <gtest/gtest.h>

#include <boost/crc.hpp>
#include <filesystem>
#include <fstream>
#include <map>
#include <unistd.h>
#include <sstream>

#include "overstep/web/mcap_writer.hpp"

namespace {

using overstep::web::McapError;
using overstep::web::McapWriter;
namespace fs = std::filesystem;

std::uint64_t le(const std::string& s, std::size_t at, int n) {
  std::uint64_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s.at(at + static_cast<std::size_t>(i)));
  return v;
}
std::uint32_t crc(std::string_view s) {
  boost::crc_32_type c;
  c.process_bytes(s.data(), s.size());
  return c.checksum();
}
struct Rec {
  int op;
  std::size_t at, len;  // content offset and length
};
std::vector<Rec> records(const std::string& f, std::size_t from, std::size_t to) {
  std::vector<Rec> r;
  for (std::size_t p = from; p < to;) {
    const auto len = static_cast<std::size_t>(le(f, p + 1, 8));
    r.push_back({static_cast<unsigned char>(f[p]), p + 9, len});
    p += 9 + len;
  }
  return r;
}

class McapWriterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("overstep-mcap-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string read(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  fs::path dir_;
};

TEST_F(McapWriterTest, WritesAnIndexedFileWithValidCrcs) {
  const auto path = dir_ / "a.mcap";
  {
    McapWriter w(path.string(), "test", 256);  // small chunks: several of them
    const auto a = w.addChannel("/a", "json", "foxglove.SceneUpdate", "jsonschema", R"({"type":"object"})");
    const auto b = w.addChannel("/b", "json", "foxglove.SceneUpdate", "jsonschema", R"({"type":"object"})");
    const auto c = w.addChannel("/c", "json", "", "", "");  // schemaless
    EXPECT_EQ(a, 1);
    EXPECT_EQ(b, 2);
    for (int i = 0; i < 50; ++i) {
      w.write(a, 1000 + static_cast<std::uint64_t>(i), R"({"i":)" + std::to_string(i) + "}");
      if (i % 5 == 0) w.write(b, 1000 + static_cast<std::uint64_t>(i), "{}");
    }
    w.write(c, 5000, "{}");
    EXPECT_EQ(w.messages(), 61u);
    EXPECT_THROW(w.write(99, 1, "{}"), McapError);
  }
  const std::string f = read(path);
  const std::string magic("\x89MCAP0\r\n", 8);
  ASSERT_GT(f.size(), 16u);
  ASSERT_EQ(f.substr(0, 8), magic);
  ASSERT_EQ(f.substr(f.size() - 8), magic);
  // Footer: the last record before the magic.
  const std::size_t footer = f.size() - 8 - 9 - 20;
  ASSERT_EQ(f[footer], '\x02');
  const auto summary_start = static_cast<std::size_t>(le(f, footer + 9, 8));
  const auto offsets_start = static_cast<std::size_t>(le(f, footer + 17, 8));
  ASSERT_GT(summary_start, 8u);
  ASSERT_GT(offsets_start, summary_start);
  EXPECT_EQ(le(f, footer + 25, 4), crc(std::string_view(f).substr(summary_start, footer + 25 - summary_start)));
  // Data section: Header first, Data End last, its CRC over everything before it.
  const auto data = records(f, 8, summary_start);
  ASSERT_EQ(data.front().op, 0x01);
  ASSERT_EQ(data.back().op, 0x0F);
  EXPECT_EQ(le(f, data.back().at, 4), crc(std::string_view(f).substr(0, data.back().at - 9)));
  int chunks = 0;
  for (const auto& r : data) {
    if (r.op != 0x06) continue;
    ++chunks;
    const auto size = static_cast<std::size_t>(le(f, r.at + 16, 8));
    const auto comp_len = le(f, r.at + 28, 4);
    EXPECT_EQ(comp_len, 0u);  // uncompressed
    const std::size_t recs = r.at + 32 + 8;
    EXPECT_EQ(le(f, r.at + 32, 8), size);
    EXPECT_EQ(le(f, r.at + 24, 4), crc(std::string_view(f).substr(recs, size)));
    for (const auto& m : records(f, recs, recs + size)) EXPECT_EQ(m.op, 0x05);
  }
  EXPECT_GT(chunks, 3);
  // Summary: Schema (one, shared), Channel x3, Statistics, Chunk Index per chunk; then offsets.
  std::map<int, int> n;
  for (const auto& r : records(f, summary_start, offsets_start)) ++n[r.op];
  EXPECT_EQ(n[0x03], 1);
  EXPECT_EQ(n[0x04], 3);
  EXPECT_EQ(n[0x0B], 1);
  EXPECT_EQ(n[0x08], chunks);
  for (const auto& r : records(f, summary_start, offsets_start)) {
    if (r.op == 0x0B) {
      EXPECT_EQ(le(f, r.at, 8), 61u);  // message count
    }
    if (r.op != 0x08) continue;
    // Chunk Index -> a chunk record at chunk_start_offset with chunk_length.
    const auto start = static_cast<std::size_t>(le(f, r.at + 16, 8));
    const auto len = static_cast<std::size_t>(le(f, r.at + 24, 8));
    EXPECT_EQ(f[start], '\x06');
    EXPECT_EQ(le(f, start + 1, 8) + 9, len);
    // Each listed message index is a Message Index record right after the chunk.
    const auto map_len = static_cast<std::size_t>(le(f, r.at + 32, 4));
    for (std::size_t p = r.at + 36; p < r.at + 36 + map_len; p += 10) {
      EXPECT_EQ(f[static_cast<std::size_t>(le(f, p + 2, 8))], '\x07');
    }
  }
  for (const auto& r : records(f, offsets_start, footer)) {
    EXPECT_EQ(r.op, 0x0E);
    const auto group_start = static_cast<std::size_t>(le(f, r.at + 1, 8));
    EXPECT_EQ(static_cast<unsigned char>(f[group_start]), static_cast<unsigned char>(f[r.at]));
  }
}

TEST_F(McapWriterTest, AnUnwritablePathIsAnErrorNamingIt) {
  const auto bad = (dir_ / "no" / "such" / "dir" / "x.mcap").string();
  try {
    McapWriter w(bad, "test");
    FAIL() << "expected McapError";
  } catch (const McapError& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
}

TEST_F(McapWriterTest, CloseIsIdempotentAndWritesAfterCloseThrow) {
  McapWriter w((dir_ / "b.mcap").string(), "test");
  const auto a = w.addChannel("/a", "json", "", "", "");
  w.write(a, 1, "{}");
  w.close();
  w.close();
  EXPECT_THROW(w.write(a, 2, "{}"), McapError);
  EXPECT_EQ(read(dir_ / "b.mcap").substr(0, 5), std::string("\x89MCAP", 5));
}

}  // namespace
