#include "cli.hpp"

#include <charconv>
#include <cmath>
#include <string_view>

#include "hc/app/args.hpp"
#include "hc/app/text.hpp"
#include "hc/sim/urdf.hpp"

namespace hc::inspect {

namespace {

// Splits "a,b,c" at the commas; every piece must be non-empty and given once.
Expected<std::vector<std::string>> splitFrames(std::string_view option, const std::string& text) {
  std::vector<std::string> names;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string name =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (name.empty()) {
      return fail(app::usageError("option " + std::string(option) + ": '" + text +
                                  "' has an empty frame name (expected a,b,c)"));
    }
    for (const std::string& n : names) {
      if (n == name) {
        return fail(app::usageError("option " + std::string(option) + ": frame '" + name +
                                    "' is given twice"));
      }
    }
    names.push_back(name);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return names;
}

Expected<Command> parseSubcommand(CommandKind kind, const std::vector<std::string>& args) {
  const bool fk = kind == CommandKind::kFk;
  Command cmd;
  cmd.kind = kind;
  bool help = false;
  bool have_file = false;
  app::ArgReader in(args);
  while (!in.done()) {
    const app::Arg a = in.next();
    if (!a.isOption()) {
      if (have_file) {
        return fail(app::usageError("unexpected argument '" + a.text + "' (the model file is '" +
                                    cmd.load.path + "')"));
      }
      cmd.load.path = a.text;
      have_file = true;
      continue;
    }
    if (a.name == "--help" || a.name == "-h") {
      if (auto f = in.flag(a); !f) return fail(f.error());
      help = true;
    } else if (a.name == "--json") {
      if (auto f = in.flag(a); !f) return fail(f.error());
      cmd.json = true;
    } else if (a.name == "--free-floating") {
      if (auto f = in.flag(a); !f) return fail(f.error());
      cmd.load.free_floating = true;
    } else if (a.name == "--scale") {
      auto text = in.value(a);
      if (!text) return fail(text.error());
      auto s = app::parseReal(a.name, *text);
      if (!s) return fail(s.error());
      // checked here, on the value given: 1e-300 makes every mass 0, 1e9 every inertia inf
      if (!(*s >= sim::kUrdfMinScale && *s <= sim::kUrdfMaxScale)) {
        return fail(
            app::usageError(app::strPrintf("option --scale: %s is not in [%g, %g]", text->c_str(),
                                           sim::kUrdfMinScale, sim::kUrdfMaxScale)));
      }
      cmd.load.scale = *s;
    } else if (fk && a.name == "--q") {
      auto text = in.value(a);
      if (!text) return fail(text.error());
      cmd.q = *text;
    } else if (fk && a.name == "--frames") {
      auto text = in.value(a);
      if (!text) return fail(text.error());
      auto names = splitFrames(a.name, *text);
      if (!names) return fail(names.error());
      cmd.frames = std::move(*names);
    } else {
      return fail(app::usageError("unknown option " + a.name));
    }
  }
  if (help) {
    cmd.kind = fk ? CommandKind::kFkUsage : CommandKind::kInfoUsage;
    return cmd;
  }
  if (!have_file) return fail(app::usageError("no model file given (expected a URDF file)"));
  return cmd;
}

}  // namespace

Expected<Command> parseCommandLine(const std::vector<std::string>& args) {
  if (args.empty()) return fail(app::usageError("no command given"));
  const std::string& first = args.front();
  if (first == "--help" || first == "-h" || first == "help") {
    Command cmd;
    cmd.kind = CommandKind::kUsage;
    return cmd;
  }
  CommandKind kind = CommandKind::kUsage;
  if (first == "info") {
    kind = CommandKind::kInfo;
  } else if (first == "fk") {
    kind = CommandKind::kFk;
  } else if (first.starts_with("-")) {
    return fail(app::usageError("unknown option " + first));
  } else {
    return fail(app::usageError("unknown command '" + first + "'"));
  }
  auto cmd = parseSubcommand(kind, std::vector<std::string>(args.begin() + 1, args.end()));
  if (!cmd) return fail(cmd.error().withContext(first));
  return cmd;
}

std::string usageText() {
  return "usage: hc-model COMMAND FILE [OPTIONS]\n"
         "\n"
         "Inspects a URDF model as the library loads it (hc::sim::loadUrdfFile).\n"
         "\n"
         "commands:\n"
         "  info    bodies, joints (type, q/v indices, limits), frames, collision\n"
         "          shapes, nq/nv, total mass, the Jacobian convention\n"
         "  fk      forward kinematics: world placement and Jacobian of frames at a\n"
         "          configuration\n"
         "\n"
         "'hc-model info --help' and 'hc-model fk --help' list their options.\n";
}

namespace {
constexpr const char* kLoadOptionsText =
    "  --free-floating        a free (SE(3)) joint 'root_joint' between the world and\n"
    "                         the root link (default: the root link is fixed)\n"
    "  --scale S              geometric scale of the model, 0.001 .. 1000 (default 1)\n";
constexpr const char* kExitCodesText =
    "\n"
    "exit code: 0 = done, 1 = the file could not be loaded, 2 = bad command line\n"
    "(options, --q values, joint or frame names).\n";
}  // namespace

std::string infoUsageText() {
  return std::string(
             "usage: hc-model info FILE [OPTIONS]\n"
             "\n"
             "Lists the bodies, joints (type, q and v indices, limits), frames and\n"
             "collision shapes of the URDF model FILE, its nq and nv, total mass and the\n"
             "Jacobian convention.\n"
             "\n"
             "options:\n"
             "  --json                 a JSON object on stdout instead of tables\n") +
         kLoadOptionsText + "  -h, --help             this text\n" + kExitCodesText;
}

std::string fkUsageText() {
  return std::string(
             "usage: hc-model fk FILE [--q JSON] [--frames a,b] [OPTIONS]\n"
             "\n"
             "Forward kinematics of the URDF model FILE at a configuration: the world\n"
             "position p [m] and rotation R of each frame and, with --json, its Jacobian J\n"
             "(6 x nv), which maps v to [linear; angular] velocity of the frame origin, in\n"
             "world-aligned axes.\n"
             "\n"
             "options:\n"
             "  --q JSON               joint values, e.g. '{\"elbow\": 0.5, \"ball\": [0, 0, "
             "0.3]}':\n"
             "                           revolute, prismatic  a number [rad], [m]\n"
             "                           spherical            [x, y, z, w] (a quaternion,\n"
             "                                                normalised) or [rx, ry, rz]\n"
             "                                                (a rotation vector [rad])\n"
             "                           free                 [x, y, z, qx, qy, qz, qw] or\n"
             "                                                [x, y, z, rx, ry, rz]\n"
             "                         joints not named are at zero (identity rotations)\n"
             "  --frames a,b           the frames to report (default: every frame)\n"
             "  --json                 JSON on stdout: {\"nq\", \"nv\", \"q\", \"frames\":\n"
             "                         {name: {\"p\", \"R\" (3 rows), \"J\" (6 rows)}}}\n") +
         kLoadOptionsText + "  -h, --help             this text\n" + kExitCodesText;
}

}  // namespace hc::inspect
