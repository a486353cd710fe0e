// Fuzzes the parsers of database rows: keypoints, descriptors, matches, two_view_geometries,
// varcal_two_view_covariances, cameras and varcal_camera_covariances. Each input replaces one row
// of the template database (its sizes, ids and blobs from the input), the library reads it
// back, and the row is restored from the template.
//
// Input: u8 table, i64 a, i64 b, i64 c, then uint16-length-prefixed blobs f0, f1, ... (see kRows).

#include "tests/fuzz/database_template.h"
#include "tests/fuzz/fuzz_utils.h"

#include <array>
#include <cstdlib>
#include <memory>
#include <stdexcept>

#include <sqlite3.h>

namespace varcal {
namespace {

struct RowKind {
  const char* table;
  const char* key;  // the row of the template that the input replaces
  // Parameters: ?1 = a, ?2 = b, ?3 = c, ?4... = f0, f1, ...
  const char* update;
  const char* select;  // the same columns, for writing the template's row as a seed
  int num_blobs;
  int first_nullable_blob;  // blobs from here on are NULL when empty
};

constexpr std::array<RowKind, 7> kRows = {{
    {"keypoints",
     "image_id = 1",
     "UPDATE keypoints SET rows = ?1, cols = ?2, data = ?4",
     "SELECT rows, cols, 0, data FROM keypoints",
     1,
     1},
    {"descriptors",
     "image_id = 1",
     "UPDATE descriptors SET rows = ?1, cols = ?2, data = ?4",
     "SELECT rows, cols, 0, data FROM descriptors",
     1,
     1},
    {"matches",
     "pair_id = 2147483649",
     "UPDATE matches SET rows = ?1, cols = ?2, data = ?4",
     "SELECT rows, cols, 0, data FROM matches",
     1,
     1},
    {"two_view_geometries",
     "pair_id = 2147483649",
     "UPDATE two_view_geometries SET rows = ?1, cols = ?2, config = ?3, data = ?4, F = ?5, E = ?6, "
     "H = ?7, qvec = ?8, tvec = ?9",
     "SELECT rows, cols, config, data, F, E, H, qvec, tvec FROM two_view_geometries",
     6,
     1},
    {"varcal_two_view_covariances",
     "pair_id = 2147483649",
     "UPDATE varcal_two_view_covariances SET rows = ?1, cols = ?2, num_inliers = ?3, data = ?4, "
     "intrinsics_data = ?5, points_data = ?6",
     "SELECT rows, cols, num_inliers, data, intrinsics_data, points_data FROM "
     "varcal_two_view_covariances",
     3,
     1},
    {"cameras",
     "camera_id = 1",
     "UPDATE cameras SET width = ?1, height = ?2, model = ?3, params = ?4",
     "SELECT width, height, model, params FROM cameras",
     1,
     1},
    {"varcal_camera_covariances",
     "camera_id = 1",
     "UPDATE varcal_camera_covariances SET rows = ?1, cols = ?2, data = ?4",
     "SELECT rows, cols, 0, data FROM varcal_camera_covariances",
     1,
     1},
}};

void Exec(sqlite3* db, const std::string& sql) {
  char* message = nullptr;
  if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &message) != SQLITE_OK) {
    const std::string error = message != nullptr ? message : "?";
    sqlite3_free(message);
    throw std::runtime_error("fuzz harness: " + sql + ": " + error);
  }
}

struct Fixture {
  std::string path = ScratchDir() + "/rows.db";
  sqlite3* raw = nullptr;
  std::unique_ptr<Database> database;

