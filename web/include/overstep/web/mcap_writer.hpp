#pragma once
// A small MCAP writer (MCAP format version 0): what overstepd and `overstep walk --mcap` record.
//
// Layout: magic, Header, then Schema and Channel records as they are added, Chunks (uncompressed)
// of Message records each followed by its Message Index records; at close() Data End, a summary
// (every Schema and Channel, Statistics, Chunk Indexes), Summary Offsets, Footer, magic. Every
// CRC is written (data section, chunks, summary), so indexed readers (@mcap/core's
// McapIndexedReader, Foxglove) seek by time, and stream readers read it front to back.
//
// A chunk is written (and the file flushed) when it reaches chunk_bytes, so a crash loses at most
// the open chunk; the file is readable only after close() (the destructor closes it).
// Thread-safe (one lock); not for the control thread (it allocates and writes files).
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

namespace overstep::web {

class McapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class McapWriter {
 public:
  /// Creates (truncates) the file; throws McapError naming it when it cannot be written.
  McapWriter(const std::string& path, std::string library, std::size_t chunk_bytes = 1u << 20);
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// A channel (its schema is written once per distinct name/encoding/data); returns its id (from 1).
  std::uint16_t addChannel(const std::string& topic, const std::string& message_encoding,
                           const std::string& schema_name, const std::string& schema_encoding,
                           const std::string& schema_data);
  /// One message; times in ns since the Unix epoch. Throws McapError on a write error or an
  /// unknown channel.
  void write(std::uint16_t channel, std::uint64_t log_time, std::string_view data, std::uint64_t publish_time = 0);
  /// Writes the last chunk, the summary and the footer. Idempotent.
  void close();

  std::uint64_t messages() const;
  const std::string& path() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace overstep::web
