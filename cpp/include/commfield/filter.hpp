#pragma once
/// @brief The grid filters: the fusion center's Bayesian filter (Eq. 3) and a robot's local
/// assessment P_l (Eq. 10). Both are kept in information form and discretised exactly for a
/// step dt with the robot held still: per cell, 1/P <- 1/P + Psi(d) dt, which never goes
/// negative (an Euler step of Eq. 3 does). A step touches only the cells of the sensing disk.
#include <cstdint>
#include <vector>

#include "commfield/grid.hpp"
#include "commfield/random.hpp"
#include "commfield/sensing.hpp"
#include "commfield/validation.hpp"

namespace commfield {

/// @brief The fusion center's estimate s_hat(q) and error variance P(q) (Eq. 3). Stored as the
/// information I = 1/P and the information vector y = I s_hat; initially P = P0, s_hat = 0.
class FusionFilter {
 public:
  FusionFilter(const Grid& g, double P0);

  /// @brief One step of length dt of a delivering robot held at the disk's centre: for each
  /// cell q of the disk, w = Psi(|q - xi|) dt and a simulated
  /// observation z = s(q) + v, v ~ N(0, 1/w) (one rng.normal() per cell, row by row), fused
  /// exactly: I <- I + w, y <- y + w z, i.e. s_hat <- (I s_hat + w z) / (I + w).
  void observe(const Disk& disk, double dt, const GridMap& s, Rng& rng);

  /// @brief Asks the memory system for the cells observe(disk, ...) will update (a hint; no
  /// effect on any value): a team's next robot's, while this one's observe() runs.
  void prefetch(const Disk& disk, const GridMap& s) const;

  /// @brief Marks the cells over which sum_P_region() is kept (e.g. the connected region C);
  /// the mask has the grid's shape.
  void set_region(const BoolMapRef& mask);
  /// @brief Marks the free cells over which sum_P_free() is kept (the cells without obstacles
  /// of a real place), apart from set_region's; until it is set, sum_P_free() is sum_P().
  void set_free(const BoolMapRef& mask);

  /// @brief P = 1 / I.
  GridMap P() const;
  /// @brief s_hat = y / I.
  GridMap s_hat() const;
  const GridMap& information() const { return info_; }

  /// @brief Sum of P over all cells, kept up to date step by step (Pi(t) / h^2); it never
  /// increases.
  double sum_P() const { return sum_P_; }
  /// @brief Sum of P over the region of set_region, and the region's number of cells.
  double sum_P_region() const { return sum_P_region_; }
  long region_size() const { return region_size_; }
  /// @brief Sum of P over the cells of set_free, and their number.
  double sum_P_free() const { return has_free_ ? sum_P_free_ : sum_P_; }
  long free_size() const { return has_free_ ? free_size_ : grid_.size(); }

 private:
  Grid grid_;
  GridMap info_, y_;
  GridMap region_;  // 1 inside the tracked region, 0 outside
  GridMap free_;    // 1 on the free cells of set_free, 0 elsewhere (empty until set)
  std::vector<double> normals_, dP_, dPr_;  // per-cell scratch of one observe()
  double sum_P_ = 0.0, sum_P_region_ = 0.0;
  long region_size_ = 0;
  bool has_free_ = false;
  double sum_P_free_ = 0.0;
  long free_size_ = 0;
};

/// @brief Prefetches the disk's cells of a map (ny cells per row) for writing.
void prefetch_disk(const double* map, long ny, const Disk& disk);

/// @brief Adds Psi(|q - xi|) dt over the disk's cells to an information map (ny cells per
/// row), row by row: the one update of Eq. (10), shared by the classes below.
void add_disk_information(double* info, long ny, const DiskRow* rows, std::size_t n_rows,
                          const double* psi, double dt);

/// @brief Robot l's local assessment P_l (Eq. 10), in information form, starting at P0.
class LocalAssessment {
 public:
  LocalAssessment(const Grid& g, double P0);
  /// @brief One step of length dt of robot j's received observations (j = l or a neighbour):
  /// 1/P_l <- 1/P_l + Psi(|q - xi_j|) dt over j's disk.
  void observe(const Disk& disk, double dt);
  GridMap P() const;
  const GridMap& information() const { return info_; }

