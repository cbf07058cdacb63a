#pragma once
// The on-disk container of the ILF database (.tilf, DESIGN.md §7 "Files"): a fixed binary
// preamble, a free-form JSON header, a section table and named binary sections, each section
// 64-byte aligned so that float/half arrays can be used in place from a read-only mapping.
// Every part is checked with zlib's crc32() (the CRC-32 of gzip and PNG). The container never
// interprets the header or the sections.
//
// Layout (little-endian; offsets in bytes from the start of the file):
//   preamble   [0, 64)
//     0  u8[8] magic "TILF\x89\r\n\n" (8th bit and both line-ending forms catch text mode)
//     8  u32   format version (1)
//    12  u32   flags (0; a reader rejects flags it does not know)
//    16  u64   header length H (bytes of UTF-8 JSON)
//    24  u64   section-table offset T
//    32  u32   section count N
//    36  u32   CRC-32 of the header JSON
//    40  u32   CRC-32 of the section table
//    44  u8[16] reserved, zero
//    60  u32   CRC-32 of bytes [0, 60)
//   header     [64, 64 + H)                JSON object
//   table      [T, T + 56 N), T = align64(64 + H); entry i:
//     0  char[32] name, NUL-padded (1..31 printable ASCII characters)
//    32  u64   offset (absolute, multiple of 64)
//    40  u64   size in bytes
//    48  u32   CRC-32 of the section's bytes
//    52  u32   element type: 0 raw, 1 u8, 2 i8, 3 u16, 4 i16, 5 u32, 6 i32, 7 u64, 8 i64,
//              9 f16, 10 f32, 11 f64
//   sections   in table order, section i at align64(end of the previous part); the file ends
//              where the last part ends. Padding bytes are zero and are checked, so any
//              single-byte change of a file is detected.
#include <bit>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <ranges>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

namespace tilf::ilf {

static_assert(std::endian::native == std::endian::little,
              ".tilf sections are used in place, which needs a little-endian host");

inline constexpr std::uint32_t kTilfFormatVersion = 1;
inline constexpr std::size_t kTilfAlignment = 64;
inline constexpr std::size_t kTilfMaxNameLength = 31;

// Element type recorded per section, so that a reader can refuse to view f32 data as i32.
// kF16 has no C++20 type: write and read it through std::uint16_t with an explicit type.
enum class ElementType : std::uint32_t {
  kRaw = 0,
  kU8,
  kI8,
  kU16,
  kI16,
  kU32,
  kI32,
  kU64,
  kI64,
  kF16,
  kF32,
  kF64,
};

std::string_view to_string(ElementType type);

// The element type a span of T records by default: exact for arithmetic types, kRaw for
// everything else (structs, char, bool), which typed<T>() then accepts as any layout.
template <typename T>
consteval ElementType element_type_of() {
  using U = std::remove_cv_t<T>;
  if constexpr (std::is_same_v<U, float>) {
    return ElementType::kF32;
  } else if constexpr (std::is_same_v<U, double>) {
    return ElementType::kF64;
  } else if constexpr (std::is_integral_v<U> && !std::is_same_v<U, bool> &&
                       !std::is_same_v<U, char>) {
    constexpr bool s = std::is_signed_v<U>;
    if constexpr (sizeof(U) == 1) return s ? ElementType::kI8 : ElementType::kU8;
    if constexpr (sizeof(U) == 2) return s ? ElementType::kI16 : ElementType::kU16;
    if constexpr (sizeof(U) == 4) return s ? ElementType::kI32 : ElementType::kU32;
    if constexpr (sizeof(U) == 8) return s ? ElementType::kI64 : ElementType::kU64;
    return ElementType::kRaw;
  } else {
    return ElementType::kRaw;
  }
}
template <typename T>
inline constexpr ElementType element_type_v = element_type_of<T>();

// What a section can be viewed as, and what it can be written from.
template <typename T>
concept TilfElement = std::is_trivially_copyable_v<T>;
template <typename R>
concept TilfElementRange = std::ranges::contiguous_range<R> && std::ranges::sized_range<R> &&
    TilfElement<std::ranges::range_value_t<R>>;

struct TilfSection {
  std::string name;
  std::uint64_t offset = 0;  // from the start of the file
  std::uint64_t size = 0;    // bytes
  std::uint32_t crc32 = 0;
  ElementType type = ElementType::kRaw;
};

// Collects a header and sections in memory, then writes them in one go. Sections are copied,
// so the caller's buffers need not outlive the writer.
class TilfWriter {
 public:
  // The header must be a JSON object; it is serialised here, so invalid UTF-8 fails early.
  // Throws std::invalid_argument.
  void set_header(const nlohmann::json& header);

