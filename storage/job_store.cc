#include "storage/job_store.h"

#include <algorithm>
#include <cstring>
#include <string>

namespace ustir::storage {

const char* toString(JobStatus status) {
  switch (status) {
    case JobStatus::kQueued:
      return "queued";
    case JobStatus::kRunning:
      return "running";
    case JobStatus::kDone:
      return "done";
    case JobStatus::kFailed:
      return "failed";
    case JobStatus::kCancelled:
      return "cancelled";
  }
  return "unknown";
}

std::optional<JobStatus> parseJobStatus(const std::string& text) {
  for (JobStatus s : {JobStatus::kQueued, JobStatus::kRunning, JobStatus::kDone, JobStatus::kFailed,
                      JobStatus::kCancelled}) {
    if (text == toString(s)) return s;
  }
  return std::nullopt;
}

bool isTerminal(JobStatus status) {
  switch (status) {
    case JobStatus::kQueued:
    case JobStatus::kRunning:
      return false;
    case JobStatus::kDone:
    case JobStatus::kFailed:
    case JobStatus::kCancelled:
      return true;
  }
  return false;
}

// --- schema -----------------------------------------------------------------

namespace {

constexpr Migration kMigrations[] = {
    {1, R"sql(
CREATE TABLE jobs (
  id            INTEGER PRIMARY KEY AUTOINCREMENT,
  state         TEXT    NOT NULL
                CHECK (state IN ('queued', 'running', 'done', 'failed', 'cancelled')),
  spec          BLOB    NOT NULL,
  rpm           REAL    NOT NULL,
  created_ms    INTEGER NOT NULL,
  started_ms    INTEGER,
  finished_ms   INTEGER,
  error         TEXT    NOT NULL DEFAULT '',
  samples_done  INTEGER NOT NULL DEFAULT 0,
  total_samples INTEGER NOT NULL DEFAULT 0,
  resume_count  INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE samples (
  job_id            INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  idx               INTEGER NOT NULL,
  revolution        REAL    NOT NULL,
  sim_time_s        REAL    NOT NULL,
  separation_index  REAL    NOT NULL,
  lacey_index       REAL    NOT NULL,
  particles_in_slab INTEGER NOT NULL,
  particles_lost    INTEGER NOT NULL,
  wall_time_s       REAL    NOT NULL,
  recorded_ms       INTEGER NOT NULL,
  PRIMARY KEY (job_id, idx)
) WITHOUT ROWID;
CREATE TABLE checkpoints (
  job_id       INTEGER PRIMARY KEY REFERENCES jobs(id) ON DELETE CASCADE,
  samples_done INTEGER NOT NULL,
  created_ms   INTEGER NOT NULL,
  data         BLOB    NOT NULL
);
)sql"},
    {2, R"sql(
CREATE INDEX jobs_by_state_rpm ON jobs (state, rpm);
CREATE TABLE fits (
  job_id       INTEGER PRIMARY KEY REFERENCES jobs(id) ON DELETE CASCADE,
  sample_count INTEGER NOT NULL,
  s0 REAL NOT NULL, a REAL NOT NULL, b REAL NOT NULL,
  s0_se REAL NOT NULL, a_se REAL NOT NULL, b_se REAL NOT NULL,
  r_squared    REAL    NOT NULL,
  fitted_ms    INTEGER NOT NULL
);
-- Point lists and field arrays are packed little-endian float64/int32 blobs:
-- they are only ever read whole.
CREATE TABLE trajectories (
  job_id   INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  particle INTEGER NOT NULL,
  points   BLOB    NOT NULL,  -- (t_s, x_m, y_m, z_m) x n
  PRIMARY KEY (job_id, particle)
) WITHOUT ROWID;
CREATE TABLE velocity_fields (
  job_id          INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  ordinal         INTEGER NOT NULL,
  revolution      INTEGER NOT NULL,
  shaft_angle_deg REAL    NOT NULL,
  nx INTEGER NOT NULL, ny INTEGER NOT NULL,
  x_min_m REAL NOT NULL, y_min_m REAL NOT NULL, dx_m REAL NOT NULL, dy_m REAL NOT NULL,
  vx_m_s BLOB NOT NULL, vy_m_s BLOB NOT NULL, count BLOB NOT NULL,
  PRIMARY KEY (job_id, ordinal)
) WITHOUT ROWID;
CREATE TABLE snapshots (
  job_id     INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  revolution INTEGER NOT NULL,
  vtk        TEXT    NOT NULL,
  PRIMARY KEY (job_id, revolution)
) WITHOUT ROWID;
)sql"},
    // Bounded resumes: a job left 'running' by a daemon that died without
    // checkpointing it (killed, crashed, out of memory) counts an unclean
    // stop at the next start; stopped_cleanly marks the checkpoint a
    // SIGTERM'd daemon took, which does not count. daemon_state holds the
    // row each start writes to prove the database writable.
    {3, R"sql(
ALTER TABLE jobs ADD COLUMN unclean_stops INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN stopped_cleanly INTEGER NOT NULL DEFAULT 0;
CREATE INDEX jobs_by_finished ON jobs (finished_ms);
CREATE TABLE daemon_state (
  key   TEXT PRIMARY KEY,
  value TEXT NOT NULL
) WITHOUT ROWID;
)sql"},
    // Recovery from a tripped health guard: the count per sample, and the
    // stretches a job ran finer than its step or resumed at another one.
    // A failed job keeps its last checkpoint, for a resume.
    {4, R"sql(
ALTER TABLE samples ADD COLUMN recoveries INTEGER NOT NULL DEFAULT 0;
ALTER TABLE samples ADD COLUMN max_overlap_fraction REAL NOT NULL DEFAULT 0;
CREATE TABLE step_history (
  job_id          INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  ordinal         INTEGER NOT NULL,
  kind            TEXT    NOT NULL CHECK (kind IN ('finer', 'resumed')),
  start_s         REAL    NOT NULL,  -- simulated time since stirring began
  end_s           REAL    NOT NULL,
  time_step_s     REAL    NOT NULL,
  previous_step_s REAL    NOT NULL,
  fault_time_s    REAL    NOT NULL,
  reason          TEXT    NOT NULL,
  PRIMARY KEY (job_id, ordinal)
) WITHOUT ROWID;
)sql"},
    // Studies: jobs queued together, each at a point of a sweep (the
    // settings that vary, as text), starting from a bed poured once per
    // scene, seed and step and kept (beds, keyed by the core's bedKey text)
    // for later studies of the same scene. A job with an empty bed_key
    // pours its own.
    {5, R"sql(
CREATE TABLE studies (
  id         INTEGER PRIMARY KEY AUTOINCREMENT,
  name       TEXT    NOT NULL DEFAULT '',
  created_ms INTEGER NOT NULL
);
ALTER TABLE jobs ADD COLUMN study_id INTEGER REFERENCES studies(id);
ALTER TABLE jobs ADD COLUMN study_point TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN bed_key TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN bed_reused INTEGER NOT NULL DEFAULT 0;
CREATE INDEX jobs_by_study ON jobs (study_id);
CREATE TABLE beds (
  key        TEXT    PRIMARY KEY,
  particles  INTEGER NOT NULL,
  poured_by  INTEGER,  -- the job that poured it (it may be deleted since)
  created_ms INTEGER NOT NULL,
  data       BLOB    NOT NULL
) WITHOUT ROWID;
)sql"},
    // The bed seen along the axis (the grains of the analysis slab, each an
    // ellipse) at the first sample and the last, for a study's report.
    {6, R"sql(
CREATE TABLE cross_sections (
  job_id     INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  revolution REAL    NOT NULL,
  ellipses   BLOB    NOT NULL,  -- (cx_m, cy_m, semi_major_m, semi_minor_m, angle_rad, layer) x n
  PRIMARY KEY (job_id, revolution)
) WITHOUT ROWID;
)sql"},
    // Of a sample's recoveries, the pinches let through at the pinch bound.
    {7, R"sql(
ALTER TABLE samples ADD COLUMN pinches INTEGER NOT NULL DEFAULT 0;
)sql"},
    // Workers lease jobs: the generation rises with every lease, so that a
    // report under an older lease can be refused; leases records who ran
    // what, and how each lease ended.
    {8, R"sql(
ALTER TABLE jobs ADD COLUMN lease_generation INTEGER NOT NULL DEFAULT 0;
CREATE TABLE leases (
  job_id     INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  generation INTEGER NOT NULL,
  worker     TEXT    NOT NULL,
  host       TEXT    NOT NULL,
  threads    INTEGER NOT NULL,
  granted_ms INTEGER NOT NULL,
  ended_ms   INTEGER NOT NULL DEFAULT 0,
  outcome    TEXT    NOT NULL DEFAULT '',  -- done, failed, cancelled, handed back, expired
  PRIMARY KEY (job_id, generation)
) WITHOUT ROWID;
)sql"},
};

template <typename T>
std::vector<T> unpack(const std::vector<std::uint8_t>& bytes) {
  std::vector<T> out(bytes.size() / sizeof(T));
  if (!out.empty()) std::memcpy(out.data(), bytes.data(), out.size() * sizeof(T));
  return out;
}

template <typename T>
void bindPacked(Statement& st, int index, const std::vector<T>& values) {
  st.bindBlob(index, values.data(), values.size() * sizeof(T));
}

constexpr const char* kJobColumns =
    "SELECT j.id, j.state, j.spec, j.rpm, j.created_ms, j.started_ms, j.finished_ms, j.error, "
    "j.samples_done, j.total_samples, j.resume_count, s.idx, s.revolution, s.sim_time_s, "
    "s.separation_index, s.lacey_index, s.particles_in_slab, s.particles_lost, s.wall_time_s, "
    "s.recorded_ms, s.recoveries, s.max_overlap_fraction, j.study_id, j.study_point, j.bed_key, "
    "j.bed_reused, s.pinches, (SELECT l.worker FROM leases l WHERE l.job_id = j.id ORDER BY "
    "l.generation DESC LIMIT 1) FROM jobs j LEFT JOIN samples s ON "
    "s.job_id = j.id AND s.idx = "
    "j.samples_done - 1 ";

SampleRecord readSample(const Statement& st, std::int64_t job_id, int first) {
  SampleRecord s;
  s.job_id = job_id;
  s.index = st.columnInt(first);
  s.revolution = st.columnDouble(first + 1);
  s.sim_time_s = st.columnDouble(first + 2);
  s.separation_index = st.columnDouble(first + 3);
  s.lacey_index = st.columnDouble(first + 4);
  s.particles_in_slab = st.columnInt(first + 5);
  s.particles_lost = st.columnInt(first + 6);
  s.wall_time_s = st.columnDouble(first + 7);
  s.recorded_ms = st.columnInt64(first + 8);
  s.recoveries = st.columnInt(first + 9);
  s.max_overlap_fraction = st.columnDouble(first + 10);
  return s;
}

}  // namespace

std::span<const Migration> migrations() {
  return kMigrations;
}

int migrate(Database& db, std::span<const Migration> steps) {
  const int current = db.userVersion();
  const int target = steps.empty() ? 0 : steps.back().version;
  if (current > target) {
    throw StorageError("database " + db.path() + " has schema version " + std::to_string(current) +
                           ", newer than this build knows (" + std::to_string(target) + ")",
                       "PRAGMA user_version", "refusing to open");
  }
  if (current == target) return current;
  Transaction tx(db);
  for (const Migration& m : steps) {
    if (m.version <= current) continue;
    db.exec(m.sql);
    db.exec("PRAGMA user_version = " + std::to_string(m.version));
  }
  tx.commit();
  return target;
}

// --- JobStore ---------------------------------------------------------------

JobStore::JobStore(const std::string& path) : writer_(std::make_unique<Connection>(path)) {
  // Incremental auto-vacuum, so that deleted jobs give their pages back
  // (reclaimSpace). SQLite cannot switch it inside a transaction, so it is
  // not a migration step: set here, and a database made without it is
  // rebuilt once by VACUUM (quick on an empty or small file).
  Database& db = writer_->db;
  if (path != ":memory:" && !path.empty()) {
    Statement& mode = db.cached("PRAGMA auto_vacuum");
    const bool incremental = mode.step() && mode.columnInt(0) == 2;
    mode.reset();
    if (!incremental) {
      db.exec("PRAGMA auto_vacuum = INCREMENTAL");
      db.exec("VACUUM");
    }
  }
  migrate(writer_->db, migrations());
  if (path == ":memory:" || path.empty()) {
    reader_ = writer_.get();
  } else {
    reader_owned_ = std::make_unique<Connection>(path);
    reader_ = reader_owned_.get();
  }
}

int JobStore::schemaVersion() {
  std::lock_guard lock(reader_->mutex);
  return reader_->db.userVersion();
}

std::int64_t JobStore::createJob(const std::string& spec, double rpm, std::int64_t created_ms) {
  std::lock_guard lock(writer_->mutex);
  Statement& st = writer_->db.cached(
      "INSERT INTO jobs (state, spec, rpm, created_ms) VALUES ('queued', ?, ?, ?)");
  st.bindBlob(1, spec.data(), spec.size()).bind(2, rpm).bind(3, created_ms).run();
  return writer_->db.lastInsertRowId();
}

std::int64_t JobStore::createStudy(const std::string& name, std::int64_t created_ms,
                                   const std::vector<StudyJobRow>& jobs,
                                   std::vector<std::int64_t>* job_ids) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  db.cached("INSERT INTO studies (name, created_ms) VALUES (?, ?)")
      .bind(1, name)
      .bind(2, created_ms)
      .run();
  const std::int64_t study = db.lastInsertRowId();
  Statement& st = db.cached(
      "INSERT INTO jobs (state, spec, rpm, created_ms, study_id, study_point, bed_key) "
      "VALUES ('queued', ?, ?, ?, ?, ?, ?)");
  for (const StudyJobRow& j : jobs) {
    st.bindBlob(1, j.spec.data(), j.spec.size())
        .bind(2, j.rpm)
        .bind(3, created_ms)
        .bind(4, study)
        .bind(5, j.point)
        .bind(6, j.bed_key)
        .run();
    if (job_ids) job_ids->push_back(db.lastInsertRowId());
  }
  tx.commit();
  return study;
}

std::optional<StudyRecord> JobStore::study(std::int64_t id) {
  auto rows = queryStudies(id - 1, 1);
  if (rows.empty() || rows.front().id != id) return std::nullopt;
  return std::move(rows.front());
}

std::vector<StudyRecord> JobStore::listStudies(std::int64_t after_id, int limit) {
  return queryStudies(after_id, limit);
}

std::vector<StudyRecord> JobStore::queryStudies(std::int64_t after_id, int limit) {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(
      "SELECT id, name, created_ms FROM studies WHERE id > ? ORDER BY id LIMIT ?");
  st.bind(1, after_id).bind(2, std::max(limit, 0));
  std::vector<StudyRecord> out;
  while (st.step()) {
    StudyRecord r;
    r.id = st.columnInt64(0);
    r.name = st.columnText(1);
    r.created_ms = st.columnInt64(2);
    out.push_back(std::move(r));
  }
  st.reset();
  Statement& jobs =
      reader_->db.cached(std::string(kJobColumns) + "WHERE j.study_id = ? ORDER BY j.id");
  for (StudyRecord& r : out) {
    jobs.bind(1, r.id);
    r.jobs = queryJobs(jobs);
  }
  return out;
}

void JobStore::saveBed(const BedRecord& bed) {
  std::lock_guard lock(writer_->mutex);
  // The first bed stored for a key stays: a second pour of the same key
  // (two daemons, or a crash between pour and store) is the same bed.
  writer_->db
      .cached(
          "INSERT OR IGNORE INTO beds (key, particles, poured_by, created_ms, data) "
          "VALUES (?, ?, ?, ?, ?)")
      .bind(1, bed.key)
      .bind(2, bed.particles)
      .bind(3, bed.poured_by)
      .bind(4, bed.created_ms)
      .bindBlob(5, bed.data.data(), bed.data.size())
      .run();
}

std::optional<BedRecord> JobStore::bed(const std::string& key) {
  std::lock_guard lock(reader_->mutex);
  Statement& st =
      reader_->db.cached("SELECT particles, poured_by, created_ms, data FROM beds WHERE key = ?");
  st.bind(1, key);
  std::optional<BedRecord> out;
  if (st.step()) {
    BedRecord b;
    b.key = key;
    b.particles = st.columnInt(0);
    b.poured_by = st.isNull(1) ? 0 : st.columnInt64(1);
    b.created_ms = st.columnInt64(2);
    const auto data = st.columnBlob(3);
    b.data.assign(data.begin(), data.end());
    out = std::move(b);
  }
  st.reset();
  return out;
}

std::int64_t JobStore::grantLease(std::int64_t id, const LeaseHolder& holder, bool remote,
                                  std::int64_t granted_ms) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  db.cached(
        "UPDATE jobs SET lease_generation = lease_generation + 1, state = 'running', "
        "started_ms = coalesce(started_ms, ?2), stopped_cleanly = ?3 WHERE id = ?1")
      .bind(1, id)
      .bind(2, granted_ms)
      .bind(3, remote ? 1 : 0)
      .run();
  Statement& st = db.cached("SELECT lease_generation FROM jobs WHERE id = ?");
  st.bind(1, id);
  if (!st.step()) {
    st.reset();
    throw StorageError("no job " + std::to_string(id) + " to lease", st.sql(), "");
  }
  const std::int64_t generation = st.columnInt64(0);
  st.reset();
  db.cached(
        "INSERT OR REPLACE INTO leases (job_id, generation, worker, host, threads, granted_ms) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6)")
      .bind(1, id)
      .bind(2, generation)
      .bind(3, holder.worker)
      .bind(4, holder.host)
      .bind(5, holder.threads)
      .bind(6, granted_ms)
      .run();
  tx.commit();
  return generation;
}

