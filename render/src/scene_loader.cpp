// Scene JSON → Scene (format: docs/scene-format.md). Validation is strict: every value is
// range-checked and unknown keys are errors, each reported at its JSON path, because a typo
// in a scene silently changes every capture and render made from it.
#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>
#include "file_bytes.hpp"

#include <tilf/render/image_io.hpp>
#include <tilf/render/json_reader.hpp>
#include <tilf/render/objects.hpp>
#include <tilf/render/scene_loader.hpp>

namespace tilf {

namespace {

using json_reader::fail;
using json_reader::field_index;
using json_reader::field_key;
using json_reader::format_number;
using json_reader::format_vec;
using json_reader::json;
using json_reader::JsonObject;
using json_reader::kNonNegative;
using json_reader::kPositive;
using json_reader::kUnit;
using json_reader::Range;

constexpr Range kAlbedo{0.0, false, 1.0, true};  // [0, 1): energy must be lost
constexpr Range kRoughness{0.0, true, 1.0, false};
constexpr Range kConeAngleDeg{0.0, true, 180.0, false};
constexpr Range kFovDeg{0.0, true, 180.0, true};
constexpr Range kIor{1.0, true};
constexpr Vec3 kUp{0.0f, 1.0f, 0.0f};

// Everything parsing needs besides the JSON: where relative paths start and the hash of the
// bytes read so far (scene text first, then referenced files in order of reference).
struct Context {
  std::filesystem::path base_dir;
  detail::Fnv1a64 hash;
};

// Resolves a referenced file, checks it exists and adds its bytes to the scene hash.
std::filesystem::path referenced_file(Context& ctx, const JsonObject& obj, std::string_view key,
                                      std::string* bytes_out = nullptr) {
  const std::string field = obj.field(key);
  const std::filesystem::path rel = obj.string(key);
  if (rel.empty()) fail(field, "must name a file");
  const std::filesystem::path path = rel.is_absolute() ? rel : ctx.base_dir / rel;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) fail(field, "file not found: " + path.string());
  if (!std::filesystem::is_regular_file(path, ec)) fail(field, "not a file: " + path.string());
  std::string bytes;
  try {
    bytes = detail::read_file_bytes(path);
  } catch (const std::runtime_error& e) {
    fail(field, e.what());
  }
  ctx.hash.add(bytes);
  if (bytes_out != nullptr) *bytes_out = std::move(bytes);
  return path;
}

// Width edge of a quad or rect light when none is given: horizontal for walls (so a wall's
// size reads [length, height]), +X for floors and ceilings.
Vec3 default_tangent(const Vec3& normal) {
  const Vec3 t = glm::cross(kUp, normal);
  return glm::length(t) > 1e-3f ? glm::normalize(t) : Vec3(1.0f, 0.0f, 0.0f);
}

// A tangent given next to a normal: must be (nearly) perpendicular; made exactly so.
Vec3 read_tangent(const JsonObject& obj, const Vec3& normal, std::string_view normal_key) {
  if (!obj.has("tangent")) return default_tangent(normal);
  const Vec3 t = obj.direction("tangent");
  const float c = glm::dot(t, normal);
  if (std::fabs(c) > 1e-3f) {
    fail(obj.field("tangent"), "must be perpendicular to '" + std::string(normal_key) +
                                   "' (cosine " + format_number(c) + ")");
  }
  return glm::normalize(t - c * normal);
}

// [x, y, z] Euler degrees (about X, then Y, then Z, fixed axes) or {"axis", "angle"}.
Mat3 read_rotation(const json& v, const std::string& field) {
  if (v.is_array()) {
    const Vec3 deg = json_reader::read_vec3(v, field);
    Mat4 r(1.0f);
    r = glm::rotate(r, glm::radians(deg.z), Vec3(0, 0, 1));
    r = glm::rotate(r, glm::radians(deg.y), Vec3(0, 1, 0));
    r = glm::rotate(r, glm::radians(deg.x), Vec3(1, 0, 0));
    return Mat3(r);
  }
  if (!v.is_object()) {
    fail(field, "must be [x, y, z] in degrees or {\"axis\": [x, y, z], \"angle\": degrees}");
  }
  const JsonObject obj(v, field);
  obj.allow({"axis", "angle"}, "a rotation");
  const Vec3 axis = obj.direction("axis");
  const float angle = obj.number("angle");
  return Mat3(glm::rotate(Mat4(1.0f), glm::radians(angle), axis));
}

struct Transform {
  Mat4 matrix{1.0f};
  Vec3 scale{1.0f};
  bool uniform_scale = true;
};

// translate · rotate · scale: scale first, about the object's own origin.
Transform read_transform(const JsonObject& surface) {
  Transform t;
  if (!surface.has("transform")) return t;
  const JsonObject obj(surface.at("transform"), surface.field("transform"));
  obj.allow({"translate", "rotate_deg", "scale"}, "a transform");
  const Vec3 translate = obj.vec3_or("translate", Vec3(0.0f));
  const Mat3 rotate = obj.has("rotate_deg")
                          ? read_rotation(obj.at("rotate_deg"), obj.field("rotate_deg"))
                          : Mat3(1.0f);
  if (obj.has("scale")) {
    t.scale = json_reader::read_rgb(obj.at("scale"), obj.field("scale"), kPositive);
    t.uniform_scale = t.scale.x == t.scale.y && t.scale.y == t.scale.z;
  }
  t.matrix = glm::translate(Mat4(1.0f), translate) * Mat4(rotate) * glm::scale(Mat4(1.0f), t.scale);
  return t;
}

MaterialPtr read_material(Context& ctx, const JsonObject& m) {
  const std::string type = m.string("type");
  MaterialPtr base;
  if (type == "lambertian") {
    if (m.has("texture")) {
      m.allow({"type", "texture", "tint", "emission"}, "a textured lambertian material");
      std::string bytes;
      const auto path = referenced_file(ctx, m, "texture", &bytes);
      std::string ext = path.extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      Image texture;
      try {
        if (ext == ".exr") {
          texture = read_exr(path);
        } else if (ext == ".png") {
          texture = decode_png(std::vector<unsigned char>(bytes.begin(), bytes.end()));
        } else {
          fail(m.field("texture"), "unsupported texture format '" + ext + "' (use .exr or .png)");
        }
      } catch (const SceneError&) {
        throw;
      } catch (const std::exception& e) {
        fail(m.field("texture"), std::string("cannot read texture: ") + e.what());
      }
      if (texture.width <= 0 || texture.height <= 0) fail(m.field("texture"), "texture is empty");
      for (const Rgb& p : texture.pixels) {
        if (!is_finite(p) || p.r < 0.0f || p.g < 0.0f || p.b < 0.0f) {
          fail(m.field("texture"), "texture has negative or non-finite texels");
        }
      }
      base = make_lambertian_textured(std::move(texture), m.rgb_or("tint", Rgb(1.0f), kUnit));
    } else {
      m.allow({"type", "albedo", "emission"}, "a lambertian material");
      base = make_lambertian(m.rgb("albedo", kAlbedo));
    }
  } else if (type == "conductor") {
    m.allow({"type", "f0", "roughness", "emission"}, "a conductor material");
    base = make_conductor(m.rgb("f0", kUnit), m.number("roughness", kRoughness));
  } else if (type == "plastic") {
    m.allow({"type", "diffuse", "roughness", "ior", "emission"}, "a plastic material");
    base = make_plastic(m.rgb("diffuse", kAlbedo), m.number("roughness", kRoughness),
                        m.number_or("ior", 1.5f, kIor));
  } else if (type == "mirror") {
    m.allow({"type", "reflectance", "emission"}, "a mirror material");
    base = make_mirror(m.rgb_or("reflectance", Rgb(1.0f), kUnit));
  } else {
    fail(m.field("type"), "unknown material type '" + type +
                              "' (expected lambertian, conductor, plastic or mirror)");
  }
  if (m.has("emission")) return make_emissive(base, m.rgb("emission", kNonNegative));
  return base;
}

void read_materials(Context& ctx, const JsonObject& root, Scene& scene) {
  const JsonObject materials(root.at("materials"), "materials");
  // nlohmann keeps object keys sorted, so material indices do not depend on file order.
  for (const auto& [name, value] : materials.value().items()) {
    if (name.empty()) fail("materials", "a material name must not be empty");
    const JsonObject m(value, materials.field(name));
    scene.materials.push_back(read_material(ctx, m));
    scene.material_names.push_back(name);
  }
}

int material_index(const Scene& scene, const JsonObject& s) {
  const std::string name = s.string("material");
  const auto it = std::find(scene.material_names.begin(), scene.material_names.end(), name);
  if (it == scene.material_names.end()) {
    std::string known;
    for (const auto& n : scene.material_names)
      known += (known.empty() ? "" : ", ") + n;
    fail(s.field("material"),
         "unknown material '" + name + "'" + (known.empty() ? "" : " (known: " + known + ")"));
  }
  return static_cast<int>(it - scene.material_names.begin());
}

TriangleMesh read_box(const JsonObject& s) {
  const JsonObject box(s.at("box"), s.field("box"));
  box.allow({"min", "max", "inward"}, "a box");
  const Vec3 lo = box.vec3("min");
  const Vec3 hi = box.vec3("max");
  for (int i = 0; i < 3; ++i) {
    if (!(hi[i] > lo[i])) {
      fail(field_index(box.field("max"), static_cast<std::size_t>(i)),
           "must be > min[" + std::to_string(i) + "] = " + format_number(lo[i]) + " (got " +
               format_number(hi[i]) + ")");
    }
  }
  return make_box(lo, hi, box.boolean_or("inward", false));
}

TriangleMesh read_quad(const JsonObject& s) {
  const JsonObject quad(s.at("quad"), s.field("quad"));
  quad.allow({"center", "size", "normal", "tangent"}, "a quad");
  const Vec3 center = quad.vec3_or("center", Vec3(0.0f));
  const json& size = quad.at("size");
  if (!size.is_array() || size.size() != 2) fail(quad.field("size"), "must be [width, depth]");
  const float width =
      json_reader::read_number(size[0], field_index(quad.field("size"), 0), kPositive);
  const float depth =
      json_reader::read_number(size[1], field_index(quad.field("size"), 1), kPositive);
  const Vec3 n = quad.direction_or("normal", kUp);
  const Vec3 t = read_tangent(quad, n, "normal");
  // make_quad spans x (width) and z (depth) with normal +Y; map x→t, y→n, z→t×n (a rotation).
  Mat4 place(Mat3(t, n, glm::cross(t, n)));
  place[3] = glm::vec4(center, 1.0f);
  TriangleMesh mesh = make_quad(width, depth);
  mesh.transform(place);
  return mesh;
}

TriangleMesh read_obj(Context& ctx, const JsonObject& s) {
  const auto path = referenced_file(ctx, s, "obj");
  TriangleMesh mesh;
  try {
    mesh = load_obj(path);
  } catch (const std::exception& e) {
    fail(s.field("obj"), e.what());
  }
  for (const Vec3& p : mesh.positions) {
    if (!is_finite(p)) fail(s.field("obj"), path.string() + ": non-finite vertex position");
  }
  return mesh;
}

Surface read_surface(Context& ctx, const JsonObject& s, const Scene& scene) {
  constexpr std::array<std::string_view, 4> kShapes{"box", "quad", "sphere", "obj"};
  std::string_view shape;
  for (const auto k : kShapes) {
    if (!s.has(k)) continue;
    if (!shape.empty()) {
      fail(s.field(), "has both '" + std::string(shape) + "' and '" + std::string(k) +
                          "'; give exactly one shape");
    }
    shape = k;
  }
  if (shape.empty()) fail(s.field(), "needs a shape: one of 'box', 'quad', 'sphere', 'obj'");
  s.allow({"name", "material", "transform", shape}, "a surface");

  Surface surface;
  surface.name = s.string("name");
  if (surface.name.empty()) fail(s.field("name"), "must not be empty");
  surface.material = material_index(scene, s);
  const Transform transform = read_transform(s);
  if (shape == "sphere") {
    const JsonObject sphere(s.at("sphere"), s.field("sphere"));
    sphere.allow({"center", "radius"}, "a sphere");
    surface.is_sphere = true;
    surface.sphere.center = sphere.vec3("center");
    surface.sphere.radius = sphere.number("radius", kPositive);
    if (!transform.uniform_scale) {
      fail(field_key(s.field("transform"), "scale"), "must be uniform for a sphere");
    }
    surface.sphere.center = Vec3(transform.matrix * glm::vec4(surface.sphere.center, 1.0f));
    surface.sphere.radius *= transform.scale.x;
    return surface;
  }
  if (shape == "box") surface.mesh = read_box(s);
  if (shape == "quad") surface.mesh = read_quad(s);
  if (shape == "obj") surface.mesh = read_obj(ctx, s);
  if (s.has("transform")) surface.mesh.transform(transform.matrix);
  return surface;
}

// key: "surfaces" in a scene, "objects" in an objects file (the same entries).
void read_surfaces(Context& ctx, const JsonObject& root, Scene& scene,
                   const std::string& key = "surfaces") {
  const json& list = root.array(key);
  for (std::size_t i = 0; i < list.size(); ++i) {
    const JsonObject s(list[i], field_index(key, i));
    Surface surface = read_surface(ctx, s, scene);
    for (std::size_t j = 0; j < scene.surfaces.size(); ++j) {
      if (scene.surfaces[j].name == surface.name) {
        fail(s.field("name"),
             "duplicate surface name '" + surface.name + "' (also " + field_index(key, j) + ")");
      }
    }
    scene.surfaces.push_back(std::move(surface));
  }
}

Light read_light(const JsonObject& l) {
  Light light;
  const std::string type = l.string("type");
  if (type == "point") {
    light.type = LightType::Point;
    l.allow({"id", "type", "position", "intensity", "color", "on", "radius"}, "a point light");
  } else if (type == "spot") {
    light.type = LightType::Spot;
    l.allow({"id", "type", "position", "intensity", "color", "on", "radius", "direction",
             "cone_angle_deg", "falloff"},
            "a spot light");
  } else if (type == "rect") {
    light.type = LightType::Rect;
    l.allow({"id", "type", "position", "radiance", "color", "on", "direction", "tangent", "width",
             "height", "two_sided"},
            "a rect light");
  } else {
    fail(l.field("type"), "unknown light type '" + type + "' (expected point, spot or rect)");
  }
  light.id = l.string("id");
  if (light.id.empty()) fail(l.field("id"), "must not be empty");
  light.position = l.vec3("position");
  light.color = l.rgb_or("color", Rgb(1.0f), kNonNegative);
  light.on = l.boolean_or("on", true);
  if (light.type == LightType::Rect) {
    light.emission = l.rgb("radiance", kNonNegative);
    light.direction = l.direction("direction");
    light.tangent = read_tangent(l, light.direction, "direction");
    light.width = l.number("width", kPositive);
    light.height = l.number("height", kPositive);
    light.two_sided = l.boolean_or("two_sided", false);
  } else {
    light.emission = l.rgb("intensity", kNonNegative);
    light.radius = l.number_or("radius", light.radius, kPositive);
  }
  if (light.type == LightType::Spot) {
    light.direction = l.direction("direction");
    if (l.has("cone_angle_deg")) {
      light.cone_angle = glm::radians(l.number("cone_angle_deg", kConeAngleDeg));
    }
    light.falloff = l.number_or("falloff", light.falloff, kUnit);
  }
  return light;
}

void read_lights(const JsonObject& root, Scene& scene) {
  if (!root.has("lights")) return;
  const json& list = root.array("lights");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const JsonObject l(list[i], field_index("lights", i));
    Light light = read_light(l);
    for (std::size_t j = 0; j < scene.lights.size(); ++j) {
      if (scene.lights[j].id == light.id) {
        fail(l.field("id"),
             "duplicate light id '" + light.id + "' (also lights[" + std::to_string(j) + "])");
      }
    }
    scene.lights.push_back(std::move(light));
  }
}