 private:
  Grid grid_;
  GridMap info_;
};

/// @brief The local assessments P_l (Eq. 10) of a team, in information form, starting at
/// P0, with the updates of robot-robot links deferred to the reads that need them.
///
/// A step posts the disk of every delivering robot (post) and notes which map takes which
/// disk (receive, in the order the eager update would run them). The updates wait in a
/// per-map list and run, in the order noted, when a read needs them: information(l, region)
/// runs every waiting update of map l that reaches the region's cells, with every earlier
/// waiting update that reaches the same cells (by bounding boxes); information(l) runs them
/// all; and all run once `batch` steps wait. So each cell of each map takes the same
/// additions in the same order as LocalAssessment::observe called at receive time: the maps
/// are the same bit for bit. What it saves: a map takes a batch's updates together, while
/// the cells they touch are in cache, instead of one sweep through a map per linked pair and
/// step (with many robots, R maps of a large grid do not fit in any cache).
///
/// With n_maps = 1 (links "always": every robot's map is the same) the updates run at
/// observe(), as LocalAssessment's.
///
/// Order::Regrouped (for large teams): a read of a region runs only the waiting updates that
/// reach it, and the rest run by sender when the batch is full (or at a whole-map read):
/// the disks one map received from one robot over the batch are summed in a small buffer,
/// which is then added to the map once, so a map takes one update per linked pair and
/// batch instead of one per pair and step, and each robot's disks are read once per batch.
/// The sums are regrouped (I + (a + b) instead of (I + a) + b), so a cell may differ from
/// the eager order's by a few rounding errors of its value (tests/cpp/test_filter.cpp
/// checks 1e-12 relative); a run is still fixed bit for bit by its inputs. What waits is
/// one bit per (map, sender, step) of the batch: receive() sets a bit, and a read looks only
/// at the senders whose disks of the batch come near the region (one box per sender). A
/// posted quartic disk without occlusion is kept as its rows and centre, its Psi recomputed
/// with Disk::place's expressions (the same values bit for bit) once per sender when the
/// batch is added, and per disk when a read needs it. When the batch is added, a sender's
/// disks are laid out once on its box as whole aligned chunks of 8 cells (Psi in a disk's
/// cells, 0 around them) and each of its groups is summed chunk by chunk: adding 0 dt leaves
/// a sum as it was, so every cell takes the same additions in the same order as row by row.
///
/// receive() takes each posted disk at most once per map, and every map takes a posted disk
/// with the same dt (the first receive's); anything else throws std::logic_error.
class LocalAssessments {
 public:
  /// @brief How the waiting updates are added: in the eager order (bit for bit), or
  /// regrouped by sender (see the class comment).
  enum class Order { Eager, Regrouped };
  /// @brief n_maps maps (1, or one per robot) for n_robots robots; batch >= 1 steps wait at
  /// most (0: 16 steps in the eager order, 64 regrouped).
  LocalAssessments(const Grid& g, double P0, int n_maps, int n_robots, int batch = 0,
                   Order order = Order::Eager);
  Order order() const { return order_; }

  int size() const { return static_cast<int>(info_.size()); }
  /// @brief The map robot l reads (map 0 for every robot when there is one map).
  int map_of(int l) const { return info_.size() == 1 ? 0 : l; }

  /// @brief Map m takes robot j's disk of this step at once (no deferral).
  void observe(int m, const Disk& disk, double dt);
  /// @brief Starts a step; runs every waiting update once `batch` steps wait.
  void begin_step();
  /// @brief Robot j's disk of this step, kept for receive(); once per step and robot.
  void post(int j, const Disk& disk);
  /// @brief Map m takes robot j's posted disk of this step with weight dt (deferred).
  void receive(int m, int j, double dt);

  /// @brief Map m with every update run.
  const GridMap& information(int m) const;
  /// @brief Map m, up to date on the cells of `region` (others may still wait).
  const GridMap& information(int m, const Disk& region) const;
  /// @brief Asks the memory system for the cells of map m on the disk (a hint, as
  /// FusionFilter::prefetch): the next robot's controller reads them.
  void prefetch(int m, const Disk& disk) const;
  /// @brief P = 1 / I of map m.
  GridMap P(int m) const { return information(m).cwiseInverse(); }
  /// @brief Updates waiting over all maps (for tests and benchmarks).
  std::size_t n_waiting() const;

