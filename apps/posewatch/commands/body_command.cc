// `posewatch body` — the body model: export the built-in model, run the forward pass on parameter files,
// describe a model, draw a sheet of poses and shapes.
//
//   posewatch body export-builtin --out posewatch_body.npz
//   posewatch body forward --model builtin --params params.npz --out mesh.npz [--regressor h36m=J_regressor_h36m.npy]
//   posewatch body info --model SMPL_NEUTRAL.npz
//   posewatch body render-sheet --out docs/body_model.png
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "../command.h"
#include "posewatch/base/file.h"
#include "posewatch/base/threads.h"
#include "posewatch/body/body_model.h"
#include "posewatch/body/builtin_model.h"
#include "posewatch/body/mesh_topology.h"
#include "posewatch/body/poses.h"
#include "posewatch/io/npy.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::cli {
namespace {

// ---- forward ------------------------------------------------------------------------------------------------
struct ForwardParams {
  int64_t n = 0;
  std::vector<body::RotationSet> rotations;
  std::vector<float> betas;  // [n, k]
  int k = 0;
};

base::StatusOr<ForwardParams> ReadParams(const std::string& path, int model_betas) {
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open(path));
  ForwardParams p;
  if (npz.Has("pose")) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> pose, npz.GetFloat32("pose", {-1, 72}));
    p.n = pose.dim(0);
    p.rotations.resize(static_cast<size_t>(p.n));
    for (int64_t i = 0; i < p.n; ++i) {
      const float* row = pose.data.data() + 72 * i;
      for (int j = 0; j < 72; ++j) {
        if (!std::isfinite(row[j])) {
          return base::InvalidArgumentError(path + ": key 'pose': expected finite values, found " +
                                            std::to_string(row[j]) + " at [" + std::to_string(i) + "," +
                                            std::to_string(j) + "]");
        }
      }
      p.rotations[static_cast<size_t>(i)] = body::PoseToRotations(row);
    }
  } else if (npz.Has("rotmat")) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> rm, npz.GetFloat32("rotmat", {-1, 24, 3, 3}));
    p.n = rm.dim(0);
    p.rotations.resize(static_cast<size_t>(p.n));
    for (int64_t i = 0; i < p.n; ++i) {
      for (int j = 0; j < 24; ++j) {
        const float* m = rm.data.data() + (i * 24 + j) * 9;
        Eigen::Matrix3f R;
        for (int e = 0; e < 9; ++e) R(e / 3, e % 3) = m[e];
        p.rotations[static_cast<size_t>(i)][static_cast<size_t>(j)] = R;
      }
    }
  } else {
    return base::NotFoundError(path + ": expected key 'pose' [N,72] or 'rotmat' [N,24,3,3], found neither");
  }
  if (npz.Has("betas")) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> b, npz.GetFloat32("betas", {p.n, -1}));
    p.k = static_cast<int>(b.dim(1));
    if (p.k > model_betas) {
      return base::InvalidArgumentError(path + ": key 'betas': expected at most " + std::to_string(model_betas) +
                                        " shape coefficients (the model's), found " + std::to_string(p.k));
    }
    p.betas = std::move(b.data);
  }
  return p;
}

