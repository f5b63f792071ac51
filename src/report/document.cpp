#include "report/document.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "core/atomic_file.h"

namespace caustica {
namespace {

std::string base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  for (size_t i = 0; i < in.size(); i += 3) {
    uint32_t v = uint32_t(uint8_t(in[i])) << 16;
    if (i + 1 < in.size()) v |= uint32_t(uint8_t(in[i + 1])) << 8;
    if (i + 2 < in.size()) v |= uint32_t(uint8_t(in[i + 2]));
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < in.size() ? k[(v >> 6) & 63] : '=';
    out += i + 2 < in.size() ? k[v & 63] : '=';
  }
  return out;
}

void htmlTable(std::ostream& h, const Block& b) {
  h << "<table>";
  for (size_t r = 0; r < b.rows.size(); ++r) {
    h << "<tr>";
    for (const std::string& c : b.rows[r])
      h << (r == 0 ? "<th>" : "<td>") << escapeXml(c) << (r == 0 ? "</th>" : "</td>");
    h << "</tr>";
  }
  h << "</table>\n";
}

void markdownTable(std::ostream& md, const Block& b) {
  for (size_t r = 0; r < b.rows.size(); ++r) {
    md << "|";
    for (const std::string& c : b.rows[r]) md << " " << c << " |";
    md << "\n";
    if (r == 0) {
      md << "|";
      for (size_t k = 0; k < b.rows[0].size(); ++k) md << " --- |";
      md << "\n";
    }
  }
  md << "\n";
}

}  // namespace

void Document::heading(int level, const std::string& text) {
  Block b;
  b.kind = Block::Kind::Heading;
  b.level = level;
  b.text = text;
  blocks_.push_back(std::move(b));
}

void Document::paragraph(const std::string& text, const std::string& style) {
  Block b;
  b.kind = Block::Kind::Paragraph;
  b.text = text;
  b.style = style;
  blocks_.push_back(std::move(b));
}

void Document::table(std::vector<std::string> header, std::vector<std::vector<std::string>> rows) {
  Block b;
  b.kind = Block::Kind::Table;
  b.rows.push_back(std::move(header));
  for (auto& r : rows) b.rows.push_back(std::move(r));
  blocks_.push_back(std::move(b));
}

void Document::list(std::vector<std::string> items, std::vector<std::string> styles) {
  Block b;
  b.kind = Block::Kind::List;
  b.items = std::move(items);
  b.item_styles = std::move(styles);
  blocks_.push_back(std::move(b));
}

void Document::images(const std::string& caption, std::vector<std::string> paths, int width,
                      bool pixelated) {
  Block b;
  b.kind = Block::Kind::Images;
  b.text = caption;
  b.items = std::move(paths);
  b.image_width = width;
  b.pixelated = pixelated;
  blocks_.push_back(std::move(b));
}

void Document::svg(const std::string& markup, const std::string& file) {
  Block b;
  b.kind = Block::Kind::Svg;
  b.svg = markup;
  b.svg_file = file;
  blocks_.push_back(std::move(b));
}

std::string renderHtml(const Document& doc, const std::string& dir) {
  std::ostringstream h;
  h << "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>" << escapeXml(doc.title())
    << "</title><style>"
    << "body{font-family:sans-serif;margin:2em;max-width:72em}table{border-collapse:collapse;"
       "margin:1em 0}td,th{border:1px solid #ccc;padding:.2em .6em;text-align:left}"
       "img{margin:2px;vertical-align:top}.px{image-rendering:pixelated}"
       "figure{display:inline-block;margin:0 .6em .6em 0}figcaption{font-size:.85em;color:#555}"
    << ".bad{color:#b00;font-weight:bold}.good{color:#070;font-weight:bold}</style>"
    << "<script>window.addEventListener('load',function(){var im=document.images,ok=0;"
       "for(var i=0;i<im.length;i++)if(im[i].complete&&im[i].naturalWidth>0)ok++;"
       "document.body.setAttribute('data-images',ok+'/'+im.length);});</script>"
       "</head><body>\n"
    << "<h1>" << escapeXml(doc.title()) << "</h1>\n";
  for (const Block& b : doc.blocks()) {
    switch (b.kind) {
      case Block::Kind::Heading:
        h << "<h" << b.level << ">" << escapeXml(b.text) << "</h" << b.level << ">\n";
        break;
      case Block::Kind::Paragraph:
        h << "<p" << (b.style.empty() ? "" : " class=\"" + b.style + "\"") << ">"
          << escapeXml(b.text) << "</p>\n";
        break;
      case Block::Kind::Table:
        htmlTable(h, b);
        break;
      case Block::Kind::List:
        h << "<ul>";
        for (size_t i = 0; i < b.items.size(); ++i) {
          const std::string style = i < b.item_styles.size() ? b.item_styles[i] : "";
          h << "<li" << (style.empty() ? "" : " class=\"" + style + "\"") << ">"
            << escapeXml(b.items[i]) << "</li>";
        }
        h << "</ul>\n";
        break;
      case Block::Kind::Images:
        h << "<div>" << escapeXml(b.text) << "<br>";
        for (const std::string& p : b.items) {
          const std::string bytes = readFileBytes(dir + "/" + p);
          // A missing file stays a broken image, for the page's own load check to count.
          h << "<img alt=\"" << escapeXml(p) << "\" width=\"" << b.image_width << "\""
            << (b.pixelated ? " class=\"px\"" : "") << " src=\""
            << (bytes.empty() ? "missing:" + escapeXml(p)
                              : "data:image/png;base64," + base64(bytes))
            << "\">";
        }
        h << "</div>\n";
        break;
      case Block::Kind::Svg:
        h << b.svg << "\n";
        break;
    }
  }
  h << "</body></html>\n";
  return h.str();
}

std::string renderMarkdown(const Document& doc) {
  std::ostringstream md;
  md << "# " << doc.title() << "\n\n";
  for (const Block& b : doc.blocks()) {
    switch (b.kind) {
      case Block::Kind::Heading:
        md << std::string(size_t(b.level), '#') << " " << b.text << "\n\n";
        break;
      case Block::Kind::Paragraph:
        md << (b.style == "bad" ? "**" + b.text + "**" : b.text) << "\n\n";
        break;
      case Block::Kind::Table:
        markdownTable(md, b);
        break;
      case Block::Kind::List:
        for (const std::string& i : b.items) md << "- " << i << "\n";
        md << "\n";
        break;
      case Block::Kind::Images:
        md << "**" << b.text << "**:";
        for (const std::string& p : b.items) md << " ![" << p << "](" << p << ")";
        md << "\n\n";
        break;
      case Block::Kind::Svg:
        if (!b.svg_file.empty()) md << "![" << b.svg_file << "](" << b.svg_file << ")\n\n";
        break;
    }
  }
  return md.str();
}

std::string formatNumber(double v, int digits) {
  if (!std::isfinite(v)) return "n/a";
  std::ostringstream os;
  os.precision(digits);
  os << v;
  return os.str();
}

std::string escapeXml(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else if (c == '"')
      o += "&quot;";
    else
      o += c;
  }
  return o;
}

}  // namespace caustica