void JobStore::endLease(std::int64_t id, std::int64_t generation, const std::string& outcome,
                        std::int64_t ended_ms) {
  std::lock_guard lock(writer_->mutex);
  writer_->db
      .cached(
          "UPDATE leases SET ended_ms = ?3, outcome = ?4 WHERE job_id = ?1 AND generation = ?2 "
          "AND ended_ms = 0")
      .bind(1, id)
      .bind(2, generation)
      .bind(3, ended_ms)
      .bind(4, outcome)
      .run();
}

void JobStore::requeue(std::int64_t id) {
  std::lock_guard lock(writer_->mutex);
  writer_->db.cached("UPDATE jobs SET state = 'queued' WHERE id = ? AND state = 'running'")
      .bind(1, id)
      .run();
}

std::vector<LeaseRecord> JobStore::leases(std::int64_t job_id) {
  std::lock_guard lock(writer_->mutex);
  Statement& st = writer_->db.cached(
      "SELECT generation, worker, host, threads, granted_ms, ended_ms, outcome FROM leases "
      "WHERE job_id = ? ORDER BY generation");
  st.bind(1, job_id);
  std::vector<LeaseRecord> out;
  while (st.step()) {
    out.push_back({job_id,
                   st.columnInt64(0),
                   {st.columnText(1), st.columnText(2), st.columnInt(3)},
                   st.columnInt64(4),
                   st.columnInt64(5),
                   st.columnText(6)});
  }
  st.reset();
  return out;
}

