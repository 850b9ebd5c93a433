// python/src/eval.cc — posewatch.evaluate: Tables I–III, the extended metrics and the HTML report, as
// `posewatch evaluate` computes them: both fill a pipeline::EvaluateRequest and call pipeline::Evaluate (same
// options, defaults from the one struct, same table layout and run information), returned as Python data.
#include <filesystem>

#include <nlohmann/json.hpp>

#include "common.h"
#include "data_handles.h"
#include "monitors_handles.h"
#include "posewatch/pipeline/evaluate_request.h"

namespace posewatch::python {
namespace {

std::string FsPath(const py::handle& obj) {
  return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
}
bool IsPathLike(const py::handle& obj) { return py::isinstance<py::str>(obj) || py::hasattr(obj, "__fspath__"); }

py::dict TableToPython(const eval::Table& t) {
  py::dict d;
  d["id"] = t.id;
  d["title"] = t.title;
  d["note"] = t.note;
  d["row_header"] = t.row_header;
  std::vector<std::string> rows, columns;
  for (const eval::TableRow& r : t.rows) rows.push_back(r.label);
  for (const eval::TableColumn& c : t.columns) columns.push_back(c.FullName());
  d["rows"] = rows;
  d["columns"] = columns;
  const std::vector<std::vector<bool>> best = t.BestCells();
  py::dict values, text, best_cells;
  for (size_t c = 0; c < t.columns.size(); ++c) {
    std::vector<double> v;
    std::vector<uint8_t> b;
    std::vector<std::string> s;
    for (size_t r = 0; r < t.rows.size(); ++r) {
      v.push_back(t.rows[r].cells[c].value);
      s.push_back(t.rows[r].cells[c].text);
      b.push_back(best[r][c] ? 1 : 0);
    }
    values[py::str(columns[c])] = OwningVector(std::move(v));
    text[py::str(columns[c])] = s;
    best_cells[py::str(columns[c])] = OwningVector(std::move(b)).attr("astype")("bool");
  }
  d["values"] = values;
  d["text"] = text;
  d["best"] = best_cells;
  return d;
}

// The request behind posewatch.evaluate: its keyword defaults (DefineEval) and evaluate_defaults() read it.
const pipeline::EvaluateRequest& Defaults() {
  static const pipeline::EvaluateRequest defaults;
  return defaults;
}

// The keyword arguments that are fields of the request, with their values in `r`.
py::dict RequestKeywords(const pipeline::EvaluateRequest& r) {
  py::dict d;
  d["reject_fraction"] = r.reject_fraction;
  d["mpjpe_fail_mm"] = r.mpjpe_fail_mm;
  d["iou_fail"] = r.iou_fail;
  d["bootstrap"] = r.bootstrap;
  d["seed"] = r.seed;
  d["invalid"] = r.invalid;
  d["gallery"] = r.gallery;
  d["gallery_monitor"] = r.gallery_monitor;
  d["report"] = r.report;
  return d;
}

py::dict Evaluate(const py::handle& data_obj, const py::handle& scores_obj, const py::handle& out_obj,
                  const py::handle& losses_obj, double reject_fraction, double mpjpe_fail_mm, double iou_fail,
                  int bootstrap, uint64_t seed, const std::string& invalid, int gallery,
                  const std::string& gallery_monitor, bool report, const py::handle& run_info_obj,
                  const py::kwargs& overrides_kw) {
  pipeline::EvaluateRequest request;
  request.reject_fraction = reject_fraction;
  request.mpjpe_fail_mm = mpjpe_fail_mm;
  request.iou_fail = iou_fail;
  request.bootstrap = bootstrap;
  request.seed = seed;
  request.invalid = invalid;
  request.gallery = gallery;
  request.gallery_monitor = gallery_monitor;
  request.report = report;
  const std::string out = FsPath(out_obj);
  request.out_dir = out;
  // One dataset or a list; scores: per dataset a path, a ScoreTable or a list of them.
  const bool single = IsPathLike(data_obj) || py::isinstance<DatasetHandle>(data_obj);
  py::list data_list, scores_list, losses_list;
  if (single) {
    data_list.append(data_obj);
    scores_list.append(scores_obj);
    if (!losses_obj.is_none()) losses_list.append(losses_obj);
  } else {
    data_list = AsList(data_obj);
    scores_list = AsList(scores_obj);
    if (!losses_obj.is_none()) losses_list = AsList(losses_obj);
  }
  if (scores_list.size() != data_list.size()) {
    ThrowInvalidArgument("scores: expected one entry per dataset (" + std::to_string(data_list.size()) + "), found " +
                         std::to_string(scores_list.size()));
  }
  if (!losses_list.empty() && losses_list.size() != data_list.size()) {
    ThrowInvalidArgument("losses: expected None or one per dataset (" + std::to_string(data_list.size()) +
                         "), found " + std::to_string(losses_list.size()));
  }
  const data::DatasetOverrides kw_overrides = [&] {
    // The CLI applies its override flags to every --data; so do the keyword arguments here.
    data::DatasetOverrides o;
    const std::pair<const char*, std::string*> fields[] = {
        {"name", &o.name},           {"predictions", &o.predictions},         {"image_root", &o.image_root},
        {"mask_root", &o.mask_root}, {"body_model", &o.body_model},           {"body_model_male", &o.body_model_male},
        {"body_model_female", &o.body_model_female}, {"regressor", &o.regressor}, {"mesh", &o.mesh}};
    for (const auto& item : overrides_kw) {
      const std::string key = item.first.cast<std::string>();
      bool known = false;
      for (const auto& [name, field] : fields) {
        if (key == name) {
          *field = FsPath(item.second);
          known = true;
        }
      }
      if (!known) throw py::type_error("evaluate() got an unexpected keyword argument '" + key + "'");
    }
    return o;
  }();

  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) ThrowIfError(base::NotFoundError(out + ": cannot create the output folder: " + ec.message()));
  for (size_t i = 0; i < data_list.size(); ++i) {
    pipeline::StudyInput in;
    const py::handle d = data_list[i];
    if (py::isinstance<DatasetHandle>(d)) {
      const DatasetHandle& h = d.cast<const DatasetHandle&>();
      in.data = h.path;
      in.overrides = h.overrides;
    } else {
      in.data = FsPath(d);
      in.overrides = kw_overrides;
    }
    py::list entries;
    const py::handle s = scores_list[i];
    if (IsPathLike(s) || py::isinstance<ScoreTableHandle>(s)) {
      entries.append(s);
    } else {
      entries = AsList(s);
    }
    for (size_t k = 0; k < entries.size(); ++k) {
      const py::handle e = entries[k];
      std::string path;
      if (py::isinstance<ScoreTableHandle>(e)) {
        // In-memory tables go through the CLI's CSV (same numbers as `posewatch evaluate --scores`).
        const ScoreTableHandle& t = e.cast<const ScoreTableHandle&>();
        std::filesystem::create_directories(out + "/scores", ec);
        path = out + "/scores/data" + std::to_string(i + 1) + "_" + std::to_string(k + 1) + ".csv";
        ThrowIfError(t.table->WriteCsv(path));
      } else {
        path = FsPath(e);
      }
      in.scores.push_back(path);
    }
    if (!losses_list.empty() && !losses_list[i].is_none()) in.losses = FsPath(losses_list[i]);
    request.inputs.push_back(std::move(in));
  }

