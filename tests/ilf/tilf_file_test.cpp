// Tests of the .tilf container. Expected bytes and offsets come from the layout table in
// tilf_file.hpp, re-derived here by an independent hand encoder (encode_by_hand) and by zlib
// directly, never from the code under test.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <tilf/ilf/tilf_file.hpp>

namespace tilf::ilf {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::byte>;

// --- independent encoding of the documented layout -------------------------------------------

constexpr std::uint64_t round64(std::uint64_t x) {
  return (x + 63) / 64 * 64;
}

void put_le(Bytes& b, std::size_t at, std::uint64_t value, int width) {
  for (int i = 0; i < width; ++i)
    b[at + i] = std::byte((value >> (8 * i)) & 0xff);
}
std::uint64_t get_le(const Bytes& b, std::size_t at, int width) {
  std::uint64_t v = 0;
  for (int i = 0; i < width; ++i)
    v |= std::uint64_t(std::to_integer<unsigned>(b[at + i])) << (8 * i);
  return v;
}
std::uint32_t zcrc(const Bytes& b, std::size_t from, std::size_t length) {
  return static_cast<std::uint32_t>(
      crc32_z(0, reinterpret_cast<const Bytef*>(b.data()) + from, length));
}

struct HandSection {
  std::string name;
  Bytes data;
  std::uint32_t type = 0;
};

// Recomputes all checksums from the fields in the bytes, wherever they point inside the file:
// lets fuzzed files get past the CRCs to the structural checks behind them.
void fix_crcs(Bytes& b) {
  if (b.size() < 64) return;
  const std::uint64_t hlen = get_le(b, 16, 8), table = get_le(b, 24, 8), count = get_le(b, 32, 4);
  const std::uint64_t size = b.size();
  if (table <= size && count * 56 <= size - table) {
    for (std::uint64_t i = 0; i < count; ++i) {
      const std::size_t e = table + i * 56;
      const std::uint64_t off = get_le(b, e + 32, 8), len = get_le(b, e + 40, 8);
      if (off <= size && len <= size - off) put_le(b, e + 48, zcrc(b, off, len), 4);
    }
    put_le(b, 40, zcrc(b, table, count * 56), 4);
  }
  if (hlen <= size - 64) put_le(b, 36, zcrc(b, 64, hlen), 4);
  put_le(b, 60, zcrc(b, 0, 60), 4);
}

Bytes encode_by_hand(const std::string& header, const std::vector<HandSection>& sections) {
  const std::uint64_t table = round64(64 + header.size());
  std::uint64_t end = table + 56 * sections.size();
  std::vector<std::uint64_t> offsets;
  for (const HandSection& s : sections) {
    offsets.push_back(round64(end));
    end = offsets.back() + s.data.size();
  }
  Bytes b(end, std::byte{0});
  const unsigned char magic[8] = {0x54, 0x49, 0x4c, 0x46, 0x89, 0x0d, 0x0a, 0x0a};
  std::memcpy(b.data(), magic, 8);
  put_le(b, 8, 1, 4);
  put_le(b, 16, header.size(), 8);
  put_le(b, 24, table, 8);
  put_le(b, 32, sections.size(), 4);
  std::memcpy(b.data() + 64, header.data(), header.size());
  for (std::size_t i = 0; i < sections.size(); ++i) {
    const std::size_t e = table + 56 * i;
    std::memcpy(b.data() + e, sections[i].name.data(), sections[i].name.size());
    put_le(b, e + 32, offsets[i], 8);
    put_le(b, e + 40, sections[i].data.size(), 8);
    put_le(b, e + 52, sections[i].type, 4);
    std::copy(sections[i].data.begin(), sections[i].data.end(), b.begin() + offsets[i]);
  }
  fix_crcs(b);
  return b;
}

template <typename T>
Bytes bytes_of(const std::vector<T>& v) {
  const auto s = std::as_bytes(std::span(v));
  return Bytes(s.begin(), s.end());
}
Bytes bytes_of(std::string_view s) {
  const auto b = std::as_bytes(std::span(s.data(), s.size()));
  return Bytes(b.begin(), b.end());
}

// --- files -----------------------------------------------------------------------------------

class TilfFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("tilf_file_test." + std::to_string(::getpid()) + "." + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path file(const std::string& name) const { return dir_ / name; }

  static void write_bytes(const fs::path& p, const Bytes& b) {
    // Unlink first: ext4 flushes a file rewritten through O_TRUNC on close, which made the
    // thousands of rewrites here take seconds.
    fs::remove(p);
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    ASSERT_TRUE(out.good()) << p;
  }
  static Bytes read_bytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    const std::vector<char> c((std::istreambuf_iterator<char>(in)), {});
    return bytes_of(std::string_view(c.data(), c.size()));
  }
  // The message of the std::runtime_error that opening throws, or "" if it opens. Any other
  // exception type escapes and fails the test.
  static std::string open_error(const fs::path& p) {
    try {
      const TilfFile f = TilfFile::open(p);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return {};
  }

  fs::path dir_;
};

// The small file used for the cut and flip tests, with its layout worked out by hand:
//   header {"k":"v"} 9 bytes [64,73), padding [73,128), table 4 x 56 [128,352),
//   padding [352,384), a [384,389), padding [389,448), b empty at 448, c [448,460),
//   padding [460,512), e empty at 512 = end of file.
const std::vector<HandSection> kSmallSections = {
    {"a", bytes_of(std::string_view("hello")), 0},
    {"b", {}, 0},
    {"c", bytes_of(std::vector<float>{1.5f, -2.0f, 1e-30f}), 10},
    {"e", {}, 0},
};
constexpr std::size_t kSmallSize = 512;
constexpr std::array<std::pair<std::size_t, std::size_t>, 4> kSmallPadding{
    {{73, 128}, {352, 384}, {389, 448}, {460, 512}}};

TilfWriter small_writer() {
  TilfWriter w;
  w.set_header({{"k", "v"}});
  w.add_section("a", std::span(kSmallSections[0].data));
  w.add_section("b", std::span<const std::byte>());
  w.add_section("c", std::vector<float>{1.5f, -2.0f, 1e-30f});
  w.add_section("e", std::span<const std::byte>());
  return w;
}

// --- layout ----------------------------------------------------------------------------------

TEST_F(TilfFileTest, WriterOutputMatchesTheDocumentedLayoutByteForByte) {
  const fs::path p = file("small.tilf");
  small_writer().write(p);
  const Bytes got = read_bytes(p);
  const Bytes expected = encode_by_hand(R"({"k":"v"})", kSmallSections);
  ASSERT_EQ(expected.size(), kSmallSize);
  ASSERT_EQ(got.size(), kSmallSize);
  EXPECT_TRUE(got == expected);
  // A few fields spelled out, so that a shared mistake in both encoders still shows.
  const unsigned char magic[8] = {'T', 'I', 'L', 'F', 0x89, '\r', '\n', '\n'};
  EXPECT_EQ(std::memcmp(got.data(), magic, 8), 0);
  EXPECT_EQ(get_le(got, 8, 4), 1u);     // version
  EXPECT_EQ(get_le(got, 16, 8), 9u);    // header length
  EXPECT_EQ(get_le(got, 24, 8), 128u);  // table offset
  EXPECT_EQ(get_le(got, 32, 4), 4u);    // section count
  EXPECT_EQ(std::memcmp(got.data() + 64, R"({"k":"v"})", 9), 0);
  EXPECT_EQ(get_le(got, 128 + 56 * 2 + 32, 8), 448u);  // c's offset
  EXPECT_EQ(get_le(got, 128 + 56 * 2 + 40, 8), 12u);   // c's size
  EXPECT_EQ(get_le(got, 128 + 56 * 2 + 52, 4), 10u);   // c's type: f32
  EXPECT_EQ(get_le(got, 128 + 56 * 3 + 32, 8), 512u);  // e's offset
}

TEST_F(TilfFileTest, ReaderReadsAHandEncodedFile) {
  const fs::path p = file("hand.tilf");
  write_bytes(p, encode_by_hand(R"({"k":"v"})", kSmallSections));
  const TilfFile f = TilfFile::open(p);
  EXPECT_EQ(f.header(), nlohmann::json({{"k", "v"}}));
  ASSERT_EQ(f.sections().size(), 4u);
  EXPECT_EQ(f.sections()[2].name, "c");
  EXPECT_EQ(f.sections()[2].offset, 448u);
  EXPECT_EQ(f.sections()[2].type, ElementType::kF32);
  const auto c = f.typed<float>("c");
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0], 1.5f);
  EXPECT_EQ(c[1], -2.0f);
  EXPECT_EQ(c[2], 1e-30f);
  EXPECT_EQ(f.section("b").size(), 0u);
}

