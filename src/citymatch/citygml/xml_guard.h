#pragma once

// Checks on CityGML text before it reaches Xerces (through libcitygml, which
// offers no way to configure the parser), and a locator for the syntax
// errors Xerces reports without a position.
#include <string>

namespace citymatch {

// Throws Error naming `path` (and the line) for text Xerces must not see:
// a DOCTYPE that declares entities (entity expansion: "billion laughs") or
// names an external DTD (SYSTEM / PUBLIC: files and URLs would be read),
// NUL bytes (UTF-16 / UTF-32 text, whose prolog this check could not read)
// and declared encodings that are not ASCII-compatible. CityGML needs no
// DTD; a bare `<!DOCTYPE name>` or one with element/attribute declarations
// only is accepted.
void CheckXmlIsSafe(const std::string& path, const std::string& text);

// The first well-formedness error found by a small scanner: mismatched or
// unclosed tags, undefined entity references, text after the root element,
// unterminated comments, CDATA sections or tags. Returns the 1-based line
// and sets *what; 0 when the scanner finds nothing (the text may still be
// malformed in ways it does not check, e.g. invalid characters).
int FindXmlSyntaxError(const std::string& text, std::string* what);

}  // namespace citymatch
