#include "overstep/web/mcap_writer.hpp"

#include <boost/crc.hpp>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <tuple>
#include <vector>

namespace overstep::web {

namespace {

constexpr char kMagic[8] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// Little-endian record building.
struct Buf {
  std::string b;
  void u8(std::uint8_t v) { b.push_back(static_cast<char>(v)); }
  void u16(std::uint16_t v) { le(v, 2); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void str(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size()));
    b.append(s);
  }
  void raw(std::string_view s) { b.append(s); }
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) b.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  }
};

std::string record(std::uint8_t op, const std::string& content) {
  Buf r;
  r.u8(op);
  r.u64(content.size());
  r.raw(content);
  return std::move(r.b);
}

std::uint32_t crc32(std::string_view s) {
  boost::crc_32_type c;
  c.process_bytes(s.data(), s.size());
  return c.checksum();
}

}  // namespace

struct McapWriter::Impl {
  std::string path;
  std::string library;
  std::size_t chunk_bytes;
  std::ofstream out;
  std::mutex mu;
  bool closed = false;
  std::uint64_t offset = 0;  // bytes written so far
  boost::crc_32_type data_crc;

  struct SchemaRec {
    std::uint16_t id;
    std::string record;
  };
  std::map<std::tuple<std::string, std::string, std::string>, SchemaRec> schemas;
  std::map<std::uint16_t, std::string> channel_records;  // id -> Channel record (for the summary)
  std::vector<std::string> schema_records;
  std::uint16_t next_schema = 1, next_channel = 1;

  // The open chunk.
  std::string chunk;  // uncompressed records
  std::uint64_t chunk_start = 0, chunk_end = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index;
  std::vector<std::string> chunk_indexes;  // Chunk Index records for the summary

  std::uint64_t message_count = 0, start_time = 0, end_time = 0;
  std::map<std::uint16_t, std::uint64_t> channel_counts;
  std::uint32_t chunk_count = 0;

  void put(const std::string& bytes) {
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw McapError(path + ": write failed: " + std::strerror(errno));
    data_crc.process_bytes(bytes.data(), bytes.size());
    offset += bytes.size();
  }

  void flushChunk() {
    if (chunk.empty()) return;
    Buf c;
    c.u64(chunk_start);
    c.u64(chunk_end);
    c.u64(chunk.size());
    c.u32(crc32(chunk));
    c.str("");
    c.u64(chunk.size());
    c.raw(chunk);
    const std::string rec = record(kChunk, c.b);
    const std::uint64_t chunk_offset = offset;
    put(rec);
    const std::uint64_t index_start = offset;
    Buf offsets;
    for (const auto& [ch, entries] : chunk_index) {
      Buf m;
      m.u16(ch);
      m.u32(static_cast<std::uint32_t>(entries.size() * 16));
      for (const auto& [t, o] : entries) {
        m.u64(t);
        m.u64(o);
      }
      offsets.u16(ch);
      offsets.u64(offset);
      put(record(kMessageIndex, m.b));
    }
    Buf ci;
    ci.u64(chunk_start);
    ci.u64(chunk_end);
    ci.u64(chunk_offset);
    ci.u64(rec.size());
    ci.u32(static_cast<std::uint32_t>(offsets.b.size()));
    ci.raw(offsets.b);
    ci.u64(offset - index_start);
    ci.str("");
    ci.u64(chunk.size());  // compressed size: the records as stored
    ci.u64(chunk.size());
    chunk_indexes.push_back(record(kChunkIndex, ci.b));
    ++chunk_count;
    chunk.clear();
    chunk_index.clear();
    out.flush();
  }
};

McapWriter::McapWriter(const std::string& path, std::string library, std::size_t chunk_bytes)
    : impl_(std::make_unique<Impl>()) {
  auto& d = *impl_;
  d.path = path;
  d.library = std::move(library);
  d.chunk_bytes = chunk_bytes == 0 ? 1 : chunk_bytes;
  d.out.open(path, std::ios::binary | std::ios::trunc);
  if (!d.out) throw McapError(path + ": cannot create the MCAP file: " + std::strerror(errno));
  d.put(std::string(kMagic, sizeof kMagic));
  Buf h;
  h.str("");
  h.str(d.library);
  d.put(record(kHeader, h.b));
}

McapWriter::~McapWriter() {
  try {
    close();
  } catch (...) {
    // Destructors do not throw; a failed close leaves a file without a summary.
  }
}