Camera read_camera(const JsonObject& c) {
  const std::string type = c.string("type");
  if (type == "perspective") {
    c.allow({"type", "position", "look_at", "up", "fov_deg"}, "a perspective camera");
    const Vec3 eye = c.vec3("position");
    const Vec3 target = c.vec3("look_at");
    const Vec3 up = c.direction_or("up", kUp);
    const float fov = c.number_or("fov_deg", 45.0f, kFovDeg);
    const Vec3 view = target - eye;
    if (!(glm::length(view) > 0.0f)) fail(c.field("look_at"), "must differ from position");
    if (glm::length(glm::cross(glm::normalize(view), up)) < 1e-4f) {
      fail(c.has("up") ? c.field("up") : c.field("look_at"),
           "view direction is parallel to up " + format_vec(up) + "; give another 'up'");
    }
    return Camera::look_at(eye, target, up, glm::radians(fov));
  }
  if (type == "equirect") {
    c.allow({"type", "position", "rotate_deg"}, "an equirect camera");
    const Mat3 orientation =
        c.has("rotate_deg") ? read_rotation(c.at("rotate_deg"), c.field("rotate_deg")) : Mat3(1.0f);
    return Camera::probe(c.vec3("position"), orientation);
  }
  fail(c.field("type"), "unknown camera type '" + type + "' (expected perspective or equirect)");
}

