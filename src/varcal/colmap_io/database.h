#pragma once

#include "varcal/geometry/camera_models.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

struct sqlite3;

namespace varcal {

// COLMAP's TwoViewGeometry::ConfigurationType.
enum class TwoViewConfig : int {
  kUndefined = 0,
  kDegenerate = 1,
  kCalibrated = 2,
  kUncalibrated = 3,
  kPlanar = 4,
  kPanoramic = 5,
  kPlanarOrPanoramic = 6,
  kWatermark = 7,
  kMultiple = 8,
  kCalibratedRig = 9,
};

struct Image {
  image_t image_id = 0;
  std::string name;  // relative to the image folder
  camera_t camera_id = 0;
};

// A row of two_view_geometries, seen from (image_id1, image_id2) in the order the caller asked for.
struct TwoViewGeometry {
  TwoViewConfig config = TwoViewConfig::kUndefined;
  std::vector<FeatureMatch> inlier_matches;
  std::optional<Eigen::Matrix3d> F;  // x2^T F x1 = 0, pixels
  std::optional<Eigen::Matrix3d> E;  // x2^T E x1 = 0, normalized coordinates
  std::optional<Eigen::Matrix3d> H;  // x2 ~ H x1, pixels
  std::optional<Rigid3d> cam2_from_cam1;

  // The same geometry seen from (image_id2, image_id1): columns swapped, F^T, E^T, H^-1, inverse
  // pose. The one place where COLMAP's swap/invert rule is implemented.
  TwoViewGeometry Inverted() const;
};

// A row of varcal_two_view_covariances: the 6x6 covariance of [dtheta (3); dt (3)] about the pair's
// stored cam2_from_cam1 (R, t), |t| = 1: the true pose is Exp([dtheta]x) R and (t + dt)/|t + dt|
// with dt orthogonal to t (rank 5).
// One inlier of a pair whose pose was estimated from refined points (least-squares matching): the
// two points it was estimated with (COLMAP pixels) and their pixel covariances.
struct TwoViewPoint {
  Eigen::Vector2d point1_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d point2_px = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance1_px = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d covariance2_px = Eigen::Matrix2d::Zero();
};

struct TwoViewCovariance {
  Matrix6d covariance = Matrix6d::Zero();
  // The part of `covariance` that comes from the cameras' intrinsics (column intrinsics_data,
  // NULL when zero): an error that every pair of the same cameras shares, which fusion must not
  // average away.
  Matrix6d covariance_intrinsics = Matrix6d::Zero();
  int num_inliers = 0;
  double chi2 = 0;
  double variance_factor = 1;
  double sigma_px = 0;
  std::string scaling;  // "a_priori", "a_posteriori", "conservative" or "empirical"
  std::string method;   // e.g. "trivedi_lm"
  // Column points_data (NULL: empty, the pose came from the keypoints with sigma_px): one entry
  // per inlier match of the pair's two_view_geometries row, in its order, as 10 doubles x1 y1 x2
  // y2, S1 xx xy yy, S2 xx xy yy.
  std::vector<TwoViewPoint> points;

  // The covariance of the inverse pair (image_id2, image_id1), about the inverse pose
  // (R^T, -R^T t), where cam2_from_cam1 = (R, t) is the pose this covariance is about (the points'
  // two images swap places). Linearised:
  //   dtheta' = -R^T dtheta,  dt' = -R^T [t]x dtheta - R^T dt,
  // i.e. C' = J C J^T with J = [[-R^T, 0], [-R^T [t]x, -R^T]] (also for covariance_intrinsics).
  // Other fields are copied.
  TwoViewCovariance Inverted(const Rigid3d& cam2_from_cam1) const;
};

// The layout of a database, detected from its columns (never from user_version).
struct DatabaseLayout {
  bool images_have_priors = false;        // 3.8/3.9: images.prior_qw..prior_tz
  bool has_pose_priors = false;           // >= 3.10
  bool pose_priors_have_gravity = false;  // >= 4.0: pose_priors.gravity, corr_data_id, ...
  bool has_rigs = false;                  // >= 3.12: rigs, frames, frame_data
  bool descriptors_have_type = false;     // >= 4.0
  bool two_view_have_cameras = false;     // >= 4.2.0.dev: camera1, camera2
};

// A COLMAP database (SQLite) opened with the C API. Not copyable; one connection per object.
// Every write method must be called inside a Transaction (std::invalid_argument otherwise).
// Bad content (missing tables, wrong blob sizes, unknown camera models, unknown image ids) throws
// InputError with a one-line message naming the table, the row and the problem.
class Database {
 public:
  enum class OpenMode { kReadOnly, kReadWrite, kCreate };