int JobStore::expiredLeases(std::int64_t job_id) {
  std::lock_guard lock(writer_->mutex);
  Statement& st =
      writer_->db.cached("SELECT count(*) FROM leases WHERE job_id = ? AND outcome = 'expired'");
  st.bind(1, job_id);
  const int n = st.step() ? st.columnInt(0) : 0;
  st.reset();
  return n;
}

void JobStore::markBedReused(std::int64_t job_id) {
  std::lock_guard lock(writer_->mutex);
  writer_->db.cached("UPDATE jobs SET bed_reused = 1 WHERE id = ?").bind(1, job_id).run();
}

std::vector<JobRecord> JobStore::queryJobs(Statement& st) {
  std::vector<JobRecord> out;
  while (st.step()) {
    JobRecord j;
    j.id = st.columnInt64(0);
    const std::string state = st.columnText(1);
    const auto status = parseJobStatus(state);
    if (!status) throw StorageError("unknown job state '" + state + "'", st.sql(), "");
    j.status = *status;
    const auto spec = st.columnBlob(2);
    j.spec.assign(spec.begin(), spec.end());
    j.rpm = st.columnDouble(3);
    j.created_ms = st.columnInt64(4);
    j.started_ms = st.isNull(5) ? 0 : st.columnInt64(5);
    j.finished_ms = st.isNull(6) ? 0 : st.columnInt64(6);
    j.error = st.columnText(7);
    j.samples_done = st.columnInt(8);
    j.total_samples = st.columnInt(9);
    j.resume_count = st.columnInt(10);
    if (!st.isNull(11)) {
      j.last_sample = readSample(st, j.id, 11);
      j.last_sample->pinches = st.columnInt(26);
    }
    j.study_id = st.isNull(22) ? 0 : st.columnInt64(22);
    j.study_point = st.columnText(23);
    j.bed_key = st.columnText(24);
    j.bed_reused = st.columnInt(25) != 0;
    j.worker = st.isNull(27) ? std::string() : st.columnText(27);
    out.push_back(std::move(j));
  }
  st.reset();
  return out;
}

