// Read access to the DEM state behind a MixingRun made by this library, for
// tests, benchmarks and tools (stateHash, positions, lost grains). Not part
// of the service interface.
#pragma once

#include "core/dem/world.h"
#include "core/study/mixing_run.h"

namespace ustir::core {

// The World the run is stepping (the fill's World while filling); nullptr
// for a MixingRun not made by MixingRun::create/restore or
// createMixingRunFromBed.
const World* runWorld(const MixingRun& run);
// The stepper of a stirring run made by this library (nullptr before
// stirring or for another MixingRun), e.g. to inject a fault in a test.
GuardedStepper* runStepper(MixingRun& run);

}  // namespace ustir::core
