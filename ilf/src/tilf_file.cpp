#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <tilf/ilf/tilf_file.hpp>
#include <tilf/render/json_parse.hpp>

namespace tilf::ilf {
namespace {

// Layout constants of format version 1 (see the table in tilf_file.hpp).
constexpr std::array<unsigned char, 8> kMagic{'T', 'I', 'L', 'F', 0x89, '\r', '\n', '\n'};
constexpr std::size_t kPreambleSize = 64;
constexpr std::size_t kOffVersion = 8;
constexpr std::size_t kOffFlags = 12;
constexpr std::size_t kOffHeaderLength = 16;
constexpr std::size_t kOffTableOffset = 24;
constexpr std::size_t kOffSectionCount = 32;
constexpr std::size_t kOffHeaderCrc = 36;
constexpr std::size_t kOffTableCrc = 40;
constexpr std::size_t kOffReserved = 44;
constexpr std::size_t kOffPreambleCrc = 60;
constexpr std::size_t kNameField = 32;
constexpr std::size_t kEntrySize = 56;
constexpr std::size_t kEntryOffOffset = 32;
constexpr std::size_t kEntryOffSize = 40;
constexpr std::size_t kEntryOffCrc = 48;
constexpr std::size_t kEntryOffType = 52;
constexpr auto kLastElementType = ElementType::kF64;
static_assert(kNameField == kTilfMaxNameLength + 1);

constexpr std::array<std::byte, kTilfAlignment> kZeros{};

std::uint32_t crc32_of(std::span<const std::byte> bytes) {
  const auto* p = reinterpret_cast<const Bytef*>(bytes.data());
  return static_cast<std::uint32_t>(crc32_z(crc32_z(0L, Z_NULL, 0), p, bytes.size()));
}

// Callers guarantee x <= 2^63 (it is bounded by a file size), so this cannot overflow.
constexpr std::uint64_t align_up(std::uint64_t x) {
  return (x + (kTilfAlignment - 1)) & ~std::uint64_t{kTilfAlignment - 1};
}

template <typename T>
T load(std::span<const std::byte> bytes, std::size_t offset) {
  T value;
  std::memcpy(&value, bytes.data() + offset, sizeof(T));
  return value;
}

template <typename T>
void store(std::vector<std::byte>& buffer, std::size_t offset, T value) {
  std::memcpy(buffer.data() + offset, &value, sizeof(T));
}

std::string errno_text(int err) {
  return std::strerror(err);
}

bool is_valid_name_char(char c) {
  return c >= 0x21 && c <= 0x7e;
}

bool is_reserved_name(std::string_view name) {
  return name == "preamble" || name == "header" || name == "table";
}

// Closes a file descriptor on scope exit.
class UniqueFd {
 public:
  explicit UniqueFd(int fd) : fd_(fd) {}
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;
  ~UniqueFd() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }
  // For the writer, where a failing close() can mean lost data and must be reported.
  int release() { return std::exchange(fd_, -1); }

 private:
  int fd_;
};

void write_all(int fd, std::span<const std::byte> bytes, const std::string& what) {
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd, bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(what + ": write failed: " + errno_text(errno));
    }
    bytes = bytes.subspan(static_cast<std::size_t>(n));
  }
}

// Removes the temporary file unless the rename went through.
class TempFileGuard {
 public:
  explicit TempFileGuard(std::filesystem::path path) : path_(std::move(path)) {}
  TempFileGuard(const TempFileGuard&) = delete;
  TempFileGuard& operator=(const TempFileGuard&) = delete;
  ~TempFileGuard() {
    if (!committed_) ::unlink(path_.c_str());
  }
  void commit() { committed_ = true; }

 private:
  std::filesystem::path path_;
  bool committed_ = false;
};

}  // namespace

std::string_view to_string(ElementType type) {
  switch (type) {
    case ElementType::kRaw:
      return "raw";
    case ElementType::kU8:
      return "u8";
    case ElementType::kI8:
      return "i8";
    case ElementType::kU16:
      return "u16";
    case ElementType::kI16:
      return "i16";
    case ElementType::kU32:
      return "u32";
    case ElementType::kI32:
      return "i32";
    case ElementType::kU64:
      return "u64";
    case ElementType::kI64:
      return "i64";
    case ElementType::kF16:
      return "f16";
    case ElementType::kF32:
      return "f32";
    case ElementType::kF64:
      return "f64";
  }
  return "unknown";
}

// ---------------------------------------------------------------------------------------------
// Writer