std::optional<JobRecord> JobStore::job(std::int64_t id) {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(std::string(kJobColumns) + "WHERE j.id = ?");
  st.bind(1, id);
  auto jobs = queryJobs(st);
  if (jobs.empty()) return std::nullopt;
  return std::move(jobs.front());
}

std::vector<JobRecord> JobStore::listJobs(const JobFilter& filter) {
  std::lock_guard lock(reader_->mutex);
  // NULL parameters switch a condition off, so one prepared statement serves
  // every filter combination.
  Statement& st = reader_->db.cached(
      std::string(kJobColumns) +
      "WHERE j.id > ?1 AND (?2 IS NULL OR j.state = ?2) AND (?3 IS NULL OR abs(j.rpm - ?3) < "
      "1e-9) ORDER BY j.id LIMIT ?4");
  st.bind(1, filter.after_id);
  if (filter.status) {
    st.bind(2, toString(*filter.status));
  } else {
    st.bindNull(2);
  }
  st.bindOptional(3, filter.rpm);
  st.bind(4, std::max(filter.limit, 0));
  return queryJobs(st);
}

std::vector<JobRecord> JobStore::unfinishedJobs() {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(std::string(kJobColumns) +
                                     "WHERE j.state IN ('queued', 'running') ORDER BY j.id");
  return queryJobs(st);
}

