#include "citymatch/citygml/xml_tree.h"

#include <algorithm>
#include <cstring>
#include <mutex>
#include <xercesc/framework/MemBufInputSource.hpp>
#include <xercesc/sax/Locator.hpp>
#include <xercesc/sax/SAXParseException.hpp>
#include <xercesc/sax2/Attributes.hpp>
#include <xercesc/sax2/DefaultHandler.hpp>
#include <xercesc/sax2/SAX2XMLReader.hpp>
#include <xercesc/sax2/XMLReaderFactory.hpp>
#include <xercesc/util/OutOfMemoryException.hpp>
#include <xercesc/util/PlatformUtils.hpp>
#include <xercesc/util/SecurityManager.hpp>
#include <xercesc/util/XMLException.hpp>
#include <xercesc/util/XMLUni.hpp>

#include "citymatch/core/error.h"

namespace citymatch {

namespace xc = XERCES_CPP_NAMESPACE;

const std::string* XmlElement::Attribute(const std::string& ns_, const std::string& local_) const {
  for (const XmlAttribute& a : attributes) {
    if (a.local == local_ && a.ns == ns_) return &a.value;
  }
  return nullptr;
}

const XmlElement* XmlElement::Child(const std::string& ns_, const std::string& local_) const {
  for (const auto& c : children) {
    if (c->Is(ns_, local_)) return c.get();
  }
  return nullptr;
}

std::string TrimXml(const std::string& s) {
  const char* ws = " \t\r\n";
  const size_t b = s.find_first_not_of(ws);
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(ws) - b + 1);
}

namespace {

// UTF-16 (Xerces' XMLCh) to UTF-8; an unpaired surrogate becomes U+FFFD.
void AppendUtf8(const XMLCh* s, size_t n, std::string* out) {
  for (size_t i = 0; i < n; ++i) {
    unsigned long c = s[i];
    if (c >= 0xD800 && c <= 0xDBFF && i + 1 < n && s[i + 1] >= 0xDC00 && s[i + 1] <= 0xDFFF) {
      c = 0x10000 + ((c - 0xD800) << 10) + (s[i + 1] - 0xDC00);
      ++i;
    } else if (c >= 0xD800 && c <= 0xDFFF) {
      c = 0xFFFD;
    }
    if (c < 0x80) {
      out->push_back(static_cast<char>(c));
    } else if (c < 0x800) {
      out->push_back(static_cast<char>(0xC0 | (c >> 6)));
      out->push_back(static_cast<char>(0x80 | (c & 0x3F)));
    } else if (c < 0x10000) {
      out->push_back(static_cast<char>(0xE0 | (c >> 12)));
      out->push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (c & 0x3F)));
    } else {
      out->push_back(static_cast<char>(0xF0 | (c >> 18)));
      out->push_back(static_cast<char>(0x80 | ((c >> 12) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (c & 0x3F)));
    }
  }
}

std::string Utf8(const XMLCh* s) {
  std::string out;
  if (s != nullptr) AppendUtf8(s, xc::XMLString::stringLen(s), &out);
  return out;
}

// Thrown from the handler to stop the parse; carries the line.
struct StopParse {
  int line;
  std::string what;
};

class TreeBuilder : public xc::DefaultHandler {
 public:
  void setDocumentLocator(const xc::Locator* const locator) override { locator_ = locator; }

  void startElement(const XMLCh* const uri, const XMLCh* const localname, const XMLCh* const,
                    const xc::Attributes& attrs) override {
    if (static_cast<int>(stack_.size()) >= kMaxXmlDepth) {
      throw StopParse{Line(), "elements nested deeper than " + std::to_string(kMaxXmlDepth)};
    }
    auto e = std::make_unique<XmlElement>();
    e->ns = Utf8(uri);
    e->local = Utf8(localname);
    e->line = Line();
    for (XMLSize_t i = 0; i < attrs.getLength(); ++i) {
      e->attributes.push_back(
          {Utf8(attrs.getURI(i)), Utf8(attrs.getLocalName(i)), Utf8(attrs.getValue(i))});
    }
    XmlElement* raw = e.get();
    if (stack_.empty()) {
      root_ = std::move(e);
    } else {
      stack_.back()->children.push_back(std::move(e));
    }
    stack_.push_back(raw);
  }

  void endElement(const XMLCh* const, const XMLCh* const, const XMLCh* const) override {
    if (!stack_.empty()) stack_.pop_back();
  }

  void characters(const XMLCh* const chars, const XMLSize_t length) override {
    if (!stack_.empty()) AppendUtf8(chars, length, &stack_.back()->text);
  }

  void warning(const xc::SAXParseException&) override {}
  void error(const xc::SAXParseException& e) override { Fail(e); }
  void fatalError(const xc::SAXParseException& e) override { Fail(e); }

  std::unique_ptr<XmlElement> TakeRoot() { return std::move(root_); }

 private:
  int Line() const { return locator_ ? static_cast<int>(locator_->getLineNumber()) : 0; }
  [[noreturn]] void Fail(const xc::SAXParseException& e) {
    throw StopParse{static_cast<int>(e.getLineNumber()), Utf8(e.getMessage())};
  }

  const xc::Locator* locator_ = nullptr;
  std::unique_ptr<XmlElement> root_;
  std::vector<XmlElement*> stack_;
};

