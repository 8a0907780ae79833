#pragma once

#include <string>

namespace citymatch {

// "%.17g": 17 significant digits always parse back to the same double, so
// a written file holds exactly the numbers the program computed.
std::string FormatRoundTrip(double value);

// "%.<significant>g": numbers in messages stay short whatever their size
// (a determinant of 1e300 is not printed with 300 digits).
std::string FormatShort(double value, int significant = 6);

}  // namespace citymatch
