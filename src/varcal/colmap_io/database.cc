// COLMAP database access through the SQLite C API.
//
// Compatibility rules (see /work/shared/docs/colmap.md):
// - The layout is detected from the columns (PRAGMA table_info), never from user_version, and
//   neither user_version nor the journal mode is ever changed: COLMAP itself rewrites
//   user_version on every open, and sets WAL persistently.
// - New databases get the exact COLMAP 3.8 schema, in its column order, because 3.8 reads
//   cameras, images, matches and two_view_geometries with SELECT * by column position.
// - Every statement names its columns (COLMAP >= 4.2 has 12 columns in two_view_geometries).
// - Rows are stored in canonical order (smaller image id first). The swap/invert rule for a pair
//   asked for as (id1, id2) with id1 > id2 lives in TwoViewGeometry::Inverted() and
//   TwoViewCovariance::Inverted() only.
// - All blobs are little-endian (the only byte order COLMAP runs on), matrices row-major.

#include "varcal/colmap_io/database.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include <Eigen/LU>
#include <sqlite3.h>

namespace varcal {
namespace {

using RowMajorMatrix3d = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
using RowMajorMatrix6d = Eigen::Matrix<double, 6, 6, Eigen::RowMajor>;

// SensorType::CAMERA of COLMAP >= 3.12 (rigs, rig_sensors, frame_data).
constexpr int kSensorTypeCamera = 0;
// FeatureExtractorType::SIFT of COLMAP >= 4.0 (descriptors.type).
constexpr int kDescriptorTypeSift = 0;
// The largest TwoViewConfig value (kCalibratedRig).
constexpr int kMaxTwoViewConfig = 9;

// The exact COLMAP 3.8 schema (3.8 src/base/database.cc, Database::Create*Table). The column order
// matters: 3.8 reads several tables with SELECT * by position.
constexpr const char* kCreateColmap38SchemaSql = R"sql(
CREATE TABLE IF NOT EXISTS cameras
   (camera_id            INTEGER  PRIMARY KEY AUTOINCREMENT  NOT NULL,
    model                INTEGER                             NOT NULL,
    width                INTEGER                             NOT NULL,
    height               INTEGER                             NOT NULL,
    params               BLOB,
    prior_focal_length   INTEGER                             NOT NULL);
CREATE TABLE IF NOT EXISTS images
   (image_id   INTEGER  PRIMARY KEY AUTOINCREMENT  NOT NULL,
    name       TEXT                                NOT NULL UNIQUE,
    camera_id  INTEGER                             NOT NULL,
    prior_qw   REAL,
    prior_qx   REAL,
    prior_qy   REAL,
    prior_qz   REAL,
    prior_tx   REAL,
    prior_ty   REAL,
    prior_tz   REAL,
CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647),
FOREIGN KEY(camera_id) REFERENCES cameras(camera_id));
CREATE UNIQUE INDEX IF NOT EXISTS index_name ON images(name);
CREATE TABLE IF NOT EXISTS keypoints
   (image_id  INTEGER  PRIMARY KEY  NOT NULL,
    rows      INTEGER               NOT NULL,
    cols      INTEGER               NOT NULL,
    data      BLOB,
FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS descriptors
   (image_id  INTEGER  PRIMARY KEY  NOT NULL,
    rows      INTEGER               NOT NULL,
    cols      INTEGER               NOT NULL,
    data      BLOB,
FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS matches
   (pair_id  INTEGER  PRIMARY KEY  NOT NULL,
    rows     INTEGER               NOT NULL,
    cols     INTEGER               NOT NULL,
    data     BLOB);
CREATE TABLE IF NOT EXISTS two_view_geometries
   (pair_id  INTEGER  PRIMARY KEY  NOT NULL,
    rows     INTEGER               NOT NULL,
    cols     INTEGER               NOT NULL,
    data     BLOB,
    config   INTEGER               NOT NULL,
    F        BLOB,
    E        BLOB,
    H        BLOB,
    qvec     BLOB,
    tvec     BLOB);
)sql";

// varcal's own table; created by the first WriteTwoViewCovariance.
constexpr const char* kCreateCovarianceTableSql =
    "CREATE TABLE IF NOT EXISTS varcal_two_view_covariances (pair_id INTEGER PRIMARY KEY NOT NULL, "
    "rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB NOT NULL, num_inliers INTEGER NOT "
    "NULL, chi2 REAL NOT NULL, variance_factor REAL NOT NULL, sigma_px REAL NOT NULL, scaling TEXT "
    "NOT NULL, method TEXT NOT NULL, intrinsics_data BLOB, points_data BLOB);";
constexpr const char* kCovarianceTable = "varcal_two_view_covariances";
constexpr const char* kCreateCameraCovarianceTableSql =
    "CREATE TABLE IF NOT EXISTS varcal_camera_covariances (camera_id INTEGER PRIMARY KEY NOT "
    "NULL, rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB NOT NULL);";
constexpr const char* kCameraCovarianceTable = "varcal_camera_covariances";
constexpr const char* kCreateCornersTableSql =
    "CREATE TABLE IF NOT EXISTS varcal_corners (image_id INTEGER PRIMARY KEY NOT NULL, rows "
    "INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB, FOREIGN KEY(image_id) REFERENCES "
    "images(image_id) ON DELETE CASCADE);";
constexpr const char* kCornersTable = "varcal_corners";

// The tables and the columns that varcal reads or writes; anything else may be present.
struct RequiredTable {
  const char* name;
  std::vector<const char*> columns;
};
const std::vector<RequiredTable>& RequiredColmapTables() {
  static const std::vector<RequiredTable> tables = {
      {"cameras", {"camera_id", "model", "width", "height", "params", "prior_focal_length"}},
      {"images", {"image_id", "name", "camera_id"}},
      {"keypoints", {"image_id", "rows", "cols", "data"}},
      {"descriptors", {"image_id", "rows", "cols", "data"}},
      {"matches", {"pair_id", "rows", "cols", "data"}},
      {"two_view_geometries",
       {"pair_id", "rows", "cols", "data", "config", "F", "E", "H", "qvec", "tvec"}},
  };
  return tables;
}

[[noreturn]] void ThrowSqliteError(sqlite3* db, const std::string& context) {
  const std::string message = "SQLite error (" + context + "): " + sqlite3_errmsg(db);
  // A damaged file is bad input, not a failure of varcal.
  const int code = sqlite3_errcode(db);
  if (code == SQLITE_CORRUPT || code == SQLITE_NOTADB) {
    throw InputError(message + "; the database file is damaged: restore it from a backup");
  }
  throw std::runtime_error(message);
}

// A zero-copy view of a blob column; valid until the statement is stepped, reset or finalised.
struct BlobView {
  const void* data = nullptr;
  size_t num_bytes = 0;
};

// RAII wrapper of a prepared statement: prepared in the constructor, finalised in the destructor.
// Every SQLite failure throws std::runtime_error with sqlite3_errmsg.
class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql) : db_(db), sql_(sql) {
    if (sqlite3_prepare_v2(db_, sql_.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
      ThrowSqliteError(db_, "preparing \"" + sql_ + "\"");
    }
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  // Returns true when a row is available, false when the statement is done.
  bool Step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    ThrowSqliteError(db_, "running \"" + sql_ + "\"");
  }
  // Runs a statement that returns no rows.
  void Run() {
    while (Step()) {
    }
  }

  // Parameter indices are 1-based (as in SQLite); column indices are 0-based.
  void BindInt64(int index, int64_t value) { Check(sqlite3_bind_int64(stmt_, index, value)); }
  void BindDouble(int index, double value) { Check(sqlite3_bind_double(stmt_, index, value)); }
  void BindNull(int index) { Check(sqlite3_bind_null(stmt_, index)); }
  void BindText(int index, const std::string& text) {
    Check(sqlite3_bind_text(
        stmt_, index, text.c_str(), static_cast<int>(text.size()), SQLITE_TRANSIENT));
  }
  // An empty blob is stored as NULL, as COLMAP does for empty matrices.
  void BindBlob(int index, const void* data, size_t num_bytes) {
    if (num_bytes == 0) {
      BindNull(index);
      return;
    }
    Check(sqlite3_bind_blob64(stmt_, index, data, num_bytes, SQLITE_TRANSIENT));
  }

  // Binds a value read from another statement (any type, copied).
  void BindValue(int index, const sqlite3_value* value) {
    Check(sqlite3_bind_value(stmt_, index, value));
  }
  // Makes the statement ready to run again with new bindings.
  void Reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  // The column's value (valid until the statement is stepped, reset or finalised).
  sqlite3_value* ColumnValue(int column) const { return sqlite3_column_value(stmt_, column); }

  bool ColumnIsNull(int column) const { return sqlite3_column_type(stmt_, column) == SQLITE_NULL; }
  int64_t ColumnInt64(int column) const { return sqlite3_column_int64(stmt_, column); }
  double ColumnDouble(int column) const { return sqlite3_column_double(stmt_, column); }
  std::string ColumnText(int column) const {
    const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, column));
    return text == nullptr ? std::string() : std::string(text, sqlite3_column_bytes(stmt_, column));
  }
  // NULL and zero-length blobs both give num_bytes = 0.
  BlobView ColumnBlob(int column) const {
    BlobView blob;
    blob.data = sqlite3_column_blob(stmt_, column);
    blob.num_bytes = static_cast<size_t>(sqlite3_column_bytes(stmt_, column));
    return blob;
  }

 private:
  void Check(int rc) {
    if (rc != SQLITE_OK) ThrowSqliteError(db_, "binding a parameter of \"" + sql_ + "\"");
  }

  sqlite3* db_;
  std::string sql_;
  sqlite3_stmt* stmt_ = nullptr;
};

void Exec(sqlite3* db, const std::string& sql) {
  char* error = nullptr;
  if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error) != SQLITE_OK) {
    const std::string message = error != nullptr ? error : sqlite3_errmsg(db);
    sqlite3_free(error);
    throw std::runtime_error("SQLite error (running \"" + sql + "\"): " + message);
  }
}

bool TableExists(sqlite3* db, const std::string& table) {
  Statement stmt(db, "SELECT name FROM sqlite_master WHERE type = 'table' AND name = ?");
  stmt.BindText(1, table);
  return stmt.Step();
}

std::vector<std::string> TableColumns(sqlite3* db, const std::string& table) {
  // PRAGMA table_info(t) returns (cid, name, type, notnull, dflt_value, pk).
  Statement stmt(db, "SELECT name FROM pragma_table_info(?) ORDER BY cid");
  stmt.BindText(1, table);
  std::vector<std::string> columns;
  while (stmt.Step()) columns.push_back(stmt.ColumnText(0));
  return columns;
}

