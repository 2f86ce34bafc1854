// server/translate.cc: JobSpec <-> MixingSpec, records -> proto and core -> records.
#include "server/translate.h"

#include <gtest/gtest.h>

namespace ustir::server {
namespace {

TEST(Translate, AnEmptyJobSpecIsTheMixingSpecDefault) {
  const auto spec = toMixingSpec(v1::JobSpec{});
  ASSERT_TRUE(spec.ok());
  const core::MixingSpec d;
  EXPECT_EQ(spec->particle_count, d.particle_count);
  EXPECT_EQ(spec->rpm, d.rpm);
  EXPECT_EQ(spec->revolutions, d.revolutions);
  EXPECT_EQ(spec->time_step_s, d.time_step_s);
  EXPECT_EQ(spec->rayleigh_fraction, d.rayleigh_fraction);
  EXPECT_EQ(spec->seed, d.seed);
  EXPECT_EQ(spec->shape.kind, d.shape.kind);
  EXPECT_EQ(spec->shape.spheres, d.shape.spheres);
  EXPECT_EQ(spec->fill, d.fill);
  EXPECT_EQ(spec->tank.lid, d.tank.lid);
  EXPECT_EQ(spec->tank.tank_radius_m, d.tank.tank_radius_m);
  EXPECT_EQ(spec->tank.blade_count, d.tank.blade_count);
  EXPECT_EQ(spec->wall_material.shear_modulus_pa, d.wall_material.shear_modulus_pa);
  EXPECT_EQ(spec->particle_particle.static_friction, d.particle_particle.static_friction);
  EXPECT_EQ(spec->particle_wall.static_friction, d.particle_wall.static_friction);
  EXPECT_EQ(spec->analysis.grid_nx, d.analysis.grid_nx);
  EXPECT_EQ(spec->analysis.slab_center_z_m, d.analysis.slab_center_z_m);
  EXPECT_EQ(spec->analysis.samples_per_revolution, d.analysis.samples_per_revolution);
}

TEST(Translate, EverySetFieldReachesTheMixingSpec) {
  v1::JobSpec in;
  in.set_rpm(10);
  in.set_revolutions(2.5);
  in.set_particle_count(150);
  in.set_semi_axis_long_m(0.003);
  in.set_semi_axis_short_m(0.0012);
  in.mutable_shape()->set_kind(v1::SHAPE_KIND_MULTISPHERE);
  in.mutable_shape()->set_spheres(7);
  in.mutable_particle_material()->set_density_kg_m3(1400);
  in.mutable_particle_material()->set_poisson(0.35);
  in.mutable_particle_material()->set_shear_modulus_pa(2e7);
  in.mutable_wall_material()->set_shear_modulus_pa(8e10);
  in.mutable_particle_particle()->set_restitution(0.5);
  in.mutable_particle_particle()->set_rolling_friction(0);
  in.mutable_particle_wall()->set_static_friction(0.2);
  in.set_time_step_s(1e-5);
  in.set_rayleigh_fraction(0.1);
  in.set_seed(42);
  in.set_fill(v1::FILL_MODE_ALL_AT_ONCE);
  in.mutable_tank()->set_lid(true);
  in.mutable_tank()->set_blade_count(4);
  in.mutable_tank()->set_blade_stagger_deg(90);
  in.mutable_tank()->set_tank_length_m(0.05);
  auto* a = in.mutable_analysis();
  a->set_grid_nx(4);
  a->set_cell_dz_m(0.01);
  a->set_slab_center_z_m(0.03);
  a->set_samples_per_revolution(4);
  a->add_trajectory_particles(3);
  a->add_trajectory_particles(9);
  a->set_trajectory_random_count(2);
  a->set_trajectory_interval_s(0.02);
  a->add_velocity_field_angles_deg(90);
  a->add_snapshot_revolutions(0);
  a->add_snapshot_revolutions(2);

  const auto out = toMixingSpec(in);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out->rpm, 10);
  EXPECT_EQ(out->revolutions, 2.5);
  EXPECT_EQ(out->particle_count, 150);
  EXPECT_EQ(out->semi_axis_long_m, 0.003);
  EXPECT_EQ(out->semi_axis_short_m, 0.0012);
  EXPECT_EQ(out->shape.kind, core::ShapeKind::kMultisphere);
  EXPECT_EQ(out->shape.spheres, 7);
  EXPECT_EQ(out->particle_material.density_kg_m3, 1400);
  EXPECT_EQ(out->particle_material.poisson, 0.35);
  EXPECT_EQ(out->particle_material.shear_modulus_pa, 2e7);
  EXPECT_EQ(out->wall_material.shear_modulus_pa, 8e10);
  EXPECT_EQ(out->wall_material.density_kg_m3, 7800) << "unset sibling keeps its default";
  EXPECT_EQ(out->particle_particle.restitution, 0.5);
  EXPECT_EQ(out->particle_particle.rolling_friction, 0) << "an explicit 0 is not 'unset'";
  EXPECT_EQ(out->particle_wall.static_friction, 0.2);
  EXPECT_EQ(out->time_step_s, 1e-5);
  EXPECT_EQ(out->rayleigh_fraction, 0.1);
  EXPECT_EQ(out->seed, 42u);
  EXPECT_EQ(out->fill, core::FillMode::kAllAtOnce);
  EXPECT_TRUE(out->tank.lid);
  EXPECT_EQ(out->tank.blade_count, 4);
  EXPECT_EQ(out->tank.blade_stagger_deg, 90);
  EXPECT_EQ(out->tank.tank_length_m, 0.05);
  EXPECT_EQ(out->analysis.grid_nx, 4);
  EXPECT_EQ(out->analysis.cell_dz_m, 0.01);
  EXPECT_EQ(out->analysis.slab_center_z_m, 0.03);
  EXPECT_EQ(out->analysis.samples_per_revolution, 4);
  EXPECT_EQ(out->analysis.trajectory_particles, (std::vector<int>{3, 9}));
  EXPECT_EQ(out->analysis.trajectory_random_count, 2);
  EXPECT_EQ(out->analysis.trajectory_interval_s, 0.02);
  EXPECT_EQ(out->analysis.velocity_field_angles_deg, (std::vector<double>{90}));
  EXPECT_EQ(out->analysis.snapshot_revolutions, (std::vector<int>{0, 2}));
}

TEST(Translate, UnknownEnumValuesAreRejectedNamingTheField) {
  v1::JobSpec in;
  in.mutable_shape()->set_kind(static_cast<v1::ShapeKind>(17));
  auto out = toMixingSpec(in);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.error().kind, core::Error::Kind::kInvalidArgument);
  EXPECT_NE(out.error().message.find("shape.kind"), std::string::npos);
  EXPECT_EQ(toGrpcStatus(out.error()).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  v1::JobSpec fill;
  fill.set_fill(static_cast<v1::FillMode>(9));
  out = toMixingSpec(fill);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.error().message.find("fill"), std::string::npos);
}