void TilfWriter::set_header(const nlohmann::json& header) {
  if (!header.is_object()) {
    throw std::invalid_argument(".tilf header must be a JSON object, not " +
                                std::string(header.type_name()));
  }
  try {
    header_json_ = header.dump();
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string(".tilf header cannot be serialised: ") + e.what());
  }
}

void TilfWriter::add_section(std::string_view name, std::span<const std::byte> data,
                             ElementType type) {
  const std::string quoted = "section '" + std::string(name) + "'";
  if (name.empty() || name.size() > kTilfMaxNameLength ||
      !std::ranges::all_of(name, is_valid_name_char)) {
    throw std::invalid_argument(quoted + ": a name needs 1 to " +
                                std::to_string(kTilfMaxNameLength) +
                                " printable ASCII characters without spaces");
  }
  if (is_reserved_name(name)) {
    throw std::invalid_argument(quoted + ": the name is reserved for the container");
  }
  if (std::ranges::any_of(sections_, [&](const Pending& s) { return s.name == name; })) {
    throw std::invalid_argument(quoted + " added twice");
  }
  if (static_cast<std::uint32_t>(type) > static_cast<std::uint32_t>(kLastElementType)) {
    throw std::invalid_argument(quoted + ": unknown element type " +
                                std::to_string(static_cast<std::uint32_t>(type)));
  }
  sections_.push_back(Pending{std::string(name), std::vector<std::byte>(data.begin(), data.end()),
                              type, crc32_of(data)});
}

void TilfWriter::write(const std::filesystem::path& path) const {
  const std::string where = path.string();
  // An empty name would turn into a file called ".tmp" and a rename onto "".
  if (!path.has_filename()) throw std::runtime_error(where + ": not a file path");
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  if (sections_.size() > std::numeric_limits<std::uint32_t>::max()) {
    throw std::runtime_error(where + ": too many sections");
  }

  // Everything before the first section goes into one buffer: preamble, header, table.
  const std::uint64_t header_end = kPreambleSize + header_json_.size();
  const std::uint64_t table_offset = align_up(header_end);
  const std::uint64_t table_size = kEntrySize * sections_.size();
  std::vector<std::byte> front(table_offset + table_size, std::byte{0});
  std::memcpy(front.data(), kMagic.data(), kMagic.size());
  store<std::uint32_t>(front, kOffVersion, kTilfFormatVersion);
  store<std::uint32_t>(front, kOffFlags, 0);
  store<std::uint64_t>(front, kOffHeaderLength, header_json_.size());
  store<std::uint64_t>(front, kOffTableOffset, table_offset);
  store<std::uint32_t>(front, kOffSectionCount, static_cast<std::uint32_t>(sections_.size()));
  std::memcpy(front.data() + kPreambleSize, header_json_.data(), header_json_.size());
  store<std::uint32_t>(
      front, kOffHeaderCrc,
      crc32_of(std::as_bytes(std::span(header_json_.data(), header_json_.size()))));

  std::uint64_t end = table_offset + table_size;
  std::vector<std::uint64_t> offsets;
  offsets.reserve(sections_.size());
  for (std::size_t i = 0; i < sections_.size(); ++i) {
    const Pending& s = sections_[i];
    const std::uint64_t offset = align_up(end);
    offsets.push_back(offset);
    end = offset + s.data.size();
    const std::size_t e = table_offset + i * kEntrySize;
    std::memcpy(front.data() + e, s.name.data(), s.name.size());  // rest stays NUL
    store<std::uint64_t>(front, e + kEntryOffOffset, offset);
    store<std::uint64_t>(front, e + kEntryOffSize, s.data.size());
    store<std::uint32_t>(front, e + kEntryOffCrc, s.crc32);
    store<std::uint32_t>(front, e + kEntryOffType, static_cast<std::uint32_t>(s.type));
  }
  store<std::uint32_t>(front, kOffTableCrc,
                       crc32_of(std::span(front).subspan(table_offset, table_size)));
  store<std::uint32_t>(front, kOffPreambleCrc, crc32_of(std::span(front).first(kOffPreambleCrc)));

  TempFileGuard guard(tmp);
  const std::string tmp_where = where + ": cannot write " + tmp.string();
  UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666));
  if (fd.get() < 0) throw std::runtime_error(tmp_where + ": " + errno_text(errno));
  write_all(fd.get(), front, tmp_where);
  std::uint64_t pos = front.size();
  for (std::size_t i = 0; i < sections_.size(); ++i) {
    write_all(fd.get(), std::span(kZeros).first(offsets[i] - pos), tmp_where);
    write_all(fd.get(), sections_[i].data, tmp_where);
    pos = offsets[i] + sections_[i].data.size();
  }
  // The data must be on disk before the rename makes it visible under the real name.
  if (::fsync(fd.get()) != 0) throw std::runtime_error(tmp_where + ": fsync: " + errno_text(errno));
  if (::close(fd.release()) != 0) {
    throw std::runtime_error(tmp_where + ": close: " + errno_text(errno));
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    throw std::runtime_error(where + ": cannot rename " + tmp.string() +
                             " to it: " + errno_text(errno));
  }
  guard.commit();
  // Make the rename itself durable. Best effort: the file is already complete either way.
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  const UniqueFd dir_fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (dir_fd.get() >= 0) static_cast<void>(::fsync(dir_fd.get()));
}