  if (py::isinstance<py::dict>(run_info_obj)) {
    for (const auto& item : run_info_obj.cast<py::dict>()) {
      request.run_info.push_back({py::str(item.first).cast<std::string>(), py::str(item.second).cast<std::string>()});
    }
  } else if (!run_info_obj.is_none()) {
    for (const auto& kv : run_info_obj.cast<std::vector<std::pair<std::string, std::string>>>()) {
      request.run_info.push_back(kv);
    }
  }
  base::StatusOr<pipeline::StudyResult> result = [&] {
    py::gil_scoped_release release;
    return pipeline::Evaluate(request);
  }();
  const pipeline::StudyResult r = ValueOrThrow(std::move(result));

  py::dict tables;
  for (const eval::Table& t : r.results.Tables(r.tables)) tables[py::str(t.id)] = TableToPython(t);
  eval::TableOptions brief = r.tables;
  brief.extended = false;
  py::dict d;
  d["tables"] = tables;
  d["markdown"] = r.tables_markdown;
  d["brief_markdown"] = r.results.TablesMarkdown(brief);
  d["results"] = py::module_::import("json").attr("loads")(r.results.ToJson().dump());
  d["results_json"] = r.results_json_path;
  d["tables_md"] = r.tables_path;
  d["report"] = r.report_path.empty() ? py::object(py::none()) : py::object(py::str(r.report_path));
  return d;
}

}  // namespace

void DefineEval(py::module_& m) {
  const pipeline::EvaluateRequest& d = Defaults();
  m.def("evaluate", &Evaluate, py::arg("data"), py::arg("scores"), py::arg("out"), py::arg("losses") = py::none(),
        py::kw_only(), py::arg("reject_fraction") = d.reject_fraction, py::arg("mpjpe_fail_mm") = d.mpjpe_fail_mm,
        py::arg("iou_fail") = d.iou_fail, py::arg("bootstrap") = d.bootstrap, py::arg("seed") = d.seed,
        py::arg("invalid") = d.invalid, py::arg("gallery") = d.gallery, py::arg("gallery_monitor") = d.gallery_monitor,
        py::arg("report") = d.report, py::arg("run_info") = py::none(),
        R"doc(Tables I–III, the extended metrics and the HTML report, as `posewatch evaluate`.

data: one dataset (path or Dataset) or a list (one column group each); scores: per dataset a score CSV path, a
ScoreTable from score(), or a list of them; out: the report folder (results.json, tables.md, CSVs, index.html;
ScoreTables are written to out/scores/ first); losses: optional `posewatch losses` CSV per dataset. Options as
the CLI's flags (reject_fraction, mpjpe_fail_mm, iou_fail, bootstrap, seed, invalid, gallery, gallery_monitor,
report = not --no-report, run_info {key: value}); keyword dataset overrides apply to every path in data.
Returns {'tables': {id: {'title', 'rows', 'columns', 'values': {column: [rows] float64}, 'text', 'best', ...}},
'markdown', 'brief_markdown' (what the CLI prints), 'results' (results.json as Python data), 'results_json',
'tables_md', 'report'}. The GIL is released.)doc");
  m.def(
      "evaluate_defaults", [] { return RequestKeywords(Defaults()); },
      R"doc(The library's defaults of evaluate()'s options ({keyword: value}, from a default-constructed
pipeline::EvaluateRequest, the struct `posewatch evaluate`'s flags bind to): what evaluate() uses when a keyword
is left out.)doc");
}

}  // namespace posewatch::python
