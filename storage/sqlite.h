// A small RAII wrapper over the SQLite C API (after SQLiteCpp): a connection,
// prepared statements, and a transaction that rolls back in its destructor.
// Every error is a StorageError carrying the SQL and SQLite's own message.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

struct sqlite3;
struct sqlite3_stmt;

namespace ustir::storage {

class StorageError : public std::runtime_error {
 public:
  StorageError(const std::string& what, std::string sql, std::string sqlite_message);
  const std::string& sql() const { return sql_; }
  const std::string& sqliteMessage() const { return sqlite_message_; }

 private:
  std::string sql_;
  std::string sqlite_message_;
};

// One prepared statement. Parameters are 1-based as in SQLite; columns are
// 0-based. Not thread-safe: guard it with the connection it came from.
class Statement {
 public:
  Statement(sqlite3* db, std::string sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;

  Statement& bind(int index, std::int64_t value);
  Statement& bind(int index, int value) { return bind(index, static_cast<std::int64_t>(value)); }
  Statement& bind(int index, double value);
  Statement& bind(int index, std::string_view text);
  Statement& bind(int index, const char* text) { return bind(index, std::string_view(text)); }
  Statement& bindBlob(int index, const void* data, std::size_t size);
  Statement& bindNull(int index);
  template <typename T>
  Statement& bindOptional(int index, const std::optional<T>& value) {
    return value ? bind(index, *value) : bindNull(index);
  }

  // Advances to the next row; false when done.
  bool step();
  // Runs a statement that returns no rows, then resets it for reuse.
  void run();
  // Clears bindings and rewinds; called automatically by Database::cached().
  void reset();

  bool isNull(int column) const;
  std::int64_t columnInt64(int column) const;
  int columnInt(int column) const { return static_cast<int>(columnInt64(column)); }
  double columnDouble(int column) const;
  std::string columnText(int column) const;
  std::vector<std::uint8_t> columnBlob(int column) const;

  const std::string& sql() const { return sql_; }

 private:
  [[noreturn]] void fail(const std::string& what) const;

  sqlite3* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
  std::string sql_;
};

class Database {
 public:
  // Opens (creating if needed) the file at path, with WAL journaling, a busy
  // timeout and foreign keys on.
  explicit Database(const std::string& path, int busy_timeout_ms = 5000);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  void exec(const std::string& sql);
  // A statement prepared once per connection and reused; reset on return.
  Statement& cached(const std::string& sql);
  std::int64_t lastInsertRowId() const;
  int changes() const;
  int userVersion();
  const std::string& path() const { return path_; }
  sqlite3* handle() const { return db_; }

 private:
  sqlite3* db_ = nullptr;
  std::string path_;
  std::map<std::string, std::unique_ptr<Statement>, std::less<>> statements_;
};

// BEGIN IMMEDIATE on construction (so a writer takes the lock up front rather
// than failing half way), COMMIT on commit(), ROLLBACK in the destructor
// unless committed.
class Transaction {
 public:
  explicit Transaction(Database& db);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  Database& db_;
  bool done_ = false;
};

}  // namespace ustir::storage