void JobStore::markRunning(std::int64_t id, std::int64_t started_ms, int total_samples,
                           bool resumed) {
  std::lock_guard lock(writer_->mutex);
  Statement& st = writer_->db.cached(
      "UPDATE jobs SET state = 'running', started_ms = coalesce(started_ms, ?2), "
      "total_samples = ?3, resume_count = resume_count + ?4 WHERE id = ?1");
  st.bind(1, id).bind(2, started_ms).bind(3, total_samples).bind(4, resumed ? 1 : 0).run();
}

void JobStore::markStarted(std::int64_t id, std::int64_t started_ms) {
  std::lock_guard lock(writer_->mutex);
  writer_->db
      .cached(
          "UPDATE jobs SET state = 'running', started_ms = coalesce(started_ms, ?2), "
          "stopped_cleanly = 0 WHERE id = ?1")
      .bind(1, id)
      .bind(2, started_ms)
      .run();
}

int JobStore::countUncleanStop(std::int64_t id) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  db.cached(
        "UPDATE jobs SET unclean_stops = unclean_stops + (1 - stopped_cleanly), "
        "stopped_cleanly = 0, state = 'queued' WHERE id = ?1 AND state = 'running'")
      .bind(1, id)
      .run();
  Statement& st = db.cached("SELECT unclean_stops FROM jobs WHERE id = ?");
  st.bind(1, id);
  const int stops = st.step() ? st.columnInt(0) : 0;
  st.reset();
  tx.commit();
  return stops;
}

void JobStore::probeWritable(std::int64_t now_ms) {
  std::lock_guard lock(writer_->mutex);
  writer_->db.cached("INSERT OR REPLACE INTO daemon_state (key, value) VALUES ('opened_ms', ?)")
      .bind(1, std::to_string(now_ms))
      .run();
}

void JobStore::setMaxBytes(std::int64_t bytes) {
  std::lock_guard lock(writer_->mutex);
  Statement& size = writer_->db.cached("PRAGMA page_size");
  const std::int64_t page = size.step() ? size.columnInt64(0) : 4096;
  size.reset();
  const std::int64_t pages = bytes > 0 ? std::max<std::int64_t>(1, bytes / page) : 4294967294LL;
  writer_->db.exec("PRAGMA max_page_count = " + std::to_string(pages));
}

DeleteOutcome JobStore::deleteJob(std::int64_t id) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  Statement& st = db.cached("SELECT state FROM jobs WHERE id = ?");
  st.bind(1, id);
  std::optional<std::string> state;
  if (st.step()) state = st.columnText(0);
  st.reset();
  if (!state) return DeleteOutcome::kNotFound;
  if (*state != "done" && *state != "failed" && *state != "cancelled") {
    return DeleteOutcome::kNotFinished;
  }
  // Samples, checkpoints, fits and recordings go with it (ON DELETE CASCADE).
  db.cached("DELETE FROM jobs WHERE id = ?").bind(1, id).run();
  tx.commit();
  return DeleteOutcome::kDeleted;
}

std::vector<std::int64_t> JobStore::deleteFinishedBefore(std::int64_t finished_before_ms) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  std::vector<std::int64_t> ids;
  Statement& st = db.cached(
      "SELECT id FROM jobs WHERE state IN ('done', 'failed', 'cancelled') AND finished_ms < ? "
      "ORDER BY id");
  st.bind(1, finished_before_ms);
  while (st.step()) ids.push_back(st.columnInt64(0));
  st.reset();
  for (const std::int64_t id : ids) db.cached("DELETE FROM jobs WHERE id = ?").bind(1, id).run();
  tx.commit();
  return ids;
}