bool HasColumn(const std::vector<std::string>& columns, const std::string& column) {
  return std::find(columns.begin(), columns.end(), column) != columns.end();
}

// Whether a table has at least one row matching `where` (a constant SQL condition or "1").
bool AnyRow(sqlite3* db, const std::string& table, const std::string& where) {
  Statement stmt(db, "SELECT EXISTS(SELECT 1 FROM " + table + " WHERE " + where + ")");
  stmt.Step();
  return stmt.ColumnInt64(0) != 0;
}

// Write methods must run inside a transaction, so that a command's writes commit or fail as one.
void CheckInTransaction(sqlite3* db, const char* method) {
  if (sqlite3_get_autocommit(db) != 0) {
    throw std::invalid_argument(std::string("Database::") + method +
                                " called outside a transaction (use Database::Transaction)");
  }
}

bool ImageExists(sqlite3* db, image_t image_id) {
  Statement stmt(db, "SELECT EXISTS(SELECT 1 FROM images WHERE image_id = ?)");
  stmt.BindInt64(1, image_id);
  stmt.Step();
  return stmt.ColumnInt64(0) != 0;
}

bool CameraExists(sqlite3* db, camera_t camera_id) {
  Statement stmt(db, "SELECT EXISTS(SELECT 1 FROM cameras WHERE camera_id = ?)");
  stmt.BindInt64(1, camera_id);
  stmt.Step();
  return stmt.ColumnInt64(0) != 0;
}

void CheckImageIdRange(int64_t image_id, const std::string& label) {
  if (image_id < 1 || image_id >= static_cast<int64_t>(kMaxNumImages)) {
    throw InputError(label + ": image_id " + std::to_string(image_id) +
                     " is out of range (COLMAP image ids are 1 .. 2147483646)");
  }
}

// Precondition of every pair method: two distinct, valid image ids.
void CheckImagePair(image_t image_id1, image_t image_id2) {
  THROW_CHECK_NE(image_id1, image_id2);
  THROW_CHECK_GE(image_id1, 1u);
  THROW_CHECK_GE(image_id2, 1u);
  THROW_CHECK_LT(image_id1, kMaxNumImages);
  THROW_CHECK_LT(image_id2, kMaxNumImages);
}

// "matches row pair_id=2147483650 (images 1 and 3)"
std::string PairRowLabel(const std::string& table, pair_t pair_id) {
  const auto [image_id1, image_id2] = PairIdToImagePair(pair_id);
  std::ostringstream label;
  label << table << " row pair_id=" << pair_id << " (images " << image_id1 << " and " << image_id2
        << ")";
  return label.str();
}

// Checks that a blob holds rows x cols elements of element_size bytes, e.g.
// "keypoints row image_id=3: blob has 100 bytes, rows*cols*4 = 96".
void CheckBlobSize(const std::string& label,
                   const BlobView& blob,
                   int64_t rows,
                   int64_t cols,
                   size_t element_size) {
  // (The upper bound keeps rows*cols*element_size from overflowing.)
  constexpr int64_t kMaxDimension = std::numeric_limits<int32_t>::max();
  if (rows < 0 || cols < 0 || rows > kMaxDimension || cols > kMaxDimension) {
    throw InputError(label + ": invalid size rows=" + std::to_string(rows) +
                     ", cols=" + std::to_string(cols));
  }
  const uint64_t expected =
      static_cast<uint64_t>(rows) * static_cast<uint64_t>(cols) * element_size;
  if (blob.num_bytes != expected) {
    throw InputError(label + ": blob has " + std::to_string(blob.num_bytes) + " bytes, rows*cols*" +
                     std::to_string(element_size) + " = " + std::to_string(expected));
  }
}

// "keypoints row image_id=3 (left04.jpg)"; the name is left out when the image does not exist.
std::string KeypointsRowLabel(sqlite3* db, image_t image_id) {
  std::string label = "keypoints row image_id=" + std::to_string(image_id);
  Statement stmt(db, "SELECT name FROM images WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  if (stmt.Step()) label += " (" + stmt.ColumnText(0) + ")";
  return label;
}

// 2: x, y; 4: x, y, scale, orientation; 6: x, y, a11, a12, a21, a22. An empty row may have any
// cols (COLMAP >= 4.0 accepts that too). The label (a query for the image's name) is made only
// for the error: the count is checked on every read of matches.
void CheckKeypointsSize(
    sqlite3* db, image_t image_id, int64_t rows, int64_t cols, size_t num_bytes) {
  const int64_t used_cols = rows > 0 ? cols : 0;
  // With no keypoints any cols will do (COLMAP writes 2 or 0); with some, each needs x and y.
  const bool valid_cols = rows <= 0 || cols == 2 || cols == 4 || cols == 6;
  const bool valid = valid_cols && rows >= 0 && rows <= std::numeric_limits<int32_t>::max() &&
                     static_cast<uint64_t>(rows * used_cols) * sizeof(float) == num_bytes;
  if (valid) return;
  const std::string label = KeypointsRowLabel(db, image_id);
  if (!valid_cols) {
    throw InputError(label + ": cols = " + std::to_string(cols) +
                     ", expected 2, 4 or 6 (float32 x, y[, shape])");
  }
  CheckBlobSize(label, BlobView{nullptr, num_bytes}, rows, used_cols, sizeof(float));
}

// The keypoint count of the image's keypoints row, checked against its blob, or nullopt when the
// image has no row.
std::optional<int64_t> KeypointRows(sqlite3* db, image_t image_id) {
  Statement stmt(db,
                 "SELECT rows, cols, length(CAST(data AS BLOB)) FROM keypoints WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  if (!stmt.Step()) return std::nullopt;
  const int64_t rows = stmt.ColumnInt64(0);
  CheckKeypointsSize(
      db, image_id, rows, stmt.ColumnInt64(1), static_cast<size_t>(stmt.ColumnInt64(2)));
  return rows;
}

// Reads `count` float64 from a fixed-size blob column (F, E, H, qvec, tvec). NULL or zero-length
// means unset (nullopt); any other size than count * 8 bytes is refused.
std::optional<std::vector<double>> ReadDoubleBlob(const std::string& label,
                                                  const char* column,
                                                  const char* layout,
                                                  const BlobView& blob,
                                                  size_t count) {
  if (blob.num_bytes == 0) return std::nullopt;
  if (blob.num_bytes != count * sizeof(double)) {
    throw InputError(label + ": " + column + " blob has " + std::to_string(blob.num_bytes) +
                     " bytes, expected " + std::to_string(count * sizeof(double)) + " (" + layout +
                     ")");
  }
  std::vector<double> values(count);
  std::memcpy(values.data(), blob.data, blob.num_bytes);
  if (!std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); })) {
    throw InputError(label + ": " + column + " holds NaN or infinite values");
  }
  return values;
}

bool AllZero(const std::vector<double>& values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return v == 0.0; });
}

// A 3x3 float64 row-major matrix blob; all zeros (COLMAP 3.x's "not computed") reads as unset.
std::optional<Eigen::Matrix3d> ReadMatrix3dBlob(const std::string& label,
                                                const char* column,
                                                const BlobView& blob) {
  const auto values = ReadDoubleBlob(label, column, "3x3 float64, row-major", blob, 9);
  if (!values || AllZero(*values)) return std::nullopt;
  return Eigen::Matrix3d(Eigen::Map<const RowMajorMatrix3d>(values->data()));
}

void BindMatrix3d(Statement* stmt, int index, const std::optional<Eigen::Matrix3d>& matrix) {
  if (!matrix) {
    stmt->BindNull(index);
    return;
  }
  const RowMajorMatrix3d row_major = *matrix;
  stmt->BindBlob(index, row_major.data(), sizeof(double) * 9);
}

// Parses a uint32 N x 2 row-major matches blob (matches.data, two_view_geometries.data).
std::vector<FeatureMatch> ParseMatchesBlob(const std::string& label,
                                           int64_t rows,
                                           int64_t cols,
                                           const BlobView& blob) {
  if (rows > 0 && cols != 2) {
    throw InputError(label + ": cols = " + std::to_string(cols) + ", expected 2");
  }
  CheckBlobSize(label, blob, rows, rows > 0 ? cols : 0, sizeof(uint32_t));
  std::vector<uint32_t> indices(static_cast<size_t>(rows) * 2);
  if (!indices.empty()) std::memcpy(indices.data(), blob.data, blob.num_bytes);
  std::vector<FeatureMatch> matches(static_cast<size_t>(rows));
  for (size_t i = 0; i < matches.size(); ++i) {
    matches[i].point2D_idx1 = indices[2 * i];
    matches[i].point2D_idx2 = indices[2 * i + 1];
  }
  return matches;
}

void BindMatches(Statement* stmt,
                 int rows_index,
                 int cols_index,
                 int data_index,
                 const std::vector<FeatureMatch>& matches) {
  std::vector<uint32_t> indices;
  indices.reserve(2 * matches.size());
  for (const FeatureMatch& match : matches) {
    indices.push_back(match.point2D_idx1);
    indices.push_back(match.point2D_idx2);
  }
  stmt->BindInt64(rows_index, static_cast<int64_t>(matches.size()));
  stmt->BindInt64(cols_index, 2);
  stmt->BindBlob(data_index, indices.data(), indices.size() * sizeof(uint32_t));
}

std::vector<FeatureMatch> SwapMatchColumns(const std::vector<FeatureMatch>& matches) {
  std::vector<FeatureMatch> swapped(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) {
    swapped[i].point2D_idx1 = matches[i].point2D_idx2;
    swapped[i].point2D_idx2 = matches[i].point2D_idx1;
  }
  return swapped;
}

