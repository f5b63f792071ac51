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
  std::string svg;                             ///< Svg: the markup (HTML inlines it)
  std::string svg_file;  ///< Svg: the same picture as a file (Markdown links it)
};

class Document {
 public:
  explicit Document(std::string title) : title_(std::move(title)) {}

  void heading(int level, const std::string& text);
  void paragraph(const std::string& text, const std::string& style = "");
  void table(std::vector<std::string> header, std::vector<std::vector<std::string>> rows);
  void list(std::vector<std::string> items);
  /// A row of images (paths relative to the report's folder) under a caption.
  void images(const std::string& caption, std::vector<std::string> paths);
  void svg(const std::string& markup, const std::string& file = "");

  const std::string& title() const { return title_; }
  const std::vector<Block>& blocks() const { return blocks_; }

 private:
  std::string title_;
  std::vector<Block> blocks_;
};

/// The document as one HTML page; images are read from `dir` and embedded.
std::string renderHtml(const Document& doc, const std::string& dir);

/// The document as Markdown.
std::string renderMarkdown(const Document& doc);

/// `s` with <, >, & and " escaped for HTML and SVG text.
std::string escapeXml(const std::string& s);

/// A number for people: `digits` significant digits, "n/a" when not finite.
std::string formatNumber(double v, int digits = 4);

}  // namespace caustica