base::Status RunForward(const std::string& model_path, const std::vector<std::string>& regressors,
                        const std::string& params_path, const std::string& out_path) {
  POSEWATCH_ASSIGN_OR_RETURN(body::BodyModel model, body::BodyModel::Load(model_path));
  for (const std::string& spec : regressors) {
    const size_t eq = spec.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == spec.size()) {
      return base::InvalidArgumentError("--regressor: expected NAME=path.npy, found '" + spec + "'");
    }
    POSEWATCH_RETURN_IF_ERROR(model.LoadRegressorNpy(spec.substr(0, eq), spec.substr(eq + 1)));
  }
  POSEWATCH_ASSIGN_OR_RETURN(ForwardParams p, ReadParams(params_path, model.num_betas()));
  const int64_t V = model.num_vertices();
  const std::vector<std::string> names = model.RegressorNames();
  std::vector<float> vertices(static_cast<size_t>(p.n * V * 3));
  std::vector<float> joints(static_cast<size_t>(p.n * 24 * 3));
  std::vector<std::vector<float>> extra(names.size());
  for (size_t r = 0; r < names.size(); ++r) extra[r].resize(static_cast<size_t>(p.n * model.regressor(names[r]).rows() * 3));
  std::mutex error_mutex;
  base::Status first_error;
  std::atomic<bool> failed{false};
  base::ParallelFor(p.n, [&](int64_t i) {
    if (failed.load()) return;
    body::BodyOutput out;
    const float* betas = p.k > 0 ? p.betas.data() + i * p.k : nullptr;
    base::Status s = model.Forward(p.rotations[static_cast<size_t>(i)], betas, p.k, &out);
    for (size_t r = 0; s.ok() && r < names.size(); ++r) {
      base::StatusOr<geometry::Points3f> j = model.Regress(names[r], out.vertices);
      if (!j.ok()) {
        s = j.status();
        break;
      }
      std::copy(j->data(), j->data() + j->size(), extra[r].data() + i * j->size());
    }
    if (!s.ok()) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!failed.exchange(true)) first_error = s.WithContext(params_path + ": sample " + std::to_string(i));
      return;
    }
    std::copy(out.vertices.data(), out.vertices.data() + V * 3, vertices.data() + i * V * 3);
    std::copy(out.joints.data(), out.joints.data() + 72, joints.data() + i * 72);
  });
  if (failed.load()) return first_error;
  io::NpzWriter w;
  w.Add("vertices", io::NpyArray::FromFloat32({p.n, V, 3}, vertices.data()));
  w.Add("joints", io::NpyArray::FromFloat32({p.n, 24, 3}, joints.data()));
  for (size_t r = 0; r < names.size(); ++r) {
    w.Add("joints_" + names[r], io::NpyArray::FromFloat32({p.n, model.regressor(names[r]).rows(), 3}, extra[r].data()));
  }
  POSEWATCH_RETURN_IF_ERROR(w.Write(out_path));
  std::cout << "forward pass of '" << model.name() << "' on " << p.n << " samples written to " << out_path
            << " (vertices [" << p.n << "," << V << ",3], joints";
  for (const std::string& n : names) std::cout << ", joints_" << n;
  std::cout << ")\n";
  return base::Status::Ok();
}

// ---- render-sheet -------------------------------------------------------------------------------------------
// One figure of the sheet: a posed mesh seen from the front turned by `yaw` about the vertical axis.
struct Figure {
  geometry::Points3f vertices;
  double yaw = 0.0;
  std::string label;
  cv::Rect cell;
  int group = 0;  // figures of a group share one scale, so that sizes compare
};

constexpr int kLabelPx = 18;

Eigen::Matrix3d FigureRotation(double yaw) {
  // Model frame (y up, facing +z) -> camera (y down, looking at the front).
  return Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal() * body::AxisAngleToMatrix(Eigen::Vector3d(0.0, yaw, 0.0));
}

void Bounds(const Figure& f, Eigen::Vector3d* lo, Eigen::Vector3d* hi) {
  const Eigen::Matrix3d R = FigureRotation(f.yaw);
  *lo = Eigen::Vector3d::Constant(1e9);
  *hi = -*lo;
  for (int64_t v = 0; v < f.vertices.rows(); ++v) {
    const Eigen::Vector3d p = R * f.vertices.row(v).cast<double>().transpose();
    *lo = lo->cwiseMin(p);
    *hi = hi->cwiseMax(p);
  }
}