SpaceReport JobStore::reclaimSpace() {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  auto pragma = [&](const char* sql) {
    Statement& st = db.cached(sql);
    const std::int64_t v = st.step() ? st.columnInt64(0) : 0;
    st.reset();
    return v;
  };
  SpaceReport r;
  r.page_size = pragma("PRAGMA page_size");
  r.pages_before = pragma("PRAGMA page_count");
  // Returns the free pages to the file system (auto_vacuum = INCREMENTAL),
  // then folds the WAL into the database and truncates it to zero bytes.
  db.exec("PRAGMA incremental_vacuum");
  r.pages_after = pragma("PRAGMA page_count");
  db.exec("PRAGMA wal_checkpoint(TRUNCATE)");
  return r;
}

void JobStore::finishJob(std::int64_t id, JobStatus status, std::int64_t finished_ms,
                         const std::string& error,
                         const std::vector<TrajectoryRecord>& trajectories,
                         const std::vector<VelocityFieldRecord>& fields) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  db.cached("UPDATE jobs SET state = ?2, finished_ms = ?3, error = ?4 WHERE id = ?1")
      .bind(1, id)
      .bind(2, toString(status))
      .bind(3, finished_ms)
      .bind(4, error)
      .run();
  // A failed job keeps its last checkpoint: resumeFailed() carries it on.
  if (status != JobStatus::kFailed)
    db.cached("DELETE FROM checkpoints WHERE job_id = ?").bind(1, id).run();
  Statement& traj =
      db.cached("INSERT OR REPLACE INTO trajectories (job_id, particle, points) VALUES (?, ?, ?)");
  for (const TrajectoryRecord& t : trajectories) {
    std::vector<double> packed;
    packed.reserve(t.points.size() * 4);
    for (const auto& p : t.points) packed.insert(packed.end(), {p.t_s, p.x_m, p.y_m, p.z_m});
    traj.bind(1, id).bind(2, t.particle);
    bindPacked(traj, 3, packed);
    traj.run();
  }
  Statement& field = db.cached(
      "INSERT OR REPLACE INTO velocity_fields (job_id, ordinal, revolution, shaft_angle_deg, nx, "
      "ny, x_min_m, y_min_m, dx_m, dy_m, vx_m_s, vy_m_s, count) "
      "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  int ordinal = 0;
  for (const VelocityFieldRecord& f : fields) {
    field.bind(1, id)
        .bind(2, ordinal++)
        .bind(3, f.revolution)
        .bind(4, f.shaft_angle_deg)
        .bind(5, f.nx)
        .bind(6, f.ny)
        .bind(7, f.x_min_m)
        .bind(8, f.y_min_m)
        .bind(9, f.dx_m)
        .bind(10, f.dy_m);
    bindPacked(field, 11, f.vx_m_s);
    bindPacked(field, 12, f.vy_m_s);
    std::vector<std::int32_t> count(f.count.begin(), f.count.end());
    bindPacked(field, 13, count);
    field.run();
  }
  tx.commit();
}

ResumeOutcome JobStore::resumeFailed(std::int64_t id, const std::string& spec) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  Statement& q = db.cached(
      "SELECT j.state, c.job_id IS NOT NULL FROM jobs j LEFT JOIN checkpoints c ON c.job_id = "
      "j.id WHERE j.id = ?");
  q.bind(1, id);
  const bool found = q.step();
  const std::string state = found ? q.columnText(0) : std::string();
  const bool has_checkpoint = found && q.columnInt(1) != 0;
  q.reset();
  if (!found) return ResumeOutcome::kNotFound;
  if (state != toString(JobStatus::kFailed)) return ResumeOutcome::kNotFailed;
  if (!has_checkpoint) return ResumeOutcome::kNoCheckpoint;
  db.cached(
        "UPDATE jobs SET state = 'queued', spec = ?2, error = '', finished_ms = NULL, "
        "unclean_stops = 0, stopped_cleanly = 0 WHERE id = ?1")
      .bind(1, id)
      .bind(2, spec)
      .run();
  tx.commit();
  return ResumeOutcome::kQueued;
}

void JobStore::saveStepHistory(std::int64_t id, const std::vector<StepRecord>& rows) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  db.cached("DELETE FROM step_history WHERE job_id = ?").bind(1, id).run();
  Statement& ins = db.cached(
      "INSERT INTO step_history (job_id, ordinal, kind, start_s, end_s, time_step_s, "
      "previous_step_s, fault_time_s, reason) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)");
  int ordinal = 0;
  for (const StepRecord& r : rows) {
    ins.bind(1, id)
        .bind(2, ordinal++)
        .bind(3, r.kind == StepRecord::Kind::kFiner ? "finer" : "resumed")
        .bind(4, r.start_s)
        .bind(5, r.end_s)
        .bind(6, r.time_step_s)
        .bind(7, r.previous_step_s)
        .bind(8, r.fault_time_s)
        .bind(9, r.reason)
        .run();
  }
  tx.commit();
}

