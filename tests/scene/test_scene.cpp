// Scene parsing: defaults, the frame, and one message per bad field.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "scene/receiver.h"
#include "scene/scene.h"
#include "solver/registry.h"

namespace caustica {
namespace {

nlohmann::json goodScene() {
  return nlohmann::json::parse(R"({
    "object": {"width": 40, "height": 30, "cells": [32, 24], "thickness": 6},
    "patterns": [{"name": "a", "image": "a.png", "distance": 100, "size": [40, 40]}]
  })");
}

Scene parse(const nlohmann::json& j) {
  return parseScene(j.dump(), "scene.json", "/base", solverCatalog());
}

TEST(Scene, DefaultsAndFrame) {
  const Scene s = parse(goodScene());
  EXPECT_DOUBLE_EQ(s.object.ior, 1.49);
  EXPECT_EQ(s.lights[0].direction, (Vec3{0, 0, 1}));
  EXPECT_EQ(s.patterns[0].image, "/base/a.png");  // relative to the scene file
  EXPECT_DOUBLE_EQ(s.receiverZ(0), 106.0);        // thickness + distance
  const Receiver r = receiverFor(s, 0);
  EXPECT_EQ(r.res_x, 32);  // the working grid defaults to the cell grid
  EXPECT_EQ(r.res_y, 24);
  EXPECT_EQ(s.trace.rays_per_cell, 16);
}

TEST(Scene, LightDirectionIsNormalised) {
  auto j = goodScene();
  j["light"] = {{"type", "directional"}, {"direction", {0, 0.3, 2}}};
  const Scene s = parse(j);
  EXPECT_NEAR(length(s.lights[0].direction), 1.0, 1e-15);
}

TEST(Scene, PointLightSunAndSeveralLightsParseAndRoundTrip) {
  auto j = goodScene();
  j["light"] = {{"type", "point"}, {"position", {5, 0, -300}}, {"diameter", 5}};
  Scene s = parse(j);
  ASSERT_EQ(s.lights.size(), 1u);
  EXPECT_EQ(s.lights[0].kind, Light::Kind::Point);
  EXPECT_EQ(s.lights[0].position, (Vec3{5, 0, -300}));
  EXPECT_DOUBLE_EQ(s.lights[0].diameter, 5);
  EXPECT_TRUE(s.lights[0].extended());
  // The scene written out reads back to the same lights.
  Scene again = parseScene(sceneToJson(s, "/base"), "again.json", "/base", solverCatalog());
  EXPECT_EQ(again.lights[0].position, s.lights[0].position);
  EXPECT_DOUBLE_EQ(again.lights[0].diameter, 5);

  j.erase("light");
  j["lights"] = {{{"name", "sun"}, {"angular_diameter_deg", 0.53}},
                 {{"name", "lamp"}, {"type", "point"}, {"position", {0, 0, -250}}}};
  j["patterns"][0]["light"] = "lamp";
  j["patterns"].push_back(j["patterns"][0]);
  j["patterns"][1]["name"] = "b";
  j["patterns"][1]["light"] = "sun";
  s = parse(j);
  ASSERT_EQ(s.lights.size(), 2u);
  EXPECT_EQ(s.patterns[0].light, 1);
  EXPECT_EQ(s.patterns[1].light, 0);
  EXPECT_EQ(s.lightOf(0).name, "lamp");
  EXPECT_NEAR(s.lights[0].angularDiameter(), 0.53 * M_PI / 180, 1e-15);
  again = parseScene(sceneToJson(s, "/base"), "again.json", "/base", solverCatalog());
  EXPECT_EQ(again.patterns[0].light, 1);
  EXPECT_EQ(again.lights[1].name, "lamp");
}

TEST(Scene, OutlinesParseAndRoundTrip) {
  auto j = goodScene();
  j["object"]["outline"] = {{"type", "polygon"},
                            {"points", {{-10, -10}, {10, -10}, {0, 12}, {-10, -10}}}};
  Scene s = parse(j);
  EXPECT_EQ(s.object.outline.kind, Outline::Kind::Polygon);
  EXPECT_EQ(s.object.outline.points.size(), 3u);  // the repeated closing point dropped
  EXPECT_TRUE(s.object.outline.contains(0, 0, 40, 30));
  EXPECT_FALSE(s.object.outline.contains(9, 9, 40, 30));
  const Scene again = parseScene(sceneToJson(s, "/base"), "again.json", "/base", solverCatalog());
  EXPECT_EQ(again.object.outline.points.size(), 3u);
  j["object"]["outline"] = {{"type", "circle"}};
  s = parse(j);
  EXPECT_TRUE(s.object.outline.contains(19.9, 0, 40, 30));
  EXPECT_FALSE(s.object.outline.contains(19.9, 14, 40, 30));
  EXPECT_NEAR(s.object.insideFraction(0, 0), 0.0, 1e-12);  // a corner cell
  EXPECT_EQ(s.object.insideFraction(16, 12), 1.0);
}

// object.sides "auto": black where the design light runs outwards through the glass (a lamp,
// a tilted beam), clear under a beam along the axis and on a mirror; the field round-trips.
TEST(Scene, SidesAreBlackWhereTheLightRunsOutwardsThroughTheGlass) {
  auto j = goodScene();
  EXPECT_FALSE(blackSides(parse(j)));  // parallel light along +z
  j["light"] = {{"type", "point"}, {"position", {0, 0, -300}}};
  EXPECT_TRUE(blackSides(parse(j)));
  j["light"] = {{"direction", {0.05, 0, 1}}};
  EXPECT_TRUE(blackSides(parse(j)));
  j["object"]["sides"] = "clear";
  Scene s = parse(j);
  EXPECT_FALSE(blackSides(s));
  EXPECT_EQ(
      parseScene(sceneToJson(s, "/base"), "again.json", "/base", solverCatalog()).object.sides,
      "clear");
  j["object"]["sides"] = "black";
  j.erase("light");
  EXPECT_TRUE(blackSides(parse(j)));
  j["object"]["mode"] = "mirror";
  EXPECT_FALSE(blackSides(parse(j)));
}

TEST(Scene, MirrorIsLitFromTheFrontByDefault) {
  auto j = goodScene();
  j["object"]["mode"] = "mirror";
  Scene s = parse(j);
  EXPECT_EQ(s.object.surface, Surface::Mirror);
  EXPECT_EQ(s.lights[0].direction, (Vec3{0, 0, -1}));
  j["light"] = {{"direction", {0.3, 0, -1}}};
  s = parse(j);
  EXPECT_LT(s.lights[0].direction.z, 0);
  const Scene again = parseScene(sceneToJson(s, "/base"), "again.json", "/base", solverCatalog());
  EXPECT_EQ(again.object.surface, Surface::Mirror);
  EXPECT_NEAR(again.lights[0].direction.x, s.lights[0].direction.x, 1e-15);
}

TEST(Scene, ReceiverMappingShowsTheImageUprightToAViewerFacingIt) {
  // Facing +z with +y up, the viewer's right is -x: column 0 is at +x, row 0 at +y.
  Receiver r;
  r.w = r.h = 10;
  r.res_x = r.res_y = 10;
  int col, row;
  ASSERT_TRUE(r.pixelOf(4.9, 4.9, col, row));
  EXPECT_EQ(col, 0);
  EXPECT_EQ(row, 0);
  ASSERT_TRUE(r.pixelOf(-4.9, -4.9, col, row));
  EXPECT_EQ(col, 9);
  EXPECT_EQ(row, 9);
  EXPECT_FALSE(r.pixelOf(5.1, 0, col, row));
}

struct BadCase {
  std::string what;
  std::function<void(nlohmann::json&)> edit;
  std::string message;  // a part of the expected message
};

// Test logs name the case instead of dumping its bytes.
void PrintTo(const BadCase& c, std::ostream* os) { *os << c.what; }

class SceneValidation : public ::testing::TestWithParam<BadCase> {};

TEST_P(SceneValidation, NamesTheFieldAndWhatIsAllowed) {
  auto j = goodScene();
  GetParam().edit(j);
  try {
    parse(j);
    FAIL() << "accepted: " << GetParam().what;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(GetParam().message), std::string::npos)
        << GetParam().what << ": " << e.what();
    EXPECT_NE(std::string(e.what()).find("scene.json"), std::string::npos) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Fields, SceneValidation,
    ::testing::Values(
        BadCase{"negative width", [](auto& j) { j["object"]["width"] = -1; },
                "object.width: -1 is not allowed"},
        BadCase{"zero height", [](auto& j) { j["object"]["height"] = 0; },
                "object.height: 0 is not allowed"},
        BadCase{"width as string", [](auto& j) { j["object"]["width"] = "40"; },
                "object.width: \"40\""},
        BadCase{"zero cells",
                [](auto& j) {
                  j["object"]["cells"] = {0, 4};
                },
                "object.cells[0]: 0 is not allowed"},
        BadCase{"fractional cells",
                [](auto& j) {
                  j["object"]["cells"] = {4, 2.5};
                },
                "object.cells[1]: 2.5"},
        BadCase{"cells not a pair", [](auto& j) { j["object"]["cells"] = 4; }, "object.cells: 4"},
        BadCase{"too many cells",
                [](auto& j) {
                  j["object"]["cells"] = {5000, 4};
                },
                "integers in [1, 4096]"},
        BadCase{"ior 1", [](auto& j) { j["object"]["ior"] = 1.0; },
                "object.ior: 1.0 is not allowed: a refractive index in (1, 4]"},
        BadCase{"ior below 1", [](auto& j) { j["object"]["ior"] = 0.5; }, "object.ior"},
        BadCase{"tilt 90", [](auto& j) { j["object"]["max_tilt_deg"] = 90; },
                "object.max_tilt_deg: 90"},
        BadCase{"min thickness above thickness", [](auto& j) { j["object"]["min_thickness"] = 7; },
                "object.min_thickness: 7"},
        BadCase{"missing thickness", [](auto& j) { j["object"].erase("thickness"); },
                "object.thickness is missing"},
        BadCase{"unknown object field", [](auto& j) { j["object"]["thicknes"] = 3; },
                "object.thicknes: unknown field"},
        BadCase{"unknown top field", [](auto& j) { j["pattern"] = 1; }, "pattern: unknown field"},
        BadCase{"placement scale",
                [](auto& j) {
                  j["optimize"]["placement"]["scale"] = {1.2, 2};
                },
                "optimize.placement.scale: [1.2,2] is not allowed: [min, max] with 0.1 <= min <= 1 "
                "<= max <= 10"},
        BadCase{"placement iterations",
                [](auto& j) { j["optimize"]["placement"]["iterations"] = 0; },
                "optimize.placement.iterations: 0 is not allowed"},
        BadCase{"shape miss fraction",
                [](auto& j) { j["optimize"]["shape"]["max_miss_fraction"] = 2; },
                "optimize.shape.max_miss_fraction: 2 is not allowed: a fraction in [0, 1]"},
        BadCase{"unknown optimize step", [](auto& j) { j["optimize"]["colour"] = {}; },
                "optimize.colour: unknown field"},
        BadCase{"lbfgs placement shift",
                [](auto& j) {
                  j["solver"]["placement"] = {{"max_shift", 2}};
                },
                "solver.placement.max_shift: 2 is not allowed: a fraction of the pattern's size in "
                "[0, 1]"},
        BadCase{"lbfgs restarts", [](auto& j) { j["solver"]["restarts"] = 17; },
                "solver.restarts: 17 is not allowed: an integer in [0, 16]"},
        BadCase{"lbfgs start jitter", [](auto& j) { j["solver"]["start_jitter"] = -0.1; },
                "solver.start_jitter: -0.1 is not allowed: a number in [0, 1]"},
        BadCase{"lbfgs coarse levels", [](auto& j) { j["solver"]["coarse_levels"] = 9; },
                "solver.coarse_levels: 9 is not allowed: an integer in [0, 8]"},
        BadCase{"lbfgs coarse weight", [](auto& j) { j["solver"]["coarse_weight"] = -1; },
                "solver.coarse_weight: -1 is not allowed: a weight in [0, 1000000]"},
        BadCase{"lbfgs integrability", [](auto& j) { j["solver"]["integrability"] = -3; },
                "solver.integrability: -3 is not allowed: a weight in [0, 1000000]"},
        BadCase{"light type",
                [](auto& j) {
                  j["light"] = {{"type", "spot"}};
                },
                "light.type: \"spot\" is not allowed: \"directional\" or \"point\""},
        BadCase{"point light without position",
                [](auto& j) {
                  j["light"] = {{"type", "point"}};
                },
                "light.position is missing"},
        BadCase{"point light in front of the object",
                [](auto& j) {
                  j["light"] = {{"type", "point"}, {"position", {0, 0, 300}}};
                },
                "light.position: [0,0,300] is not allowed: [x, y, z] in mm with z < 0"},
        BadCase{"point light on the back face",
                [](auto& j) {
                  j["light"] = {{"type", "point"}, {"position", {0, 0, 0}}};
                },
                "light.position: [0,0,0] is not allowed"},
        BadCase{"point light grazing the back face",
                [](auto& j) {
                  j["light"] = {{"type", "point"}, {"position", {0, 0, -0.5}}};
                },
                "less than 87 degrees off the z axis"},
        BadCase{"negative diameter",
                [](auto& j) {
                  j["light"] = {{"type", "point"}, {"position", {0, 0, -300}}, {"diameter", -5}};
                },
                "light.diameter: -5 is not allowed: a diameter in mm in [0, 300"},
        BadCase{"point light with a direction",
                [](auto& j) {
                  j["light"] = {{"type", "point"}, {"position", {0, 0, -300}}, {"direction", {0, 0, 1}}};
                },
                "light.direction: unknown field (allowed here: type, position, diameter)"},
        BadCase{"negative angular diameter",
                [](auto& j) {
                  j["light"] = {{"angular_diameter_deg", -0.5}};
                },
                "light.angular_diameter_deg: -0.5 is not allowed: degrees in [0, 20]"},
        BadCase{"light and lights",
                [](auto& j) {
                  j["light"] = nlohmann::json::object();
                  j["lights"] = {{{"name", "a"}}};
                },
                "lights: [{\"name\":\"a\"}] is not allowed: either \"light\""},
        BadCase{"unnamed light in a list",
                [](auto& j) { j["lights"] = {{{"type", "directional"}}}; },
                "lights[0].name is missing"},
        BadCase{"two lights of one name",
                [](auto& j) { j["lights"] = {{{"name", "a"}}, {{"name", "a"}}}; },
                "lights[1].name: \"a\" is not allowed: a name not used by another light"},
        BadCase{"pattern naming no light",
                [](auto& j) { j["lights"] = {{{"name", "a"}}, {{"name", "b"}}}; },
                "patterns[0].light is missing: the name of one of the scene's lights: \"a\", \"b\""},
        BadCase{"pattern naming an unknown light",
                [](auto& j) {
                  j["lights"] = {{{"name", "a"}}, {{"name", "b"}}};
                  j["patterns"][0]["light"] = "lamp";
                },
                "patterns[0].light: \"lamp\" is not allowed: the name of one of the scene's lights"},
        BadCase{"pattern naming a light of the one-light form",
                [](auto& j) { j["patterns"][0]["light"] = "sun"; },
                "patterns[0].light: \"sun\" is not allowed: nothing (the scene has one light"},
        BadCase{"unknown sides", [](auto& j) { j["object"]["sides"] = "grey"; },
                "object.sides: \"grey\" is not allowed: \"auto\", \"clear\" or \"black\""},
        BadCase{"unknown mode", [](auto& j) { j["object"]["mode"] = "glass"; },
                "object.mode: \"glass\" is not allowed: \"refract\" or \"mirror\""},
        BadCase{"mirror lit from behind",
                [](auto& j) {
                  j["object"]["mode"] = "mirror";
                  j["light"] = {{"direction", {0, 0, 1}}};
                },
                "light.direction: [0,0,1] is not allowed: [x, y, z] with z < 0: a mirror"},
        BadCase{"mirror under a point light",
                [](auto& j) {
                  j["object"]["mode"] = "mirror";
                  j["light"] = {{"type", "point"}, {"position", {0, 0, 300}}};
                },
                "light.type: \"point\" is not allowed: \"directional\": a mirror"},
        BadCase{"unknown outline", [](auto& j) { j["object"]["outline"] = {{"type", "hexagon"}}; },
                "object.outline.type: \"hexagon\" is not allowed: \"rectangle\", \"circle\", "
                "\"polygon\" or \"mask\""},
        BadCase{"mask without image", [](auto& j) { j["object"]["outline"] = {{"type", "mask"}}; },
                "object.outline.image is missing"},
        BadCase{"polygon of two points",
                [](auto& j) {
                  j["object"]["outline"] = {{"type", "polygon"}, {"points", {{0, 0}, {5, 5}}}};
                },
                "object.outline.points: [[0,0],[5,5]] is not allowed: a list of at least 3 points"},
        BadCase{"polygon without area",
                [](auto& j) {
                  j["object"]["outline"] = {{"type", "polygon"},
                                            {"points", {{0, 0}, {5, 5}, {10, 10}}}};
                },
                "a polygon that encloses an area"},
        BadCase{"polygon point not a pair",
                [](auto& j) {
                  j["object"]["outline"] = {{"type", "polygon"},
                                            {"points", {{0, 0}, {5, 5, 1}, {10, 0}}}};
                },
                "object.outline.points[1]: [5,5,1] is not allowed: [x, y] in mm"},
        BadCase{"no lights",
                [](auto& j) { j["lights"] = nlohmann::json::array(); },
                "lights: [] is not allowed: a list of 1 to 16 lights"},
        BadCase{"light backwards",
                [](auto& j) {
                  j["light"] = {{"direction", {0, 0, -1}}};
                },
                "light.direction"},
        BadCase{"light zero",
                [](auto& j) {
                  j["light"] = {{"direction", {0, 0, 0}}};
                },
                "light.direction"},
        BadCase{"no patterns", [](auto& j) { j["patterns"] = nlohmann::json::array(); },
                "patterns: [] is not allowed"},
        BadCase{"patterns missing", [](auto& j) { j.erase("patterns"); }, "patterns is missing"},
        BadCase{"zero distance", [](auto& j) { j["patterns"][0]["distance"] = 0; },
                "patterns[0].distance: 0 is not allowed"},
        BadCase{"negative size",
                [](auto& j) {
                  j["patterns"][0]["size"] = {40, -2};
                },
                "patterns[0].size"},
        BadCase{"size of three",
                [](auto& j) {
                  j["patterns"][0]["size"] = {1, 2, 3};
                },
                "patterns[0].size"},
        BadCase{"bad name", [](auto& j) { j["patterns"][0]["name"] = "a/b"; },
                "patterns[0].name: \"a/b\""},
        BadCase{"duplicate name", [](auto& j) { j["patterns"].push_back(j["patterns"][0]); },
                "patterns[1].name: \"a\" is not allowed: a name not used"},
        BadCase{"zero weight", [](auto& j) { j["patterns"][0]["weight"] = 0; },
                "patterns[0].weight: 0"},
        BadCase{"unknown pattern field", [](auto& j) { j["patterns"][0]["distnce"] = 3; },
                "patterns[0].distnce: unknown field"},
        BadCase{"missing image", [](auto& j) { j["patterns"][0].erase("image"); },
                "patterns[0].image is missing"},
        BadCase{"zero rays",
                [](auto& j) {
                  j["trace"] = {{"rays_per_cell", 0}};
                },
                "trace.rays_per_cell: 0"},
        BadCase{"negative seed",
                [](auto& j) {
                  j["trace"] = {{"seed", -3}};
                },
                "trace.seed: -3"},
        BadCase{"depth zero", [](auto& j) { j["trace"] = {{"max_depth", 0}}; },
                "trace.max_depth: 0"},
        BadCase{"noise ratio above one", [](auto& j) { j["trace"] = {{"noise_ratio", 2}}; },
                "trace.noise_ratio: 2 is not allowed: a fraction in [0, 1]"},
        BadCase{"ray limit under the rays",
                [](auto& j) {
                  j["trace"] = {{"rays_per_cell", 64}, {"max_rays_per_cell", 16}};
                },
                "trace.max_rays_per_cell: 16 is not allowed: at least trace.rays_per_cell (64)"},
        BadCase{"solver name", [](auto& j) { j["solver"] = {{"name", "magic"}}; },
                "solver.name: \"magic\""},
        BadCase{"solver mode",
                [](auto& j) {
                  j["solver"] = {{"name", "joint-pmf"}, {"mode", "best"}};
                },
                "solver.mode: \"best\""},
        // A solver's settings belong to it: lbfgs has no mode, joint-pmf no placement.
        BadCase{"setting of another solver",
                [](auto& j) {
                  j["solver"] = {{"name", "lbfgs"}, {"mode", "mode"}};
                },
                "solver.mode: unknown field (allowed here: name, seed, iterations"},
        BadCase{"placement on joint-pmf",
                [](auto& j) {
                  j["solver"] = {{"name", "joint-pmf"}, {"placement", nlohmann::json::object()}};
                },
                "solver.placement: unknown field (allowed here: name, seed, mode"}),
    [](const ::testing::TestParamInfo<BadCase>& info) {
      std::string n = info.param.what;
      for (char& c : n)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      return n;
    });

TEST(Scene, MalformedJsonIsABadInput) {
  EXPECT_THROW(parseScene("{\"object\": ", "s.json", "/", solverCatalog()), InputError);
  EXPECT_THROW(parseScene("[1, 2]", "s.json", "/", solverCatalog()), InputError);
}

TEST(Scene, NaNAndInfinityAreRejected) {
  // JSON has no NaN literal; a huge exponent overflows to infinity in the parser.
  EXPECT_THROW(
      parseScene(R"({"object": {"width": 1e999, "height": 3, "cells": [2,2], "thickness": 4},
      "patterns": [{"name": "a", "image": "a.png", "distance": 1, "size": [1, 1]}]})",
                 "s.json", "/", solverCatalog()),
      InputError);
}

TEST(Scene, MissingFileIsABadInput) {
  EXPECT_THROW(loadScene("/nonexistent/scene.json", solverCatalog()), InputError);
}

TEST(Scene, RoundTripsThroughJson) {
  auto j = goodScene();
  j["patterns"][0]["weight"] = 2.5;
  const Scene a = parse(j);
  const Scene b = parseScene(sceneToJson(a, "/base"), "again.json", "/base", solverCatalog());
  EXPECT_EQ(b.patterns[0].image, a.patterns[0].image);
  EXPECT_EQ(b.patterns[0].weight, 2.5);
  EXPECT_EQ(b.object.nx, 32);
}

}  // namespace
}  // namespace caustica