  Fixture() {
    const std::string template_path = ScratchDir() + "/template.db";
    WriteTemplateDatabase(template_path);
    std::filesystem::copy_file(
        template_path, path, std::filesystem::copy_options::overwrite_existing);
    if (sqlite3_open(path.c_str(), &raw) != SQLITE_OK) throw std::runtime_error("open " + path);
    Exec(raw, "PRAGMA synchronous = OFF");
    Exec(raw, "PRAGMA journal_mode = MEMORY");
    Exec(raw, "ATTACH '" + template_path + "' AS template");
    database = std::make_unique<Database>(path, Database::OpenMode::kReadOnly);
  }
  ~Fixture() { sqlite3_close(raw); }
  Fixture(const Fixture&) = delete;
  Fixture& operator=(const Fixture&) = delete;
};

// Writes the template's rows in the input format, one seed file per table, and the template
// itself as the seed of database_file.
void WriteSeeds(const std::string& dir) {
  const Fixture fixture;
  std::filesystem::create_directories(dir + "/database_rows");
  std::filesystem::create_directories(dir + "/database_file");
  std::filesystem::copy_file(fixture.path,
                             dir + "/database_file/template",
                             std::filesystem::copy_options::overwrite_existing);
  for (size_t k = 0; k < kRows.size(); ++k) {
    const std::string select = std::string(kRows[k].select) + " WHERE " + kRows[k].key;
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(fixture.raw, select.c_str(), -1, &stmt, nullptr) != SQLITE_OK ||
        sqlite3_step(stmt) != SQLITE_ROW) {
      throw std::runtime_error("fuzz harness: " + select);
    }
    std::string seed(1, static_cast<char>(k));
    for (int i = 0; i < 3; ++i) {
      const int64_t value = sqlite3_column_int64(stmt, i);
      seed.append(reinterpret_cast<const char*>(&value), sizeof(value));
    }
    for (int i = 0; i < kRows[k].num_blobs; ++i) {
      const uint16_t size = static_cast<uint16_t>(sqlite3_column_bytes(stmt, 3 + i));
      seed.append(reinterpret_cast<const char*>(&size), sizeof(size));
      if (size > 0) seed.append(static_cast<const char*>(sqlite3_column_blob(stmt, 3 + i)), size);
    }
    sqlite3_finalize(stmt);
    WriteBytes(dir + "/database_rows/" + kRows[k].table,
               reinterpret_cast<const uint8_t*>(seed.data()),
               seed.size());
  }
}

}  // namespace
}  // namespace varcal

// VARCAL_FUZZ_WRITE_SEEDS=DIR: writes the seeds of database_rows and database_file, then exits.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("VARCAL_FUZZ_WRITE_SEEDS")) {
    varcal::WriteSeeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace varcal;
  static Fixture fixture;
  FuzzInput input(data, size);
  const RowKind& kind = kRows[input.Take<uint8_t>() % kRows.size()];
  sqlite3_stmt* stmt = nullptr;
  const std::string update = std::string(kind.update) + " WHERE " + kind.key;
  if (sqlite3_prepare_v2(fixture.raw, update.c_str(), -1, &stmt, nullptr) != SQLITE_OK) {
    throw std::runtime_error("fuzz harness: " + update);
  }
  for (int i = 1; i <= 3; ++i) sqlite3_bind_int64(stmt, i, input.Take<int64_t>());
  for (int i = 0; i < kind.num_blobs; ++i) {
    const std::string blob = input.TakeField();
    if (blob.empty() && i >= kind.first_nullable_blob) {
      sqlite3_bind_null(stmt, 4 + i);
    } else {
      sqlite3_bind_blob(stmt, 4 + i, blob.data(), static_cast<int>(blob.size()), SQLITE_TRANSIENT);
    }
  }
  const int rc = sqlite3_step(stmt);
  sqlite3_finalize(stmt);
  // A value the schema refuses (NOT NULL) never reaches the library.
  if (rc == SQLITE_DONE) ReadEverything(*fixture.database);
  Exec(fixture.raw,
       std::string("DELETE FROM main.") + kind.table + " WHERE " + kind.key +
           "; INSERT INTO main." + kind.table + " SELECT * FROM template." + kind.table +
           " WHERE " + kind.key);
  return 0;
}