  // Names: 1..31 printable ASCII characters, unique; "preamble", "header" and "table" are
  // reserved for the container's own parts (they name those parts in error messages).
  // Throws std::invalid_argument.
  void add_section(std::string_view name, std::span<const std::byte> data,
                   ElementType type = ElementType::kRaw);

  // Any contiguous range of trivially copyable elements (std::vector<float>, std::span<const
  // Rgb>, ...), recorded with the element type of its value type unless one is given.
  template <TilfElementRange R>
  void add_section(std::string_view name, const R& data,
                   ElementType type = element_type_v<std::ranges::range_value_t<R>>) {
    add_section(name, std::as_bytes(std::span(std::ranges::data(data), std::ranges::size(data))),
                type);
  }

  // Writes path + ".tmp", flushes it to disk and renames it over path, so that path holds
  // either the old file or the complete new one, never a partial one. Not safe against two
  // writers of the same path at once (they share the .tmp name). Throws std::runtime_error
  // naming the path.
  void write(const std::filesystem::path& path) const;

 private:
  struct Pending {
    std::string name;
    std::vector<std::byte> data;
    ElementType type = ElementType::kRaw;
    std::uint32_t crc32 = 0;
  };
  std::string header_json_ = "{}";
  std::vector<Pending> sections_;
};

namespace detail {
// A read-only private mapping of a whole file; unmapped on destruction. Move-only.
class ReadOnlyMapping {
 public:
  ReadOnlyMapping() = default;
  ReadOnlyMapping(const std::byte* data, std::size_t size) : data_(data), size_(size) {}
  ReadOnlyMapping(ReadOnlyMapping&& other) noexcept;
  ReadOnlyMapping& operator=(ReadOnlyMapping&& other) noexcept;
  ReadOnlyMapping(const ReadOnlyMapping&) = delete;
  ReadOnlyMapping& operator=(const ReadOnlyMapping&) = delete;
  ~ReadOnlyMapping();

  std::span<const std::byte> bytes() const { return {data_, size_}; }

 private:
  const std::byte* data_ = nullptr;
  std::size_t size_ = 0;
};
}  // namespace detail

// A validated, memory-mapped .tilf file. Section spans point into the mapping (no copy) and
// stay valid as long as this object or the one it is moved into lives. The file must not be
// truncated in place while mapped (TilfWriter never does: it replaces files by rename).
class TilfFile {
 public:
  // Validates everything before returning: magic, version, flags, every size and offset
  // against the file size, layout, zero padding, names, and every CRC. Throws
  // std::runtime_error whose message starts with the path.
  [[nodiscard]] static TilfFile open(const std::filesystem::path& path);

  const std::filesystem::path& path() const { return path_; }
  std::uint64_t file_size() const { return mapping_.bytes().size(); }
  const nlohmann::json& header() const { return header_; }
  std::span<const TilfSection> sections() const { return sections_; }  // in file order

  bool has_section(std::string_view name) const;
  const TilfSection& info(std::string_view name) const;  // throws std::runtime_error if absent
  std::span<const std::byte> section(std::string_view name) const;  // likewise

  // A typed view; checks that the size is a multiple of sizeof(T), the alignment, and that
  // the recorded element type is compatible (equal, or one of the two is kRaw).
  template <TilfElement T>
  std::span<const T> typed(std::string_view name) const {
    return cast<T>(checked_bytes(name, sizeof(T), alignof(T), element_type_v<T>, false));
  }
  // The same, but the recorded element type must be exactly `expected` (e.g. kF16 read as
  // std::uint16_t, or kF32 read as a struct of floats).
  template <TilfElement T>
  std::span<const T> typed(std::string_view name, ElementType expected) const {
    return cast<T>(checked_bytes(name, sizeof(T), alignof(T), expected, true));
  }

 private:
  TilfFile(std::filesystem::path path, detail::ReadOnlyMapping mapping);
  void validate();
  [[noreturn]] void fail(const std::string& what) const;
  std::span<const std::byte> checked_bytes(std::string_view name, std::size_t elem_size,
                                           std::size_t elem_align, ElementType type,
                                           bool exact) const;
  template <typename T>
  static std::span<const T> cast(std::span<const std::byte> bytes) {
    // The mapping holds the bytes of trivially copyable objects written by TilfWriter;
    // viewing them in place is the point of the format (std::start_lifetime_as is C++23).
    return {reinterpret_cast<const T*>(bytes.data()), bytes.size() / sizeof(T)};
  }

  std::filesystem::path path_;
  detail::ReadOnlyMapping mapping_;
  nlohmann::json header_;
  std::vector<TilfSection> sections_;
};

}  // namespace tilf::ilf