// Xerces is initialised once for the process and never terminated:
// Initialize/Terminate are reference counted and not thread-safe, and
// libcitygml calls them around each of its parses.
void InitXerces() {
  static std::once_flag once;
  std::call_once(once, [] { xc::XMLPlatformUtils::Initialize(); });
}

}  // namespace

std::unique_ptr<XmlElement> ParseXmlTree(const std::string& path, const std::string& text) {
  InitXerces();
  std::unique_ptr<xc::SAX2XMLReader> reader(xc::XMLReaderFactory::createXMLReader());
  reader->setFeature(xc::XMLUni::fgSAX2CoreNameSpaces, true);
  reader->setFeature(xc::XMLUni::fgSAX2CoreNameSpacePrefixes, false);
  reader->setFeature(xc::XMLUni::fgSAX2CoreValidation, false);
  reader->setFeature(xc::XMLUni::fgXercesSchema, false);
  reader->setFeature(xc::XMLUni::fgXercesLoadSchema, false);
  reader->setFeature(xc::XMLUni::fgXercesLoadExternalDTD, false);
  reader->setFeature(xc::XMLUni::fgXercesDisableDefaultEntityResolution, true);
  reader->setFeature(xc::XMLUni::fgXercesSkipDTDValidation, true);
  // Entities are refused before Xerces (CheckXmlIsSafe); the limit backs
  // that up should one get through.
  xc::SecurityManager security;
  security.setEntityExpansionLimit(100);
  reader->setProperty(xc::XMLUni::fgXercesSecurityManager, &security);
  TreeBuilder builder;
  reader->setContentHandler(&builder);
  reader->setErrorHandler(&builder);
  xc::MemBufInputSource source(reinterpret_cast<const XMLByte*>(text.data()), text.size(),
                               "citygml", false);
  try {
    reader->parse(source);
  } catch (const StopParse& stop) {
    ThrowInputError(path, stop.line, "malformed XML: " + stop.what);
  } catch (const xc::SAXParseException& e) {
    ThrowInputError(path, static_cast<int>(e.getLineNumber()),
                    "malformed XML: " + Utf8(e.getMessage()));
  } catch (const xc::OutOfMemoryException&) {
    ThrowError(path + ": the XML parser ran out of memory");
  } catch (const xc::XMLException& e) {
    ThrowInputError(path, static_cast<int>(e.getSrcLine()),
                    "malformed XML: " + Utf8(e.getMessage()));
  }
  std::unique_ptr<XmlElement> root = builder.TakeRoot();
  if (!root) ThrowError(path + ": malformed XML: no root element");
  return root;
}

namespace {

bool StartsWithAt(const std::string& text, size_t pos, const char* s) {
  return text.compare(pos, std::strlen(s), s) == 0;
}

}  // namespace

XmlRootInfo FindXmlRoot(const std::string& text) {
  XmlRootInfo info;
  size_t i = StartsWithAt(text, 0, "\xEF\xBB\xBF") ? 3 : 0;
  while (i < text.size()) {
    const size_t lt = text.find('<', i);
    if (lt == std::string::npos) return info;
    size_t end = std::string::npos;
    if (StartsWithAt(text, lt, "<?")) {
      end = text.find("?>", lt);
      if (end != std::string::npos) end += 1;
    } else if (StartsWithAt(text, lt, "<!--")) {
      end = text.find("-->", lt);
      if (end != std::string::npos) end += 2;
    } else if (StartsWithAt(text, lt, "<!")) {
      int depth = 0;  // a DOCTYPE, past its internal subset
      for (size_t k = lt + 2; k < text.size(); ++k) {
        if (text[k] == '[') ++depth;
        if (text[k] == ']') --depth;
        if (text[k] == '>' && depth <= 0) {
          end = k;
          break;
        }
      }
    } else {
      // The root's start tag: its name, then xmlns[:prefix]="uri".
      size_t k = lt + 1;
      while (k < text.size() && !std::strchr(" \t\r\n/>", text[k])) ++k;
      info.qname = text.substr(lt + 1, k - lt - 1);
      info.line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + lt, '\n'));
      const size_t colon = info.qname.find(':');
      const std::string attr =
          colon == std::string::npos ? "xmlns" : "xmlns:" + info.qname.substr(0, colon);
      size_t gt = text.find('>', k);
      if (gt == std::string::npos) gt = text.size();
      for (size_t a = k; a < gt;) {
        while (a < gt && std::strchr(" \t\r\n", text[a])) ++a;
        const size_t eq = text.find('=', a);
        if (eq == std::string::npos || eq >= gt) break;
        const std::string name = TrimXml(text.substr(a, eq - a));
        size_t q = eq + 1;
        while (q < gt && std::strchr(" \t\r\n", text[q])) ++q;
        if (q >= gt || (text[q] != '"' && text[q] != '\'')) break;
        const size_t close = text.find(text[q], q + 1);
        if (close == std::string::npos) break;
        if (name == attr) {
          info.ns = text.substr(q + 1, close - q - 1);
          break;
        }
        // A '>' inside an attribute value does not end the tag.
        a = close + 1;
        if (gt < a) {
          gt = text.find('>', a);
          if (gt == std::string::npos) gt = text.size();
        }
      }
      return info;
    }
    if (end == std::string::npos) return info;
    i = end + 1;
  }
  return info;
}

}  // namespace citymatch