// --- round trips -----------------------------------------------------------------------------

TEST_F(TilfFileTest, RoundTripIsBitIdentical) {
  std::vector<float> radiance(3 * 1000);
  for (std::size_t i = 0; i < radiance.size(); ++i)
    radiance[i] = std::sin(0.37f * i) * 1e3f;
  radiance[7] = std::numeric_limits<float>::infinity();
  radiance[8] = -0.0f;
  std::uint32_t nan_bits = 0x7fc12345;  // a NaN payload must survive too
  std::memcpy(&radiance[9], &nan_bits, 4);
  const std::vector<std::uint16_t> halves{0x3c00, 0xc000, 0x7bff, 0x0001};
  const std::vector<std::int64_t> ids{-1, 0, std::numeric_limits<std::int64_t>::max()};
  const nlohmann::json header = {{"region", {{"min", {-1.0, 0.0, -1.5}}, {"max", {1.0, 2.5, 1.5}}}},
                                 {"resolutions", {{"face", 64}, {"directions", 32}}},
                                 {"units", "W sr^-1 m^-2 (m²)"},
                                 {"scene_hash", "0123456789abcdef"}};

  TilfWriter w;
  w.set_header(header);
  w.add_section("radiance", radiance);
  w.add_section("empty", std::span<const std::byte>());
  w.add_section("halves", halves, ElementType::kF16);
  w.add_section("ids", std::span(ids));
  w.add_section("odd", bytes_of(std::string_view("x")));
  const fs::path p = file("round.tilf");
  w.write(p);

  const TilfFile f = TilfFile::open(p);
  EXPECT_EQ(f.header(), header);
  ASSERT_EQ(f.sections().size(), 5u);
  const char* const names[] = {"radiance", "empty", "halves", "ids", "odd"};
  for (std::size_t i = 0; i < 5; ++i)
    EXPECT_EQ(f.sections()[i].name, names[i]);

  const auto r = f.section("radiance");
  ASSERT_EQ(r.size(), radiance.size() * 4);
  EXPECT_EQ(std::memcmp(r.data(), radiance.data(), r.size()), 0);
  EXPECT_EQ(f.info("radiance").type, ElementType::kF32);
  EXPECT_EQ(f.typed<float>("radiance").size(), radiance.size());
  EXPECT_TRUE(f.has_section("empty"));
  EXPECT_EQ(f.section("empty").size(), 0u);
  const auto h = f.typed<std::uint16_t>("halves", ElementType::kF16);
  EXPECT_TRUE(std::equal(h.begin(), h.end(), halves.begin(), halves.end()));
  const auto id = f.typed<std::int64_t>("ids");
  EXPECT_TRUE(std::equal(id.begin(), id.end(), ids.begin(), ids.end()));
  EXPECT_EQ(f.info("ids").type, ElementType::kI64);
  ASSERT_EQ(f.section("odd").size(), 1u);
  EXPECT_EQ(f.section("odd")[0], std::byte{'x'});
}