// Checks the images of a canonical pair (image_id1 < image_id2) and its matches: both images must
// exist, and every feature index must be below the image's keypoint count when the image has a
// keypoints row (an image without one is not checked: its keypoints may be written later).
void CheckMatchedImages(sqlite3* db,
                        const std::string& label,
                        image_t image_id1,
                        image_t image_id2,
                        const std::vector<FeatureMatch>& matches) {
  for (const image_t image_id : {image_id1, image_id2}) {
    if (!ImageExists(db, image_id)) {
      throw InputError(label + ": image " + std::to_string(image_id) + " does not exist");
    }
  }
  if (matches.empty()) return;
  const std::optional<int64_t> num_keypoints1 = KeypointRows(db, image_id1);
  const std::optional<int64_t> num_keypoints2 = KeypointRows(db, image_id2);
  for (size_t i = 0; i < matches.size(); ++i) {
    const bool bad1 = num_keypoints1 && matches[i].point2D_idx1 >= *num_keypoints1;
    const bool bad2 = num_keypoints2 && matches[i].point2D_idx2 >= *num_keypoints2;
    if (bad1 || bad2) {
      const image_t image_id = bad1 ? image_id1 : image_id2;
      const point2D_t index = bad1 ? matches[i].point2D_idx1 : matches[i].point2D_idx2;
      const int64_t count = bad1 ? *num_keypoints1 : *num_keypoints2;
      throw InputError(label + ": match " + std::to_string(i) + " refers to keypoint " +
                       std::to_string(index) + " of image " + std::to_string(image_id) +
                       ", which has " + std::to_string(count) + " keypoints");
    }
  }
}

template <typename Derived>
bool AllFinite(const Eigen::MatrixBase<Derived>& matrix) {
  return matrix.allFinite();
}

void CheckFinite(const TwoViewGeometry& geometry) {
  const bool finite =
      (!geometry.F || AllFinite(*geometry.F)) && (!geometry.E || AllFinite(*geometry.E)) &&
      (!geometry.H || AllFinite(*geometry.H)) &&
      (!geometry.cam2_from_cam1 || (AllFinite(geometry.cam2_from_cam1->rotation.coeffs()) &&
                                    AllFinite(geometry.cam2_from_cam1->translation)));
  if (!finite) {
    throw std::invalid_argument("WriteTwoViewGeometry: F, E, H or the pose is not finite");
  }
}

Camera ReadCameraRow(const Statement& stmt) {
  // Columns: camera_id, model, width, height, params, prior_focal_length.
  Camera camera;
  const int64_t camera_id = stmt.ColumnInt64(0);
  const std::string label = "cameras row camera_id=" + std::to_string(camera_id);
  if (camera_id < 1 || camera_id > std::numeric_limits<camera_t>::max()) {
    throw InputError(label + ": camera ids must be >= 1");
  }
  camera.camera_id = static_cast<camera_t>(camera_id);
  const int64_t model = stmt.ColumnInt64(1);
  camera.model_id =
      model >= std::numeric_limits<int>::min() && model <= std::numeric_limits<int>::max()
          ? CameraModelIdFromInt(static_cast<int>(model))
          : CameraModelId::kInvalid;
  if (camera.model_id == CameraModelId::kInvalid) {
    throw InputError(label + ": unknown model id " + std::to_string(model));
  }
  const int64_t width = stmt.ColumnInt64(2);
  const int64_t height = stmt.ColumnInt64(3);
  constexpr int64_t kMaxSize = std::numeric_limits<int>::max();
  if (width <= 0 || height <= 0 || width > kMaxSize || height > kMaxSize) {
    throw InputError(label + ": width " + std::to_string(width) + " and height " +
                     std::to_string(height) +
                     " must be positive; set them to the images' size in pixels");
  }
  camera.width = static_cast<int>(width);
  camera.height = static_cast<int>(height);
  const int num_params = CameraModelNumParams(camera.model_id);
  const BlobView params = stmt.ColumnBlob(4);
  if (params.num_bytes != num_params * sizeof(double)) {
    throw InputError(label + ": params blob has " + std::to_string(params.num_bytes) +
                     " bytes, model " + CameraModelIdToName(camera.model_id) + " needs " +
                     std::to_string(num_params) +
                     " float64 = " + std::to_string(num_params * sizeof(double)) + " bytes");
  }
  camera.params.resize(num_params);
  std::memcpy(camera.params.data(), params.data, params.num_bytes);
  if (!std::all_of(
          camera.params.begin(), camera.params.end(), [](double v) { return std::isfinite(v); })) {
    throw InputError(label + ": a parameter is NaN or infinite; set the camera's parameters again");
  }
  camera.has_prior_focal_length = stmt.ColumnInt64(5) != 0;
  return camera;
}

// Refuses a camera that COLMAP could not read back.
void CheckCameraToWrite(const Camera& camera) {
  const std::string label = "cameras: cannot write camera_id=" + std::to_string(camera.camera_id);
  if (CameraModelIdFromInt(static_cast<int>(camera.model_id)) == CameraModelId::kInvalid) {
    throw InputError(label + ": unknown model id " +
                     std::to_string(static_cast<int>(camera.model_id)));
  }
  const int num_params = CameraModelNumParams(camera.model_id);
  if (static_cast<int>(camera.params.size()) != num_params) {
    throw InputError(label + ": model " + CameraModelIdToName(camera.model_id) + " needs " +
                     std::to_string(num_params) + " params, got " +
                     std::to_string(camera.params.size()));
  }
  if (camera.width <= 0 || camera.height <= 0) {
    throw InputError(label + ": width and height must be positive");
  }
}

void BindCamera(Statement* stmt, const Camera& camera) {
  // Parameters 1-5: model, width, height, params, prior_focal_length.
  stmt->BindInt64(1, static_cast<int>(camera.model_id));
  stmt->BindInt64(2, camera.width);
  stmt->BindInt64(3, camera.height);
  stmt->BindBlob(4, camera.params.data(), camera.params.size() * sizeof(double));
  stmt->BindInt64(5, camera.has_prior_focal_length ? 1 : 0);
}

// SELECT of images with a flag telling whether the image's camera exists.
constexpr const char* kSelectImagesSql =
    "SELECT images.image_id, images.name, images.camera_id, cameras.camera_id IS NOT NULL "
    "FROM images LEFT JOIN cameras ON images.camera_id = cameras.camera_id";

Image ReadImageRow(const Statement& stmt) {
  const int64_t image_id = stmt.ColumnInt64(0);
  const std::string label = "images row image_id=" + std::to_string(image_id);
  CheckImageIdRange(image_id, label);
  Image image;
  image.image_id = static_cast<image_t>(image_id);
  image.name = stmt.ColumnText(1);
  image.camera_id = static_cast<camera_t>(stmt.ColumnInt64(2));
  if (stmt.ColumnInt64(3) == 0) {
    throw InputError(label + ": camera " + std::to_string(stmt.ColumnInt64(2)) +
                     " does not exist in table cameras");
  }
  return image;
}

// COLMAP >= 3.12 (rigs, frames, frame_data with rows): every image needs a frame, or 4.x's
// DatabaseCache::Load fails THROW_CHECK(image.HasFrameId()). Adds one frame holding the image,
// of the rig whose sensor the camera is; creates a one-camera rig when the camera has none (a
// single-sensor rig has only its reference sensor, which lives in rigs, so no rig_sensors row).
void AddFrameForImage(sqlite3* db, image_t image_id, camera_t camera_id) {
  int64_t rig_id = -1;
  {
    Statement stmt(db,
                   "SELECT rig_id FROM rigs WHERE ref_sensor_id = ?1 AND ref_sensor_type = ?2 "
                   "UNION ALL "
                   "SELECT rig_id FROM rig_sensors WHERE sensor_id = ?1 AND sensor_type = ?2");
    stmt.BindInt64(1, camera_id);
    stmt.BindInt64(2, kSensorTypeCamera);
    if (stmt.Step()) rig_id = stmt.ColumnInt64(0);
  }
  if (rig_id < 0) {
    Statement stmt(db, "INSERT INTO rigs(ref_sensor_id, ref_sensor_type) VALUES(?, ?)");
    stmt.BindInt64(1, camera_id);
    stmt.BindInt64(2, kSensorTypeCamera);
    stmt.Run();
    rig_id = sqlite3_last_insert_rowid(db);
  }
  Statement insert_frame(db, "INSERT INTO frames(rig_id) VALUES(?)");
  insert_frame.BindInt64(1, rig_id);
  insert_frame.Run();
  const int64_t frame_id = sqlite3_last_insert_rowid(db);
  Statement insert_data(
      db, "INSERT INTO frame_data(frame_id, data_id, sensor_id, sensor_type) VALUES(?, ?, ?, ?)");
  insert_data.BindInt64(1, frame_id);
  insert_data.BindInt64(2, image_id);
  insert_data.BindInt64(3, camera_id);
  insert_data.BindInt64(4, kSensorTypeCamera);
  insert_data.Run();
}

// Ends a read transaction on scope exit (used by Backup).
class ReadTransactionGuard {
 public:
  explicit ReadTransactionGuard(sqlite3* db) : db_(db) {
    Exec(db_, "BEGIN");
    // A deferred transaction takes its read lock (or WAL read mark) at the first read.
    Statement stmt(db_, "SELECT COUNT(*) FROM sqlite_master");
    stmt.Step();
  }
  ~ReadTransactionGuard() { sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr); }
  ReadTransactionGuard(const ReadTransactionGuard&) = delete;
  ReadTransactionGuard& operator=(const ReadTransactionGuard&) = delete;

 private:
  sqlite3* db_;
};

std::string CurrentTimestamp() {
  const std::time_t now = std::time(nullptr);
  std::tm local_time{};
  localtime_r(&now, &local_time);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y%m%d-%H%M%S", &local_time);
  return buffer;
}