 private:
  struct Box {
    int i0 = 0, i1 = -1, j0 = 0, j1 = -1;  // inclusive cell ranges; empty if i1 < i0
    bool overlaps(const Box& o) const {
      return i0 <= o.i1 && o.i0 <= i1 && j0 <= o.j1 && o.j0 <= j1;
    }
    bool meets(const Box& o) const {  // overlaps(o), without branches
      return (i0 <= o.i1) & (o.i0 <= i1) & (j0 <= o.j1) & (o.j0 <= j1);
    }
  };
  struct Stamp {  // a posted disk: its rows and Psi per cell
    std::vector<DiskRow> rows;
    std::vector<double> psi;
    Box box;
    long step = -1;  // the step it was posted in
    double dt = 0.0;  // Order::Regrouped: the dt its receivers take (the first receive's)
    long n_cells = 0;
    // Regrouped, the quartic without occlusion: psi is empty and recomputed from the rows,
    // the centre and the quartic's parameters (Disk::place's expressions).
    bool recompute = false;
    double x = 0.0, y = 0.0, alpha = 0.0, r2 = 0.0;
  };
  struct Item {
    std::size_t slot;  // into ring_
    double dt;
  };
  static Box box_of(const Disk& disk);
  static void widen(Box& b, const Box& o);
  Stamp& stamp_of(int j);  // this step's slot of robot j
  // Robot j's slot of step t of the batch.
  const Stamp& slot(int t, int j) const {
    return ring_[static_cast<std::size_t>(t) * static_cast<std::size_t>(n_robots_) +
                 static_cast<std::size_t>(j)];
  }
  void psi_into(const Stamp& s, double* out) const;  // the stamp's Psi per cell
  // The same, each non-empty row's cells at out(row) (a double*), rows in order.
  template <class Out>
  void psi_rows(const Stamp& s, Out out) const;
  const double* psi_of(const Stamp& s) const;         // its Psi (kept, or into scratch_)
  // Adds the stamp with weight dt to map m, its Psi given (or null: psi_of).
  void apply(int m, const Stamp& s, double dt, const double* psi) const;
  void cache_sender(int j) const;  // sender j's disks of the batch into the chunks below
  void run_all(int m) const;
  void run_reaching(int m, const Box& region) const;
  // Order::Regrouped: the waiting updates of map m from sender j, one bit per step of the
  // batch (bit t of word t / 64), set by receive() in step order.
  std::uint64_t* mask(int m, int j) const {
    return masks_.data() + (static_cast<std::size_t>(m) * static_cast<std::size_t>(n_robots_) +
                            static_cast<std::size_t>(j)) *
                               words_;
  }
  // What a (map, sender) mask adds: its disks, their union box and their cells, summed.
  struct Group {
    int m = -1, j = -1;
    std::size_t n = 0;
    Box box;
    long cells = 0;
  };
  Group group(int m, int j) const;
  void fuse_all() const;
  void fuse_map(int m) const;
  void fuse(const Group& grp) const;      // adds the group and clears its bits
  static bool summed(const Group& grp);   // whether grp is added as one box (else disk by disk)
  void prefetch(const Group& grp) const;

  Grid grid_;
  int n_robots_, batch_;
  Order order_;
  int step_in_batch_ = -1;
  long step_ = -1;  // steps begun
  mutable std::vector<GridMap> info_;
  std::vector<Stamp> ring_;  // batch_ x n_robots_: slot = step_in_batch * n_robots + j
  mutable std::vector<std::vector<Item>> waiting_;  // Order::Eager: per map, in the order received
  mutable std::vector<char> mark_;                  // scratch of run_reaching
  mutable std::vector<int> near_;                   // scratch of run_reaching (Regrouped)
  mutable std::vector<Box> need_;
  // Order::Regrouped: n_maps x n_robots masks of words_ words each; per sender the union box
  // of its disks posted in this batch.
  std::size_t words_ = 0;
  mutable std::vector<std::uint64_t> masks_;
  std::vector<Box> sender_box_;
  mutable std::vector<double> sum_;  // scratch of fuse: the summed disks, on the sender's box
  mutable std::vector<double> scratch_;  // recomputed Psi of one disk
  // Sender cached_j_'s disks of the batch as fuse adds them (cache_sender): each disk row a
  // run of whole chunks of kChunk cells on the sender's box (rows of cached_stride_ cells,
  // 64-byte aligned), its Psi in the row's cells and 0 around them.
  mutable int cached_j_ = -1;
  static constexpr int kChunk = 8;
  struct Run {
    long at;     // first cell in the box (row-major, cached_stride_ per row)
    long value;  // first value in padded_data_
    long n;      // chunks
  };
  static double* aligned_chunks(std::vector<double>& v, std::size_t n);
  mutable std::vector<Run> runs_;               // disk after disk, rows in order
  mutable std::vector<std::size_t> runs_of_;    // disk of step t: runs_of_[t] .. runs_of_[t + 1]
  mutable std::vector<double> padded_;          // storage of padded_data_
  mutable double* padded_data_ = nullptr;
  mutable Box cached_box_;
  mutable long cached_stride_ = 0;
};

}  // namespace commfield