  // kReadOnly/kReadWrite: the file must exist and hold COLMAP's tables (InputError otherwise).
  // kCreate: creates the file with the 3.8 schema if missing; refuses a path that exists but is not
  // a COLMAP database. Sets a busy timeout (10 s) and foreign_keys=ON; never changes user_version
  // nor the journal mode. The layout is detected from the columns (PRAGMA table_info).
  Database(const std::string& path, OpenMode mode);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  const std::string& Path() const { return path_; }
  const DatabaseLayout& Layout() const { return layout_; }

  // Transactions: Begin ... Commit; the destructor of an uncommitted transaction rolls back.
  class Transaction {
   public:
    explicit Transaction(Database* database);
    ~Transaction();
    void Commit();
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;

   private:
    Database* database_;
    bool done_ = false;
  };

  // Whether any keypoints, matches or two-view geometries (rows > 0) are stored: a database whose
  // results a write would touch, so that a backup is made first.
  bool HoldsResults() const;
  // Rows of keypoints, and of matches, with rows > 0.
  int64_t NumKeypointRows() const;
  int64_t NumMatchRows() const;

  // Copies the database file to "<path>.varcal-backup-<YYYYmmdd-HHMMSS>" (plus "-1", "-2", ... if
  // that exists) and returns the new path. In WAL mode the WAL is checkpointed first
  // (PRAGMA wal_checkpoint(FULL)), so that the single file holds every committed change; during the
  // copy a read transaction keeps other connections from changing the file. Must be called outside
  // a transaction (std::invalid_argument otherwise); std::runtime_error if the copy fails.
  std::string Backup() const;

  // --- cameras ---
  std::vector<Camera> ReadAllCameras() const;  // throws InputError for an unknown model id
  std::optional<Camera> ReadCamera(camera_t camera_id) const;
  camera_t WriteCamera(const Camera& camera);  // camera_id 0 = new id; returns the id
  void UpdateCamera(const Camera& camera);

  // --- images ---
  std::vector<Image> ReadAllImages() const;
  std::optional<Image> ReadImage(image_t image_id) const;
  std::optional<Image> ReadImageWithName(const std::string& name) const;
  image_t WriteImage(const Image& image);  // image_id 0 = new id; adds frames rows if needed

  // --- prior rotations (3.8/3.9 layout: images.prior_qw..prior_qz) ---
  // The image's prior cam_from_world rotation; nullopt when NULL or the layout has no such column.
  std::optional<Eigen::Quaterniond> ReadImagePriorRotation(image_t image_id) const;
  // Writes prior_qw..prior_qz (the prior position is left as it is). InputError when the layout
  // has no prior_* columns or the image does not exist.
  void WriteImagePriorRotation(image_t image_id, const Eigen::Quaterniond& cam_from_world);

  // --- gravity priors (>= 4.0 layout: pose_priors.gravity, three float64 in the camera frame) ---
  // Of the row with corr_data_id = image_id, corr_sensor_type = 0 (a camera); nullopt when there
  // is none or its gravity is NULL.
  std::optional<Eigen::Vector3d> ReadGravityPrior(image_t image_id) const;
  // Updates the gravity of that row, or adds a row (corr_sensor_id = the image's camera, position
  // and its covariance NaN, coordinate_system -1, undefined); any position already there is kept.
  // InputError when the layout has no pose_priors.gravity or the image does not exist.
  void WriteGravityPrior(image_t image_id, const Eigen::Vector3d& gravity_in_cam);

  // --- keypoints (x, y in COLMAP's pixel convention, kept as stored) and descriptors ---
  // Reads 2, 4 or 6 float32 columns, returns x, y. An image without a row gives an empty vector.
  // InputError for other cols (when rows > 0) or a blob whose size is not rows*cols*4.
  std::vector<Eigen::Vector2d> ReadKeypoints(image_t image_id) const;
  int NumKeypoints(image_t image_id) const;
  // Writes rows = N, cols = 2 (also when N = 0).
  void WriteKeypoints(image_t image_id, const std::vector<Eigen::Vector2d>& keypoints);
  // uint8 N x cols, row-major (COLMAP 3.8: cols = 128).
  using Descriptors = Eigen::Matrix<uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  // An image without a row gives a 0 x 0 matrix.
  Descriptors ReadDescriptors(image_t image_id) const;
  // Inserts or replaces; writes descriptors.type = 0 (SIFT) when the layout has that column.
  void WriteDescriptors(image_t image_id, const Descriptors& descriptors);

