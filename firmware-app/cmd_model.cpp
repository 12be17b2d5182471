// facebooth model build | info | render
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "firmware-app/cmd_model_descriptor.h"
#include "firmware-app/commands.h"
#include "pipeline/common/atomic_file.h"
#include "pipeline/common/error.h"
#include "pipeline/common/paths.h"
#include "pipeline/model/model.h"

namespace facebooth::cli {

namespace {

struct ModelArgs {
  std::string from, mediapipe, output, file, id = "mean", expr = "neutral", vis = "rest";
  std::vector<int> ranks;
  int vertices = 2000;
  double yaw = 0, pitch = 0;
  bool json = false, plain = false;
};

FaceModel load_or_default(const std::string& file) {
  return FaceModel::load(file.empty() ? FaceModel::default_path() : file);
}

void build(const ModelArgs& a) {
  ScanSet scans;
  if (a.from.rfind("ict:", 0) == 0) {
    IctOptions o;
    o.target_vertices = a.vertices;
    std::fprintf(stderr, "model: reading ICT Face Model Light from %s\n", a.from.substr(4).c_str());
    scans = build_ict_scan_set(a.from.substr(4), o);
  } else if (a.from == "default") {
    const std::string dir = a.mediapipe.empty() ? cache_dir() + "/mediapipe" : a.mediapipe;
    std::fprintf(stderr, "model: reading MediaPipe canonical mesh from %s\n", dir.c_str());
    scans = build_default_scan_set(dir);
  } else {
    throw Error("--from " + a.from, "unknown source; use ict:DIR or default");
  }
  std::fprintf(stderr, "model: %d vertices, %zu triangles, %d x %d x %d scans; N-mode SVD...\n", scans.vertex_count,
               scans.topology.triangles.size(), scans.n_id, scans.n_expr, scans.n_vis);
  ModelRanks r;
  if (a.ranks.size() == 3) r = {a.ranks[0], a.ranks[1], a.ranks[2]};
  const FaceModel m = FaceModel::build(scans, r);
  m.save(a.output);
  std::printf("%s: model %s (%d vertices, ranks %d/%d/%d)\n", a.output.c_str(), m.hash().c_str(), m.vertex_count(),
              m.rank(Attribute::Identity), m.rank(Attribute::Expression), m.rank(Attribute::Viseme));
}

void info(const ModelArgs& a) {
  const std::string path = a.file.empty() ? FaceModel::default_path() : a.file;
  const FaceModel m = FaceModel::load(path);
  const auto& t = m.topology();
  nlohmann::json j;
  j["file"] = path;
  j["hash"] = m.hash();
  j["source"] = m.source();
  j["units"] = m.units();
  j["vertices"] = m.vertex_count();
  j["triangles"] = t.triangles.size();
  for (Attribute at : {Attribute::Identity, Attribute::Expression, Attribute::Viseme}) {
    j["ranks"][attribute_name(at)] = m.rank(at);
    j["scans"][attribute_name(at)] = m.scans(at);
    j["names"][attribute_name(at)] = m.names(at);
  }
  j["annotations"]["landmarks"] = 68;
  j["annotations"]["inner_lip_loop"] = t.inner_lip_loop.size();
  j["annotations"]["boundary_loop"] = t.boundary_loop.size();
  j["annotations"]["hole_centres"] = t.hole_centres.size();
  for (const auto& [name, verts] : t.regions) j["annotations"]["regions"][name] = verts.size();
  if (a.json) {
    std::printf("%s\n", j.dump().c_str());
    return;
  }
  std::printf("%s\n  hash %s\n  source %s\n  %d vertices, %zu triangles (%s)\n", path.c_str(), m.hash().c_str(),
              m.source().c_str(), m.vertex_count(), t.triangles.size(), m.units().c_str());
  for (Attribute at : {Attribute::Identity, Attribute::Expression, Attribute::Viseme}) {
    std::string names;
    for (const auto& n : m.names(at)) names += (names.empty() ? "" : " ") + n;
    std::printf("  %-10s rank %d of %d: %s\n", attribute_name(at), m.rank(at), m.scans(at), names.c_str());
  }
  std::printf("  annotations: 68 landmarks, inner-lip loop %zu, boundary loop %zu, %zu filled holes\n",
              t.inner_lip_loop.size(), t.boundary_loop.size(), t.hole_centres.size());
  for (const auto& [name, verts] : t.regions) std::printf("  region %-10s %zu vertices\n", name.c_str(), verts.size());
}

void render(const ModelArgs& a) {
  const FaceModel m = load_or_default(a.file);
  const Weights w = m.named_weights(a.id, a.expr, a.vis);
  const cv::Mat img = render_face(m, w, 512, a.yaw, a.pitch, !a.plain);
  AtomicFile out(a.output);
  if (!cv::imwrite(out.temp_path(), img)) throw Error(a.output, "cannot write image");
  out.commit();
  std::printf("%s\n", a.output.c_str());
}

}  // namespace

void add_model_command(CLI::App& app) {
  auto args = std::make_shared<ModelArgs>();
  CLI::App* model = app.add_subcommand("model", "build, inspect and draw multilinear face models");
  model->require_subcommand(1);

  CLI::App* b = model->add_subcommand("build", "build a model from a scan-set source");
  b->add_option("--from", args->from, "ict:DIR (ICT Face Model Light) or default (MediaPipe mesh)")->required();
  b->add_option("--mediapipe", args->mediapipe, "folder of the @mediapipe/face_mesh package (default: the set-up's cache)");
  b->add_option("-o,--output", args->output, "model file to write")->required();
  b->add_option("--ranks", args->ranks, "truncated ranks id expr vis (default: full)")->expected(3);
  b->add_option("--vertices", args->vertices, "ICT decimation target")->capture_default_str();
  b->callback([args] { build(*args); });

  CLI::App* i = model->add_subcommand("info", "describe a model file");
  i->add_option("file", args->file, "model file (default: the installed default model)");
  i->add_flag("--json", args->json, "one JSON object");
  i->callback([args] { info(*args); });

  CLI::App* r = model->add_subcommand("render", "draw face(w) to a PNG");
  r->add_option("file", args->file, "model file (default: the installed default model)");
  r->add_option("--id", args->id, "identity: mean, a scan number or name")->capture_default_str();
  r->add_option("--expr", args->expr, "expression: mean, a number or name")->capture_default_str();
  r->add_option("--vis", args->vis, "viseme: mean, a number or name")->capture_default_str();
  r->add_option("--yaw", args->yaw, "degrees");
  r->add_option("--pitch", args->pitch, "degrees");
  r->add_flag("--plain", args->plain, "no annotation overlay");
  r->add_option("-o,--output", args->output, "PNG to write")->required();
  r->callback([args] { render(*args); });

  add_model_descriptor_command(model);
}

}  // namespace facebooth::cli
