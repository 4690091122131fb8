#pragma once
// Bits on a moving belt, followed from frame to frame. Each detection is moved back by the belt's
// travel since a fixed origin (the encoder), so a bit lying still on the belt keeps one position
// in belt coordinates while it crosses the camera's view; a detection near a track's position is
// that bit again. Each track votes its class over the frames (score-weighted), keeps the axis and
// heading it was best seen with, and knows where the bit is at any later encoder reading. A track
// the camera should have seen but did not, too often, is dropped before it is ever offered; a
// bit that passes the pick window's far end unpicked is counted missed and reported.
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace picker::conveyor {

struct TrackerOptions {
  int classes = 12;
  cv::Point2d travel_direction{1, 0};  // unit vector, world mm: the way the belt moves
  double gate_mm = 6;                  // a detection this close to a track's place is that bit
  int confirm_hits = 2;                // seen this often before it may be picked
  int max_misses = 3;                  // unconfirmed, unseen this often where the camera looks: dropped
  // Confirmed, unseen this often in a row where the camera looks, the belt standing since it was
  // last seen: gone (taken by hand, or a second track of a bit picked).
  int vanish_misses = 20;
  // The camera's view along the travel, world mm: where a track is expected to be seen.
  double view_from_mm = -80, view_to_mm = 80;
  double view_margin_mm = 15;          // near the view's edges a bit may be cut off: not a miss (on a moving belt)
  // Bits enter upstream: a first sighting this near the view's downstream end is a piece of a bit
  // leaving (its centre not the bit's), not a new bit; once the belt has carried a view's length
  // past (before that, and on a standing belt, what lies there was there at the start).
  double no_new_tracks_mm = 40;
};

struct Observation {
  int class_id = 0;
  float score = 0;
  cv::Point2d position_mm;  // world, at the frame's capture
  bool oriented = false;
  double angle_deg = 0, heading_deg = 0;
  double length_mm = 0, width_mm = 0;  // its outline's sides
  bool clipped = false;  // cut off by the frame's edge: its centre is not the bit's, so it is not used
};

struct Track {
  int id = 0;
  cv::Point2d belt_mm;  // where it lies on the belt: world position minus the travel at capture
  std::vector<double> votes;  // per class, summed scores
  int hits = 0, misses = 0;
  bool confirmed = false;
  bool oriented = false;
  double angle_deg = 0, heading_deg = 0, best_score = 0;
  double length_mm = 0, width_mm = 0;  // from the same sighting as the angle
  int first_frame = 0, last_frame = 0;
  double seen_at_travel = 0;  // the encoder when it was last seen

  int classId() const;
  double classShare() const;  // the voted class's share of all votes, [0, 1]
};

class BitTracker {
 public:
  explicit BitTracker(TrackerOptions options);

  // One frame, captured at encoder travel `travel_mm`.
  void update(double travel_mm, const std::vector<Observation>& observations);

  // A track's world position when the encoder reads `travel_mm`.
  cv::Point2d worldAt(const Track& t, double travel_mm) const;
  // Its position along the travel (world mm) then.
  double alongAt(const Track& t, double travel_mm) const;

  const std::vector<Track>& tracks() const { return tracks_; }
  const Track* find(int id) const;
  // The robot took it (it leaves the tracker), or it passed downstream unpicked (counted missed).
  bool markPicked(int id);
  // Every track at or past `along_mm` when the encoder reads `travel_mm` leaves the tracker and is
  // returned: a bit that went by unpicked, for the count and the report. Sightings of it while it
  // is still in view make no new track.
  std::vector<Track> dropPassed(double travel_mm, double along_mm);

  int framesSeen() const { return frame_; }
  int dropped() const { return dropped_; }  // unconfirmed tracks the camera did not see again
  int vanished() const { return vanished_; }  // confirmed ones it stopped seeing in its view

 private:
  TrackerOptions o_;
  std::vector<Track> tracks_;
  std::vector<cv::Point2d> gone_;  // belt positions of passed tracks, until they leave the view
  double first_travel_ = 0;  // the encoder at the first frame
  int next_id_ = 1, frame_ = 0, dropped_ = 0, vanished_ = 0;
};

}  // namespace picker::conveyor