// Flat-shaded drawing at `px_per_m`, centred horizontally, feet on the cell's baseline; colours by body part when
// the model has part labels.
base::Status DrawFigure(const body::BodyModel& model, const Figure& fig, double px_per_m, cv::Mat* sheet) {
  Eigen::Vector3d lo, hi;
  Bounds(fig, &lo, &hi);
  const double distance = 30.0;  // nearly orthographic
  geometry::PinholeCamera cam;
  cam.R = FigureRotation(fig.yaw);
  cam.fx = cam.fy = px_per_m * distance;
  cam.t = Eigen::Vector3d(0.0, 0.0, distance - 0.5 * (lo.z() + hi.z()));
  const int height = fig.cell.height - kLabelPx;
  cam.cx = 0.5 * fig.cell.width - px_per_m * 0.5 * (lo.x() + hi.x());
  cam.cy = (height - 6.0) - px_per_m * hi.y();
  POSEWATCH_ASSIGN_OR_RETURN(render::FaceIdBuffer ids,
                             render::RenderFaceIds(fig.vertices, model.faces(), cam, fig.cell.width, height));
  static const cv::Vec3d kPartColour[body::kNumBodyParts] = {
      {205, 215, 240}, {215, 215, 215}, {170, 200, 255}, {255, 200, 170}, {170, 235, 200}, {240, 205, 235}};  // BGR
  const Eigen::Vector3d light = Eigen::Vector3d(-0.35, -0.45, -0.82).normalized();  // from the camera's top-left
  const auto& faces = model.faces();
  const auto& parts = model.data().face_parts;
  cv::Mat roi = (*sheet)(fig.cell);
  for (int r = 0; r < ids.face_id.rows; ++r) {
    for (int c = 0; c < ids.face_id.cols; ++c) {
      const int face = ids.face_id.at<int>(r, c);
      if (face < 0) continue;
      const Eigen::Vector3d a = cam.ToCamera(fig.vertices.row(faces(face, 0)).cast<double>().transpose());
      const Eigen::Vector3d b = cam.ToCamera(fig.vertices.row(faces(face, 1)).cast<double>().transpose());
      const Eigen::Vector3d d = cam.ToCamera(fig.vertices.row(faces(face, 2)).cast<double>().transpose());
      const double shade = 0.25 + 0.75 * std::abs((b - a).cross(d - a).normalized().dot(light));
      const cv::Vec3d base = parts.empty() ? kPartColour[1] : kPartColour[parts[static_cast<size_t>(face)]];
      roi.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<uchar>(base[0] * shade),
                                          cv::saturate_cast<uchar>(base[1] * shade),
                                          cv::saturate_cast<uchar>(base[2] * shade));
    }
  }
  cv::putText(roi, fig.label, cv::Point(3, fig.cell.height - 6), cv::FONT_HERSHEY_SIMPLEX, 0.32,
              cv::Scalar(235, 235, 235), 1, cv::LINE_AA);
  return base::Status::Ok();
}

