// The scene: its records' layouts (RECORD_LAYOUTS, from scene_records.h), the
// constants their fields take, and Scene built from geometry arrays and records.
#include <cmath>
#include <string>

#include "common.h"
#include "../lights.h"
#include "../material.h"
#include "../procedural_textures.h"
#include "../scene.h"
#include "../texture.h"

namespace appm::bindings {

using namespace nb::literals;

namespace {

// A record's layout for Python: its size, its fields (name, type, shape,
// offset, rule, doc) and the bytes of a default record.
template <typename Record>
nb::dict record_layout(const Record& defaults) {
    nb::list fields;
    for (const RecordField& f : RecordLayout<Record>::fields) {
        nb::tuple shape = f.columns > 1   ? nb::make_tuple(f.rows, f.columns)
                          : f.rows > 1    ? nb::make_tuple(f.rows)
                                          : nb::make_tuple();
        static const char* rule_names[] = {"any", "non-negative", "positive", "range", "index", "0 to 1"};
        std::string rule = rule_names[f.rule.kind];
        if (f.rule.kind == FieldRule::Range)
            rule = std::to_string(f.rule.lowest) + " to " + std::to_string(f.rule.highest);
        if (f.rule.kind == FieldRule::Index) rule = f.rule.none_allowed ? "row index or -1" : "row index";
        fields.append(nb::make_tuple(f.name, std::string(1, f.type), shape, f.offset, rule, f.doc));
    }
    nb::dict layout;
    layout["itemsize"] = sizeof(Record);
    layout["table"] = RecordLayout<Record>::table;
    layout["fields"] = fields;
    layout["default"] = nb::bytes(reinterpret_cast<const char*>(&defaults), sizeof(Record));
    return layout;
}

}  // namespace

void bind_scene(nb::module_& m) {
    m.attr("DIFFUSE") = static_cast<int>(MaterialKind::Diffuse);
    m.attr("MIRROR") = static_cast<int>(MaterialKind::Mirror);
    m.attr("GLASS") = static_cast<int>(MaterialKind::Glass);
    m.attr("GLOSSY") = static_cast<int>(MaterialKind::Glossy);
    m.attr("METAL") = static_cast<int>(MaterialKind::Metal);
    m.attr("LOBE_DIFFUSE") = static_cast<int>(LobeKind::Diffuse);
    m.attr("LOBE_GLOSSY") = static_cast<int>(LobeKind::Glossy);
    m.attr("LOBE_METAL") = static_cast<int>(LobeKind::Metal);
    m.attr("LOBE_SPECULAR") = static_cast<int>(LobeKind::Specular);
    m.attr("LOBE_GLASS") = static_cast<int>(LobeKind::Glass);
    m.attr("MAX_LOBES") = kMaxLobes;
    m.attr("OBJECT_ATTRIBUTES") = kObjectAttributes;
    m.attr("RAY_CAMERA") = static_cast<int>(kCameraRay);
    m.attr("RAY_DIFFUSE") = static_cast<int>(kDiffuseRay);
    m.attr("RAY_GLOSSY") = static_cast<int>(kGlossyRay);
    m.attr("RAY_TRANSMISSION") = static_cast<int>(kTransmissionRay);
    m.attr("RAY_SHADOW") = static_cast<int>(kShadowRay);
    // The lobe record's codes by name: which colours a texture gives, which part of a Mix Shader.
    nb::dict textured, mix;
    textured["NONE"] = static_cast<int>(LobeTexture::None);
    textured["COLOR"] = static_cast<int>(LobeTexture::Color);
    textured["COLOR_SQRT"] = static_cast<int>(LobeTexture::ColorSquareRoot);
    textured["COLOR_AND_TINT"] = static_cast<int>(LobeTexture::ColorAndTint);
    mix["NONE"] = static_cast<int>(MixPart::None);
    mix["FACTOR"] = static_cast<int>(MixPart::Factor);
    mix["ONE_MINUS_FACTOR"] = static_cast<int>(MixPart::OneMinusFactor);
    m.attr("LOBE_TEXTURED") = textured;
    m.attr("LOBE_MIX") = mix;
    m.attr("POINT") = static_cast<int>(LightKind::Point);
    m.attr("SPOT") = static_cast<int>(LightKind::Spot);
    m.attr("AREA") = static_cast<int>(LightKind::Area);
    m.attr("SUN") = static_cast<int>(LightKind::Sun);
    m.attr("SQUARE") = static_cast<int>(AreaShape::Square);
    m.attr("RECTANGLE") = static_cast<int>(AreaShape::Rectangle);
    m.attr("DISK") = static_cast<int>(AreaShape::Disk);
    m.attr("ELLIPSE") = static_cast<int>(AreaShape::Ellipse);
    m.attr("CLOSEST") = static_cast<int>(TextureInterpolation::Closest);
    m.attr("LINEAR") = static_cast<int>(TextureInterpolation::Linear);
    m.attr("CUBIC") = static_cast<int>(TextureInterpolation::Cubic);
    m.attr("REPEAT") = static_cast<int>(TextureExtension::Repeat);
    m.attr("EXTEND") = static_cast<int>(TextureExtension::Extend);
    m.attr("CLIP") = static_cast<int>(TextureExtension::Clip);

    // Shader-node programs: each op's number, and the Blender identifiers of the modes of the ops
    // that take them by name.
    const char* op_names[] = {"COORDINATE", "IMAGE", "CHECKER", "MATH", "VECTOR_MATH", "MIX", "MIX_VECTOR",
                              "COLOR_RAMP", "INVERT", "GAMMA", "BRIGHT_CONTRAST", "HUE_SATURATION", "SEPARATE",
                              "COMBINE", "CLAMP", "MAP_RANGE", "FRESNEL", "LAYER_WEIGHT", "CONVERT", "MAPPING",
                              "NORMAL_MAP", "NOISE", "GRADIENT", "WHITE_NOISE", "VORONOI", "WAVE", "MAGIC", "BUMP", "CURVES", "VECTOR_ROTATE", "BRICK",
                              "DISPLACEMENT", "VECTOR_TRANSFORM", "WIREFRAME"};
    static_assert(std::size(op_names) == static_cast<size_t>(NodeOp::Count));
    nb::dict ops;
    for (size_t i = 0; i < std::size(op_names); ++i) ops[op_names[i]] = static_cast<int>(i);
    m.attr("NODE_OPS") = ops;
    nb::dict modes;
    auto names = [](const std::vector<const char*>& list) {
        nb::list out;
        for (const char* name : list) out.append(name);
        return out;
    };
    modes["COORDINATE"] = names(kCoordinateModes);
    modes["MATH"] = names(kMathModes);
    modes["VECTOR_MATH"] = names(kVectorMathModes);
    modes["MIX"] = names(kMixModes);
    modes["MAP_RANGE"] = names(kMapRangeModes);
    modes["MAPPING"] = names(kMappingModes);
    modes["NORMAL_MAP"] = names(kNormalMapModes);
    modes["NOISE"] = names(kNoiseModes);
    modes["GRADIENT"] = names(kGradientTypes);
    modes["VORONOI"] = names(kVoronoiOutputs);
    modes["VECTOR_ROTATE"] = names(kVectorRotateModes);
    modes["DISPLACEMENT"] = names(kDisplacementSpaces);
    modes["VECTOR_TRANSFORM"] = names(kVectorTransformTypes);
    m.attr("NOISE_COLOR") = kNoiseColor;
    m.attr("VORONOI_LEGACY_HASH") = kVoronoiLegacyHash;
    m.attr("NODE_INPUTS") = kNodeInputs;
    m.attr("BUMP_STEPS") = kBumpSteps;
    // Settings the procedural textures take as parameters, by Blender property: its identifiers in order.
    nb::dict settings, voronoi, wave;
    voronoi["feature"] = names(kVoronoiFeatures);
    voronoi["distance"] = names(kVoronoiMetrics);
    wave["wave_type"] = names(kWaveTypes);
    wave["bands_direction"] = names(kWaveBandsDirections);
    wave["rings_direction"] = names(kWaveRingsDirections);
    wave["wave_profile"] = names(kWaveProfiles);
    settings["VORONOI"] = voronoi;
    settings["WAVE"] = wave;
    m.attr("NODE_SETTINGS") = settings;
    m.def("object_random_id", [](const std::string& name) { return object_random_id(name.c_str()); },
          "Cycles' random id of an object that is not an instance (Object Info's Random), from its name");
    m.attr("NODE_MODES") = modes;
    m.attr("MAX_PROGRAM_NODES") = kMaxProgramNodes;

    nb::dict layouts;
    for_each_record_kind([&](auto record) { layouts[RecordLayout<decltype(record)>::name] = record_layout(record); });
    m.attr("RECORD_LAYOUTS") = layouts;

    nb::class_<Scene>(m, "Scene")
        .def(
            "__init__",
            [](Scene* self, Array<float> positions, Array<uint32_t> triangles, Array<uint32_t> triangle_material,
               std::optional<Array<float>> corner_normals, std::optional<Array<float>> corner_uvs,
               Array<uint8_t> materials, std::optional<Array<uint8_t>> lobes, Array<uint8_t> lights,
               Array<uint8_t> textures, Array<uint8_t> images, Array<float> image_pixels, Array<uint8_t> world,
               std::optional<Array<uint32_t>> triangle_object, std::optional<Array<uint8_t>> objects,
               Array<uint8_t> nodes, std::optional<Array<float>> corner_tangents,
               std::optional<Array<float>> corner_colors) {
                SceneInput in;
                in.vertex_count = rows_of("positions", positions, {3});
                in.positions = positions.data();
                in.triangle_count = rows_of("triangles", triangles, {3});
                in.triangles = triangles.data();
                require_rows("triangle_material", triangle_material, in.triangle_count, {});
                in.triangle_material = triangle_material.data();
                in.corner_normals = optional_rows("corner_normals", corner_normals, in.triangle_count, {3, 3});
                in.corner_uvs = optional_rows("corner_uvs", corner_uvs, in.triangle_count, {3, 2});
                in.corner_tangents = optional_rows("corner_tangents", corner_tangents, in.triangle_count, {3, 4});
                in.corner_colors = optional_rows("corner_colors", corner_colors, in.triangle_count, {3, 4});
                in.triangle_object = optional_rows("triangle_object", triangle_object, in.triangle_count, {});
                // Records are copied out of the caller's bytes (which need not be aligned).
                std::vector<MaterialRecord> material_rows = records_of<MaterialRecord>(materials);
                std::vector<LobeRecord> lobe_rows = lobes ? records_of<LobeRecord>(*lobes) : std::vector<LobeRecord>{};
                std::vector<LightRecord> light_rows = records_of<LightRecord>(lights);
                std::vector<TextureRecord> texture_rows = records_of<TextureRecord>(textures);
                std::vector<ImageRecord> image_rows = records_of<ImageRecord>(images);
                std::vector<NodeRecord> node_rows = records_of<NodeRecord>(nodes);
                std::vector<WorldRecord> world_rows = records_of<WorldRecord>(world);
                std::vector<ObjectRecord> object_rows =
                    objects ? records_of<ObjectRecord>(*objects) : std::vector<ObjectRecord>{};
                if (world_rows.size() != 1)
                    throw std::invalid_argument("world: expected one record, got " + std::to_string(world_rows.size()));
                in.materials = material_rows.data();
                in.material_count = material_rows.size();
                in.has_lobes = lobes.has_value();
                in.lobes = lobe_rows.data();
                in.lobe_count = lobe_rows.size();
                in.lights = light_rows.data();
                in.light_count = light_rows.size();
                in.textures = texture_rows.data();
                in.texture_count = texture_rows.size();
                in.images = image_rows.data();
                in.image_count = image_rows.size();
                in.nodes = node_rows.data();
                in.node_count = node_rows.size();
                in.image_pixel_count = rows_of("image_pixels", image_pixels, {3});
                in.image_pixels = image_pixels.data();
                in.world = world_rows[0];
                in.objects = object_rows.data();
                in.object_count = object_rows.size();
                nb::gil_scoped_release release;
                new (self) Scene(in);
            },
            nb::kw_only(), "positions"_a, "triangles"_a, "triangle_material"_a, "corner_normals"_a.none(),
            "corner_uvs"_a.none(), "materials"_a, "lobes"_a.none(), "lights"_a, "textures"_a, "images"_a,
            "image_pixels"_a, "world"_a, "triangle_object"_a.none(), "objects"_a.none(), "nodes"_a,
            "corner_tangents"_a.none(), "corner_colors"_a.none())
        .def_prop_ro("texture_bytes", &Scene::texture_bytes)
        .def_prop_ro("triangle_count", &Scene::triangle_count)
        .def_prop_ro("dropped_triangles", &Scene::dropped_triangles)
        .def_prop_ro("light_count", [](const Scene& s) { return s.emitters().size(); })
        .def_prop_ro("has_light", &Scene::has_light)
        .def_prop_ro("total_power", [](const Scene& s) { return s.emitter_distribution().total_luminance(); })
        .def(
            "intersect",
            [](const Scene& s, Array<float> origins, Array<float> directions) {
                size_t n = rows_of("origins", origins, {3});
                require_rows("directions", directions, n, {3});
                std::vector<float> distances(n);
                std::vector<int64_t> triangles(n);
                {
                    nb::gil_scoped_release release;
                    for (size_t i = 0; i < n; ++i) {
                        const float* o = origins.data() + 3 * i;
                        const float* d = directions.data() + 3 * i;
                        RayHit hit = s.intersect({o[0], o[1], o[2]}, {d[0], d[1], d[2]}, INFINITY, kAnyRay);
                        distances[i] = hit.distance;
                        triangles[i] = hit.hit() ? static_cast<int64_t>(s.original_triangle(hit.triangle)) : -1;
                    }
                }
                return nb::make_tuple(to_numpy(std::move(distances), {n}), to_numpy(std::move(triangles), {n}));
            },
            "origins"_a, "directions"_a);
}

}  // namespace appm::bindings
