// The step for the ellipsoid shape model, in its own file so that the three
// shape models compile in parallel.
// The lanes:: vectors (32 bytes) of the AVX2 kernels live in always
// inlined code and never cross a call; GCC still warns, at each call site
// of the lanes.h helpers, that passing them in a function not compiled for
// AVX changes the ABI.
#pragma GCC diagnostic ignored "-Wpsabi"

#include "core/dem/step/make_engine.h"

namespace ustir::core {

template std::unique_ptr<WorldState> makeForShape<EllipsoidPolicy>(const SceneDef& s);

}  // namespace ustir::core