base::Status RunRenderSheet(const std::string& model_path, const std::string& out_path, int cell_w, int cell_h) {
  POSEWATCH_ASSIGN_OR_RETURN(body::BodyModel model, body::BodyModel::Load(model_path));
  const std::vector<std::string> poses = body::NamedPoseNames();
  const int cols = static_cast<int>(poses.size());
  // Rows 0-1 (group 0): the named poses from the front and from the front-left. Rows 2-3 (group 1): beta_k = -3
  // and +3 for the first 10 shape components in the relaxed pose, 10 figures per row, at one common scale.
  const int num_shapes = 2 * std::min(model.num_betas(), 10);
  constexpr int kShapesPerRow = 10;
  const int shape_rows = (num_shapes + kShapesPerRow - 1) / kShapesPerRow;
  std::vector<Figure> figures;
  for (int c = 0; c < cols; ++c) {
    POSEWATCH_ASSIGN_OR_RETURN(std::vector<float> pose, body::NamedPose(poses[static_cast<size_t>(c)]));
    POSEWATCH_ASSIGN_OR_RETURN(body::BodyOutput out, model.ForwardAxisAngle(pose, {}));
    figures.push_back({out.vertices, 0.0, poses[static_cast<size_t>(c)], cv::Rect(c * cell_w, 0, cell_w, cell_h), 0});
    figures.push_back({out.vertices, -0.9, poses[static_cast<size_t>(c)] + " (3/4)",
                       cv::Rect(c * cell_w, cell_h, cell_w, cell_h), 0});
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<float> relaxed, body::NamedPose("relaxed"));
  const int shape_w = cols * cell_w / kShapesPerRow;
  for (int s = 0; s < num_shapes; ++s) {
    const int k = s / 2;
    const float value = s % 2 == 0 ? -3.f : 3.f;
    std::vector<float> betas(static_cast<size_t>(model.num_betas()), 0.f);
    betas[static_cast<size_t>(k)] = value;
    POSEWATCH_ASSIGN_OR_RETURN(body::BodyOutput out, model.ForwardAxisAngle(relaxed, betas));
    const std::string name = static_cast<size_t>(k) < model.data().shape_component_names.size()
                                 ? model.data().shape_component_names[static_cast<size_t>(k)]
                                 : "beta" + std::to_string(k);
    figures.push_back({out.vertices, 0.0, name + (value < 0 ? " -3" : " +3"),
                       cv::Rect((s % kShapesPerRow) * shape_w, (2 + s / kShapesPerRow) * cell_h, shape_w, cell_h), 1});
  }
  std::array<double, 2> scale = {1e9, 1e9};  // px per metre: the largest at which every figure of the group fits
  for (const Figure& f : figures) {
    Eigen::Vector3d lo, hi;
    Bounds(f, &lo, &hi);
    const double fit = std::min(0.92 * f.cell.width / (hi.x() - lo.x()), (f.cell.height - kLabelPx - 10.0) / (hi.y() - lo.y()));
    scale[static_cast<size_t>(f.group)] = std::min(scale[static_cast<size_t>(f.group)], fit);
  }
  cv::Mat sheet((2 + shape_rows) * cell_h, cols * cell_w, CV_8UC3, cv::Scalar(48, 44, 40));
  for (const Figure& f : figures) POSEWATCH_RETURN_IF_ERROR(DrawFigure(model, f, scale[static_cast<size_t>(f.group)], &sheet));
  std::vector<uchar> png;
  try {
    if (!cv::imencode(".png", sheet, png, {cv::IMWRITE_PNG_COMPRESSION, 9})) {
      return base::InternalError(out_path + ": OpenCV could not encode the PNG");
    }
  } catch (const cv::Exception& e) {
    return base::InternalError(out_path + ": OpenCV failed to encode the PNG: " + e.what());
  }
  POSEWATCH_RETURN_IF_ERROR(base::WriteFileAtomically(out_path, std::string(png.begin(), png.end())));
  std::cout << "sheet of '" << model.name() << "' (" << cols << " poses, " << num_shapes << " shapes) written to "
            << out_path << "\n";
  return base::Status::Ok();
}

// ---- info ---------------------------------------------------------------------------------------------------
base::Status RunInfo(const std::string& model_path) {
  POSEWATCH_ASSIGN_OR_RETURN(body::BodyModel model, body::BodyModel::Load(model_path));
  const auto& v = model.data().v_template;
  const body::MeshTopology topo = body::AnalyzeTopology(model.faces(), model.num_vertices());
  std::cout << "model:        " << model.name() << "\n"
            << "vertices:     " << model.num_vertices() << "\n"
            << "faces:        " << model.num_faces() << "\n"
            << "betas:        " << model.num_betas() << "\n"
            << "posedirs:     " << (model.posedirs_are_zero() ? "zero" : "non-zero") << "\n"
            << "regressors:   J_regressor (24)";
  for (const std::string& n : model.RegressorNames()) std::cout << ", " << n << " (" << model.regressor(n).rows() << ")";
  std::cout << "\n"
            << std::fixed << std::setprecision(3) << "height:       " << v.col(1).maxCoeff() - v.col(1).minCoeff()
            << " m (template)\n"
            << "volume:       " << 1000.0 * body::SignedVolume(v, model.faces()) << " l\n"
            << "closed genus-0 surface: " << (topo.IsTopologicalSphere() ? "yes" : "no") << " (" << topo.Summary()
            << ")\n";
  if (!model.data().shape_component_names.empty()) {
    std::cout << "shape components:";
    for (const std::string& n : model.data().shape_component_names) std::cout << " " << n;
    std::cout << "\n";
  }
  return base::Status::Ok();
}

