#include <gtest/gtest.h>
#include <tilf/capture/probe_set.hpp>
#include <tilf/capture/probe_unwrap.hpp>
#include <tilf/render/image_io.hpp>

#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;

// A valid 2x1x2 probe set on disk; each case breaks one thing and checks the message.
struct ProbeDir {
  fs::path dir;
  ProbeManifest manifest;

  explicit ProbeDir(const std::string& name) : dir(fs::path(testing::TempDir()) / name) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    manifest.scene = "test";
    manifest.capture_region.lo = Vec3(-1, 0, -1);
    manifest.capture_region.hi = Vec3(1, 1, 1);
    int id = 0;
    for (const float x : {-0.5f, 0.5f}) {
      for (const float z : {-0.5f, 0.5f}) {
        ProbeRecord r;
        r.id = id;
        r.image = std::string("p").append(std::to_string(id)).append(".exr");
        r.position = Vec3(x, x < 0.0f ? 0.25f : 0.75f, z);  // two layers: the set spans y too
        r.width = 8;
        r.height = 4;
        write_exr(dir / r.image, Image(8, 4, Rgb(0.5f)));
        manifest.probes.push_back(r);
        ++id;
      }
    }
  }
  std::string load_error() {
    write_probe_manifest(dir / "probes.json", manifest);
    try {
      load_probe_set(dir / "probes.json");
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "";
  }
};

void expect_error(const std::string& error, const std::string& part) {
  EXPECT_NE(error.find(part), std::string::npos) << "expected '" << part << "' in: " << error;
}

TEST(ProbeSet, AValidSetLoads) {
  ProbeDir d("valid");
  write_probe_manifest(d.dir / "probes.json", d.manifest);
  const ProbeSet set = load_probe_set(d.dir / "probes.json");
  ASSERT_EQ(set.probes.size(), 4u);
  EXPECT_EQ(set.probes[3].position, Vec3(0.5f, 0.75f, 0.5f));
  EXPECT_EQ(set.probes[0].image.at(7, 3), Rgb(0.5f));
}

TEST(ProbeSet, EveryProblemNamesTheProbe) {
  {
    ProbeDir d("missing");
    fs::remove(d.dir / "p2.exr");
    expect_error(d.load_error(), "probe 2 (p2.exr): image file is missing");
  }
  {
    ProbeDir d("size");
    write_exr(d.dir / "p1.exr", Image(16, 8, Rgb(0.5f)));
    expect_error(d.load_error(), "probe 1 (p1.exr): image is 16x8 but the manifest says 8x4");
  }
  {
    ProbeDir d("aspect");
    d.manifest.probes[0].width = d.manifest.probes[0].height = 0;
    write_exr(d.dir / "p0.exr", Image(8, 8, Rgb(0.5f)));
    expect_error(d.load_error(),
                 "probe 0 (p0.exr): image is 8x8, a lat-long probe needs width = 2 x height");
  }
  {
    ProbeDir d("nan");
    Image img(8, 4, Rgb(0.5f));
    img.at(3, 2) = Rgb(0.5f, NAN, 0.5f);
    write_exr(d.dir / "p3.exr", img);
    expect_error(d.load_error(), "probe 3 (p3.exr): pixel (3, 2) is not finite");
  }
  {
    ProbeDir d("negative");
    Image img(8, 4, Rgb(0.5f));
    img.at(0, 0) = Rgb(-1.0f);
    write_exr(d.dir / "p1.exr", img);
    expect_error(d.load_error(), "probe 1 (p1.exr): pixel (0, 0) is negative");
  }
  {
    ProbeDir d("outside");
    d.manifest.probes[2].position = Vec3(0, 3, 0);
    expect_error(d.load_error(), "probe 2 (p2.exr): position");
  }
  {
    ProbeDir d("span");
    for (auto& p : d.manifest.probes)
      p.position.x = 0.1f * p.position.x;  // all near x = 0
    expect_error(d.load_error(), "do not span the capture region along x");
  }
  {
    ProbeDir d("corrupt");
    std::ofstream(d.dir / "p0.exr") << "not an exr";
    expect_error(d.load_error(), "probe 0 (p0.exr): unreadable image");
  }
}

}  // namespace
}  // namespace tilf::capture

namespace tilf::capture {
namespace {

void write_hdr(const fs::path& path, int w, int h, float value) {
  ASSERT_TRUE(cv::imwrite(path.string(), cv::Mat(h, w, CV_32FC3, cv::Scalar(value, value, value))));
}

TEST(ProbeSet, RadianceHdrProbesLoadAndTheirErrorsNameTheFile) {
  {
    ProbeDir d("hdr");
    d.manifest.probes[1].image = "p1.hdr";
    write_hdr(d.dir / "p1.hdr", 8, 4, 2.0f);
    write_probe_manifest(d.dir / "probes.json", d.manifest);
    const ProbeSet set = load_probe_set(d.dir / "probes.json");
    EXPECT_NEAR(set.probes[1].image.at(5, 2).g, 2.0f, 0.02f);  // RGBE: 1 % steps
  }
  {
    ProbeDir d("hdr-aspect");
    d.manifest.probes[1].image = "p1.hdr";
    d.manifest.probes[1].width = d.manifest.probes[1].height = 0;
    write_hdr(d.dir / "p1.hdr", 12, 4, 1.0f);
    expect_error(d.load_error(),
                 "probe 1 (p1.hdr): image is 12x4, a lat-long probe needs width = 2 x height");
  }
  {
    ProbeDir d("hdr-broken");
    d.manifest.probes[2].image = "p2.hdr";
    std::ofstream(d.dir / "p2.hdr") << "#?RADIANCE\ngarbage";
    expect_error(d.load_error(), "probe 2 (p2.hdr): unreadable image:");
    expect_error(d.load_error(), "p2.hdr: cannot read the Radiance .hdr image");
  }
}

TEST(ProbeSet, MasksLoadBesideTheirProbes) {
  {
    ProbeDir d("mask");
    std::vector<std::uint8_t> valid(32, 1);
    valid[5] = 0;
    write_probe_mask(d.dir / "p0.mask.png", valid, 8, 4);
    d.manifest.probes[0].mask = "p0.mask.png";
    write_probe_manifest(d.dir / "probes.json", d.manifest);
    EXPECT_EQ(read_probe_manifest(d.dir / "probes.json").probes[0].mask, "p0.mask.png");
    const ProbeSet set = load_probe_set(d.dir / "probes.json");
    EXPECT_EQ(set.probes[0].valid, valid);
    EXPECT_TRUE(set.probes[1].valid.empty());  // no mask: every pixel measured
  }
  {
    ProbeDir d("mask-size");
    write_probe_mask(d.dir / "p0.mask.png", std::vector<std::uint8_t>(8, 1), 4, 2);
    d.manifest.probes[0].mask = "p0.mask.png";
    expect_error(d.load_error(), "probe 0 (p0.exr): mask: ");
    expect_error(d.load_error(), "p0.mask.png: mask is 4x2, its probe 8x4");
  }
}

}  // namespace
}  // namespace tilf::capture
