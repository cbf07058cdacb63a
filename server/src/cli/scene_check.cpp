// `tilf scene check SCENE.json`: validates a scene and prints what it contains.
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "commands.hpp"

#include <tilf/render/scene_loader.hpp>

namespace tilf::cli {
namespace {

std::string vec(const Vec3& v) {
  const Vec3 p = v + Vec3(0.0f);  // -0 prints as 0
  std::ostringstream out;
  out << std::setprecision(4) << "(" << p.x << ", " << p.y << ", " << p.z << ")";
  return out.str();
}

// A grey value prints as one number, a colour as three.
std::string rgb(const Rgb& c) {
  if (c.r == c.g && c.g == c.b) {
    std::ostringstream out;
    out << c.r;
    return out.str();
  }
  return vec(c);
}

std::string box(const Bounds3& b) {
  return b.empty() ? "(empty)" : vec(b.lo) + " .. " + vec(b.hi);
}

void print_summary(const Scene& scene, std::ostream& out) {
  std::size_t spheres = 0;
  for (const auto& s : scene.surfaces)
    spheres += s.is_sphere ? 1 : 0;
  out << "scene          " << scene.name << "\n"
      << "hash           " << scene.source_hash << "\n"
      << "surfaces       " << scene.surfaces.size() << " (" << scene.triangle_count()
      << " triangles, " << spheres << " spheres)\n";
  for (const auto& s : scene.surfaces) {
    out << "  " << std::left << std::setw(14) << s.name << " "
        << scene.material_names[static_cast<std::size_t>(s.material)] << ", ";
    if (s.is_sphere) {
      out << "sphere at " << vec(s.sphere.center) << " r " << s.sphere.radius << "\n";
    } else {
      out << s.mesh.triangle_count() << " triangles, " << s.mesh.area() << " m²\n";
    }
  }
  out << "materials      " << scene.materials.size() << ":";
  for (const auto& name : scene.material_names)
    out << " " << name;
  out << "\nlights         " << scene.lights.size() << "\n";
  for (const auto& l : scene.lights) {
    out << "  " << std::left << std::setw(14) << l.id << " " << light_type_name(l.type) << " at "
        << vec(l.position);
    if (l.type != LightType::Point) out << " facing " << vec(l.direction);
    if (l.type == LightType::Rect) {
      out << ", " << l.width << " x " << l.height << " m" << (l.two_sided ? " two-sided" : "")
          << ", radiance " << rgb(l.emission) << " W/(sr m²)";
    } else {
      out << ", radius " << l.radius << " m, intensity " << rgb(l.emission) << " W/sr";
    }
    if (l.type == LightType::Spot) out << ", cone " << glm::degrees(l.cone_angle) << "°";
    if (l.color != Rgb(1.0f)) out << ", colour " << rgb(l.color);
    if (!l.on) out << ", off";
    out << "\n";
  }
  out << "cameras        " << scene.cameras.size() << "\n";
  for (const auto& [name, c] : scene.cameras) {
    out << "  " << std::left << std::setw(14) << name << " ";
    if (c.type == CameraType::Equirect) {
      out << "equirect at " << vec(c.position) << "\n";
    } else {
      out << "perspective at " << vec(c.position) << " looking " << vec(-c.orientation[2])
          << ", fov " << glm::degrees(c.fov_y) << "°\n";
    }
  }
  out << "capture region " << box(scene.capture_region) << "\n"
      << "bounds         " << box(scene.bounds()) << "\n";
}

}  // namespace

void add_scene_command(CLI::App& app) {
  auto* scene = app.add_subcommand("scene", "Inspect scene files");
  scene->require_subcommand(1);
  auto path = std::make_shared<std::string>();
  auto* check = scene->add_subcommand("check", "Validate a scene JSON and print a summary");
  check->add_option("scene", *path, "Scene JSON file")->required();
  check->callback([path] {
    try {
      print_summary(load_scene(*path), std::cout);
    } catch (const SceneError& e) {
      // The message names the file and the JSON path; the exit status says it failed.
      std::cerr << "error: " << e.what() << "\n";
      throw CLI::RuntimeError(1);
    }
  });
}

}  // namespace tilf::cli