std::uint16_t McapWriter::addChannel(const std::string& topic, const std::string& message_encoding,
                                     const std::string& schema_name, const std::string& schema_encoding,
                                     const std::string& schema_data) {
  auto& d = *impl_;
  std::lock_guard lk(d.mu);
  if (d.closed) throw McapError(d.path + ": closed");
  std::uint16_t schema_id = 0;
  if (!schema_name.empty() || !schema_data.empty()) {
    auto key = std::make_tuple(schema_name, schema_encoding, schema_data);
    auto it = d.schemas.find(key);
    if (it == d.schemas.end()) {
      Buf s;
      s.u16(d.next_schema);
      s.str(schema_name);
      s.str(schema_encoding);
      s.str(schema_data);  // u32 length + bytes
      const std::string rec = record(kSchema, s.b);
      d.put(rec);
      d.schema_records.push_back(rec);
      it = d.schemas.emplace(key, Impl::SchemaRec{d.next_schema++, rec}).first;
    }
    schema_id = it->second.id;
  }
  if (d.next_channel == 0xffff) throw McapError(d.path + ": too many channels");
  const std::uint16_t id = d.next_channel++;
  Buf c;
  c.u16(id);
  c.u16(schema_id);
  c.str(topic);
  c.str(message_encoding);
  c.u32(0);  // empty metadata map
  const std::string rec = record(kChannel, c.b);
  d.put(rec);
  d.channel_records[id] = rec;
  return id;
}

void McapWriter::write(std::uint16_t channel, std::uint64_t log_time, std::string_view data,
                       std::uint64_t publish_time) {
  auto& d = *impl_;
  std::lock_guard lk(d.mu);
  if (d.closed) throw McapError(d.path + ": closed");
  if (!d.channel_records.count(channel)) throw McapError(d.path + ": unknown channel " + std::to_string(channel));
  Buf m;
  m.u16(channel);
  m.u32(static_cast<std::uint32_t>(d.channel_counts[channel] + 1));
  m.u64(log_time);
  m.u64(publish_time ? publish_time : log_time);
  m.raw(data);
  if (d.chunk.empty()) {
    d.chunk_start = d.chunk_end = log_time;
  }
  d.chunk_start = std::min(d.chunk_start, log_time);
  d.chunk_end = std::max(d.chunk_end, log_time);
  d.chunk_index[channel].emplace_back(log_time, d.chunk.size());
  d.chunk += record(kMessage, m.b);
  if (d.message_count == 0) d.start_time = d.end_time = log_time;
  d.start_time = std::min(d.start_time, log_time);
  d.end_time = std::max(d.end_time, log_time);
  ++d.message_count;
  ++d.channel_counts[channel];
  if (d.chunk.size() >= d.chunk_bytes) d.flushChunk();
}

void McapWriter::close() {
  auto& d = *impl_;
  std::lock_guard lk(d.mu);
  if (d.closed) return;
  d.closed = true;
  d.flushChunk();
  {
    Buf e;
    e.u32(d.data_crc.checksum());
    d.put(record(kDataEnd, e.b));
  }
  // Summary: grouped by opcode, each group's place noted in a Summary Offset.
  const std::uint64_t summary_start = d.offset;
  std::string summary;
  std::vector<std::tuple<std::uint8_t, std::uint64_t, std::uint64_t>> groups;
  auto group = [&](std::uint8_t op, const std::vector<std::string>& recs) {
    if (recs.empty()) return;
    const std::uint64_t start = summary_start + summary.size();
    for (const auto& r : recs) summary += r;
    groups.emplace_back(op, start, summary_start + summary.size() - start);
  };
  group(kSchema, d.schema_records);
  std::vector<std::string> chans;
  for (const auto& [id, r] : d.channel_records) chans.push_back(r);
  group(kChannel, chans);
  Buf st;
  st.u64(d.message_count);
  st.u16(static_cast<std::uint16_t>(d.schema_records.size()));
  st.u32(static_cast<std::uint32_t>(d.channel_records.size()));
  st.u32(0);  // attachments
  st.u32(0);  // metadata
  st.u32(d.chunk_count);
  st.u64(d.start_time);
  st.u64(d.end_time);
  st.u32(static_cast<std::uint32_t>(d.channel_counts.size() * 10));
  for (const auto& [id, n] : d.channel_counts) {
    st.u16(id);
    st.u64(n);
  }
  group(kStatistics, {record(kStatistics, st.b)});
  group(kChunkIndex, d.chunk_indexes);
  const std::uint64_t summary_offset_start = summary_start + summary.size();
  for (const auto& [op, start, len] : groups) {
    Buf so;
    so.u8(op);
    so.u64(start);
    so.u64(len);
    summary += record(kSummaryOffset, so.b);
  }
  Buf footer_head;
  footer_head.u8(kFooter);
  footer_head.u64(20);
  footer_head.u64(summary_start);
  footer_head.u64(summary_offset_start);
  const std::uint32_t summary_crc = crc32(summary + footer_head.b);
  Buf f;
  f.u32(summary_crc);
  d.put(summary + footer_head.b + f.b + std::string(kMagic, sizeof kMagic));
  d.out.flush();
  if (!d.out) throw McapError(d.path + ": write failed: " + std::strerror(errno));
  d.out.close();
}

std::uint64_t McapWriter::messages() const {
  std::lock_guard lk(impl_->mu);
  return impl_->message_count;
}

const std::string& McapWriter::path() const { return impl_->path; }

}  // namespace overstep::web
