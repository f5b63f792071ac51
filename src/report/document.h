// A report as a list of blocks (headings, paragraphs, tables, lists, images, inline SVG),
// written once and rendered twice: one self-contained HTML file (images embedded as data URIs)
// and Markdown (images linked).
#pragma once

#include <string>
#include <vector>

namespace caustica {

struct Block {
  enum class Kind { Heading, Paragraph, Table, List, Images, Svg };
  Kind kind = Kind::Paragraph;
  int level = 2;                               ///< Heading: 1 to 3
  std::string text;                            ///< Heading, Paragraph, Images (caption)
  std::string style;                           ///< Paragraph: "good", "bad" or ""
  std::vector<std::vector<std::string>> rows;  ///< Table: the header row first
  std::vector<std::string> items;              ///< List items; Images: PNG paths (relative)
  std::vector<std::string> item_styles;        ///< List: per item "good", "bad" or ""
  int image_width = 160;                       ///< Images: pixels on the page
  bool pixelated = true;  ///< Images: magnified without smoothing (renders, targets)
  std::string svg;        ///< Svg: the markup (HTML inlines it)
  std::string svg_file;   ///< Svg: the same picture as a file (Markdown links it)
};

class Document {
 public:
  explicit Document(std::string title) : title_(std::move(title)) {}

  void heading(int level, const std::string& text);
  void paragraph(const std::string& text, const std::string& style = "");
  void table(std::vector<std::string> header, std::vector<std::vector<std::string>> rows);
  void list(std::vector<std::string> items, std::vector<std::string> styles = {});
  /// A row of images (paths relative to the report's folder) under a caption, each `width`
  /// pixels wide on the page.
  void images(const std::string& caption, std::vector<std::string> paths, int width = 160,
              bool pixelated = true);
  void svg(const std::string& markup, const std::string& file = "");

  const std::string& title() const { return title_; }
  const std::vector<Block>& blocks() const { return blocks_; }

 private:
  std::string title_;
  std::vector<Block> blocks_;
};

/// The document as one HTML page; images are read from `dir` and embedded (an image missing
/// from `dir` stays on the page as a broken image). When the page has loaded, the body's
/// data-images attribute holds "loaded/total" images, for a browser test to read.
std::string renderHtml(const Document& doc, const std::string& dir);

/// The document as Markdown.
std::string renderMarkdown(const Document& doc);

/// `s` with <, >, & and " escaped for HTML and SVG text.
std::string escapeXml(const std::string& s);

/// A number for people: `digits` significant digits, "n/a" when not finite.
std::string formatNumber(double v, int digits = 4);

}  // namespace caustica