TEST_F(TilfFileTest, EverySectionIsAlignedTo64Bytes) {
  TilfWriter w;
  w.set_header({{"pad", std::string(37, 'p')}});  // an odd header length
  const std::size_t sizes[] = {1, 63, 64, 65, 0, 127, 3, 200};
  const std::string names[] = {"s0", "s1", "s2", "s3", "s4", "s5", "s6", "s7"};
  for (std::size_t i = 0; i < std::size(sizes); ++i) {
    w.add_section(names[i], Bytes(sizes[i], std::byte(i + 1)));
  }
  const fs::path p = file("aligned.tilf");
  w.write(p);
  const TilfFile f = TilfFile::open(p);
  for (std::size_t i = 0; i < std::size(sizes); ++i) {
    const auto s = f.section(names[i]);
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(s.data()) % 64, 0u) << i;
    EXPECT_EQ(f.sections()[i].offset % 64, 0u) << i;
    ASSERT_EQ(s.size(), sizes[i]);
    EXPECT_TRUE(
        std::all_of(s.begin(), s.end(), [&](std::byte b) { return b == std::byte(i + 1); }));
  }
}

TEST_F(TilfFileTest, ManySections) {
  TilfWriter w;
  constexpr int kCount = 1000;
  for (int i = 0; i < kCount; ++i) {
    std::vector<std::int32_t> v(i % 97);
    for (std::size_t j = 0; j < v.size(); ++j)
      v[j] = i * 1000 + static_cast<int>(j);
    w.add_section("section_" + std::to_string(i), v);
  }
  const fs::path p = file("many.tilf");
  w.write(p);
  const TilfFile f = TilfFile::open(p);
  ASSERT_EQ(f.sections().size(), std::size_t{kCount});
  for (int i = 0; i < kCount; ++i) {
    const auto v = f.typed<std::int32_t>("section_" + std::to_string(i));
    ASSERT_EQ(v.size(), std::size_t(i % 97)) << i;
    for (std::size_t j = 0; j < v.size(); ++j)
      ASSERT_EQ(v[j], i * 1000 + static_cast<int>(j));
  }
}

