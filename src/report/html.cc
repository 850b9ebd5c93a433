#include "posewatch/report/html.h"

#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <ctime>
#include <filesystem>

#include "posewatch/base/file.h"
#include "posewatch/base/threads.h"
#include "posewatch/base/version.h"
#include "posewatch/report/svg.h"

namespace posewatch::report {
namespace {

constexpr const char* kCss = R"css(
body { font-family: Helvetica, Arial, sans-serif; margin: 0 auto; max-width: 1200px; padding: 16px 24px;
       color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.3em; }
h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: 4px; margin-top: 2em; }
table.runinfo { border-collapse: collapse; font-size: 0.9em; margin-bottom: 1em; }
table.runinfo th { text-align: left; padding: 2px 12px 2px 0; color: #555; vertical-align: top; font-weight: normal; }
table.runinfo td { padding: 2px 0; font-family: Menlo, Consolas, monospace; white-space: pre-wrap; }
nav ol { columns: 2; font-size: 0.9em; }
figure { margin: 1.2em 0; }
figure.table { overflow-x: auto; }
figure > figcaption { font-weight: bold; margin-bottom: 6px; }
table.results { border-collapse: collapse; font-size: 0.85em; }
table.results th, table.results td { border: 1px solid #ccc; padding: 3px 7px; }
table.results thead th { background: #f2f2f2; text-align: center; }
table.results tbody th { text-align: left; font-weight: normal; white-space: nowrap; }
table.results td { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
table.results td.best { background: #e6f4e6; }
table.results tr.reference th, table.results tr.reference td { color: #666; font-style: italic; }
p.note { font-size: 0.85em; color: #555; max-width: 900px; }
.figures { display: flex; flex-wrap: wrap; gap: 12px; }
figure.plot { display: inline-block; margin: 0.5em 0; }
figure.plot figcaption { font-weight: normal; font-size: 0.85em; color: #444; max-width: 480px; }
.thumbs { display: flex; flex-wrap: wrap; gap: 10px; }
figure.thumb { margin: 0; text-align: center; font-size: 0.8em; }
figure.thumb img { display: block; border: 1px solid #bbb; image-rendering: auto; }
footer { margin-top: 3em; font-size: 0.8em; color: #777; border-top: 1px solid #ddd; padding-top: 6px; }
)css";

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::string PercentEncodePath(const std::string& path) {
  static const char* kHex = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : path) {
    if (std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~' || c == '/') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

std::string Base64(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint32_t(uint8_t(bytes[i])) << 16) | (uint32_t(uint8_t(bytes[i + 1])) << 8) |
                       uint32_t(uint8_t(bytes[i + 2]));
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes.size()) {
    uint32_t v = uint32_t(uint8_t(bytes[i])) << 16;
    if (i + 1 < bytes.size()) v |= uint32_t(uint8_t(bytes[i + 1])) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

base::Status CheckImagePath(const std::string& path) {
  auto bad = [&](const std::string& why) {
    return base::InvalidArgumentError("gallery image path '" + path + "' " + why +
                                      "; expected a '/'-separated path relative to the page");
  };
  if (path.empty()) return bad("is empty");
  if (path[0] == '/') return bad("is absolute");
  if (path.find('\\') != std::string::npos) return bad("contains '\\'");
  if (path.find(':') != std::string::npos) return bad("contains ':' (a URL scheme or drive)");
  size_t start = 0;
  while (start <= path.size()) {
    const size_t end = std::min(path.find('/', start), path.size());
    if (path.compare(start, end - start, "..") == 0 && end - start == 2) return bad("contains '..'");
    start = end + 1;
  }
  return base::Status::Ok();
}

void RenderTable(const eval::Table& t, std::string* out) {
  const std::vector<std::vector<bool>> best = t.BestCells();
  bool has_group = false, has_subgroup = false;
  for (const eval::TableColumn& c : t.columns) {
    has_group = has_group || !c.group.empty();
    has_subgroup = has_subgroup || !c.subgroup.empty();
  }
  // Header rows, top to bottom: group (if any column has one), subgroup (likewise), name. Adjacent columns with
  // the same labels down to a level are merged (colspan); a column whose remaining upper labels are empty shows
  // its name from that level down (rowspan), e.g. Table III's time column.
  std::vector<int> kinds;  // 0 = group, 1 = subgroup, 2 = name
  if (has_group) kinds.push_back(0);
  if (has_subgroup) kinds.push_back(1);
  kinds.push_back(2);
  const int levels = static_cast<int>(kinds.size());
  auto label = [&](size_t c, int kind) -> const std::string& {
    const eval::TableColumn& col = t.columns[c];
    return kind == 0 ? col.group : kind == 1 ? col.subgroup : col.name;
  };
  // name_row[c]: the header row where column c's name cell starts (it spans to the bottom).
  std::vector<int> name_row(t.columns.size(), levels - 1);
  for (size_t c = 0; c < t.columns.size(); ++c) {
    int r = levels - 1;
    while (r > 0 && label(c, kinds[static_cast<size_t>(r - 1)]).empty()) --r;
    name_row[c] = r;
  }
  std::string& o = *out;
  o += "<figure class=\"table\"" + (t.id.empty() ? std::string() : " id=\"" + EscapeHtml(t.id) + "\"") + ">\n";
  if (!t.title.empty()) o += "<figcaption>" + EscapeHtml(t.title) + "</figcaption>\n";
  o += "<table class=\"results\">\n<thead>\n";
  for (int r = 0; r < levels; ++r) {
    o += "<tr>";
    if (r == 0) o += "<th rowspan=\"" + std::to_string(levels) + "\">" + EscapeHtml(t.row_header) + "</th>";
    size_t c = 0;
    while (c < t.columns.size()) {
      if (name_row[c] < r) {  // covered by a rowspan from above
        ++c;
        continue;
      }
      if (name_row[c] == r) {
        const int span = levels - r;
        o += "<th" + (span > 1 ? " rowspan=\"" + std::to_string(span) + "\"" : std::string()) + ">" +
             EscapeHtml(t.columns[c].name) + "</th>";
        ++c;
        continue;
      }
      // An upper-level cell: merge the following columns that share every label down to this row.
      auto same = [&](size_t a, size_t b) {
        if (name_row[b] <= r) return false;
        for (int k = 0; k <= r; ++k) {
          if (label(a, kinds[static_cast<size_t>(k)]) != label(b, kinds[static_cast<size_t>(k)])) return false;
        }
        return true;
      };
      size_t e = c + 1;
      while (e < t.columns.size() && same(c, e)) ++e;
      o += "<th" + (e - c > 1 ? " colspan=\"" + std::to_string(e - c) + "\"" : std::string()) + ">" +
           EscapeHtml(label(c, kinds[static_cast<size_t>(r)])) + "</th>";
      c = e;
    }
    o += "</tr>\n";
  }
  o += "</thead>\n<tbody>\n";
  for (size_t r = 0; r < t.rows.size(); ++r) {
    const eval::TableRow& row = t.rows[r];
    o += std::string("<tr") + (row.compete ? "" : " class=\"reference\"") + "><th>" + EscapeHtml(row.label) + "</th>";
    for (size_t c = 0; c < row.cells.size(); ++c) {
      const std::string text = EscapeHtml(row.cells[c].text);
      o += best[r][c] ? "<td class=\"best\"><strong>" + text + "</strong></td>" : "<td>" + text + "</td>";
    }
    o += "</tr>\n";
  }
  o += "</tbody>\n</table>\n";
  if (!t.note.empty()) o += "<p class=\"note\">" + EscapeHtml(t.note) + "</p>\n";
  o += "</figure>\n";
}

}  // namespace

std::string EscapeHtml(std::string_view text) { return EscapeXml(text); }

std::vector<std::pair<std::string, std::string>> MachineInfo() {
  std::vector<std::pair<std::string, std::string>> info;
  info.emplace_back("posewatch", POSEWATCH_VERSION);
#if defined(__clang__)
  info.emplace_back("compiler", std::string("clang ") + __clang_version__);
#elif defined(__GNUC__)
  info.emplace_back("compiler", std::string("GCC ") + __VERSION__);
#else
  info.emplace_back("compiler", "unknown");
#endif
#ifdef NDEBUG
  info.emplace_back("build", "optimised (NDEBUG)");
#else
  info.emplace_back("build", "debug (assertions on)");
#endif
  char host[256] = {0};
  if (gethostname(host, sizeof host - 1) == 0) info.emplace_back("host", host);
  struct utsname u;
  if (uname(&u) == 0) info.emplace_back("os", std::string(u.sysname) + " " + u.release + " " + u.machine);
  info.emplace_back("hardware threads", std::to_string(base::HardwareThreads()));
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char date[64];
  std::strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", &tm);
  info.emplace_back("date", date);
  return info;
}

base::Status ReportBuilder::Options::Validate() const {
  if (thumbnail_px < 32 || thumbnail_px > 1024) {
    return base::InvalidArgumentError("ReportBuilder::Options.thumbnail_px must be in [32, 1024], found " +
                                      std::to_string(thumbnail_px));
  }
  return base::Status::Ok();
}

ReportBuilder::ReportBuilder(std::string title) : ReportBuilder(std::move(title), Options{}) {}
ReportBuilder::ReportBuilder(std::string title, Options options)
    : title_(std::move(title)), options_(std::move(options)) {}

void ReportBuilder::AddRunInfo(std::string key, std::string value) {
  run_info_.emplace_back(std::move(key), std::move(value));
}

void ReportBuilder::AddSection(std::string heading) {
  Block b{Block::Kind::kSection, std::move(heading), {}, {}, {}, {}};
  int sections = 0;
  for (const Block& x : blocks_) sections += x.kind == Block::Kind::kSection ? 1 : 0;
  b.anchor = "sec-" + std::to_string(sections + 1);
  blocks_.push_back(std::move(b));
}

void ReportBuilder::AddParagraph(std::string text) {
  blocks_.push_back({Block::Kind::kParagraph, std::move(text), {}, {}, {}, {}});
}

base::Status ReportBuilder::AddTable(const eval::Table& table) {
  POSEWATCH_RETURN_IF_ERROR(table.Validate());
  Block b{Block::Kind::kTable, {}, {}, table, {}, {}};
  blocks_.push_back(std::move(b));
  return base::Status::Ok();
}

base::Status ReportBuilder::AddFigure(std::string svg, std::string caption) {
  const std::string trimmed = Trim(svg);
  const std::string lower = Lower(trimmed);
  if (lower.rfind("<svg", 0) != 0 || lower.size() < 10 || lower.compare(lower.size() - 6, 6, "</svg>") != 0) {
    return base::InvalidArgumentError("figure '" + caption + "': expected one <svg>...</svg> element");
  }
  for (const char* banned : {"<script", "href=\"http", "href='http", "href=\"//", "href='//", "url(http", "url(//"}) {
    if (lower.find(banned) != std::string::npos) {
      return base::InvalidArgumentError("figure '" + caption + "': contains '" + banned +
                                        "' (the report must be static and offline)");
    }
  }
  blocks_.push_back({Block::Kind::kFigure, std::move(caption), {}, {}, trimmed, {}});
  return base::Status::Ok();
}

base::Status ReportBuilder::AddGallery(std::string title, std::vector<GalleryImage> images) {
  for (const GalleryImage& im : images) POSEWATCH_RETURN_IF_ERROR(CheckImagePath(im.path));
  blocks_.push_back({Block::Kind::kGallery, std::move(title), {}, {}, {}, std::move(images)});
  return base::Status::Ok();
}

std::string ReportBuilder::ToHtml() const {
  base::StatusOr<std::string> html = Render("", false, false);
  return html.ok() ? *html : std::string();  // cannot fail without file access
}

base::StatusOr<std::string> ReportBuilder::Render(const std::string& base_dir, bool check, bool embed) const {
  POSEWATCH_RETURN_IF_ERROR(options_.Validate());
  std::string o;
  o += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  o += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  o += "<title>" + EscapeHtml(title_) + "</title>\n<style>" + kCss + "</style>\n</head>\n<body>\n";
  o += "<header>\n<h1>" + EscapeHtml(title_) + "</h1>\n";
  if (!run_info_.empty()) {
    o += "<table class=\"runinfo\">\n";
    for (const auto& [k, v] : run_info_) o += "<tr><th>" + EscapeHtml(k) + "</th><td>" + EscapeHtml(v) + "</td></tr>\n";
    o += "</table>\n";
  }
  o += "</header>\n";
  std::vector<const Block*> sections;
  for (const Block& b : blocks_) {
    if (b.kind == Block::Kind::kSection) sections.push_back(&b);
  }
  if (sections.size() > 1) {
    o += "<nav>\n<ol>\n";
    for (const Block* s : sections) o += "<li><a href=\"#" + s->anchor + "\">" + EscapeHtml(s->text) + "</a></li>\n";
    o += "</ol>\n</nav>\n";
  }
  o += "<main>\n";
  bool open_section = false, open_figures = false;
  auto close_figures = [&]() {
    if (open_figures) o += "</div>\n";
    open_figures = false;
  };
  for (const Block& b : blocks_) {
    if (b.kind != Block::Kind::kFigure) close_figures();
    switch (b.kind) {
      case Block::Kind::kSection:
        if (open_section) o += "</section>\n";
        o += "<section id=\"" + b.anchor + "\">\n<h2>" + EscapeHtml(b.text) + "</h2>\n";
        open_section = true;
        break;
      case Block::Kind::kParagraph:
        o += "<p>" + EscapeHtml(b.text) + "</p>\n";
        break;
      case Block::Kind::kTable:
        RenderTable(b.table, &o);
        break;
      case Block::Kind::kFigure:
        if (!open_figures) o += "<div class=\"figures\">\n";
        open_figures = true;
        o += "<figure class=\"plot\">\n" + b.svg + "\n";
        if (!b.text.empty()) o += "<figcaption>" + EscapeHtml(b.text) + "</figcaption>\n";
        o += "</figure>\n";
        break;
      case Block::Kind::kGallery: {
        o += "<figure class=\"gallery\">\n";
        if (!b.text.empty()) o += "<figcaption>" + EscapeHtml(b.text) + "</figcaption>\n";
        o += "<div class=\"thumbs\">\n";
        for (const GalleryImage& im : b.images) {
          const std::string file = (std::filesystem::path(base_dir.empty() ? "." : base_dir) / im.path).string();
          if (check && !base::PathExists(file)) {
            return base::NotFoundError("gallery '" + b.text + "': image '" + im.path + "' not found at " + file);
          }
          std::string src = PercentEncodePath(im.path);
          if (embed) {
            POSEWATCH_ASSIGN_OR_RETURN(std::string bytes, base::ReadFileToString(file));
            src = "data:image/png;base64," + Base64(bytes);
          }
          o += "<figure class=\"thumb\"><img src=\"" + EscapeHtml(src) + "\" alt=\"" + EscapeHtml(im.caption) +
               "\" width=\"" + std::to_string(options_.thumbnail_px) + "\" loading=\"lazy\"><figcaption>" +
               EscapeHtml(im.caption) + "</figcaption></figure>\n";
        }
        o += "</div>\n</figure>\n";
        break;
      }
    }
  }
  close_figures();
  if (open_section) o += "</section>\n";
  o += "</main>\n<footer>Generated by posewatch " POSEWATCH_VERSION
       ". Self-contained page: inline styles and figures, no scripts, no network access.</footer>\n";
  o += "</body>\n</html>\n";
  return o;
}

base::Status ReportBuilder::Write(const std::string& path) const {
  std::string dir = std::filesystem::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  if (!base::PathExists(dir)) return base::NotFoundError("report directory '" + dir + "' does not exist");
  POSEWATCH_ASSIGN_OR_RETURN(std::string html, Render(dir, options_.check_images, options_.embed_images));
  return base::WriteFileAtomically(path, html);
}

}  // namespace posewatch::report
