#pragma once

// A small element tree read with Xerces-C's SAX2 parser, namespaces
// resolved, each element keeping its line: what the CityGML 3.0 reader
// walks (libcitygml reads 1.0/2.0 only). The text must have passed
// CheckXmlIsSafe (xml_guard.h) first; the parser is set up not to load
// DTDs, schemas or external entities either way, and with a limit on
// entity expansions.
#include <memory>
#include <string>
#include <vector>

namespace citymatch {

struct XmlAttribute {
  std::string ns, local, value;
};

struct XmlElement {
  std::string ns, local;
  int line = 0;
  std::vector<XmlAttribute> attributes;
  std::string text;  // character data directly inside (UTF-8), untrimmed
  std::vector<std::unique_ptr<XmlElement>> children;

  // The attribute's value, or nullptr.
  const std::string* Attribute(const std::string& ns, const std::string& local) const;
  bool Is(const std::string& ns_, const std::string& local_) const {
    return local == local_ && ns == ns_;
  }
  // The first child element with this name, or nullptr.
  const XmlElement* Child(const std::string& ns, const std::string& local) const;
};

// Elements nested deeper than this are refused (the tree is walked
// recursively).
constexpr int kMaxXmlDepth = 256;

// Parses `text` (the contents of `path`). Throws Error naming the file and
// line for malformed XML, namespace errors (an undeclared prefix) and
// nesting deeper than kMaxXmlDepth.
std::unique_ptr<XmlElement> ParseXmlTree(const std::string& path, const std::string& text);

// The namespace URI of the root element as its start tag declares it, the
// root's qualified name and its line, found without parsing the document
// (comments, processing instructions and a DOCTYPE before it are skipped).
// Empty ns when the root has no (findable) namespace.
struct XmlRootInfo {
  std::string ns, qname;
  int line = 0;
};
XmlRootInfo FindXmlRoot(const std::string& text);

// Trims XML whitespace at both ends.
std::string TrimXml(const std::string& s);

}  // namespace citymatch
