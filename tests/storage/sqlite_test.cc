#include "storage/sqlite.h"

#include <gtest/gtest.h>

#include "storage/job_store.h"
#include "tests/storage/temp_db.h"

namespace ustir::storage {
namespace {

using testing::TempDir;

TEST(Sqlite, OpensInWalModeWithForeignKeys) {
  TempDir dir;
  Database db(dir.file("a.db"));
  Statement& mode = db.cached("PRAGMA journal_mode");
  ASSERT_TRUE(mode.step());
  EXPECT_EQ(mode.columnText(0), "wal");
  Statement& fk = db.cached("PRAGMA foreign_keys");
  ASSERT_TRUE(fk.step());
  EXPECT_EQ(fk.columnInt(0), 1);
}

TEST(Sqlite, ErrorsCarryTheSqlAndSqliteMessage) {
  TempDir dir;
  Database db(dir.file("a.db"));
  try {
    db.cached("SELECT * FROM no_such_table");
    FAIL() << "prepare of a bad statement succeeded";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.sql(), "SELECT * FROM no_such_table");
    EXPECT_NE(e.sqliteMessage().find("no such table"), std::string::npos) << e.sqliteMessage();
    EXPECT_NE(std::string(e.what()).find("no_such_table"), std::string::npos);
  }
}

TEST(Sqlite, TransactionRollsBackInItsDestructor) {
  TempDir dir;
  Database db(dir.file("a.db"));
  db.exec("CREATE TABLE t (x INTEGER)");
  {
    Transaction tx(db);
    db.cached("INSERT INTO t VALUES (?)").bind(1, 7).run();
    // no commit
  }
  {
    Transaction tx(db);
    db.cached("INSERT INTO t VALUES (?)").bind(1, 8).run();
    tx.commit();
  }
  Statement& st = db.cached("SELECT group_concat(x) FROM t");
  ASSERT_TRUE(st.step());
  EXPECT_EQ(st.columnText(0), "8");
}

TEST(Sqlite, TransactionRollsBackWhenAnExceptionUnwinds) {
  TempDir dir;
  Database db(dir.file("a.db"));
  db.exec("CREATE TABLE t (x INTEGER PRIMARY KEY)");
  EXPECT_THROW(
      {
        Transaction tx(db);
        db.cached("INSERT INTO t VALUES (?)").bind(1, 1).run();
        db.cached("INSERT INTO t VALUES (?)").bind(1, 1).run();  // duplicate key
        tx.commit();
      },
      StorageError);
  Statement& st = db.cached("SELECT count(*) FROM t");
  ASSERT_TRUE(st.step());
  EXPECT_EQ(st.columnInt(0), 0);
}

TEST(Sqlite, BlobsRoundTripIncludingEmptyAndEmbeddedZeros) {
  TempDir dir;
  Database db(dir.file("a.db"));
  db.exec("CREATE TABLE t (k INTEGER, b BLOB NOT NULL)");
  const std::vector<std::uint8_t> bytes = {0, 1, 0, 255, 0};
  db.cached("INSERT INTO t VALUES (1, ?)").bindBlob(1, bytes.data(), bytes.size()).run();
  db.cached("INSERT INTO t VALUES (2, ?)").bindBlob(1, nullptr, 0).run();
  Statement& st = db.cached("SELECT b FROM t ORDER BY k");
  ASSERT_TRUE(st.step());
  EXPECT_EQ(st.columnBlob(0), bytes);
  ASSERT_TRUE(st.step());
  EXPECT_FALSE(st.isNull(0));
  EXPECT_TRUE(st.columnBlob(0).empty());
}

}  // namespace
}  // namespace ustir::storage