class BodyCommand : public Command {
 public:
  std::string name() const override { return "body"; }
  std::string help() const override {
    return "Body model: export the built-in posewatch-body model, run the forward pass, describe a model, draw a sheet";
  }
  void Configure(CLI::App& app) override {
    app.require_subcommand(1);
    export_ = app.add_subcommand("export-builtin", "Write the built-in posewatch-body model as an SMPL-layout .npz");
    export_->add_option("--out", export_out_, "Output .npz")->required();

    forward_ = app.add_subcommand("forward", "Run the forward pass on pose/shape parameters from an .npz");
    forward_->add_option("--model", model_, "builtin, or an SMPL-layout .npz")->capture_default_str();
    forward_->add_option("--params", params_, "Input .npz: 'pose' [N,72] or 'rotmat' [N,24,3,3], optional 'betas' [N,K]")
        ->required();
    forward_->add_option("--out", forward_out_,
                         "Output .npz: 'vertices' [N,V,3], 'joints' [N,24,3], 'joints_<name>' per regressor")
        ->required();
    forward_->add_option("--regressor", regressors_, "Extra joint regressor NAME=path.npy ([J,V]); repeatable");

    info_ = app.add_subcommand("info", "Describe a body model (sizes, regressors, topology)");
    info_->add_option("--model", model_, "builtin, or an SMPL-layout .npz")->capture_default_str();

    sheet_ = app.add_subcommand("render-sheet", "Draw a PNG of the model in several poses and shapes");
    sheet_->add_option("--out", sheet_out_, "Output .png")->required();
    sheet_->add_option("--model", model_, "builtin, or an SMPL-layout .npz")->capture_default_str();
    sheet_->add_option("--cell-width", cell_w_, "Width of one figure, px")->check(CLI::Range(60, 2000))->capture_default_str();
    sheet_->add_option("--cell-height", cell_h_, "Height of one figure, px")->check(CLI::Range(80, 3000))->capture_default_str();
  }
  base::Status Run(const GlobalFlags&) override {
    if (export_->parsed()) {
      const body::BodyModel& m = body::BodyModel::Builtin();
      POSEWATCH_RETURN_IF_ERROR(m.SaveNpz(export_out_));
      std::cout << "posewatch-body (" << m.num_vertices() << " vertices, " << m.num_faces() << " faces, "
                << m.num_betas() << " shape components) written to " << export_out_ << "\n";
      return base::Status::Ok();
    }
    if (forward_->parsed()) return RunForward(model_, regressors_, params_, forward_out_);
    if (info_->parsed()) return RunInfo(model_);
    if (sheet_->parsed()) return RunRenderSheet(model_, sheet_out_, cell_w_, cell_h_);
    return base::InvalidArgumentError("posewatch body: expected a subcommand");
  }

 private:
  CLI::App* export_ = nullptr;
  CLI::App* forward_ = nullptr;
  CLI::App* info_ = nullptr;
  CLI::App* sheet_ = nullptr;
  std::string export_out_, forward_out_, sheet_out_, params_;
  std::string model_ = "builtin";
  std::vector<std::string> regressors_;
  int cell_w_ = 150, cell_h_ = 240;
};

}  // namespace
POSEWATCH_REGISTER_COMMAND(BodyCommand)
}  // namespace posewatch::cli