void read_cameras(const JsonObject& root, Scene& scene) {
  if (!root.has("cameras")) return;
  const JsonObject cameras(root.at("cameras"), "cameras");
  for (const auto& [name, value] : cameras.value().items()) {
    if (name.empty()) fail("cameras", "a camera name must not be empty");
    scene.cameras.emplace(name, read_camera(JsonObject(value, cameras.field(name))));
  }
}

// Separating-axis test of a triangle against the open box centre ± half: touching is not
// overlapping, so a region may rest on a table top.
bool triangle_enters_box(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& center,
                         const Vec3& half) {
  const std::array<Vec3, 3> v{a - center, b - center, c - center};
  const std::array<Vec3, 3> e{v[1] - v[0], v[2] - v[1], v[0] - v[2]};
  const auto separates = [&](const Vec3& axis) {
    if (glm::dot(axis, axis) < 1e-20f) return false;  // degenerate axis: no information
    const float p0 = glm::dot(v[0], axis), p1 = glm::dot(v[1], axis), p2 = glm::dot(v[2], axis);
    const float r = glm::dot(half, glm::abs(axis));
    return std::min({p0, p1, p2}) >= r || std::max({p0, p1, p2}) <= -r;
  };
  for (int i = 0; i < 3; ++i) {
    Vec3 axis(0.0f);
    axis[i] = 1.0f;
    if (separates(axis)) return false;
    for (const Vec3& edge : e) {
      if (separates(glm::cross(axis, edge))) return false;
    }
  }
  return !separates(glm::cross(e[0], e[1]));
}