TEST_F(TilfFileTest, LargeSection) {
  std::vector<std::uint32_t> big(10 * 1024 * 1024 / 4);
  std::mt19937 rng(1234);
  for (auto& x : big)
    x = rng();
  TilfWriter w;
  w.add_section("head", bytes_of(std::string_view("abc")));
  w.add_section("big", big);
  const fs::path p = file("large.tilf");
  w.write(p);
  // "{}", table at 128 (2 entries, to 240), head [256, 259), big from 320.
  EXPECT_EQ(fs::file_size(p), 320 + big.size() * 4);
  const TilfFile f = TilfFile::open(p);
  const auto s = f.section("big");
  ASSERT_EQ(s.size(), std::size_t{10 * 1024 * 1024});
  EXPECT_EQ(std::memcmp(s.data(), big.data(), s.size()), 0);
  EXPECT_EQ(f.info("big").crc32, zcrc(bytes_of(big), 0, s.size()));
}

TEST_F(TilfFileTest, SpansSurviveAMove) {
  const fs::path p = file("move.tilf");
  small_writer().write(p);
  TilfFile a = TilfFile::open(p);
  const auto c = a.typed<float>("c");
  TilfFile b = std::move(a);
  EXPECT_EQ(b.typed<float>("c").data(), c.data());
  EXPECT_EQ(c[1], -2.0f);
  TilfFile d = TilfFile::open(p);
  d = std::move(b);  // d's own mapping is released, b's moves in
  EXPECT_EQ(d.typed<float>("c").data(), c.data());
  EXPECT_EQ(c[0], 1.5f);
}

// --- typed access and lookups ----------------------------------------------------------------

// The recorded codes are part of the format (see the layout table), so they are spelled out.
static_assert(static_cast<std::uint32_t>(element_type_v<float>) == 10);
static_assert(static_cast<std::uint32_t>(element_type_v<double>) == 11);
static_assert(static_cast<std::uint32_t>(element_type_v<std::int32_t>) == 6);
static_assert(static_cast<std::uint32_t>(element_type_v<std::uint16_t>) == 3);
static_assert(static_cast<std::uint32_t>(element_type_v<long long>) == 8);
static_assert(static_cast<std::uint32_t>(ElementType::kF16) == 9);
static_assert(element_type_v<std::byte> == ElementType::kRaw);
static_assert(element_type_v<char> == ElementType::kRaw);
static_assert(TilfElementRange<std::vector<float>>);
static_assert(!TilfElementRange<std::vector<std::string>>);  // not trivially copyable
static_assert(!TilfElementRange<std::vector<bool>>);         // not contiguous