// Refuses a damaged file before anything is written to it: SQLite's quick_check (the b-trees,
// their pages and records, not the indexes against the tables) reads the whole file once.
void CheckIntegrity(sqlite3* db, const std::string& path) {
  std::string problem;
  try {
    Statement stmt(db, "PRAGMA quick_check(1)");
    if (stmt.Step() && stmt.ColumnText(0) != "ok") problem = stmt.ColumnText(0);
  } catch (const std::runtime_error& error) {
    problem = error.what();
  }
  if (!problem.empty()) {
    // quick_check's report may span lines ("*** in database main ***\nPage 9: ...").
    const std::string prefix = "*** in database main ***\n";
    if (problem.rfind(prefix, 0) == 0) problem.erase(0, prefix.size());
    std::replace(problem.begin(), problem.end(), '\n', ' ');
    throw InputError(path + " is damaged (SQLite's quick_check: " + problem +
                     "); restore it from a backup, or recover its rows with `sqlite3 " + path +
                     " .recover | sqlite3 recovered.db`");
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Swap/invert rule
// ---------------------------------------------------------------------------------------------

TwoViewGeometry TwoViewGeometry::Inverted() const {
  TwoViewGeometry inverted;
  inverted.config = config;
  inverted.inlier_matches = SwapMatchColumns(inlier_matches);
  // x2^T F x1 = 0  <=>  x1^T F^T x2 = 0 (same for E).
  if (F) inverted.F = F->transpose();
  if (E) inverted.E = E->transpose();
  // x2 ~ H x1  <=>  x1 ~ H^-1 x2. A singular H has no inverse: it becomes unset rather than a
  // matrix of inf/NaN (COLMAP 3.8's H.inverse() of a zero H).
  if (H) {
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(*H);
    if (lu.isInvertible()) inverted.H = lu.inverse();
  }
  if (cam2_from_cam1) inverted.cam2_from_cam1 = cam2_from_cam1->Inverse();
  return inverted;
}

TwoViewCovariance TwoViewCovariance::Inverted(const Rigid3d& cam2_from_cam1) const {
  // With the true pose Exp([dtheta]x) R, t + dt, the inverse pose is
  //   R'_true = R^T Exp(-[dtheta]x) = Exp(-[R^T dtheta]x) R^T         => dtheta' = -R^T dtheta
  //   t'_true = -R^T Exp(-[dtheta]x) (t + dt)
  //          ~= -R^T t - R^T dt + R^T [dtheta]x t = t' - R^T [t]x dtheta - R^T dt.
  // dt' stays orthogonal to t' = -R^T t, and |t'| = |t| = 1. So C' = J C J^T with
  //   J = [[-R^T, 0], [-R^T [t]x, -R^T]].
  const Eigen::Matrix3d rotation_transposed =
      cam2_from_cam1.rotation.toRotationMatrix().transpose();
  Matrix6d jacobian = Matrix6d::Zero();
  jacobian.topLeftCorner<3, 3>() = -rotation_transposed;
  jacobian.bottomLeftCorner<3, 3>() =
      -rotation_transposed * CrossProductMatrix(cam2_from_cam1.translation);
  jacobian.bottomRightCorner<3, 3>() = -rotation_transposed;
  TwoViewCovariance inverted = *this;
  const auto transform = [&](const Matrix6d& matrix) -> Matrix6d {
    const Matrix6d transformed = jacobian * matrix * jacobian.transpose();
    return 0.5 * (transformed + transformed.transpose());
  };
  inverted.covariance = transform(covariance);
  inverted.covariance_intrinsics = transform(covariance_intrinsics);
  for (TwoViewPoint& point : inverted.points) {
    std::swap(point.point1_px, point.point2_px);
    std::swap(point.covariance1_px, point.covariance2_px);
  }
  return inverted;
}

// ---------------------------------------------------------------------------------------------
// Opening
// ---------------------------------------------------------------------------------------------

Database::Database(const std::string& path, OpenMode mode) : path_(path) {
  namespace fs = std::filesystem;
  std::error_code error;
  const bool exists = fs::exists(path, error);
  if (!exists && mode != OpenMode::kCreate) {
    throw InputError("database not found: " + path + " (check --database_path)");
  }
  if (exists && !fs::is_regular_file(path, error)) {
    throw InputError(path + " is not an SQLite database (not a regular file)");
  }

  int flags = mode == OpenMode::kReadOnly ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE;
  if (!exists) flags |= SQLITE_OPEN_CREATE;
  if (sqlite3_open_v2(path.c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    const std::string message = db_ != nullptr ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw InputError("cannot open database " + path + ": " + message + " (check --database_path)");
  }

  // The constructor throws past here for bad files; close the connection (and remove a file that
  // this constructor created) before rethrowing, since the destructor will not run.
  try {
    // COLMAP sets no busy timeout, so a COLMAP that briefly holds the lock must not fail us.
    sqlite3_busy_timeout(db_, 10000);

    // The first read of the header tells whether this is an SQLite file at all.
    const int rc =
        sqlite3_exec(db_, "SELECT COUNT(*) FROM sqlite_master", nullptr, nullptr, nullptr);
    if (rc == SQLITE_NOTADB || rc == SQLITE_CORRUPT) {
      throw InputError(path + " is not an SQLite database (" + sqlite3_errmsg(db_) + ")");
    }
    // E.g. "unsupported file format" for a damaged header, or a lock another program holds.
    if (rc != SQLITE_OK) throw InputError("cannot read " + path + ": " + sqlite3_errmsg(db_));
    if (exists && mode != OpenMode::kReadOnly) CheckIntegrity(db_, path);

    Exec(db_, "PRAGMA foreign_keys = ON");

    if (!exists) {
      // A new file: the exact COLMAP 3.8 schema. user_version stays 0 and the journal mode at
      // SQLite's default; COLMAP sets both when it opens the file.
      Exec(db_, "BEGIN IMMEDIATE");
      Exec(db_, kCreateColmap38SchemaSql);
      Exec(db_, "COMMIT");
    }

    for (const RequiredTable& table : RequiredColmapTables()) {
      if (!TableExists(db_, table.name)) {
        throw InputError(path + " has no table '" + table.name + "': not a COLMAP database");
      }
      const std::vector<std::string> columns = TableColumns(db_, table.name);
      for (const char* column : table.columns) {
        if (!HasColumn(columns, column)) {
          // COLMAP < 3.7 lacks the geometry columns, which COLMAP adds on open.
          const bool upgradable =
              std::string(table.name) == "two_view_geometries" && std::string(column) != "config";
          throw InputError(path + ": table '" + table.name + "' has no column '" + column + "'" +
                           (upgradable ? " (a database of COLMAP < 3.7? opening it once with "
                                         "COLMAP 3.8, e.g. `colmap mapper`, upgrades it)"
                                       : ": not a COLMAP database"));
        }
      }
    }
    // varcal's own tables, when present.
    const std::vector<RequiredTable> varcal_tables = {
        {kCovarianceTable,
         {"pair_id",
          "rows",
          "cols",
          "data",
          "num_inliers",
          "chi2",
          "variance_factor",
          "sigma_px",
          "scaling",
          "method"}},
        {kCameraCovarianceTable, {"camera_id", "rows", "cols", "data"}},
        {kCornersTable, {"image_id", "rows", "cols", "data"}}};
    for (const RequiredTable& table : varcal_tables) {
      if (!TableExists(db_, table.name)) continue;
      const std::vector<std::string> columns = TableColumns(db_, table.name);
      for (const char* column : table.columns) {
        if (!HasColumn(columns, column)) {
          throw InputError(path + ": table '" + table.name + "' has no column '" + column +
                           "' (written by another program?)");
        }
      }
    }

    // Layout by structure (colmap.md section 1.2).
    layout_.images_have_priors = HasColumn(TableColumns(db_, "images"), "prior_qw");
    layout_.has_pose_priors = TableExists(db_, "pose_priors");
    layout_.pose_priors_have_gravity = layout_.has_pose_priors &&
                                       HasColumn(TableColumns(db_, "pose_priors"), "gravity") &&
                                       HasColumn(TableColumns(db_, "pose_priors"), "corr_data_id");
    layout_.has_rigs = TableExists(db_, "rigs") && TableExists(db_, "rig_sensors") &&
                       TableExists(db_, "frames") && TableExists(db_, "frame_data");
    layout_.descriptors_have_type = HasColumn(TableColumns(db_, "descriptors"), "type");
    layout_.two_view_have_cameras = HasColumn(TableColumns(db_, "two_view_geometries"), "camera1");
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    if (!exists) fs::remove(path, error);
    throw;
  }
}

Database::~Database() {
  // Every Statement is finalised when it goes out of scope, so close cannot fail with BUSY.
  if (db_ != nullptr) sqlite3_close(db_);
}

// ---------------------------------------------------------------------------------------------
// Transactions, backup
// ---------------------------------------------------------------------------------------------

Database::Transaction::Transaction(Database* database) : database_(database) {
  THROW_CHECK(database_ != nullptr);
  // IMMEDIATE takes the write lock now (waiting up to the busy timeout), so that the writes of the
  // transaction cannot fail half-way because another connection started writing.
  Exec(database_->db_, "BEGIN IMMEDIATE");
}

Database::Transaction::~Transaction() {
  if (!done_) sqlite3_exec(database_->db_, "ROLLBACK", nullptr, nullptr, nullptr);
}

void Database::Transaction::Commit() {
  THROW_CHECK(!done_);
  Exec(database_->db_, "COMMIT");
  done_ = true;
}

bool Database::HoldsResults() const {
  return AnyRow(db_, "keypoints", "rows > 0") || AnyRow(db_, "matches", "rows > 0") ||
         AnyRow(db_, "two_view_geometries", "rows > 0");
}

int64_t Database::NumKeypointRows() const {
  Statement stmt(db_, "SELECT COUNT(*) FROM keypoints WHERE rows > 0");
  stmt.Step();
  return stmt.ColumnInt64(0);
}

int64_t Database::NumMatchRows() const {
  Statement stmt(db_, "SELECT COUNT(*) FROM matches WHERE rows > 0");
  stmt.Step();
  return stmt.ColumnInt64(0);
}

std::string Database::Backup() const {
  if (sqlite3_get_autocommit(db_) == 0) {
    throw std::invalid_argument("Database::Backup called inside a transaction");
  }
  // In WAL mode, committed data may still be in the -wal file: move it into the main file.
  std::string journal_mode;
  {
    Statement stmt(db_, "PRAGMA journal_mode");
    if (stmt.Step()) journal_mode = stmt.ColumnText(0);
  }
  if (journal_mode == "wal") {
    Statement stmt(db_, "PRAGMA wal_checkpoint(FULL)");
    // Returns (busy, WAL frames, frames checkpointed).
    if (stmt.Step() && stmt.ColumnInt64(0) != 0) {
      throw std::runtime_error("cannot back up " + path_ +
                               ": another connection keeps the WAL busy; try again");
    }
  }

  // A read transaction keeps other connections from changing the main file during the copy:
  // writers wait (rollback journal) or only append to the WAL, which is not checkpointed into
  // the file while a reader needs its content.
  const ReadTransactionGuard read_guard(db_);

  namespace fs = std::filesystem;
  const std::string base = path_ + ".varcal-backup-" + CurrentTimestamp();
  std::string backup_path = base;
  for (int suffix = 1; fs::exists(backup_path); ++suffix) {
    backup_path = base + "-" + std::to_string(suffix);
  }
  std::error_code error;
  if (!fs::copy_file(path_, backup_path, fs::copy_options::none, error)) {
    throw std::runtime_error("cannot copy " + path_ + " to " + backup_path + ": " +
                             error.message());
  }
  return backup_path;
}

// ---------------------------------------------------------------------------------------------
// Cameras
// ---------------------------------------------------------------------------------------------

std::vector<Camera> Database::ReadAllCameras() const {
  Statement stmt(db_,
                 "SELECT camera_id, model, width, height, params, prior_focal_length FROM cameras "
                 "ORDER BY camera_id");
  std::vector<Camera> cameras;
  while (stmt.Step()) cameras.push_back(ReadCameraRow(stmt));
  return cameras;
}

std::optional<Camera> Database::ReadCamera(camera_t camera_id) const {
  Statement stmt(db_,
                 "SELECT camera_id, model, width, height, params, prior_focal_length FROM cameras "
                 "WHERE camera_id = ?");
  stmt.BindInt64(1, camera_id);
  if (!stmt.Step()) return std::nullopt;
  return ReadCameraRow(stmt);
}

camera_t Database::WriteCamera(const Camera& camera) {
  CheckInTransaction(db_, "WriteCamera");
  CheckCameraToWrite(camera);
  if (camera.camera_id != 0 && CameraExists(db_, camera.camera_id)) {
    throw InputError("cameras: cannot write camera_id=" + std::to_string(camera.camera_id) +
                     ": it already exists (use UpdateCamera)");
  }
  Statement stmt(db_,
                 "INSERT INTO cameras(model, width, height, params, prior_focal_length, camera_id) "
                 "VALUES(?, ?, ?, ?, ?, ?)");
  BindCamera(&stmt, camera);
  if (camera.camera_id == 0) {
    stmt.BindNull(6);  // AUTOINCREMENT picks the id.
  } else {
    stmt.BindInt64(6, camera.camera_id);
  }
  stmt.Run();
  return camera.camera_id != 0 ? camera.camera_id
                               : static_cast<camera_t>(sqlite3_last_insert_rowid(db_));
}

void Database::UpdateCamera(const Camera& camera) {
  CheckInTransaction(db_, "UpdateCamera");
  CheckCameraToWrite(camera);
  Statement stmt(db_,
                 "UPDATE cameras SET model = ?, width = ?, height = ?, params = ?, "
                 "prior_focal_length = ? WHERE camera_id = ?");
  BindCamera(&stmt, camera);
  stmt.BindInt64(6, camera.camera_id);
  stmt.Run();
  if (sqlite3_changes(db_) == 0) {
    throw InputError("cameras: cannot update camera_id=" + std::to_string(camera.camera_id) +
                     ": no such row");
  }
}

// ---------------------------------------------------------------------------------------------
// Images
// ---------------------------------------------------------------------------------------------

std::vector<Image> Database::ReadAllImages() const {
  Statement stmt(db_, std::string(kSelectImagesSql) + " ORDER BY images.image_id");
  std::vector<Image> images;
  while (stmt.Step()) images.push_back(ReadImageRow(stmt));
  return images;
}

std::optional<Image> Database::ReadImage(image_t image_id) const {
  Statement stmt(db_, std::string(kSelectImagesSql) + " WHERE images.image_id = ?");
  stmt.BindInt64(1, image_id);
  if (!stmt.Step()) return std::nullopt;
  return ReadImageRow(stmt);
}

std::optional<Image> Database::ReadImageWithName(const std::string& name) const {
  Statement stmt(db_, std::string(kSelectImagesSql) + " WHERE images.name = ?");
  stmt.BindText(1, name);
  if (!stmt.Step()) return std::nullopt;
  return ReadImageRow(stmt);
}

image_t Database::WriteImage(const Image& image) {
  CheckInTransaction(db_, "WriteImage");
  const std::string label = "images: cannot write image '" + image.name + "'";
  if (image.name.empty()) throw InputError("images: cannot write an image with an empty name");
  if (image.image_id != 0) CheckImageIdRange(image.image_id, label);
  if (!CameraExists(db_, image.camera_id)) {
    throw InputError(label + ": camera " + std::to_string(image.camera_id) +
                     " does not exist in table cameras (write the camera first)");
  }
  {
    Statement stmt(db_, "SELECT image_id FROM images WHERE name = ? OR image_id = ?");
    stmt.BindText(1, image.name);
    stmt.BindInt64(2, image.image_id != 0 ? static_cast<int64_t>(image.image_id) : -1);
    if (stmt.Step()) {
      throw InputError(label + ": the name or image_id is already used by image_id=" +
                       std::to_string(stmt.ColumnInt64(0)));
    }
  }

  // 3.8/3.9 layouts have the prior_* columns (NULL = no prior); >= 3.10 layouts do not.
  const std::string sql =
      layout_.images_have_priors
          ? "INSERT INTO images(image_id, name, camera_id, prior_qw, prior_qx, prior_qy, "
            "prior_qz, prior_tx, prior_ty, prior_tz) "
            "VALUES(?, ?, ?, NULL, NULL, NULL, NULL, NULL, NULL, NULL)"
          : "INSERT INTO images(image_id, name, camera_id) VALUES(?, ?, ?)";
  Statement stmt(db_, sql);
  if (image.image_id == 0) {
    stmt.BindNull(1);
  } else {
    stmt.BindInt64(1, image.image_id);
  }
  stmt.BindText(2, image.name);
  stmt.BindInt64(3, image.camera_id);
  stmt.Run();
  const image_t image_id =
      image.image_id != 0 ? image.image_id : static_cast<image_t>(sqlite3_last_insert_rowid(db_));

  if (layout_.has_rigs && AnyRow(db_, "frames", "1")) {
    AddFrameForImage(db_, image_id, image.camera_id);
  }
  return image_id;
}

std::optional<Eigen::Quaterniond> Database::ReadImagePriorRotation(image_t image_id) const {
  if (!layout_.images_have_priors) return std::nullopt;
  Statement stmt(db_,
                 "SELECT prior_qw, prior_qx, prior_qy, prior_qz FROM images WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  if (!stmt.Step()) return std::nullopt;
  for (int k = 0; k < 4; ++k) {
    if (stmt.ColumnIsNull(k)) return std::nullopt;
  }
  return Eigen::Quaterniond(
      stmt.ColumnDouble(0), stmt.ColumnDouble(1), stmt.ColumnDouble(2), stmt.ColumnDouble(3));
}

void Database::WriteImagePriorRotation(image_t image_id, const Eigen::Quaterniond& cam_from_world) {
  CheckInTransaction(db_, "WriteImagePriorRotation");
  if (!layout_.images_have_priors) {
    throw InputError(path_ +
                     ": table images has no prior_qw..prior_qz (a COLMAP >= 3.10 "
                     "database); write a gravity prior instead");
  }
  const Eigen::Quaterniond q = cam_from_world.normalized();
  Statement stmt(db_,
                 "UPDATE images SET prior_qw = ?, prior_qx = ?, prior_qy = ?, prior_qz = ? "
                 "WHERE image_id = ?");
  stmt.BindDouble(1, q.w());
  stmt.BindDouble(2, q.x());
  stmt.BindDouble(3, q.y());
  stmt.BindDouble(4, q.z());
  stmt.BindInt64(5, image_id);
  stmt.Run();
  if (sqlite3_changes(db_) == 0) {
    throw InputError("images: cannot write the prior rotation of image_id=" +
                     std::to_string(image_id) + ": no such row");
  }
}

std::optional<Eigen::Vector3d> Database::ReadGravityPrior(image_t image_id) const {
  if (!layout_.pose_priors_have_gravity) return std::nullopt;
  Statement stmt(db_,
                 "SELECT gravity FROM pose_priors WHERE corr_data_id = ? AND corr_sensor_type = 0");
  stmt.BindInt64(1, image_id);
  if (!stmt.Step()) return std::nullopt;
  const BlobView blob = stmt.ColumnBlob(0);
  if (blob.num_bytes == 0) return std::nullopt;
  const std::string label = "pose_priors row corr_data_id=" + std::to_string(image_id);
  CheckBlobSize(label, blob, 1, 3, sizeof(double));
  Eigen::Vector3d gravity;
  std::memcpy(gravity.data(), blob.data, blob.num_bytes);
  return gravity;
}

void Database::WriteGravityPrior(image_t image_id, const Eigen::Vector3d& gravity_in_cam) {
  CheckInTransaction(db_, "WriteGravityPrior");
  if (!layout_.pose_priors_have_gravity) {
    throw InputError(path_ + ": no pose_priors.gravity (a COLMAP < 4.0 database)");
  }
  const std::optional<Image> image = ReadImage(image_id);
  if (!image) {
    throw InputError("pose_priors: cannot write the gravity of image_id=" +
                     std::to_string(image_id) + ": no such image");
  }
  {
    Statement update(db_,
                     "UPDATE pose_priors SET gravity = ? WHERE corr_data_id = ? AND "
                     "corr_sensor_type = 0");
    update.BindBlob(1, gravity_in_cam.data(), 3 * sizeof(double));
    update.BindInt64(2, image_id);
    update.Run();
    if (sqlite3_changes(db_) > 0) return;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Eigen::Vector3d position = Eigen::Vector3d::Constant(nan);
  const Eigen::Matrix3d position_covariance = Eigen::Matrix3d::Constant(nan);
  Statement insert(db_,
                   "INSERT INTO pose_priors(corr_data_id, corr_sensor_id, corr_sensor_type, "
                   "position, position_covariance, gravity, coordinate_system) "
                   "VALUES(?, ?, 0, ?, ?, ?, -1)");
  insert.BindInt64(1, image_id);
  insert.BindInt64(2, image->camera_id);
  insert.BindBlob(3, position.data(), 3 * sizeof(double));
  insert.BindBlob(4, position_covariance.data(), 9 * sizeof(double));
  insert.BindBlob(5, gravity_in_cam.data(), 3 * sizeof(double));
  insert.Run();
}

// ---------------------------------------------------------------------------------------------
// Keypoints, descriptors
// ---------------------------------------------------------------------------------------------

std::vector<Eigen::Vector2d> Database::ReadKeypoints(image_t image_id) const {
  Statement stmt(db_, "SELECT rows, cols, data FROM keypoints WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  if (!stmt.Step()) return {};
  const int64_t rows = stmt.ColumnInt64(0);
  const int64_t cols = stmt.ColumnInt64(1);
  const BlobView blob = stmt.ColumnBlob(2);
  CheckKeypointsSize(db_, image_id, rows, cols, blob.num_bytes);
  std::vector<float> values(static_cast<size_t>(rows * (rows > 0 ? cols : 0)));
  if (!values.empty()) std::memcpy(values.data(), blob.data, blob.num_bytes);
  std::vector<Eigen::Vector2d> keypoints(static_cast<size_t>(rows));
  size_t num_not_finite = 0;
  for (size_t i = 0; i < keypoints.size(); ++i) {
    keypoints[i] = Eigen::Vector2d(values[i * cols], values[i * cols + 1]);
    num_not_finite += !keypoints[i].allFinite();
  }
  // A position that is NaN or infinite is damage, not a keypoint: refused, since leaving it out
  // would shift the index of every later keypoint that the matches refer to.
  if (num_not_finite > 0) {
    throw InputError(KeypointsRowLabel(db_, image_id) + ": " + std::to_string(num_not_finite) +
                     " of " + std::to_string(rows) +
                     " keypoints are NaN or infinite; extract this image's features again");
  }
  return keypoints;
}

int Database::NumKeypoints(image_t image_id) const {
  return static_cast<int>(KeypointRows(db_, image_id).value_or(0));
}

void Database::WriteKeypoints(image_t image_id, const std::vector<Eigen::Vector2d>& keypoints) {
  CheckInTransaction(db_, "WriteKeypoints");
  if (!ImageExists(db_, image_id)) {
    throw InputError("keypoints: cannot write keypoints of image " + std::to_string(image_id) +
                     ": the image does not exist");
  }
  std::vector<float> values;
  values.reserve(2 * keypoints.size());
  for (const Eigen::Vector2d& keypoint : keypoints) {
    values.push_back(static_cast<float>(keypoint.x()));
    values.push_back(static_cast<float>(keypoint.y()));
  }
  // cols = 2 also for N = 0: COLMAP 3.8 aborts on any other cols, even for an empty row.
  Statement stmt(db_,
                 "INSERT OR REPLACE INTO keypoints(image_id, rows, cols, data) VALUES(?, ?, 2, ?)");
  stmt.BindInt64(1, image_id);
  stmt.BindInt64(2, static_cast<int64_t>(keypoints.size()));
  stmt.BindBlob(3, values.data(), values.size() * sizeof(float));
  stmt.Run();
}

Database::Descriptors Database::ReadDescriptors(image_t image_id) const {
  Statement stmt(db_, "SELECT rows, cols, data FROM descriptors WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  if (!stmt.Step()) return Descriptors();
  const int64_t rows = stmt.ColumnInt64(0);
  const int64_t cols = stmt.ColumnInt64(1);
  const BlobView blob = stmt.ColumnBlob(2);
  CheckBlobSize("descriptors row image_id=" + std::to_string(image_id), blob, rows, cols, 1);
  Descriptors descriptors(rows, cols);
  if (blob.num_bytes > 0) std::memcpy(descriptors.data(), blob.data, blob.num_bytes);
  return descriptors;
}

void Database::WriteDescriptors(image_t image_id, const Descriptors& descriptors) {
  CheckInTransaction(db_, "WriteDescriptors");
  if (!ImageExists(db_, image_id)) {
    throw InputError("descriptors: cannot write descriptors of image " + std::to_string(image_id) +
                     ": the image does not exist");
  }
  // COLMAP >= 4.0 has descriptors.type (NOT NULL); varcal writes SIFT-like uint8 descriptors.
  const std::string sql =
      layout_.descriptors_have_type
          ? "INSERT OR REPLACE INTO descriptors(image_id, rows, cols, data, type) "
            "VALUES(?, ?, ?, ?, " +
                std::to_string(kDescriptorTypeSift) + ")"
          : "INSERT OR REPLACE INTO descriptors(image_id, rows, cols, data) VALUES(?, ?, ?, ?)";
  Statement stmt(db_, sql);
  stmt.BindInt64(1, image_id);
  stmt.BindInt64(2, descriptors.rows());
  stmt.BindInt64(3, descriptors.cols());
  stmt.BindBlob(4, descriptors.data(), static_cast<size_t>(descriptors.size()));
  stmt.Run();
}

// ---------------------------------------------------------------------------------------------
// Matches
// ---------------------------------------------------------------------------------------------

std::vector<FeatureMatch> Database::ReadMatches(image_t image_id1, image_t image_id2) const {
  CheckImagePair(image_id1, image_id2);
  const pair_t pair_id = ImagePairToPairId(image_id1, image_id2);
  Statement stmt(db_, "SELECT rows, cols, data FROM matches WHERE pair_id = ?");
  stmt.BindInt64(1, static_cast<int64_t>(pair_id));
  if (!stmt.Step()) return {};
  const std::string label = PairRowLabel("matches", pair_id);
  const std::vector<FeatureMatch> matches =
      ParseMatchesBlob(label, stmt.ColumnInt64(0), stmt.ColumnInt64(1), stmt.ColumnBlob(2));
  const auto [canonical_id1, canonical_id2] = PairIdToImagePair(pair_id);
  CheckMatchedImages(db_, label, canonical_id1, canonical_id2, matches);
  return ShouldSwapImagePair(image_id1, image_id2) ? SwapMatchColumns(matches) : matches;
}

std::vector<std::pair<image_t, image_t>> Database::ReadMatchedImagePairs() const {
  Statement stmt(db_, "SELECT pair_id, rows FROM matches WHERE rows != 0 ORDER BY pair_id");
  std::vector<std::pair<image_t, image_t>> pairs;
  while (stmt.Step()) {
    const pair_t pair_id = stmt.ColumnInt64(0);
    if (stmt.ColumnInt64(1) < 0) {
      throw InputError(PairRowLabel("matches", pair_id) +
                       ": rows = " + std::to_string(stmt.ColumnInt64(1)) +
                       " is negative; match this pair again or delete the row");
    }
    pairs.push_back(PairIdToImagePair(pair_id));
  }
  return pairs;
}

int Database::NumMatches(image_t image_id1, image_t image_id2) const {
  CheckImagePair(image_id1, image_id2);
  Statement stmt(db_, "SELECT rows FROM matches WHERE pair_id = ?");
  stmt.BindInt64(1, static_cast<int64_t>(ImagePairToPairId(image_id1, image_id2)));
  return stmt.Step() ? static_cast<int>(stmt.ColumnInt64(0)) : 0;
}

void Database::WriteMatches(image_t image_id1,
                            image_t image_id2,
                            const std::vector<FeatureMatch>& matches) {
  CheckInTransaction(db_, "WriteMatches");
  CheckImagePair(image_id1, image_id2);
  const pair_t pair_id = ImagePairToPairId(image_id1, image_id2);
  const std::vector<FeatureMatch> canonical =
      ShouldSwapImagePair(image_id1, image_id2) ? SwapMatchColumns(matches) : matches;
  const auto [canonical_id1, canonical_id2] = PairIdToImagePair(pair_id);
  CheckMatchedImages(db_,
                     "matches: cannot write pair_id=" + std::to_string(pair_id),
                     canonical_id1,
                     canonical_id2,
                     canonical);
  Statement stmt(db_,
                 "INSERT OR REPLACE INTO matches(pair_id, rows, cols, data) VALUES(?, ?, ?, ?)");
  stmt.BindInt64(1, static_cast<int64_t>(pair_id));
  BindMatches(&stmt, 2, 3, 4, canonical);
  stmt.Run();
}

void Database::DeleteMatches(image_t image_id1, image_t image_id2) {
  CheckInTransaction(db_, "DeleteMatches");
  CheckImagePair(image_id1, image_id2);
  Statement stmt(db_, "DELETE FROM matches WHERE pair_id = ?");
  stmt.BindInt64(1, static_cast<int64_t>(ImagePairToPairId(image_id1, image_id2)));
  stmt.Run();
}

// ---------------------------------------------------------------------------------------------
// Two-view geometries
// ---------------------------------------------------------------------------------------------

std::optional<TwoViewGeometry> Database::ReadTwoViewGeometry(image_t image_id1,
                                                             image_t image_id2) const {
  CheckImagePair(image_id1, image_id2);
  const pair_t pair_id = ImagePairToPairId(image_id1, image_id2);
  Statement stmt(db_,
                 "SELECT rows, cols, data, config, F, E, H, qvec, tvec FROM two_view_geometries "
                 "WHERE pair_id = ?");
  stmt.BindInt64(1, static_cast<int64_t>(pair_id));
  if (!stmt.Step()) return std::nullopt;
  const std::string label = PairRowLabel("two_view_geometries", pair_id);

  TwoViewGeometry geometry;  // canonical order
  geometry.inlier_matches =
      ParseMatchesBlob(label, stmt.ColumnInt64(0), stmt.ColumnInt64(1), stmt.ColumnBlob(2));
  const int64_t config = stmt.ColumnInt64(3);
  if (config < 0 || config > kMaxTwoViewConfig) {
    throw InputError(label + ": unknown config " + std::to_string(config));
  }
  geometry.config = static_cast<TwoViewConfig>(config);
  geometry.F = ReadMatrix3dBlob(label, "F", stmt.ColumnBlob(4));
  geometry.E = ReadMatrix3dBlob(label, "E", stmt.ColumnBlob(5));
  geometry.H = ReadMatrix3dBlob(label, "H", stmt.ColumnBlob(6));

  // The pose is unset when qvec is NULL or all zeros (COLMAP 3.x without compute_relative_pose),
  // or when it is the identity with tvec = 0 (the other sentinel that COLMAP 4 migrates to NULL).
  const auto qvec = ReadDoubleBlob(label, "qvec", "4 float64 w, x, y, z", stmt.ColumnBlob(7), 4);
  const auto tvec = ReadDoubleBlob(label, "tvec", "3 float64", stmt.ColumnBlob(8), 3);
  if (qvec && !AllZero(*qvec)) {
    if (!tvec) throw InputError(label + ": qvec is set but tvec is NULL");
    const Eigen::Quaterniond rotation((*qvec)[0], (*qvec)[1], (*qvec)[2], (*qvec)[3]);
    const Eigen::Vector3d translation((*tvec)[0], (*tvec)[1], (*tvec)[2]);
    const bool identity_sentinel =
        rotation.coeffs() == Eigen::Quaterniond::Identity().coeffs() && translation.isZero(0);
    if (!identity_sentinel) geometry.cam2_from_cam1 = Rigid3d(rotation, translation);
  }

  const auto [canonical_id1, canonical_id2] = PairIdToImagePair(pair_id);
  CheckMatchedImages(db_, label, canonical_id1, canonical_id2, geometry.inlier_matches);
  return ShouldSwapImagePair(image_id1, image_id2) ? geometry.Inverted() : geometry;
}

std::vector<std::pair<image_t, image_t>> Database::ReadTwoViewGeometryPairs() const {
  Statement stmt(db_, "SELECT pair_id FROM two_view_geometries ORDER BY pair_id");
  std::vector<std::pair<image_t, image_t>> pairs;
  while (stmt.Step()) pairs.push_back(PairIdToImagePair(stmt.ColumnInt64(0)));
  return pairs;
}

void Database::WriteTwoViewGeometry(image_t image_id1,
                                    image_t image_id2,
                                    const TwoViewGeometry& geometry) {
  CheckInTransaction(db_, "WriteTwoViewGeometry");
  CheckImagePair(image_id1, image_id2);
  CheckFinite(geometry);
  const pair_t pair_id = ImagePairToPairId(image_id1, image_id2);
  const TwoViewGeometry canonical =
      ShouldSwapImagePair(image_id1, image_id2) ? geometry.Inverted() : geometry;
  const auto [canonical_id1, canonical_id2] = PairIdToImagePair(pair_id);
  CheckMatchedImages(db_,
                     "two_view_geometries: cannot write pair_id=" + std::to_string(pair_id),
                     canonical_id1,
                     canonical_id2,
                     canonical.inlier_matches);

  // camera1/camera2 of COLMAP >= 4.2 are not listed, so they become NULL (unset).
  Statement stmt(db_,
                 "INSERT OR REPLACE INTO two_view_geometries(pair_id, rows, cols, data, config, F, "
                 "E, H, qvec, tvec) VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  stmt.BindInt64(1, static_cast<int64_t>(pair_id));
  BindMatches(&stmt, 2, 3, 4, canonical.inlier_matches);
  stmt.BindInt64(5, static_cast<int>(canonical.config));
  BindMatrix3d(&stmt, 6, canonical.F);
  BindMatrix3d(&stmt, 7, canonical.E);
  BindMatrix3d(&stmt, 8, canonical.H);
  if (canonical.cam2_from_cam1) {
    const Eigen::Quaterniond& q = canonical.cam2_from_cam1->rotation;
    const double qvec[4] = {q.w(), q.x(), q.y(), q.z()};
    stmt.BindBlob(9, qvec, sizeof(qvec));
    stmt.BindBlob(10, canonical.cam2_from_cam1->translation.data(), 3 * sizeof(double));
  } else {
    stmt.BindNull(9);
    stmt.BindNull(10);
  }
  stmt.Run();
}

void Database::DeleteTwoViewGeometry(image_t image_id1, image_t image_id2) {
  CheckInTransaction(db_, "DeleteTwoViewGeometry");
  CheckImagePair(image_id1, image_id2);
  Statement stmt(db_, "DELETE FROM two_view_geometries WHERE pair_id = ?");
  stmt.BindInt64(1, static_cast<int64_t>(ImagePairToPairId(image_id1, image_id2)));
  stmt.Run();
}

// ---------------------------------------------------------------------------------------------
// varcal_two_view_covariances
// ---------------------------------------------------------------------------------------------

bool Database::HasCovarianceTable() const { return TableExists(db_, kCovarianceTable); }

std::optional<Eigen::MatrixXd> Database::ReadCameraCovariance(camera_t camera_id) const {
  if (!TableExists(db_, kCameraCovarianceTable)) return std::nullopt;
  Statement stmt(db_, "SELECT rows, cols, data FROM varcal_camera_covariances WHERE camera_id = ?");
  stmt.BindInt64(1, camera_id);
  if (!stmt.Step()) return std::nullopt;
  const std::string label =
      std::string(kCameraCovarianceTable) + " camera_id=" + std::to_string(camera_id);
  const std::optional<Camera> camera = ReadCamera(camera_id);
  if (!camera) throw InputError(label + ": no such camera in the cameras table");
  const int64_t rows = stmt.ColumnInt64(0);
  const int64_t cols = stmt.ColumnInt64(1);
  const int64_t num_params = static_cast<int64_t>(camera->params.size());
  if (rows != num_params || cols != num_params) {
    throw InputError(label + ": rows x cols = " + std::to_string(rows) + " x " +
                     std::to_string(cols) + ", expected " + std::to_string(num_params) + " x " +
                     std::to_string(num_params) + " (the camera's parameters)");
  }
  const BlobView blob = stmt.ColumnBlob(2);
  CheckBlobSize(label, blob, rows, cols, sizeof(double));
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> row_major(rows, cols);
  std::memcpy(row_major.data(), blob.data, blob.num_bytes);
  const Eigen::MatrixXd covariance = row_major;
  if (!covariance.allFinite() || !covariance.isApprox(covariance.transpose())) {
    throw InputError(label + ": the covariance is not finite and symmetric");
  }
  return covariance;
}

void Database::WriteCameraCovariance(camera_t camera_id, const Eigen::MatrixXd& covariance) {
  CheckInTransaction(db_, "WriteCameraCovariance");
  const std::optional<Camera> camera = ReadCamera(camera_id);
  if (!camera) {
    throw std::invalid_argument("WriteCameraCovariance: no camera " + std::to_string(camera_id));
  }
  const Eigen::Index num_params = static_cast<Eigen::Index>(camera->params.size());
  if (covariance.rows() != num_params || covariance.cols() != num_params ||
      !covariance.allFinite()) {
    throw std::invalid_argument("WriteCameraCovariance: a finite " + std::to_string(num_params) +
                                " x " + std::to_string(num_params) + " matrix is needed");
  }
  Exec(db_, kCreateCameraCovarianceTableSql);
  Statement stmt(db_,
                 "INSERT OR REPLACE INTO varcal_camera_covariances(camera_id, rows, cols, data) "
                 "VALUES(?, ?, ?, ?)");
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> row_major =
      covariance;
  stmt.BindInt64(1, camera_id);
  stmt.BindInt64(2, num_params);
  stmt.BindInt64(3, num_params);
  stmt.BindBlob(4, row_major.data(), row_major.size() * sizeof(double));
  stmt.Run();
}

std::optional<TwoViewCovariance> Database::ReadTwoViewCovariance(image_t image_id1,
                                                                 image_t image_id2) const {
  CheckImagePair(image_id1, image_id2);
  if (!HasCovarianceTable()) return std::nullopt;
  const pair_t pair_id = ImagePairToPairId(image_id1, image_id2);
  Statement stmt(
      db_,
      std::string("SELECT rows, cols, data, num_inliers, chi2, variance_factor, "
                  "sigma_px, scaling, method, ") +
          (HasColumn(TableColumns(db_, kCovarianceTable), "intrinsics_data") ? "intrinsics_data"
                                                                             : "NULL") +
          ", " +
          (HasColumn(TableColumns(db_, kCovarianceTable), "points_data") ? "points_data" : "NULL") +
          " FROM varcal_two_view_covariances WHERE pair_id = ?");
  stmt.BindInt64(1, static_cast<int64_t>(pair_id));
  if (!stmt.Step()) return std::nullopt;
  const std::string label = PairRowLabel(kCovarianceTable, pair_id);
  const int64_t rows = stmt.ColumnInt64(0);
  const int64_t cols = stmt.ColumnInt64(1);
  if (rows != 6 || cols != 6) {
    throw InputError(label + ": rows x cols = " + std::to_string(rows) + " x " +
                     std::to_string(cols) + ", expected 6 x 6");
  }
  const BlobView blob = stmt.ColumnBlob(2);
  CheckBlobSize(label, blob, rows, cols, sizeof(double));
  RowMajorMatrix6d row_major;
  std::memcpy(row_major.data(), blob.data, blob.num_bytes);

  if (!row_major.allFinite()) {
    throw InputError(label + ": the covariance is not finite; estimate the pair again");
  }
  TwoViewCovariance covariance;  // about the canonical pose
  covariance.covariance = row_major;
  covariance.num_inliers = static_cast<int>(stmt.ColumnInt64(3));
  covariance.chi2 = stmt.ColumnDouble(4);
  covariance.variance_factor = stmt.ColumnDouble(5);
  covariance.sigma_px = stmt.ColumnDouble(6);
  covariance.scaling = stmt.ColumnText(7);
  covariance.method = stmt.ColumnText(8);
  const BlobView intrinsics = stmt.ColumnBlob(9);
  if (intrinsics.num_bytes > 0) {
    CheckBlobSize(label + " intrinsics_data", intrinsics, 6, 6, sizeof(double));
    RowMajorMatrix6d intrinsics_row_major;
    std::memcpy(intrinsics_row_major.data(), intrinsics.data, intrinsics.num_bytes);
    covariance.covariance_intrinsics = intrinsics_row_major;
  }
  const BlobView points = stmt.ColumnBlob(10);
  if (points.num_bytes > 0) {
    constexpr size_t kPointBytes = 10 * sizeof(double);
    if (points.num_bytes % kPointBytes != 0) {
      throw InputError(label + " points_data: " + std::to_string(points.num_bytes) +
                       " bytes, not a whole number of points of 10 doubles; delete the row and "
                       "estimate the pair again");
    }
    std::vector<double> values(points.num_bytes / sizeof(double));
    std::memcpy(values.data(), points.data, points.num_bytes);
    for (size_t i = 0; i < values.size(); i += 10) {
      const double* v = values.data() + i;
      TwoViewPoint point;
      point.point1_px = Eigen::Vector2d(v[0], v[1]);
      point.point2_px = Eigen::Vector2d(v[2], v[3]);
      point.covariance1_px << v[4], v[5], v[5], v[6];
      point.covariance2_px << v[7], v[8], v[8], v[9];
      covariance.points.push_back(point);
    }
  }
  if (!ShouldSwapImagePair(image_id1, image_id2)) return covariance;

  // Expressing it for (id2_canonical, id1_canonical) needs the pose it is about.
  const auto [canonical_id1, canonical_id2] = PairIdToImagePair(pair_id);
  const std::optional<TwoViewGeometry> geometry = ReadTwoViewGeometry(canonical_id1, canonical_id2);
  if (!geometry || !geometry->cam2_from_cam1) {
    throw InputError(label + ": the pair has no qvec/tvec in two_view_geometries, so the " +
                     "covariance cannot be converted to the order (" + std::to_string(image_id1) +
                     ", " + std::to_string(image_id2) + ")");
  }
  return covariance.Inverted(*geometry->cam2_from_cam1);
}

void Database::WriteTwoViewCovariance(image_t image_id1,
                                      image_t image_id2,
                                      const Rigid3d& cam2_from_cam1,
                                      const TwoViewCovariance& covariance) {
  CheckInTransaction(db_, "WriteTwoViewCovariance");
  CheckImagePair(image_id1, image_id2);
  if (!covariance.covariance.allFinite() || !cam2_from_cam1.rotation.coeffs().allFinite() ||
      !cam2_from_cam1.translation.allFinite()) {
    throw std::invalid_argument("WriteTwoViewCovariance: covariance or pose is not finite");
  }
  const pair_t pair_id = ImagePairToPairId(image_id1, image_id2);
  const bool swap = ShouldSwapImagePair(image_id1, image_id2);
  const TwoViewCovariance canonical = swap ? covariance.Inverted(cam2_from_cam1) : covariance;
  const auto [canonical_id1, canonical_id2] = PairIdToImagePair(pair_id);
  CheckMatchedImages(
      db_,
      std::string(kCovarianceTable) + ": cannot write pair_id=" + std::to_string(pair_id),
      canonical_id1,
      canonical_id2,
      {});

  // The covariance is about the stored pose: when the pair already has one, it must be the same.
  const std::optional<TwoViewGeometry> geometry = ReadTwoViewGeometry(canonical_id1, canonical_id2);
  if (geometry && geometry->cam2_from_cam1) {
    const Rigid3d canonical_pose = swap ? cam2_from_cam1.Inverse() : cam2_from_cam1;
    const double rotation_error =
        RotationAngleBetween(canonical_pose.rotation, geometry->cam2_from_cam1->rotation);
    const double translation_error =
        (canonical_pose.translation - geometry->cam2_from_cam1->translation).norm();
    if (rotation_error > 1e-9 || translation_error > 1e-9) {
      throw std::invalid_argument(
          "WriteTwoViewCovariance: cam2_from_cam1 differs from the pose stored in "
          "two_view_geometries for " +
          PairRowLabel("pair", pair_id));
    }
  }
  if (!canonical.points.empty() &&
      (!geometry || geometry->inlier_matches.size() != canonical.points.size())) {
    throw std::invalid_argument(
        "WriteTwoViewCovariance: " + std::to_string(canonical.points.size()) +
        " points for the inliers of " + PairRowLabel("pair", pair_id) + ", which has " +
        std::to_string(geometry ? geometry->inlier_matches.size() : 0));
  }

  Exec(db_, kCreateCovarianceTableSql);
  // Tables written before a column existed gain it (NULL in their rows: no intrinsics part, no
  // points).
  for (const char* column : {"intrinsics_data", "points_data"}) {
    if (!HasColumn(TableColumns(db_, kCovarianceTable), column)) {
      Exec(db_,
           std::string("ALTER TABLE varcal_two_view_covariances ADD COLUMN ") + column + " BLOB");
    }
  }
  Statement stmt(db_,
                 "INSERT OR REPLACE INTO varcal_two_view_covariances(pair_id, rows, cols, data, "
                 "num_inliers, chi2, variance_factor, sigma_px, scaling, method, intrinsics_data, "
                 "points_data) VALUES(?, 6, 6, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  const RowMajorMatrix6d row_major = canonical.covariance;
  stmt.BindInt64(1, static_cast<int64_t>(pair_id));
  stmt.BindBlob(2, row_major.data(), 36 * sizeof(double));
  stmt.BindInt64(3, canonical.num_inliers);
  stmt.BindDouble(4, canonical.chi2);
  stmt.BindDouble(5, canonical.variance_factor);
  stmt.BindDouble(6, canonical.sigma_px);
  stmt.BindText(7, canonical.scaling);
  stmt.BindText(8, canonical.method);
  const RowMajorMatrix6d intrinsics_row_major = canonical.covariance_intrinsics;
  if (canonical.covariance_intrinsics.isZero()) {
    stmt.BindNull(9);
  } else {
    stmt.BindBlob(9, intrinsics_row_major.data(), 36 * sizeof(double));
  }
  std::vector<double> points;
  for (const TwoViewPoint& point : canonical.points) {
    for (const double value : {point.point1_px.x(),
                               point.point1_px.y(),
                               point.point2_px.x(),
                               point.point2_px.y(),
                               point.covariance1_px(0, 0),
                               point.covariance1_px(0, 1),
                               point.covariance1_px(1, 1),
                               point.covariance2_px(0, 0),
                               point.covariance2_px(0, 1),
                               point.covariance2_px(1, 1)}) {
      points.push_back(value);
    }
  }
  if (points.empty()) {
    stmt.BindNull(10);
  } else {
    stmt.BindBlob(10, points.data(), points.size() * sizeof(double));
  }
  stmt.Run();
}

void Database::DeleteTwoViewCovariance(image_t image_id1, image_t image_id2) {
  CheckInTransaction(db_, "DeleteTwoViewCovariance");
  CheckImagePair(image_id1, image_id2);
  if (!HasCovarianceTable()) return;
  Statement stmt(db_, "DELETE FROM varcal_two_view_covariances WHERE pair_id = ?");
  stmt.BindInt64(1, static_cast<int64_t>(ImagePairToPairId(image_id1, image_id2)));
  stmt.Run();
}

namespace {

// Table names that reach SQL text must be plain identifiers (they come from varcal's code).
void CheckTableName(const std::string& table) {
  if (table.empty() || !std::all_of(table.begin(), table.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
      })) {
    throw std::invalid_argument("not a table name: '" + table + "'");
  }
}

}  // namespace

std::optional<std::vector<Eigen::Vector3d>> Database::ReadCorners(image_t image_id) const {
  if (!TableExists(db_, kCornersTable)) return std::nullopt;
  Statement stmt(db_, "SELECT rows, cols, data FROM varcal_corners WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  if (!stmt.Step()) return std::nullopt;
  const std::string label = std::string(kCornersTable) + " image_id=" + std::to_string(image_id);
  const int64_t rows = stmt.ColumnInt64(0);
  if (stmt.ColumnInt64(1) != 3) {
    throw InputError(label + ": cols = " + std::to_string(stmt.ColumnInt64(1)) +
                     ", expected 3 (float64 x, y, strength)");
  }
  const BlobView blob = stmt.ColumnBlob(2);
  CheckBlobSize(label, blob, rows, 3, sizeof(double));
  std::vector<double> values(static_cast<size_t>(3 * rows));
  if (rows > 0) std::memcpy(values.data(), blob.data, blob.num_bytes);
  std::vector<Eigen::Vector3d> corners(static_cast<size_t>(rows));
  for (size_t i = 0; i < corners.size(); ++i) {
    corners[i] = Eigen::Vector3d(values[3 * i], values[3 * i + 1], values[3 * i + 2]);
  }
  return corners;
}

void Database::WriteCorners(image_t image_id, const std::vector<Eigen::Vector3d>& corners) {
  CheckInTransaction(db_, "WriteCorners");
  if (!ImageExists(db_, image_id)) {
    throw InputError("varcal_corners: cannot write corners of image " + std::to_string(image_id) +
                     ": the image does not exist");
  }
  Exec(db_, kCreateCornersTableSql);
  Statement stmt(
      db_, "INSERT OR REPLACE INTO varcal_corners(image_id, rows, cols, data) VALUES(?, ?, 3, ?)");
  stmt.BindInt64(1, image_id);
  stmt.BindInt64(2, static_cast<int64_t>(corners.size()));
  std::vector<double> values;
  values.reserve(3 * corners.size());
  for (const Eigen::Vector3d& corner : corners)
    values.insert(values.end(), corner.data(), corner.data() + 3);
  stmt.BindBlob(3, values.data(), values.size() * sizeof(double));
  stmt.Run();
}

std::map<std::string, std::string> Database::ReadTextRecords(const std::string& table) const {
  CheckTableName(table);
  std::map<std::string, std::string> records;
  if (!TableExists(db_, table)) return records;
  Statement stmt(db_, "SELECT key, value FROM " + table);
  while (stmt.Step()) records[stmt.ColumnText(0)] = stmt.ColumnText(1);
  return records;
}

void Database::WriteTextRecord(const std::string& table,
                               const std::string& key,
                               const std::string& value) {
  CheckInTransaction(db_, "WriteTextRecord");
  CheckTableName(table);
  Exec(db_, "CREATE TABLE IF NOT EXISTS " + table + " (key TEXT PRIMARY KEY NOT NULL, value TEXT)");
  Statement stmt(db_, "INSERT OR REPLACE INTO " + table + "(key, value) VALUES(?, ?)");
  stmt.BindText(1, key);
  stmt.BindText(2, value);
  stmt.Run();
}

int64_t Database::CopyRows(const Database& source, const std::string& table) {
  CheckInTransaction(db_, "CopyRows");
  CheckTableName(table);
  if (!TableExists(source.db_, table)) return 0;
  if (!TableExists(db_, table)) {
    Statement definition(source.db_,
                         "SELECT sql FROM sqlite_master WHERE type = 'table' AND name = ?");
    definition.BindText(1, table);
    THROW_CHECK(definition.Step());
    Exec(db_, definition.ColumnText(0));
  }
  const std::vector<std::string> columns = TableColumns(source.db_, table);
  const std::vector<std::string> target_columns = TableColumns(db_, table);
  std::string names, placeholders;
  for (const std::string& column : columns) {
    if (!HasColumn(target_columns, column)) {
      throw InputError(path_ + ": table '" + table + "' has no column '" + column + "' of " +
                       source.path_ + "'s");
    }
    names += (names.empty() ? "\"" : ", \"") + column + "\"";
    placeholders += placeholders.empty() ? "?" : ", ?";
  }
  Statement select(source.db_, "SELECT " + names + " FROM " + table);
  Statement insert(
      db_, "INSERT OR REPLACE INTO " + table + "(" + names + ") VALUES(" + placeholders + ")");
  int64_t num_rows = 0;
  while (select.Step()) {
    for (size_t c = 0; c < columns.size(); ++c) {
      insert.BindValue(static_cast<int>(c) + 1, select.ColumnValue(static_cast<int>(c)));
    }
    insert.Run();
    insert.Reset();
    ++num_rows;
  }
  return num_rows;
}

void Database::DeleteDescriptors(image_t image_id) {
  CheckInTransaction(db_, "DeleteDescriptors");
  Statement stmt(db_, "DELETE FROM descriptors WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  stmt.Run();
}

void Database::DeleteAllMatchesAndGeometries() {
  CheckInTransaction(db_, "DeleteAllMatchesAndGeometries");
  Statement(db_, "DELETE FROM matches").Run();
  Statement(db_, "DELETE FROM two_view_geometries").Run();
  if (HasCovarianceTable()) Statement(db_, "DELETE FROM varcal_two_view_covariances").Run();
}

}  // namespace varcal
