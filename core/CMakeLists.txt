# The core: Eigen, the standard library and threads only; no gRPC, no
# protobuf, no SQLite (tests/arch checks). Three libraries, one way up:
#   ustir::dem       the DEM engine (core/dem) and the executor (core/parallel)
#   ustir::analysis  the analyses of a run's samples (core/analysis)
#   ustir::study     the mixing study: tank, fill, runs (core/study)
# and ustir::core, all three, for the service, the tests and the benches.
# Headers are included as "core/<sub>/<file>.h" from the repository root.

function(ustir_core_library name)
  add_library(ustir_${name} ${ARGN})
  add_library(ustir::${name} ALIAS ustir_${name})
  target_include_directories(ustir_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(ustir_${name}
    PUBLIC Eigen3::Eigen Threads::Threads ustir::sanitizers
    PRIVATE ustir::warnings)
  target_compile_features(ustir_${name} PUBLIC cxx_std_20)
endfunction()

# Reading order: state, geometry, then the stages, then the step.
ustir_core_library(dem
  parallel/executor.cc
  dem/types.cc
  dem/scene.cc
  dem/world.cc
  dem/guarded_stepper.cc
  dem/state/grain_model.cc
  dem/state/world_state.cc
  dem/geometry/ellipsoid.cc
  dem/geometry/walls.cc
  dem/geometry/wall_bins.cc
  dem/state/pair_params.cc
  dem/neighbor/morton_reorder.cc
  dem/step/health.cc
  dem/step/checkpoint.cc
  dem/step/kernel.cc
  dem/step/engine_sphere.cc
  dem/step/engine_multisphere.cc
  dem/step/engine_ellipsoid.cc)

ustir_core_library(analysis
  analysis/bed_surface.cc
  analysis/cross_section.cc
  analysis/exponential_fit.cc
  analysis/grid.cc
  analysis/separation_index.cc
  analysis/trajectory.cc
  analysis/velocity_field.cc
  analysis/vtk_writer.cc)

ustir_core_library(study
  study/fill.cc
  study/mixing_run.cc
  study/mixing_spec.cc
  study/tank.cc)
target_link_libraries(ustir_study PUBLIC ustir::dem ustir::analysis)

add_library(ustir_core INTERFACE)
add_library(ustir::core ALIAS ustir_core)
target_link_libraries(ustir_core INTERFACE ustir::dem ustir::analysis ustir::study)
