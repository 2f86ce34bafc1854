// The engine's entry points: which shape's step to make, and which pair
// kernel (scalar or AVX2 lanes) the engines use.
#include <atomic>

#include "core/dem/lanes.h"
#include "core/dem/step/engine.h"

namespace ustir::core {

namespace {
// -1 until set: bestContactKernel().
std::atomic<int> g_contact_kernel{-1};
}  // namespace

bool contactKernelSupported(ContactKernel k) {
  switch (k) {
    case ContactKernel::kScalar:
      return true;
    case ContactKernel::kAvx2:
#if USTIR_HAVE_LANES
      return __builtin_cpu_supports("avx2") != 0;
#else
      return false;
#endif
  }
  return false;
}

ContactKernel bestContactKernel() {
  return contactKernelSupported(ContactKernel::kAvx2) ? ContactKernel::kAvx2
                                                      : ContactKernel::kScalar;
}

bool setContactKernel(ContactKernel k) {
  if (!contactKernelSupported(k)) return false;
  g_contact_kernel.store(static_cast<int>(k), std::memory_order_relaxed);
  return true;
}

ContactKernel contactKernel() {
  const int k = g_contact_kernel.load(std::memory_order_relaxed);
  return k < 0 ? bestContactKernel() : static_cast<ContactKernel>(k);
}

const char* contactKernelName(ContactKernel k) {
  switch (k) {
    case ContactKernel::kScalar:
      return "scalar";
    case ContactKernel::kAvx2:
      return "avx2";
  }
  return "?";
}

std::unique_ptr<WorldState> makeEngine(const SceneDef& scene) {
  switch (scene.shape.kind) {
    case ShapeKind::kSphere:
      return makeForShape<SpherePolicy>(scene);
    case ShapeKind::kMultisphere:
      return makeForShape<ClumpPolicy>(scene);
    case ShapeKind::kEllipsoid:
      return makeForShape<EllipsoidPolicy>(scene);
  }
  return nullptr;
}

}  // namespace ustir::core