  // --- matches (raw) ---
  // Pair methods require image_id1 != image_id2, both in [1, 2147483647) (std::invalid_argument).
  // Matches of (image_id1, image_id2) in that order (columns swapped when id1 > id2); empty when
  // the pair has no row. Reading and writing check that both images exist and, for an image that
  // has a keypoints row, that every feature index is below its keypoint count (InputError); an
  // image without a keypoints row is not checked.
  std::vector<FeatureMatch> ReadMatches(image_t image_id1, image_t image_id2) const;
  // All pairs with rows > 0, canonical order, sorted by pair_id.
  std::vector<std::pair<image_t, image_t>> ReadMatchedImagePairs() const;
  int NumMatches(image_t image_id1, image_t image_id2) const;
  void WriteMatches(image_t image_id1, image_t image_id2, const std::vector<FeatureMatch>& matches);
  void DeleteMatches(image_t image_id1, image_t image_id2);

  // --- two-view geometries ---
  // The row of the pair seen from (image_id1, image_id2) (Inverted() when id1 > id2), with the same
  // checks as ReadMatches for the inlier matches. NULL or zero-length blobs read as unset, as do
  // all-zero F/E/H and an all-zero qvec (or identity qvec with zero tvec: COLMAP's "not computed").
  std::optional<TwoViewGeometry> ReadTwoViewGeometry(image_t image_id1, image_t image_id2) const;
  // All rows (any rows count), canonical order, sorted by pair_id.
  std::vector<std::pair<image_t, image_t>> ReadTwoViewGeometryPairs() const;
  // Inserts or replaces; NULL for every unset matrix/pose.
  void WriteTwoViewGeometry(image_t image_id1, image_t image_id2, const TwoViewGeometry& geometry);
  void DeleteTwoViewGeometry(image_t image_id1, image_t image_id2);

  // --- varcal_two_view_covariances (created when first written) ---
  std::optional<TwoViewCovariance> ReadTwoViewCovariance(image_t image_id1,
                                                         image_t image_id2) const;
  // Reading for id1 > id2 converts with Inverted(stored pose), which needs the pair's qvec/tvec in
  // two_view_geometries (InputError if missing). Writing takes the pose the covariance is about, in
  // the caller's order (for inverting when id1 > id2); when two_view_geometries already holds a
  // pose for the pair, it must be the same (std::invalid_argument). Inserts or replaces.
  void WriteTwoViewCovariance(image_t image_id1,
                              image_t image_id2,
                              const Rigid3d& cam2_from_cam1,
                              const TwoViewCovariance& covariance);
  void DeleteTwoViewCovariance(image_t image_id1, image_t image_id2);

  // --- varcal_camera_covariances (created when first written) ---
  // The covariance of a camera's parameters (n x n, n the number of its model's parameters, in
  // their order; float64 row-major): how well its intrinsics are known. InputError for a row of
  // another size, a blob of the wrong length, or a matrix that is not finite and symmetric.
  std::optional<Eigen::MatrixXd> ReadCameraCovariance(camera_t camera_id) const;
  // Inserts or replaces; the camera must exist and the size fit its model (std::invalid_argument).
  void WriteCameraCovariance(camera_t camera_id, const Eigen::MatrixXd& covariance);

  // --- varcal_corners (created when first written) ---
  // The detector's corners of an image at full precision: float64 x, y (COLMAP's pixel
  // convention) and strength, one row of 3 per corner, in the detector's order. keypoints holds
  // them rounded to float32; work split over processes (`varcal detect`, then shards of
  // `varcal match`) reads these, so that it matches exactly the corners one process would.
  // nullopt when the image has no row; InputError for a row of the wrong size.
  std::optional<std::vector<Eigen::Vector3d>> ReadCorners(image_t image_id) const;
  // Inserts or replaces; the image must exist (InputError).
  void WriteCorners(image_t image_id, const std::vector<Eigen::Vector3d>& corners);

  // --- varcal's text records: tables (key TEXT PRIMARY KEY, value TEXT), created when first
  // written (a shard's varcal_shard, a project's varcal_merged_options) ---
  // Every row; empty when the table does not exist.
  std::map<std::string, std::string> ReadTextRecords(const std::string& table) const;
  void WriteTextRecord(const std::string& table, const std::string& key, const std::string& value);

  // Copies every row of `table` of `source` into this database as stored (INSERT OR REPLACE,
  // columns by name), creating the table from the source's definition when this database lacks
  // it; nothing when the source lacks it. Returns the number of rows. InputError when this
  // database's table lacks a column of the source's. No row is checked: the caller checks that
  // the source belongs here (same images and cameras), as `varcal merge` does.
  int64_t CopyRows(const Database& source, const std::string& table);

  // Deletes the descriptors of an image (stale once its keypoints are replaced).
  void DeleteDescriptors(image_t image_id);
  // Deletes every row of matches, two_view_geometries and varcal_two_view_covariances: their
  // feature indices are meaningless once the keypoints are replaced.
  void DeleteAllMatchesAndGeometries();
  bool HasCovarianceTable() const;

 private:
  std::string path_;
  sqlite3* db_ = nullptr;
  DatabaseLayout layout_;
  friend class Transaction;
};

}  // namespace varcal