std::vector<StepRecord> JobStore::stepHistory(std::int64_t id) {
  std::lock_guard lock(reader_->mutex);
  std::vector<StepRecord> out;
  {
    Statement& st = reader_->db.cached(
        "SELECT kind, start_s, end_s, time_step_s, previous_step_s, fault_time_s, reason FROM "
        "step_history WHERE job_id = ? ORDER BY ordinal");
    st.bind(1, id);
    while (st.step()) {
      StepRecord r;
      r.kind = st.columnText(0) == "finer" ? StepRecord::Kind::kFiner : StepRecord::Kind::kResumed;
      r.start_s = st.columnDouble(1);
      r.end_s = st.columnDouble(2);
      r.time_step_s = st.columnDouble(3);
      r.previous_step_s = st.columnDouble(4);
      r.fault_time_s = st.columnDouble(5);
      r.reason = st.columnText(6);
      out.push_back(std::move(r));
    }
    st.reset();
  }
  return out;
}

bool JobStore::cancelQueued(std::int64_t id, std::int64_t finished_ms) {
  std::lock_guard lock(writer_->mutex);
  writer_->db
      .cached(
          "UPDATE jobs SET state = 'cancelled', finished_ms = ?2 "
          "WHERE id = ?1 AND state = 'queued'")
      .bind(1, id)
      .bind(2, finished_ms)
      .run();
  return writer_->db.changes() == 1;
}

void JobStore::appendSample(const SampleRecord& s, const std::vector<std::uint8_t>* checkpoint) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  db.cached(
        "INSERT OR IGNORE INTO samples (job_id, idx, revolution, sim_time_s, separation_index, "
        "lacey_index, particles_in_slab, particles_lost, wall_time_s, recorded_ms, recoveries, "
        "max_overlap_fraction, pinches) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)")
      .bind(1, s.job_id)
      .bind(2, s.index)
      .bind(3, s.revolution)
      .bind(4, s.sim_time_s)
      .bind(5, s.separation_index)
      .bind(6, s.lacey_index)
      .bind(7, s.particles_in_slab)
      .bind(8, s.particles_lost)
      .bind(9, s.wall_time_s)
      .bind(10, s.recorded_ms)
      .bind(11, s.recoveries)
      .bind(12, s.max_overlap_fraction)
      .bind(13, s.pinches)
      .run();
  db.cached("UPDATE jobs SET samples_done = max(samples_done, ?2) WHERE id = ?1")
      .bind(1, s.job_id)
      .bind(2, s.index + 1)
      .run();
  if (checkpoint) {
    Statement& st = db.cached(
        "INSERT OR REPLACE INTO checkpoints (job_id, samples_done, created_ms, data) "
        "VALUES (?, ?, ?, ?)");
    st.bind(1, s.job_id).bind(2, s.index + 1).bind(3, s.recorded_ms);
    bindPacked(st, 4, *checkpoint);
    st.run();
  }
  tx.commit();
}

void JobStore::saveCheckpoint(const CheckpointRecord& c, bool at_clean_stop) {
  std::lock_guard lock(writer_->mutex);
  Database& db = writer_->db;
  Transaction tx(db);
  Statement& st = db.cached(
      "INSERT OR REPLACE INTO checkpoints (job_id, samples_done, created_ms, data) "
      "VALUES (?, ?, ?, ?)");
  st.bind(1, c.job_id).bind(2, c.samples_done).bind(3, c.created_ms);
  bindPacked(st, 4, c.data);
  st.run();
  if (at_clean_stop) {
    db.cached("UPDATE jobs SET stopped_cleanly = 1 WHERE id = ?").bind(1, c.job_id).run();
  }
  tx.commit();
}

std::optional<CheckpointRecord> JobStore::checkpoint(std::int64_t job_id) {
  std::lock_guard lock(reader_->mutex);
  Statement& st =
      reader_->db.cached("SELECT samples_done, created_ms, data FROM checkpoints WHERE job_id = ?");
  st.bind(1, job_id);
  std::optional<CheckpointRecord> out;
  if (st.step()) {
    out = CheckpointRecord{job_id, st.columnInt(0), st.columnInt64(1), st.columnBlob(2)};
  }
  st.reset();
  return out;
}

std::vector<SampleRecord> JobStore::samples(std::int64_t job_id) {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(
      "SELECT idx, revolution, sim_time_s, separation_index, lacey_index, particles_in_slab, "
      "particles_lost, wall_time_s, recorded_ms, recoveries, max_overlap_fraction, pinches FROM "
      "samples WHERE job_id = ? ORDER BY idx");
  st.bind(1, job_id);
  std::vector<SampleRecord> out;
  while (st.step()) {
    out.push_back(readSample(st, job_id, 0));
    out.back().pinches = st.columnInt(11);
  }
  st.reset();
  return out;
}

void JobStore::addSnapshot(std::int64_t job_id, const SnapshotRecord& snapshot) {
  std::lock_guard lock(writer_->mutex);
  writer_->db.cached("INSERT OR REPLACE INTO snapshots (job_id, revolution, vtk) VALUES (?, ?, ?)")
      .bind(1, job_id)
      .bind(2, snapshot.revolution)
      .bind(3, snapshot.vtk)
      .run();
}

