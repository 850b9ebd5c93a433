// posewatch/report/html.h — one self-contained HTML page: run header, tables, inline SVG figures, galleries.
//
// The page has inline CSS, no scripts and no network references; figures are inline SVG; gallery thumbnails
// are PNG files referenced by paths relative to the page (or embedded as data: URIs with embed_images, so the
// page is a single file). It is written atomically, so a reader never sees a half-written report.
//
//   report::ReportBuilder page("posewatch demo");
//   page.AddRunInfo("data", "synthetic studio + street, seed 7");
//   for (const auto& [k, v] : report::MachineInfo()) page.AddRunInfo(k, v);
//   page.AddSection("Loss correlation");
//   POSEWATCH_RETURN_IF_ERROR(page.AddTable(tables[0]));
//   POSEWATCH_RETURN_IF_ERROR(page.AddFigure(svg, "Risk–coverage, studio, MPJPE"));
//   POSEWATCH_RETURN_IF_ERROR(page.AddGallery("Worst 8 before rejection", {{"thumbs/0042.png", "IoU 0.05"}}));
//   POSEWATCH_RETURN_IF_ERROR(page.Write("out/demo/report/index.html"));
//
// Thread-safety: a ReportBuilder is not safe for concurrent mutation; const methods may run concurrently.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/eval/table.h"

namespace posewatch::report {

/// Escapes & < > " ' for HTML text and attribute values.
std::string EscapeHtml(std::string_view text);

/// One thumbnail of a gallery.
struct GalleryImage {
  /// PNG path relative to the page's directory, '/'-separated (e.g. "thumbs/studio_0042.png"). Absolute paths,
  /// "..", URLs and backslashes are rejected: the report folder must stay movable and offline.
  std::string path;
  /// Text under the image (e.g. "Mask IoU 0.05").
  std::string caption;
};

/// Facts about this build and machine for the run header: posewatch version, compiler, build type, host name,
/// hardware threads, date (UTC).
std::vector<std::pair<std::string, std::string>> MachineInfo();

class ReportBuilder {
 public:
  struct Options {
    /// Write() fails with kNotFound when a gallery image does not exist beside the page. Default true
    /// (a report with broken images is a bug, not a warning).
    bool check_images = true;
    /// Write() inlines each PNG as a base64 data: URI (one file to mail; larger). Default false.
    bool embed_images = false;
    /// Display width of gallery thumbnails in CSS px. Default 160. Valid: [32, 1024].
    int thumbnail_px = 160;

    base::Status Validate() const;
  };

  explicit ReportBuilder(std::string title);
  ReportBuilder(std::string title, Options options);

  /// A row of the run header ("data", "seeds", "options", "versions", "machine", "timings", ...), in order.
  void AddRunInfo(std::string key, std::string value);
  /// Starts a section (an <h2> with an anchor listed in the page's table of contents).
  void AddSection(std::string heading);
  /// A paragraph of plain text (escaped; blank lines are not interpreted).
  void AddParagraph(std::string text);
  /// A table; best cells per column in bold (eval::Table::BestCells). Errors: eval::Table::Validate's.
  base::Status AddTable(const eval::Table& table);
  /// An inline SVG figure with a caption. Errors: kInvalidArgument when `svg` is not one <svg>...</svg>
  /// element or contains <script> or an external reference (href to http:, https: or //).
  base::Status AddFigure(std::string svg, std::string caption);
  /// A titled row of thumbnails. Errors: kInvalidArgument for a path that is empty, absolute, contains
  /// "..", '\\' or a URL scheme.
  base::Status AddGallery(std::string title, std::vector<GalleryImage> images);

  /// The page with relative image links; touches no file.
  std::string ToHtml() const;
  /// Writes the page to `path` atomically (its directory must exist). Applies check_images / embed_images
  /// relative to the directory of `path`. Errors: kInvalidArgument (invalid options), kNotFound (directory or
  /// an image missing, naming it), kInternal (I/O).
  base::Status Write(const std::string& path) const;

  const std::string& title() const { return title_; }

 private:
  struct Block {
    enum class Kind { kSection, kParagraph, kTable, kFigure, kGallery } kind;
    std::string text;  // heading, paragraph, caption or gallery title
    std::string anchor;
    eval::Table table;
    std::string svg;
    std::vector<GalleryImage> images;
  };
  base::StatusOr<std::string> Render(const std::string& base_dir, bool check, bool embed) const;

  std::string title_;
  Options options_;
  std::vector<std::pair<std::string, std::string>> run_info_;
  std::vector<Block> blocks_;
};

}  // namespace posewatch::report