bool sphere_enters_box(const Vec3& center, float radius, const Bounds3& box) {
  const Vec3 d = center - glm::clamp(center, box.lo, box.hi);
  return glm::dot(d, d) < radius * radius;
}

void read_capture_region(const JsonObject& root, Scene& scene) {
  if (!root.has("capture_region")) return;
  const JsonObject r(root.at("capture_region"), "capture_region");
  r.allow({"min", "max"}, "the capture region");
  const Vec3 lo = r.vec3("min");
  const Vec3 hi = r.vec3("max");
  for (int i = 0; i < 3; ++i) {
    if (!(hi[i] > lo[i])) {
      fail(field_index(r.field("max"), static_cast<std::size_t>(i)),
           "must be > min[" + std::to_string(i) + "] = " + format_number(lo[i]) + " (got " +
               format_number(hi[i]) + "): the region is empty");
    }
  }
  const Bounds3 bounds = scene.bounds();
  if (bounds.empty() || !bounds.contains(lo) || !bounds.contains(hi)) {
    fail("capture_region",
         json_reader::cat("[", format_vec(lo), ", ", format_vec(hi),
                          "] is not inside the room bounds [", format_vec(bounds.lo), ", ",
                          format_vec(bounds.hi), "]"));
  }
  scene.capture_region.lo = lo;
  scene.capture_region.hi = hi;

  // The ILF assumes free space inside the region (DESIGN.md §4): no geometry, no emitters.
  // A small inset keeps surfaces that merely touch the region (a table top) legal.
  const Vec3 center = 0.5f * (lo + hi);
  const Vec3 half = 0.5f * (hi - lo) - Vec3(1e-5f * (1.0f + max_component(hi - lo)));
  const Bounds3 inner{center - half, center + half};
  for (std::size_t i = 0; i < scene.surfaces.size(); ++i) {
    const Surface& s = scene.surfaces[i];
    bool enters = false;
    if (s.is_sphere) {
      enters = sphere_enters_box(s.sphere.center, s.sphere.radius, inner);
    } else {
      for (const auto& t : s.mesh.indices) {
        const auto& p = s.mesh.positions;
        if (triangle_enters_box(p[t.x], p[t.y], p[t.z], center, half)) {
          enters = true;
          break;
        }
      }
    }
    if (enters) {
      fail("capture_region", "surface '" + s.name + "' (surfaces[" + std::to_string(i) +
                                 "]) reaches into the region, which must be free space");
    }
  }
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& l = scene.lights[i];
    bool enters = false;
    if (l.type == LightType::Rect) {
      const Vec3 hu = 0.5f * l.width * l.tangent;
      const Vec3 hv = 0.5f * l.height * glm::cross(l.direction, l.tangent);
      const Vec3 c0 = l.position - hu - hv, c1 = l.position + hu - hv;
      const Vec3 c2 = l.position + hu + hv, c3 = l.position - hu + hv;
      enters = triangle_enters_box(c0, c1, c2, center, half) ||
               triangle_enters_box(c0, c2, c3, center, half);
    } else {
      enters = sphere_enters_box(l.position, l.radius, inner);
    }
    if (enters) {
      fail(field_key(field_index("lights", i), "position"),
           "light '" + l.id + "' reaches into the capture region, which must be free space");
    }
  }
}