void JobStore::addCrossSection(std::int64_t job_id, const CrossSectionRecord& section) {
  std::vector<double> packed;
  packed.reserve(section.ellipses.size() * 6);
  for (const EllipseRecord& e : section.ellipses) {
    packed.insert(packed.end(), {e.cx_m, e.cy_m, e.semi_major_m, e.semi_minor_m, e.angle_rad,
                                 static_cast<double>(e.layer)});
  }
  std::lock_guard lock(writer_->mutex);
  Statement& st = writer_->db.cached(
      "INSERT OR REPLACE INTO cross_sections (job_id, revolution, ellipses) VALUES (?, ?, ?)");
  st.bind(1, job_id).bind(2, section.revolution);
  bindPacked(st, 3, packed);
  st.run();
}

std::vector<CrossSectionRecord> JobStore::crossSections(std::int64_t job_id) {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(
      "SELECT revolution, ellipses FROM cross_sections WHERE job_id = ? ORDER BY revolution");
  st.bind(1, job_id);
  std::vector<CrossSectionRecord> out;
  while (st.step()) {
    CrossSectionRecord r;
    r.revolution = st.columnDouble(0);
    const auto blob = st.columnBlob(1);
    const std::vector<double> v =
        unpack<double>(std::vector<std::uint8_t>(blob.begin(), blob.end()));
    for (std::size_t i = 0; i + 6 <= v.size(); i += 6) {
      r.ellipses.push_back(
          {v[i], v[i + 1], v[i + 2], v[i + 3], v[i + 4], static_cast<int>(v[i + 5])});
    }
    out.push_back(std::move(r));
  }
  st.reset();
  return out;
}

std::vector<SnapshotRecord> JobStore::snapshots(std::int64_t job_id) {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(
      "SELECT revolution, vtk FROM snapshots WHERE job_id = ? ORDER BY revolution");
  st.bind(1, job_id);
  std::vector<SnapshotRecord> out;
  while (st.step()) out.push_back({st.columnInt(0), st.columnText(1)});
  st.reset();
  return out;
}

std::vector<TrajectoryRecord> JobStore::trajectories(std::int64_t job_id) {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(
      "SELECT particle, points FROM trajectories WHERE job_id = ? ORDER BY particle");
  st.bind(1, job_id);
  std::vector<TrajectoryRecord> out;
  while (st.step()) {
    TrajectoryRecord t;
    t.particle = st.columnInt(0);
    const auto packed = unpack<double>(st.columnBlob(1));
    for (std::size_t i = 0; i + 3 < packed.size(); i += 4) {
      t.points.push_back({packed[i], packed[i + 1], packed[i + 2], packed[i + 3]});
    }
    out.push_back(std::move(t));
  }
  st.reset();
  return out;
}

std::vector<VelocityFieldRecord> JobStore::velocityFields(std::int64_t job_id) {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(
      "SELECT revolution, shaft_angle_deg, nx, ny, x_min_m, y_min_m, dx_m, dy_m, vx_m_s, "
      "vy_m_s, count FROM velocity_fields WHERE job_id = ? ORDER BY ordinal");
  st.bind(1, job_id);
  std::vector<VelocityFieldRecord> out;
  while (st.step()) {
    VelocityFieldRecord f;
    f.revolution = st.columnInt(0);
    f.shaft_angle_deg = st.columnDouble(1);
    f.nx = st.columnInt(2);
    f.ny = st.columnInt(3);
    f.x_min_m = st.columnDouble(4);
    f.y_min_m = st.columnDouble(5);
    f.dx_m = st.columnDouble(6);
    f.dy_m = st.columnDouble(7);
    f.vx_m_s = unpack<double>(st.columnBlob(8));
    f.vy_m_s = unpack<double>(st.columnBlob(9));
    const auto count = unpack<std::int32_t>(st.columnBlob(10));
    f.count.assign(count.begin(), count.end());
    out.push_back(std::move(f));
  }
  st.reset();
  return out;
}

void JobStore::saveFit(const FitRecord& f) {
  std::lock_guard lock(writer_->mutex);
  writer_->db
      .cached(
          "INSERT OR REPLACE INTO fits (job_id, sample_count, s0, a, b, s0_se, a_se, b_se, "
          "r_squared, fitted_ms) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)")
      .bind(1, f.job_id)
      .bind(2, f.sample_count)
      .bind(3, f.s0)
      .bind(4, f.a)
      .bind(5, f.b)
      .bind(6, f.s0_se)
      .bind(7, f.a_se)
      .bind(8, f.b_se)
      .bind(9, f.r_squared)
      .bind(10, f.fitted_ms)
      .run();
}

std::optional<FitRecord> JobStore::fit(std::int64_t job_id) {
  std::lock_guard lock(reader_->mutex);
  Statement& st = reader_->db.cached(
      "SELECT sample_count, s0, a, b, s0_se, a_se, b_se, r_squared, fitted_ms FROM fits "
      "WHERE job_id = ?");
  st.bind(1, job_id);
  std::optional<FitRecord> out;
  if (st.step()) {
    out = FitRecord{job_id,
                    st.columnInt(0),
                    st.columnDouble(1),
                    st.columnDouble(2),
                    st.columnDouble(3),
                    st.columnDouble(4),
                    st.columnDouble(5),
                    st.columnDouble(6),
                    st.columnDouble(7),
                    st.columnInt64(8)};
  }
  st.reset();
  return out;
}

}  // namespace ustir::storage