TEST_F(TilfFileTest, TypedAccessChecksTypeSizeAndNames) {
  struct Rgb3 {
    float r, g, b;
  };
  TilfWriter w;
  w.add_section("f", std::vector<float>{1, 2, 3, 4, 5, 6});
  w.add_section("raw", Bytes(10));
  const fs::path p = file("typed.tilf");
  w.write(p);
  const TilfFile f = TilfFile::open(p);
  const std::string at = p.string() + ": ";

  const auto rgb = f.typed<Rgb3>("f");  // a struct of floats over an f32 section
  ASSERT_EQ(rgb.size(), 2u);
  EXPECT_EQ(rgb[1].g, 5.0f);
  EXPECT_EQ(f.typed<Rgb3>("f", ElementType::kF32).size(), 2u);
  EXPECT_EQ(f.typed<std::uint16_t>("raw").size(), 5u);  // raw accepts any element type

  const auto error = [&](auto&& call) -> std::string {
    try {
      call();
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_EQ(error([&] { (void)f.typed<std::int32_t>("f"); }),
            at + "section 'f' holds f32 elements, not i32");
  EXPECT_EQ(error([&] { (void)f.typed<std::uint16_t>("f", ElementType::kF16); }),
            at + "section 'f' holds f32 elements, not f16");
  EXPECT_EQ(error([&] { (void)f.typed<std::uint32_t>("raw"); }),
            at + "section 'raw' has 10 bytes, not a multiple of the element size 4");
  EXPECT_EQ(error([&] { (void)f.section("hitmap"); }), at + "no section 'hitmap' (it has: f, raw)");
  EXPECT_FALSE(f.has_section("hitmap"));
  EXPECT_FALSE(f.has_section(""));
}

TEST_F(TilfFileTest, WriterRejectsBadNamesAndHeaders) {
  TilfWriter w;
  const Bytes one(1);
  EXPECT_THROW(w.add_section("", one), std::invalid_argument);
  EXPECT_THROW(w.add_section(std::string(32, 'n'), one), std::invalid_argument);
  EXPECT_THROW(w.add_section("has space", one), std::invalid_argument);
  EXPECT_THROW(w.add_section("tab\there", one), std::invalid_argument);
  EXPECT_THROW(w.add_section("table", one), std::invalid_argument);
  EXPECT_THROW(w.add_section("header", one), std::invalid_argument);
  EXPECT_THROW(w.add_section("x", std::span(one), static_cast<ElementType>(12)),
               std::invalid_argument);
  w.add_section(std::string(31, 'n'), one);
  EXPECT_THROW(w.add_section(std::string(31, 'n'), one), std::invalid_argument);
  EXPECT_THROW(w.set_header(nlohmann::json::array({1, 2})), std::invalid_argument);
  EXPECT_THROW(w.set_header({{"bad", std::string("\xff\xfe")}}), std::invalid_argument);

  const fs::path p = file("names.tilf");
  w.write(p);
  const TilfFile f = TilfFile::open(p);
  EXPECT_TRUE(f.has_section(std::string(31, 'n')));
  EXPECT_EQ(f.header(), nlohmann::json::object());
}

// --- damage: truncation, corruption, garbage -------------------------------------------------

TEST_F(TilfFileTest, EveryTruncationIsAClearError) {
  const Bytes good = encode_by_hand(R"({"k":"v"})", kSmallSections);
  ASSERT_EQ(good.size(), kSmallSize);
  const fs::path p = file("cut.tilf");
  for (std::size_t cut = 0; cut < good.size(); ++cut) {
    write_bytes(p, Bytes(good.begin(), good.begin() + cut));
    const std::string message = open_error(p);
    EXPECT_EQ(message.rfind(p.string() + ": truncated", 0), 0u) << cut << ": " << message;
  }
  // Exact messages at a few cut points, from the hand-worked layout above.
  const auto message_at = [&](std::size_t cut) {
    write_bytes(p, Bytes(good.begin(), good.begin() + cut));
    return open_error(p);
  };
  const std::string at = p.string() + ": truncated: ";
  EXPECT_EQ(message_at(40), at + "section 'preamble' ends at byte 64 but the file has 40 bytes");
  EXPECT_EQ(message_at(70), at + "section 'header' ends at byte 73 but the file has 70 bytes");
  EXPECT_EQ(message_at(300), at + "section 'table' ends at byte 352 but the file has 300 bytes");
  EXPECT_EQ(message_at(455), at + "section 'c' ends at byte 460 but the file has 455 bytes");
  EXPECT_EQ(message_at(500), at + "section 'e' ends at byte 512 but the file has 500 bytes");
  EXPECT_EQ(message_at(0), at + "the file is empty");
}

TEST_F(TilfFileTest, AppendedBytesAreRejected) {
  Bytes b = encode_by_hand(R"({"k":"v"})", kSmallSections);
  b.push_back(std::byte{0});
  const fs::path p = file("long.tilf");
  write_bytes(p, b);
  EXPECT_EQ(open_error(p), p.string() +
                               ": 1 unexpected bytes after the last section, which ends at byte "
                               "512 (file corrupted or appended to)");
}

// Every byte of the file is covered by a CRC, checked by value (magic, version, flags) or
// required to be zero (padding, reserved bytes), so every single-byte change must fail the
// load; none is allowed to pass, not even in alignment padding.
TEST_F(TilfFileTest, EverySingleByteCorruptionIsDetected) {
  const Bytes good = encode_by_hand(R"({"k":"v"})", kSmallSections);
  ASSERT_EQ(good.size(), kSmallSize);
  const fs::path p = file("flip.tilf");
  std::size_t padding_hits = 0;
  for (std::size_t i = 0; i < good.size(); ++i) {
    for (const unsigned mask : {0xffu, 0x01u, 0x80u}) {
      Bytes bad = good;
      bad[i] ^= std::byte(mask);
      write_bytes(p, bad);
      const std::string message = open_error(p);
      ASSERT_FALSE(message.empty()) << "byte " << i << " ^ " << mask << " went unnoticed";
      EXPECT_EQ(message.rfind(p.string() + ": ", 0), 0u) << message;
      const bool in_padding = std::ranges::any_of(
          kSmallPadding, [&](const auto& range) { return i >= range.first && i < range.second; });
      if (in_padding) {
        EXPECT_NE(message.find("padding"), std::string::npos) << i << ": " << message;
        ++padding_hits;
      } else {
        const bool named = message.find("checksum mismatch") != std::string::npos ||
                           message.find("magic") != std::string::npos ||
                           message.find("format version") != std::string::npos;
        EXPECT_TRUE(named) << i << ": " << message;
      }
    }
  }
  EXPECT_EQ(padding_hits, 3u * (55 + 32 + 59 + 52));  // every padding byte was tried
}

TEST_F(TilfFileTest, ChecksumMismatchNamesTheSection) {
  TilfWriter w;
  w.add_section("hitmap", std::vector<float>(100, 0.25f));
  const fs::path p = file("crc.tilf");
  w.write(p);
  Bytes b = read_bytes(p);
  b[b.size() - 17] ^= std::byte{0x10};  // inside hitmap's data, the last part of the file
  write_bytes(p, b);
  EXPECT_EQ(open_error(p), p.string() + ": section 'hitmap' checksum mismatch (file corrupted)");

  b = encode_by_hand(R"({"k":"v"})", kSmallSections);
  b[66] = std::byte{'K'};  // header JSON, with the CRC left as it was
  write_bytes(p, b);
  EXPECT_EQ(open_error(p), p.string() + ": section 'header' checksum mismatch (file corrupted)");
}

TEST_F(TilfFileTest, WrongMagicIsNamed) {
  const fs::path p = file("magic.tilf");
  const Bytes good = encode_by_hand("{}", {});

  write_bytes(p, bytes_of(std::string_view("hello, this is a text file\n")));
  EXPECT_EQ(open_error(p), p.string() + ": not a .tilf file (wrong magic)");

  write_bytes(p, bytes_of(std::string_view("\x89PNG\r\n\x1a\n and more")));
  EXPECT_EQ(open_error(p), p.string() + ": not a .tilf file (wrong magic)");

  Bytes dos2unix = good;  // CR LF -> LF
  dos2unix.erase(dos2unix.begin() + 5);
  write_bytes(p, dos2unix);
  EXPECT_NE(open_error(p).find("damaged magic"), std::string::npos);

  Bytes unix2dos = good;  // lone LF -> CR LF
  unix2dos.insert(unix2dos.begin() + 7, std::byte{'\r'});
  write_bytes(p, unix2dos);
  EXPECT_NE(open_error(p).find("damaged magic"), std::string::npos);

  Bytes seven_bit = good;  // 8th bit stripped
  seven_bit[4] = std::byte{0x09};
  write_bytes(p, seven_bit);
  EXPECT_NE(open_error(p).find("damaged magic"), std::string::npos);
}

TEST_F(TilfFileTest, WrongVersionIsNamed) {
  const fs::path p = file("F.tilf");
  Bytes b = encode_by_hand("{}", {{"hitmap", Bytes(8), 0}});
  put_le(b, 8, 2, 4);
  fix_crcs(b);  // a consistent file of another version
  write_bytes(p, b);
  EXPECT_EQ(open_error(p), p.string() + ": format version 2, this build reads version 1");

  put_le(b, 8, 1, 4);
  put_le(b, 12, 1, 4);  // a flag this version does not know
  fix_crcs(b);
  write_bytes(p, b);
  EXPECT_NE(open_error(p).find("unsupported flags 1"), std::string::npos);
}

TEST_F(TilfFileTest, InconsistentTablesAreRejected) {
  const fs::path p = file("table.tilf");
  const auto error_of = [&](Bytes b) {
    fix_crcs(b);
    write_bytes(p, b);
    return open_error(p);
  };
  const std::string at = p.string() + ": ";
  // "{}", table at 128 (2 entries, to 240), a [256, 264), b [320, 328).
  const Bytes good = encode_by_hand("{}", {{"a", Bytes(8), 0}, {"b", Bytes(8), 0}});

  EXPECT_EQ(error_of(encode_by_hand("{}", {{"a", Bytes(8), 0}, {"a", Bytes(8), 0}})),
            at + "duplicate section 'a'");
  EXPECT_EQ(error_of(encode_by_hand("[1,2]", {})), at + "header is not a JSON object");
  EXPECT_NE(error_of(encode_by_hand("{\"k\":", {})).find("header is not valid JSON"),
            std::string::npos);
  EXPECT_NE(error_of(encode_by_hand("{\"k\":\"\xff\"}", {})).find("header is not valid JSON"),
            std::string::npos);

  Bytes b = good;
  b[128] = std::byte{0};  // empty name
  EXPECT_EQ(error_of(b), at + "section 0 ('') has an invalid name (file corrupted)");
  b = good;
  std::memset(b.data() + 128, 'x', 32);  // no terminating NUL
  EXPECT_NE(error_of(b).find("has an invalid name"), std::string::npos);
  b = good;
  b[128 + 20] = std::byte{'z'};  // bytes after the NUL must be zero
  EXPECT_NE(error_of(b).find("has an invalid name"), std::string::npos);
  b = good;
  put_le(b, 128 + 52, 99, 4);
  EXPECT_EQ(error_of(b), at + "section 0 ('a') has unknown element type 99");
  b = good;
  put_le(b, 128 + 56 + 32, 192, 8);  // b overlapping a
  EXPECT_EQ(error_of(b), at + "section 'b' is at byte 192, expected byte 320 (file corrupted)");
  b = good;
  put_le(b, 128 + 32, std::numeric_limits<std::uint64_t>::max() - 3, 8);
  EXPECT_EQ(error_of(b), at + "truncated: section 'a' ends past byte 2^64 but the file has 328 "
                              "bytes");
  b = good;
  put_le(b, 24, 0, 8);  // table over the preamble
  EXPECT_EQ(error_of(b), at + "section 'table' is at byte 0, expected byte 128 (file corrupted)");
  b = good;
  put_le(b, 16, std::numeric_limits<std::uint64_t>::max(), 8);
  EXPECT_EQ(error_of(b), at + "truncated: section 'header' ends past byte 2^64 but the file has "
                              "328 bytes");
  b = good;
  put_le(b, 32, 0xffffffffu, 4);  // 2^32 - 1 entries: must not allocate for them
  EXPECT_NE(error_of(b).find("truncated: section 'table'"), std::string::npos);
}

TEST_F(TilfFileTest, RandomGarbageNeverCrashes) {
  std::mt19937_64 rng(42);
  const fs::path p = file("garbage.tilf");
  const Bytes good = encode_by_hand(R"({"k":"v"})", kSmallSections);
  for (int round = 0; round < 300; ++round) {
    Bytes b(rng() % 1500);
    for (auto& x : b)
      x = std::byte(rng() & 0xff);
    if (round % 2 == 1 && b.size() >= 12) {  // get past the magic and version checks
      std::copy(good.begin(), good.begin() + 12, b.begin());
    }
    write_bytes(p, b);
    EXPECT_FALSE(open_error(p).empty()) << round;
  }
}

// Random damage to a valid file with every CRC then made consistent again, so the structural
// checks behind the CRCs are what stands between the reader and out-of-bounds reads (run it
// under TILF_SANITIZE to see them). A file that opens must keep every section inside itself.
TEST_F(TilfFileTest, FuzzedFilesWithValidChecksums) {
  std::mt19937_64 rng(7);
  const fs::path p = file("fuzz.tilf");
  const Bytes good = encode_by_hand(R"({"k":"v"})", kSmallSections);
  int opened = 0;
  for (int round = 0; round < 3000; ++round) {
    Bytes b = good;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      // Mostly the preamble fields and the table, where the offsets and sizes live.
      const std::size_t i = rng() % 3 == 0 ? rng() % b.size()
                            : rng() % 2    ? 8 + rng() % 32
                                           : 128 + rng() % 224;
      b[i] = std::byte(rng() & 0xff);
    }
    if (rng() % 8 == 0) b.resize(rng() % (b.size() + 100));
    fix_crcs(b);
    write_bytes(p, b);
    try {
      const TilfFile f = TilfFile::open(p);
      ++opened;
      for (const TilfSection& s : f.sections()) {
        ASSERT_LE(s.offset, f.file_size());
        ASSERT_LE(s.size, f.file_size() - s.offset);
        ASSERT_EQ(f.section(s.name).size(), s.size);
      }
    } catch (const std::runtime_error& e) {
      ASSERT_EQ(std::string(e.what()).rfind(p.string() + ": ", 0), 0u) << e.what();
    }
  }
  EXPECT_GT(opened, 0);  // some edits are harmless (e.g. a CRC field rewritten by fix_crcs)
}

// --- writing and opening ---------------------------------------------------------------------

TEST_F(TilfFileTest, AtomicWriteLeavesNoTemporary) {
  const fs::path p = file("db.tilf");
  write_bytes(file("db.tilf.tmp"), bytes_of(std::string_view("stale, from a crashed write")));
  TilfWriter first;
  first.set_header({{"generation", 1}});
  first.write(p);
  TilfWriter second;
  second.set_header({{"generation", 2}});
  second.write(p);  // replaces the first

  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir_)) {
    names.push_back(entry.path().filename().string());
  }
  EXPECT_EQ(names, std::vector<std::string>{"db.tilf"});
  EXPECT_EQ(TilfFile::open(p).header().at("generation"), 2);
}

TEST_F(TilfFileTest, FailedWriteNamesThePathAndCleansUp) {
  TilfWriter w;
  w.add_section("a", Bytes(3));
  const fs::path missing_dir = file("no/such/dir/x.tilf");
  try {
    w.write(missing_dir);
    FAIL() << "write into a missing directory succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(missing_dir.string() + ": cannot write", 0), 0u)
        << e.what();
  }
  // The rename fails when the target is a non-empty directory; the .tmp must not stay behind.
  const fs::path dir_target = file("occupied");
  fs::create_directories(dir_target / "child");
  try {
    w.write(dir_target);
    FAIL() << "write over a directory succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(dir_target.string() + ": cannot rename", 0), 0u)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(file("occupied.tmp")));
}

TEST_F(TilfFileTest, OpenNamesMissingFilesAndDirectories) {
  const fs::path p = file("absent.tilf");
  EXPECT_EQ(open_error(p), p.string() + ": cannot open: No such file or directory");
  EXPECT_EQ(open_error(dir_), dir_.string() + ": not a regular file");
}

}  // namespace
}  // namespace tilf::ilf