Scene parse(const json& j, Context& ctx) {
  const JsonObject root(j, "");
  root.allow(
      {"name", "description", "materials", "surfaces", "lights", "cameras", "capture_region"},
      "a scene");
  Scene scene;
  scene.name = root.string("name");
  if (scene.name.empty()) fail("name", "must not be empty");
  if (root.has("description")) json_reader::read_string(root.at("description"), "description");
  read_materials(ctx, root, scene);
  read_surfaces(ctx, root, scene);
  read_lights(root, scene);
  read_cameras(root, scene);
  read_capture_region(root, scene);
  scene.source_hash = ctx.hash.hex();
  return scene;
}

ObjectSet parse_objects_root(const json& j, Context& ctx) {
  const JsonObject root(j, "");
  root.allow({"name", "description", "materials", "objects", "catcher", "cameras"},
             "an objects file");
  ObjectSet set;
  set.scene.name = root.has("name") ? root.string("name") : std::string("objects");
  if (set.scene.name.empty()) fail("name", "must not be empty");
  if (root.has("description")) json_reader::read_string(root.at("description"), "description");
  read_materials(ctx, root, set.scene);
  read_surfaces(ctx, root, set.scene, "objects");
  if (set.scene.surfaces.empty()) fail("objects", "must hold at least one object");
  if (root.has("catcher")) {
    const json& list = root.at("catcher");
    if (!list.is_array()) fail("catcher", "must be an array of room surface names");
    for (std::size_t i = 0; i < list.size(); ++i) {
      std::string name = json_reader::read_string(list[i], field_index("catcher", i));
      if (name.empty()) fail(field_index("catcher", i), "must not be empty");
      set.catcher.push_back(std::move(name));
    }
  }
  read_cameras(root, set.scene);
  set.scene.source_hash = ctx.hash.hex();
  return set;
}

