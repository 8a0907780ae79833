#pragma once

namespace citymatch {
int RunCli(int argc, char** argv);
}
