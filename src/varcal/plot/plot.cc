#include "varcal/plot/plot.h"

namespace varcal {
void WritePlot(const std::string&, const std::vector<PlotPanel>&, int, int) {}
}  // namespace varcal