// Re-throws a SceneError from parsing `path` with the file name in front.
template <class Parse>
auto with_file(const std::filesystem::path& path, Parse&& parse) {
  try {
    std::string text;
    try {
      text = detail::read_file_bytes(path);
    } catch (const std::runtime_error&) {
      fail("", "cannot read the file");
    }
    Context ctx{path.parent_path(), {}};
    ctx.hash.add(text);
    return parse(parse_json(text), ctx);
  } catch (const SceneError& e) {
    throw SceneError(path.string(), e.field(), e.message());
  }
}

}  // namespace

Scene parse_scene(const nlohmann::json& json, const std::filesystem::path& base_dir) {
  Context ctx{base_dir, {}};
  // No file here: the canonical text stands in for the scene file's bytes.
  ctx.hash.add(json.dump());
  return parse(json, ctx);
}

Scene load_scene(const std::filesystem::path& path) {
  return with_file(path, [](const json& j, Context& ctx) { return parse(j, ctx); });
}

ObjectSet parse_objects(const nlohmann::json& json, const std::filesystem::path& base_dir) {
  Context ctx{base_dir, {}};
  ctx.hash.add(json.dump());  // as parse_scene
  return parse_objects_root(json, ctx);
}

ObjectSet load_objects(const std::filesystem::path& path) {
  return with_file(path, [](const json& j, Context& ctx) { return parse_objects_root(j, ctx); });
}

Camera parse_camera(const nlohmann::json& json, const std::string& field) {
  return read_camera(JsonObject(json, field));
}

Light parse_light(const nlohmann::json& json, const std::string& field) {
  return read_light(JsonObject(json, field));
}

Camera load_camera(const std::filesystem::path& path) {
  return with_file(path, [](const json& j, Context&) { return parse_camera(j); });
}

}  // namespace tilf