// ---------------------------------------------------------------------------------------------
// Mapping

namespace detail {

ReadOnlyMapping::ReadOnlyMapping(ReadOnlyMapping&& other) noexcept
    : data_(std::exchange(other.data_, nullptr)), size_(std::exchange(other.size_, 0)) {}

ReadOnlyMapping& ReadOnlyMapping::operator=(ReadOnlyMapping&& other) noexcept {
  if (this != &other) {
    ReadOnlyMapping old(std::move(*this));  // unmapped at the end of this scope
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
  }
  return *this;
}

ReadOnlyMapping::~ReadOnlyMapping() {
  if (data_ != nullptr) ::munmap(const_cast<std::byte*>(data_), size_);
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Reader

namespace {

// The checks TilfFile::validate runs on the mapped bytes, in order; each failure throws
// std::runtime_error("<path>: <what>").
class FileChecks {
 public:
  FileChecks(std::span<const std::byte> bytes, std::string path)
      : bytes_(bytes), size_(bytes.size()), path_(std::move(path)) {}

  // Where the preamble puts the header and the section table.
  struct Parts {
    std::uint64_t header_length = 0, header_end = 0;
    std::uint64_t table_offset = 0, table_size = 0;
    std::uint32_t count = 0;  // sections
  };

  // Magic first, on as much of it as there is, so that a short foreign file is called foreign
  // rather than truncated; then the version, which decides the rest of the layout.
  void magic_and_version() const {
    const std::span<const std::byte> bytes = bytes_;
    const std::uint64_t size = size_;
    if (size == 0) fail("truncated: the file is empty");
    const std::size_t magic_have = std::min<std::uint64_t>(size, kMagic.size());
    if (std::memcmp(bytes.data(), kMagic.data(), magic_have) != 0) {
      if (size >= 4 && std::memcmp(bytes.data(), kMagic.data(), 4) == 0) {
        fail(
            "damaged magic: it starts with TILF but bytes 4..7 differ (transferred in text "
            "mode?)");
      }
      fail("not a .tilf file (wrong magic)");
    }
    if (size < kMagic.size()) {
      fail("truncated: the file has " + std::to_string(size) + " bytes, less than the magic");
    }
    if (size >= kOffVersion + 4) {
      const auto version = load<std::uint32_t>(bytes, kOffVersion);
      if (version != kTilfFormatVersion) {
        fail("format version " + std::to_string(version) + ", this build reads version " +
             std::to_string(kTilfFormatVersion));
      }
    }
  }

  // The preamble, the header's and the table's placement and checksums. Each part's checksum
  // is verified before its contents are interpreted, so that damage reads as damage; a short
  // file still reads as truncated, as the parts before the cut are intact.
  Parts preamble_and_table() const {
    const std::span<const std::byte> bytes = bytes_;
    require_in_file("preamble", 0, kPreambleSize);
    check_crc("preamble", bytes.first(kOffPreambleCrc),
              load<std::uint32_t>(bytes, kOffPreambleCrc));
    if (const auto flags = load<std::uint32_t>(bytes, kOffFlags); flags != 0) {
      fail("unsupported flags " + std::to_string(flags) + " (written by a newer build?)");
    }
    if (!all_zero(kOffReserved, kOffPreambleCrc)) fail("reserved preamble bytes are not zero");

    Parts p;
    p.header_length = load<std::uint64_t>(bytes, kOffHeaderLength);
    p.table_offset = load<std::uint64_t>(bytes, kOffTableOffset);
    p.count = load<std::uint32_t>(bytes, kOffSectionCount);
    p.table_size = std::uint64_t{p.count} * kEntrySize;  // < 2^38: no overflow
    require_in_file("header", kPreambleSize, p.header_length);
    check_crc("header", bytes.subspan(kPreambleSize, p.header_length),
              load<std::uint32_t>(bytes, kOffHeaderCrc));
    p.header_end = kPreambleSize + p.header_length;
    if (p.table_offset != align_up(p.header_end)) {
      fail("section 'table' is at byte " + std::to_string(p.table_offset) + ", expected byte " +
           std::to_string(align_up(p.header_end)) + " (file corrupted)");
    }
    require_in_file("table", p.table_offset, p.table_size);
    check_crc("table", table(p), load<std::uint32_t>(bytes, kOffTableCrc));
    return p;
  }

  // Entries: names, types and every placement, before any section is read.
  std::vector<TilfSection> section_entries(const Parts& p) const {
    std::vector<TilfSection> sections;
    sections.reserve(p.count);
    std::uint64_t end = p.table_offset + p.table_size;
    for (std::uint32_t i = 0; i < p.count; ++i) {
      TilfSection s = entry(table(p).subspan(std::size_t{i} * kEntrySize, kEntrySize), i);
      if (std::ranges::any_of(sections, [&](const TilfSection& o) { return o.name == s.name; })) {
        fail("duplicate section '" + s.name + "'");
      }
      require_in_file(s.name, s.offset, s.size);
      if (s.offset != align_up(end)) {
        fail("section '" + s.name + "' is at byte " + std::to_string(s.offset) +
             ", expected byte " + std::to_string(align_up(end)) + " (file corrupted)");
      }
      end = s.offset + s.size;
      sections.push_back(std::move(s));
    }
    if (end != size_) {
      fail(std::to_string(size_ - end) + " unexpected bytes after the last section, which ends " +
           "at byte " + std::to_string(end) + " (file corrupted or appended to)");
    }
    return sections;
  }

  // Contents: padding, section checksums.
  void contents(const Parts& p, std::span<const TilfSection> sections) const {
    require_zero_padding("header", p.header_end, p.table_offset);
    std::string_view previous = "table";
    std::uint64_t previous_end = p.table_offset + p.table_size;
    for (const TilfSection& s : sections) {
      require_zero_padding(previous, previous_end, s.offset);
      check_crc(s.name, bytes_.subspan(s.offset, s.size), s.crc32);
      previous = s.name;
      previous_end = s.offset + s.size;
    }
  }

  nlohmann::json header_json(const Parts& p) const {
    const auto* json_begin = reinterpret_cast<const char*>(bytes_.data() + kPreambleSize);
    nlohmann::json header;
    try {
      header = parse_json(std::string_view(json_begin, p.header_length));
    } catch (const JsonError& e) {
      fail(std::string("header is not valid JSON: ") + e.what());
    }
    if (!header.is_object()) fail("header is not a JSON object");
    return header;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error(path_ + ": " + what);
  }

  std::span<const std::byte> table(const Parts& p) const {
    return bytes_.subspan(p.table_offset, p.table_size);
  }

  // Table entry i, its name and type checked.
  TilfSection entry(std::span<const std::byte> entry, std::uint32_t i) const {
    const auto* raw_name = reinterpret_cast<const char*>(entry.data());
    const auto name_length =
        static_cast<std::size_t>(std::find(raw_name, raw_name + kNameField, '\0') - raw_name);
    TilfSection s;
    s.name.assign(raw_name, std::min(name_length, kTilfMaxNameLength));
    s.offset = load<std::uint64_t>(entry, kEntryOffOffset);
    s.size = load<std::uint64_t>(entry, kEntryOffSize);
    s.crc32 = load<std::uint32_t>(entry, kEntryOffCrc);
    const auto type = load<std::uint32_t>(entry, kEntryOffType);
    s.type = static_cast<ElementType>(type);
    const std::string label = "section " + std::to_string(i) + " ('" + s.name + "')";
    if (name_length == 0 || name_length == kNameField ||
        !std::ranges::all_of(s.name, is_valid_name_char) || is_reserved_name(s.name) ||
        std::any_of(raw_name + name_length, raw_name + kNameField, [](char c) { return c != 0; })) {
      fail(label + " has an invalid name (file corrupted)");
    }
    if (type > static_cast<std::uint32_t>(kLastElementType)) {
      fail(label + " has unknown element type " + std::to_string(type));
    }
    return s;
  }

  // Every part is checked with this before a byte of it is read. Written as two comparisons
  // instead of offset + length <= size so that nothing can overflow.
  void require_in_file(std::string_view part, std::uint64_t offset, std::uint64_t length) const {
    if (offset <= size_ && length <= size_ - offset) return;
    const std::string end_text = length > std::numeric_limits<std::uint64_t>::max() - offset
                                     ? "past byte 2^64"
                                     : "at byte " + std::to_string(offset + length);
    fail("truncated: section '" + std::string(part) + "' ends " + end_text + " but the file has " +
         std::to_string(size_) + " bytes");
  }
  bool all_zero(std::uint64_t from, std::uint64_t to) const {
    return std::ranges::all_of(bytes_.subspan(from, to - from),
                               [](std::byte b) { return b == std::byte{0}; });
  }
  void require_zero_padding(std::string_view after, std::uint64_t from, std::uint64_t to) const {
    if (!all_zero(from, to)) {
      fail("padding after section '" + std::string(after) + "' is not zero (file corrupted)");
    }
  }
  void check_crc(std::string_view part, std::span<const std::byte> data,
                 std::uint32_t expected) const {
    if (crc32_of(data) != expected) {
      fail("section '" + std::string(part) + "' checksum mismatch (file corrupted)");
    }
  }

  std::span<const std::byte> bytes_;
  std::uint64_t size_;
  std::string path_;
};

}  // namespace

TilfFile::TilfFile(std::filesystem::path path, detail::ReadOnlyMapping mapping)
    : path_(std::move(path)), mapping_(std::move(mapping)) {}

void TilfFile::fail(const std::string& what) const {
  throw std::runtime_error(path_.string() + ": " + what);
}

TilfFile TilfFile::open(const std::filesystem::path& path) {
  const std::string where = path.string();
  const UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) throw std::runtime_error(where + ": cannot open: " + errno_text(errno));
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) {
    throw std::runtime_error(where + ": cannot stat: " + errno_text(errno));
  }
  if (!S_ISREG(st.st_mode)) throw std::runtime_error(where + ": not a regular file");
  const auto size = static_cast<std::uint64_t>(st.st_size);
  if (size > std::numeric_limits<std::size_t>::max()) {
    throw std::runtime_error(where + ": too large to map");
  }
  detail::ReadOnlyMapping mapping;
  if (size > 0) {  // mmap rejects length 0; validate() reports the empty file
    void* p = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd.get(), 0);
    if (p == MAP_FAILED) throw std::runtime_error(where + ": cannot map: " + errno_text(errno));
    mapping = detail::ReadOnlyMapping(static_cast<const std::byte*>(p), size);
  }
  // The mapping keeps the file's pages reachable; the descriptor is not needed past here.
  TilfFile file(path, std::move(mapping));
  file.validate();
  return file;
}