TEST(Translate, StoredSpecBytesDecodeToTheSameMixingSpec) {
  v1::JobSpec in;
  in.set_rpm(20);
  in.set_particle_count(99);
  in.mutable_shape()->set_kind(v1::SHAPE_KIND_SPHERE);
  const auto decoded = decodeSpec(encodeSpec(in));
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(decoded->rpm, 20);
  EXPECT_EQ(decoded->particle_count, 99);
  EXPECT_EQ(decoded->shape.kind, core::ShapeKind::kSphere);
  EXPECT_FALSE(decodeSpec("\xff\xff not a proto").ok());
}

TEST(Translate, StatesMapBothWays) {
  for (storage::JobStatus s :
       {storage::JobStatus::kQueued, storage::JobStatus::kRunning, storage::JobStatus::kDone,
        storage::JobStatus::kFailed, storage::JobStatus::kCancelled}) {
    EXPECT_EQ(toStatus(toProto(s)), s);
  }
  EXPECT_FALSE(toStatus(v1::JOB_STATE_UNSPECIFIED));
}

TEST(Translate, JobRecordCarriesSpecProgressAndLastSample) {
  v1::JobSpec spec;
  spec.set_rpm(30);
  storage::JobRecord r;
  r.id = 5;
  r.status = storage::JobStatus::kRunning;
  r.spec = encodeSpec(spec);
  r.rpm = 30;
  r.created_ms = 1700000000123;
  r.started_ms = 1700000001000;
  r.samples_done = 3;
  r.total_samples = 16;
  r.resume_count = 1;
  r.last_sample = storage::SampleRecord{5, 2, 2.0, 4.0, 0.31, 0.6, 800, 1, 12.5, 0};
  const v1::Job job = toProto(r);
  EXPECT_EQ(job.id(), 5);
  EXPECT_EQ(job.state(), v1::JOB_STATE_RUNNING);
  EXPECT_EQ(job.spec().rpm(), 30);
  EXPECT_EQ(job.created().seconds(), 1700000000);
  EXPECT_EQ(job.created().nanos(), 123000000);
  EXPECT_FALSE(job.has_finished());
  EXPECT_EQ(job.samples_done(), 3);
  EXPECT_EQ(job.total_samples(), 16);
  EXPECT_EQ(job.resume_count(), 1);
  ASSERT_TRUE(job.has_last_sample());
  EXPECT_EQ(job.last_sample().index(), 2);
  EXPECT_DOUBLE_EQ(job.last_sample().separation_index(), 0.31);
  EXPECT_EQ(job.last_sample().particles_lost(), 1);
}

