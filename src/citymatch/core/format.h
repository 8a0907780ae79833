#pragma once

#include <string>

namespace citymatch {

// "%.17g": 17 significant digits always parse back to the same double, so
// a written file holds exactly the numbers the program computed.
std::string FormatRoundTrip(double value);

}  // namespace citymatch