void TilfFile::validate() {
  const FileChecks checks(mapping_.bytes(), path_.string());
  checks.magic_and_version();
  const FileChecks::Parts parts = checks.preamble_and_table();
  sections_ = checks.section_entries(parts);
  checks.contents(parts, sections_);
  header_ = checks.header_json(parts);
}

bool TilfFile::has_section(std::string_view name) const {
  return std::ranges::any_of(sections_, [&](const TilfSection& s) { return s.name == name; });
}

const TilfSection& TilfFile::info(std::string_view name) const {
  const auto it =
      std::ranges::find_if(sections_, [&](const TilfSection& s) { return s.name == name; });
  if (it == sections_.end()) {
    std::string names;
    for (const TilfSection& s : sections_)
      names += (names.empty() ? "" : ", ") + s.name;
    fail("no section '" + std::string(name) + "' (it has: " + (names.empty() ? "none" : names) +
         ")");
  }
  return *it;
}

std::span<const std::byte> TilfFile::section(std::string_view name) const {
  const TilfSection& s = info(name);
  return mapping_.bytes().subspan(s.offset, s.size);
}

std::span<const std::byte> TilfFile::checked_bytes(std::string_view name, std::size_t elem_size,
                                                   std::size_t elem_align, ElementType type,
                                                   bool exact) const {
  const TilfSection& s = info(name);
  const std::string quoted = "section '" + s.name + "'";
  const bool compatible =
      exact ? s.type == type
            : (s.type == type || s.type == ElementType::kRaw || type == ElementType::kRaw);
  if (!compatible) {
    fail(quoted + " holds " + std::string(to_string(s.type)) + " elements, not " +
         std::string(to_string(type)));
  }
  if (s.size % elem_size != 0) {
    fail(quoted + " has " + std::to_string(s.size) + " bytes, not a multiple of the element " +
         "size " + std::to_string(elem_size));
  }
  const std::span<const std::byte> bytes = section(name);
  if (reinterpret_cast<std::uintptr_t>(bytes.data()) % elem_align != 0) {
    fail(quoted + " is not aligned to " + std::to_string(elem_align) + " bytes");
  }
  return bytes;
}

}  // namespace tilf::ilf