TEST(Translate, SamplesSurviveStorageFieldForField) {
  core::Sample s;
  s.index = 4;
  s.revolution = 2.5;
  s.sim_time_s = 5.0;
  s.separation_index = 0.21;
  s.lacey_index = 0.83;
  s.particles_in_slab = 812;
  s.particles_lost = 3;
  s.wall_time_s = 61.5;
  const storage::SampleRecord r = toRecord(7, s, 1700000000123);
  EXPECT_EQ(r.job_id, 7);
  EXPECT_EQ(r.recorded_ms, 1700000000123);
  const core::Sample back = toSample(r);
  EXPECT_EQ(back.index, s.index);
  EXPECT_EQ(back.revolution, s.revolution);
  EXPECT_EQ(back.sim_time_s, s.sim_time_s);
  EXPECT_EQ(back.separation_index, s.separation_index);
  EXPECT_EQ(back.lacey_index, s.lacey_index);
  EXPECT_EQ(back.particles_in_slab, s.particles_in_slab);
  EXPECT_EQ(back.particles_lost, s.particles_lost);
  EXPECT_EQ(back.wall_time_s, s.wall_time_s);
}

TEST(Translate, TrajectoriesAndVelocityFieldsBecomeRecords) {
  const std::vector<core::Trajectory> ts = {
      {12, {{0.0, 0.01, -0.02, 0.04}, {0.01, 0.011, -0.019, 0.04}}}};
  const auto tr = toRecords(ts);
  ASSERT_EQ(tr.size(), 1u);
  EXPECT_EQ(tr[0].particle, 12);
  ASSERT_EQ(tr[0].points.size(), 2u);
  EXPECT_EQ(tr[0].points[1].t_s, 0.01);
  EXPECT_EQ(tr[0].points[1].x_m, 0.011);
  EXPECT_EQ(tr[0].points[1].y_m, -0.019);
  EXPECT_EQ(tr[0].points[1].z_m, 0.04);

  core::VelocityField f;
  f.revolution = 3;
  f.shaft_angle_deg = 90;
  f.nx = 2;
  f.ny = 1;
  f.x_min_m = -0.03;
  f.y_min_m = -0.033;
  f.dx_m = 0.03;
  f.dy_m = 0.02;
  f.vx_m_s = {0.1, -0.2};
  f.vy_m_s = {0.3, 0.4};
  f.count = {5, 6};
  const auto fr = toRecords(std::vector<core::VelocityField>{f});
  ASSERT_EQ(fr.size(), 1u);
  EXPECT_EQ(fr[0].revolution, 3);
  EXPECT_EQ(fr[0].shaft_angle_deg, 90);
  EXPECT_EQ(fr[0].nx, 2);
  EXPECT_EQ(fr[0].ny, 1);
  EXPECT_EQ(fr[0].x_min_m, -0.03);
  EXPECT_EQ(fr[0].y_min_m, -0.033);
  EXPECT_EQ(fr[0].dx_m, 0.03);
  EXPECT_EQ(fr[0].dy_m, 0.02);
  EXPECT_EQ(fr[0].vx_m_s, f.vx_m_s);
  EXPECT_EQ(fr[0].vy_m_s, f.vy_m_s);
  EXPECT_EQ(fr[0].count, f.count);
}

TEST(Translate, RunFitCarriesTheJobAndItsCoefficients) {
  storage::JobRecord job;
  job.id = 9;
  job.rpm = 20;
  core::analysis::ExponentialFit fit;
  fit.s0 = 0.07;
  fit.a = 0.39;
  fit.b = 0.23;
  fit.r_squared = 0.99;
  fit.points = 16;
  const v1::RunFit run = toProto(job, fit);
  EXPECT_EQ(run.job_id(), 9);
  EXPECT_EQ(run.rpm(), 20);
  EXPECT_EQ(run.sample_count(), 16);
  EXPECT_EQ(run.fit().s0(), 0.07);
  EXPECT_EQ(run.fit().a(), 0.39);
  EXPECT_EQ(run.fit().b(), 0.23);
  EXPECT_EQ(run.fit().r_squared(), 0.99);
}

TEST(Translate, CoreErrorsMapToGrpcCodes) {
  EXPECT_EQ(toGrpcStatus(core::invalidArgument("x")).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(toGrpcStatus(core::physicsError("x")).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(toGrpcStatus({core::Error::Kind::kInternal, "x"}).error_code(),
            grpc::StatusCode::INTERNAL);
  EXPECT_EQ(toGrpcStatus(core::invalidArgument("rpm must be > 0")).error_message(),
            "rpm must be > 0");
}

}  // namespace
}  // namespace ustir::server
